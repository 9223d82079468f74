"""Theorem 1's invariants under actuator limits (2 m g, 35 deg), 6-DOF: each case breaks an
invariant with the paper's law alone (controller.safety.mode = paper) and keeps it with the
safety layer between (12) and (27). The layer is the only difference between the two runs."""
import copy

import numpy as np
import pytest
import yaml

from swarmctl import config, sim
from swarmctl.report import summarize

BASE = yaml.safe_load(open("configs/paper-6dof.yaml"))
GROUND_Z_M = -30.0
# what the layer guarantees (docs/paper-mapping.md, the safety layer: each barrier sits
# margin_m = 0.3 m inside its invariant, the floor max(margin_m, 1 m) above it) and what
# the paper's invariants are (delta, delta_o); the paper's law alone breaks the latter
_GEO = BASE["geometry"]
_MARGIN_M = config.load("configs/paper-6dof.yaml").controller.safety.margin_m   # 0.3 m
DELTA_M, DELTA_O_M = _GEO["min_separation_m"], _GEO["obstacle_min_separation_m"]
D_S_M = DELTA_M + _GEO["eps_m"] + _MARGIN_M                           # 5.4 m
D_O_M = DELTA_O_M + _GEO["eps_m"] + _MARGIN_M                         # 5.4 m
R_C_M = _GEO["comm_radius_m"] - _GEO["eps_m"] - _MARGIN_M             # 49.6 m
FLOOR_GAP_M = max(_MARGIN_M, 1.0)
STEP_TOL_M = 0.01     # a barrier met exactly is crossed by < 1 mm between 1 ms steps


def fly(mode, *, desired=40.0, vehicles=None, obstacles=None, duration_s=30.0,
        ground_z_m=GROUND_Z_M):
    tree = copy.deepcopy(BASE)
    tree.pop("cases")
    tree.pop("default_case")
    if vehicles is not None:
        tree["vehicles"] = vehicles
    if obstacles is not None:
        tree["obstacles"] = obstacles
    tree["formation"]["desired_m"] = desired
    tree["controller"]["safety"] = {"mode": mode}
    tree["sim"].update(duration_s=duration_s, ground_z_m=ground_z_m)
    cfg = config.from_tree(tree, "test")
    rec = sim.run(cfg)
    return cfg, rec, summarize(rec)


def still(*starts):
    return [{"id": k + 1, "start_enu_m": list(p), "velocity_enu_mps": [0.0, 0.0, 0.0]}
            for k, p in enumerate(starts)]


@pytest.mark.slow
def test_connectivity_initial_edges_stay_below_delta_for_an_admissible_wide_formation():
    # d_ij = 48 m < Delta satisfies Assumption 2; the saturated paper law overshoots past Delta
    _, _, paper = fly("paper", desired=48.0, duration_s=20.0)
    assert paper["connectivity"]["lost_edges"], "the case must break objective (1) without the layer"
    _, _, safe = fly("cbf", desired=48.0, duration_s=20.0)
    assert safe["connectivity"]["lost_edges"] == []
    assert max(p["max_m"] for p in safe["pairs"].values()) < R_C_M


@pytest.mark.slow
def test_separation_two_vehicles_closing_at_18_mps_stay_beyond_delta():
    # closing at 18 m/s from 30 m: braking at the layer's 2 alpha (7.6 m/s^2) takes 21 m
    vehicles = [{"id": 1, "start_enu_m": [0.0, 0.0, 0.0], "velocity_enu_mps": [9.0, 0.0, 0.0]},
                {"id": 2, "start_enu_m": [30.0, 0.0, 0.0], "velocity_enu_mps": [-9.0, 0.0, 0.0]}]
    _, _, paper = fly("paper", desired=20.0, vehicles=vehicles, obstacles=[], duration_s=10.0)
    assert paper["pairs"]["1-2"]["min_m"] < DELTA_M
    _, _, safe = fly("cbf", desired=20.0, vehicles=vehicles, obstacles=[], duration_s=10.0)
    assert safe["pairs"]["1-2"]["min_m"] > D_S_M


