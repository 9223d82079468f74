"""Mixed fleets: vehicles[].comm_radius_m (Delta_i) is validated at load, and every pair is
judged against its own Delta_ij = min(Delta_i, Delta_j); each refusal is one line naming
the file and the field or the pair."""
import copy

import numpy as np
import pytest
import yaml

from swarmctl import config
from swarmctl.domain.model import build_model, initial_edge_ids

MIXED = "configs/mixed-fleet.yaml"
with open(MIXED) as fh:
    TREE = yaml.safe_load(fh)


def tree_with(**edits):
    t = copy.deepcopy(TREE)
    for path, value in edits.items():
        node = t
        keys = path.split("/")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
        node[int(keys[-1]) if isinstance(node, list) else keys[-1]] = value
    return t


def refused(tree) -> str:
    with pytest.raises(config.ConfigError) as exc:
        config.from_tree(tree, MIXED)
    msg = str(exc.value)
    assert msg.startswith(MIXED) and "\n" not in msg, msg
    return msg


def test_mixed_config_loads_with_per_pair_delta():
    """The shipped config: two 35 m vehicles; its initial graph is the pairs within their own
    Delta_ij (1-2, 1-3, 2-3 at 44-45 m between long-range radios; 1-4, 2-5 at 28 m), not 3-4
    or 3-5 (46 m: within 50 m but beyond 35 m)."""
    cfg = config.load(MIXED)
    assert cfg.mixed_comm and cfg.comm_max_m == 50.0
    assert cfg.comm_radii_m().tolist() == [50.0, 50.0, 50.0, 35.0, 35.0]
    assert initial_edge_ids(cfg) == [(1, 2), (1, 3), (1, 4), (2, 3), (2, 5)]
    model = build_model(cfg)
    n = model.n
    keys = {(int(k) // n, int(k) % n) for k in model.initial_edge_keys}
    assert keys == {(0, 1), (0, 2), (0, 3), (1, 2), (1, 4)}
    i, j = np.array([0, 0, 3]), np.array([1, 3, 4])
    assert cfg.pair_comm_m(i, j).tolist() == [50.0, 35.0, 35.0]


@pytest.mark.parametrize("value, field", [
    (float("nan"), "vehicles.3.comm_radius_m (vehicle id 4): nan is not a finite number"),
    (-1.0, "vehicles.3.comm_radius_m (vehicle id 4)"),
    (30.0, "vehicles.3.comm_radius_m (vehicle id 4) = 30 m must be > 30.1 m = "
           "max(min_separation_m, obstacle_min_separation_m, obstacle_active_m) + eps_m"),
])
def test_bad_comm_radius_is_refused_naming_the_field(value, field):
    msg = refused(tree_with(**{"vehicles/3/comm_radius_m": value}))
    assert field in msg, msg


def test_initial_graph_uses_each_pairs_delta():
    """Vehicle 4 moved to 40 m from 1: within the fleet's 50 m but beyond its own 35 m, so it
    has no initial edge and Assumption 1 fails (with one Delta it would be linked)."""
    msg = refused(tree_with(**{"vehicles/3/start_enu_m": [-28.28427, 28.28427, 0.0]}))
    assert "not connected (Assumption 1)" in msg and "min(Delta_i, Delta_j)" in msg, msg


def test_pair_starting_in_the_thin_band_below_its_delta_is_refused():
    """34.95 m apart with Delta_ij = 35 m: within Delta_ij (an initial edge of (37)) but not
    inside Delta_ij - eps, where (6) would never see it."""
    msg = refused(tree_with(**{"vehicles/3/start_enu_m": [-24.713, 24.713, 0.0]}))
    assert "vehicles: 1 and 4 start 34.95 m apart, within their Delta_ij" in msg, msg
    assert "Delta_ij - eps_m = 34.9 m" in msg, msg


def test_desired_distance_beyond_a_pairs_delta_is_refused():
    """d_3-4 = 40 m for a 50 m / 35 m pair: the formation asks for a distance at which the two
    no longer hear each other."""
    msg = refused(tree_with(**{"formation/pairs/3-4": 40.0}))
    assert "formation: d_3-4 = 40 m must be < Delta_ij - eps_m = 34.9 m" in msg, msg


def test_linked_pair_desired_beyond_the_safety_bound_of_its_delta():
    """d_1-4 = 34.8 m is below Delta_ij - eps but not below Delta_ij - eps - safety margin
    (34.6 m), the longest the safety layer lets that edge get."""
    msg = refused(tree_with(**{"formation/pairs/1-4": 34.8}))
    assert "d_1-4 = 34.8 m must be < 34.6 m = Delta_ij - eps - safety.margin_m" in msg, msg
    assert "Delta_ij = 35 m" in msg, msg


def test_bus_cell_must_cover_the_largest_delta():
    """The geometry's Delta is 35 m here but vehicles 1-3 carry 50 m radios: a 40 m cell would
    leave a 50 m neighbour in a cell not listened to."""
    t = tree_with(**{"geometry/comm_radius_m": 35.0, "bus/cell_m": 40.0})
    for k in range(3):
        t["vehicles"][k]["comm_radius_m"] = 50.0
    msg = refused(t)
    assert "bus: cell_m (40) must be >= the largest vehicles[].comm_radius_m (50)" in msg, msg


def test_equal_radii_are_the_one_delta():
    """Every vehicle carrying the geometry's Delta is not a mixed fleet: the scalar path."""
    t = tree_with()
    for v in t["vehicles"]:
        v["comm_radius_m"] = 50.0
    t["formation"] = {"desired_m": 42.0, "pairs": {"1-4": 28.0, "2-5": 28.0}}
    cfg = config.from_tree(t, MIXED)
    assert not cfg.mixed_comm and build_model(cfg).comm_radii_m is None
