"""Mixed fleets' radii (swarmctl/config/comm.py): Delta_i per vehicle (default
geometry.comm_radius_m), Delta_ij = min(Delta_i, Delta_j), the floor each Delta_i must clear
and the bus cell that must cover the largest, each refusal one line naming the field."""
from pathlib import Path

import numpy as np
import pytest

from swarmctl import config

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper-6dof.yaml"


def _cfg(*overrides):
    return config.load(PAPER, overrides=["obstacles=[]", *overrides])


def _refused(*overrides) -> str:
    with pytest.raises(config.ConfigError) as exc:
        _cfg(*overrides)
    return str(exc.value)


def test_one_radius_fleet_is_not_mixed():
    """No vehicle radius, or one equal to geometry.comm_radius_m: one Delta for every pair."""
    cfg = _cfg()
    assert not cfg.mixed_comm and cfg.comm_max_m == 50.0
    assert cfg.comm_radii_m().tolist() == [50.0] * 3 and cfg.comm_radii_m().dtype == float
    assert cfg.comm_radius_by_id() == {1: 50.0, 2: 50.0, 3: 50.0}
    cfg = _cfg("vehicles.1.comm_radius_m=50")
    assert not cfg.mixed_comm and cfg.comm_radius_of(cfg.vehicles[1]) == 50.0


def test_per_vehicle_radii_and_pairs():
    """Vehicle 2 at 45 m: Delta_12 = Delta_23 = 45, Delta_13 = 50; the largest is 50 m.
    Vehicle 3 at 60 m: the largest is 60 m (the bus cell must cover it)."""
    cfg = _cfg("vehicles.1.comm_radius_m=45")
    assert cfg.mixed_comm and cfg.comm_max_m == 50.0
    assert cfg.comm_radii_m().tolist() == [50.0, 45.0, 50.0]
    assert cfg.comm_radius_by_id() == {1: 50.0, 2: 45.0, 3: 50.0}
    assert cfg.pair_comm_m([0, 0, 1], [1, 2, 2]).tolist() == [45.0, 50.0, 45.0]
    assert cfg.pair_comm_m(np.array([2]), np.array([0])).tolist() == [50.0]
    # indices that come as floats (index arithmetic in numpy) select the same vehicles
    assert cfg.pair_comm_m(np.array([0.0, 2.0]), np.array([1.0, 1.0])).tolist() == [45.0, 45.0]
    cfg = _cfg("vehicles.1.comm_radius_m=45", "vehicles.2.comm_radius_m=60",
               "bus.cell_m=60")
    assert cfg.comm_max_m == 60.0 and cfg.comm_radius_of(cfg.vehicles[2]) == 60.0
    assert cfg.comm_radius_of(cfg.vehicles[0]) == 50.0


@pytest.mark.parametrize("overrides, floor", [
    # max(min_separation_m 5, obstacle_min_separation_m 5, obstacle_active_m 15) + eps 0.1
    ((), "15.1"),
    (("geometry.obstacle_active_m=8", "geometry.obstacle_min_separation_m=7"), "8.1"),
])
def test_each_radius_must_clear_the_separations_and_the_obstacle_range(overrides, floor):
    """Delta_i > max(delta, delta_o, d_o) + eps (delta_o < d_o always): at the floor it is
    refused, just above it passes."""
    f = float(floor)
    msg = _refused(*overrides, f"vehicles.2.comm_radius_m={floor}")
    assert msg.endswith(f"vehicles.2.comm_radius_m (vehicle id 3) = {floor} m must be > {floor} m"
                        f" = max(min_separation_m, obstacle_min_separation_m, "
                        f"obstacle_active_m) + eps_m"), msg
    assert "\n" not in msg
    try:        # just above: this rule passes (Assumption 2 then refuses d_13 = 40 m)
        _cfg(*overrides, f"vehicles.2.comm_radius_m={f + 0.01:g}")
    except config.ConfigError as exc:
        assert "must be > " not in str(exc) and "Delta_ij" in str(exc), str(exc)


def test_min_separation_sets_the_floor_when_it_is_the_largest():
    """delta = 16 m above d_o = 15 m: Delta_i must exceed 16.1 m."""
    msg = _refused("geometry.min_separation_m=16", "formation.desired_m=45",
                   "vehicles.0.comm_radius_m=16.1")
    assert "vehicles.0.comm_radius_m (vehicle id 1) = 16.1 m must be > 16.1 m" in msg, msg


def test_the_bus_cell_must_cover_the_largest_radius():
    """cell_m below Delta (one radius) or below the largest Delta_i is refused naming which;
    equal is enough; without cell_m the cell is Delta + 2 margins."""
    msg = _refused("bus.cell_m=49")
    assert msg.endswith("bus: cell_m (49) must be >= geometry.comm_radius_m (50)"), msg
    msg = _refused("vehicles.1.comm_radius_m=60", "bus.cell_m=59")
    assert msg.endswith("bus: cell_m (59) must be >= the largest vehicles[].comm_radius_m (60)"), msg
    assert _cfg("bus.cell_m=50").comm_max_m == 50.0
    assert _cfg("vehicles.1.comm_radius_m=60").comm_max_m == 60.0