@pytest.mark.slow
def test_obstacle_head_on_at_20_mps_stays_beyond_delta_o():
    obstacles = [{"id": "fast", "path": {"type": "constant", "start_enu_m": [-60.0, 0.0, 0.0],
                                         "velocity_enu_mps": [20.0, 0.0, 0.0]}}]
    tri = still([0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [20.0, 20.0 * np.sqrt(3), 0.0])
    _, _, paper = fly("paper", vehicles=tri, obstacles=obstacles, duration_s=8.0)
    _, _, safe = fly("cbf", vehicles=tri, obstacles=obstacles, duration_s=8.0)
    closest = {k: min(x["min_m"] for x in s["obstacles"]["fast"].values())
               for k, s in (("paper", paper), ("cbf", safe))}
    assert closest["paper"] < DELTA_O_M and closest["cbf"] > D_O_M, closest


@pytest.mark.slow
def test_floor_a_vehicle_sinking_at_8_mps_stops_above_home_plus_min_height():
    # 15 m above ground, sinking: (12) has no notion of the ground and brakes only with
    # alpha4 s + beta sgn(s) (0.1 N), so the paper law flies into it
    vehicles = [{"id": 1, "start_enu_m": [0.0, 0.0, 0.0], "velocity_enu_mps": [0.0, 0.0, -8.0]},
                {"id": 2, "start_enu_m": [30.0, 0.0, 0.0], "velocity_enu_mps": [0.0, 0.0, -8.0]}]
    for mode, kept in (("paper", False), ("cbf", True)):
        cfg, rec, s = fly(mode, desired=30.0, vehicles=vehicles, obstacles=[], duration_s=8.0,
                          ground_z_m=-15.0)
        lowest = rec.p_enu_m[:, :, 2].min() + 15.0
        if kept:        # the floor barrier sits FLOOR_GAP_M above home + min_height_m
            assert lowest > cfg.mission.min_height_m + FLOOR_GAP_M - STEP_TOL_M, lowest
        else:
            assert lowest < cfg.mission.min_height_m, lowest
        assert s["height"]["floor_kept"] is kept
        assert s["height"]["lowest_above_home_m"]["1"]["min_m"] == pytest.approx(
            rec.p_enu_m[:, 0, 2].min() + 15.0)


@pytest.mark.slow
def test_floor_an_obstacle_dropping_onto_a_vehicle_does_not_push_it_into_the_ground():
    # the printed w_ik gives vehicle 1 the obstacle's velocity (4 m/s down) while it is near
    tri = still([0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [20.0, 20.0 * np.sqrt(3), 0.0])
    drop = [{"id": "drop", "path": {"type": "constant", "start_enu_m": [1.0, 1.0, 25.0],
                                    "velocity_enu_mps": [0.0, 0.0, -4.0]}}]
    for mode, kept in (("paper", False), ("cbf", True)):
        cfg, _, s = fly(mode, vehicles=tri, obstacles=drop, duration_s=30.0)
        assert s["height"]["floor_kept"] is kept, (mode, s["height"])
        if kept:    # and D_o with it: side-stepping, not riding the obstacle down
            assert min(v["min_m"] for v in s["obstacles"]["drop"].values()) > D_O_M
            assert s["height"]["lowest_above_home_m"]["1"]["min_m"] > \
                cfg.mission.min_height_m + FLOOR_GAP_M - STEP_TOL_M


@pytest.mark.slow
@pytest.mark.parametrize("desired", [44.0, 46.0, 48.0, 49.0, 49.5])
def test_admissible_formations_converge_with_no_edge_lost(desired):
    """Wherever admission accepts d_ij (< Delta - eps - margin): no edge lost, connected
    throughout, no pair within delta, final |d - d_ij| <= 0.1 m."""
    cfg = config.load("configs/paper-6dof.yaml", overrides=[f"formation.desired_m={desired}"])
    s = summarize(sim.run(cfg))
    assert s["connectivity"]["lost_edges"] == [] and s["connectivity"]["connected_throughout"]
    assert min(p["min_m"] for p in s["pairs"].values()) > D_S_M
    assert max(p["max_m"] for p in s["pairs"].values()) < R_C_M
    assert all(abs(p["final_m"] - desired) <= 0.1 for p in s["pairs"].values())


def test_comparison_case_still_loses_its_link_with_the_layer_on():
    """The layer keeps initial edges only where (37) attracts them: the comparison potential (38)
    has no such edges, so its link is still lost as in the paper's Figure 7."""
    # (the link goes at ~2 s: 10 s of the 150 s scenario show it)
    cfg = config.load("configs/paper-6dof.yaml", case="comparison",
                      overrides=["sim.duration_s=10"])
    assert cfg.controller.safety.mode == "cbf"
    s = summarize(sim.run(cfg))
    assert s["connectivity"]["lost_edges"]


@pytest.mark.slow
@pytest.mark.parametrize("offset_m", [0.1, 1.0, 3.0])
def test_floor_and_obstacle_together_an_obstacle_falling_onto_a_vehicle_just_above_its_floor(
        offset_m):
    """The floor 2 m under vehicle 1 (min_height_m = 28 of 30): braking away from an obstacle
    above would mean descending into the floor, so the layer must side-step in the horizontal
    plane, in time, whatever side the obstacle comes down on."""
    tri = still([0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [20.0, 20.0 * np.sqrt(3), 0.0])
    drop = [{"id": "drop", "path": {"type": "constant", "start_enu_m": [offset_m, 0.0, 25.0],
                                    "velocity_enu_mps": [0.0, 0.0, -4.0]}}]
    tree_overrides = {"min_height_m": 28.0}
    tree = copy.deepcopy(BASE)
    tree.pop("cases")
    tree.pop("default_case")
    tree.update(vehicles=tri, obstacles=drop)
    tree["mission"] = tree_overrides
    tree["sim"].update(duration_s=15.0, ground_z_m=GROUND_Z_M)
    s = summarize(sim.run(config.from_tree(tree, "test")))
    assert s["height"]["floor_kept"]
    # vehicle 1 rides the floor barrier (28 m + FLOOR_GAP_M) while it side-steps
    assert s["height"]["lowest_above_home_m"]["1"]["min_m"] > 28.0 + FLOOR_GAP_M - STEP_TOL_M
    assert min(v["min_m"] for v in s["obstacles"]["drop"].values()) > D_O_M


@pytest.mark.parametrize("kind", ["separation", "obstacle", "connectivity"])
def test_the_layer_from_the_config_stops_closing_exactly_at_its_radius(kind):
    """The flights above keep more than the layer's radii (their nominal law brakes too), so
    they cannot tell D_s = delta + eps + margin, D_o = delta_o + eps + margin or
    R_c = Delta - eps - margin from a radius without the margin. At rest (d' = 0) a barrier
    h = sqrt(2 A gap) allows a closing acceleration of gamma h, so at the radius itself
    (gap 0) the layer built from paper-6dof lets no vehicle accelerate across it, however
    hard the nominal input pushes, and 0.3 m (one margin) short of it, it does."""
    from swarmctl.domain.model import build_model, safe_u
    cfg = config.load("configs/paper-6dof.yaml", overrides=["obstacles=[]"])
    model = build_model(cfg)
    radius = {"separation": D_S_M, "obstacle": D_O_M, "connectivity": R_C_M}[kind]
    push = 2.0 * (-1.0 if kind == "connectivity" else 1.0)     # N: across the barrier
    no_obs = np.zeros((0, 3))
    for gap, crosses in ((0.0, False), (_MARGIN_M, True)):
        d = radius - gap if kind == "connectivity" else radius + gap
        p = np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0], [0.0, 45.0, 0.0]])
        v = np.zeros((3, 3))
        u = np.zeros((3, 3))
        u[0, 0] = push                    # vehicle 1 pushed along +x, toward / away from x = d
        if kind == "obstacle":            # an obstacle at rest where vehicle 2 would be
            pairs, attract = (np.array([0, 1]), np.array([2, 2])), np.array([False, False])
            p[1] = [200.0, 0.0, 0.0]
            out = safe_u(model, p, v, u, *pairs, attract, np.array([[d, 0.0, 0.0]]),
                         np.zeros((1, 3)))
        else:
            pairs = (np.array([0, 0, 1]), np.array([1, 2, 2]))
            attract = np.array([kind == "connectivity", False, False])
            out = safe_u(model, p, v, u, *pairs, attract, no_obs, no_obs)
        across = out[0, 0] * np.sign(push)          # newtons across the barrier (drag: 0)
        if crosses:     # gamma sqrt(2 A 0.3 m) of closing, half of it vehicle 1's: ~0.5 N
            assert across > 0.25, (kind, gap, out[0])
        else:           # of the 2 N pushed, nothing (measured: 0.01 N)
            assert abs(across) < 0.05, (kind, gap, out[0])
