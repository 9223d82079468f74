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
    assert max(p["max_m"] for p in safe["pairs"].values()) < 50.0 - 0.1


@pytest.mark.slow
def test_separation_two_vehicles_closing_at_18_mps_stay_beyond_delta():
    # closing at 18 m/s from 30 m: braking at the layer's 2 alpha (7.6 m/s^2) takes 21 m
    vehicles = [{"id": 1, "start_enu_m": [0.0, 0.0, 0.0], "velocity_enu_mps": [9.0, 0.0, 0.0]},
                {"id": 2, "start_enu_m": [30.0, 0.0, 0.0], "velocity_enu_mps": [-9.0, 0.0, 0.0]}]
    _, _, paper = fly("paper", desired=20.0, vehicles=vehicles, obstacles=[], duration_s=10.0)
    assert paper["pairs"]["1-2"]["min_m"] < 5.0
    _, _, safe = fly("cbf", desired=20.0, vehicles=vehicles, obstacles=[], duration_s=10.0)
    assert safe["pairs"]["1-2"]["min_m"] > 5.0 + 0.1


@pytest.mark.slow
def test_obstacle_head_on_at_20_mps_stays_beyond_delta_o():
    obstacles = [{"id": "fast", "path": {"type": "constant", "start_enu_m": [-60.0, 0.0, 0.0],
                                         "velocity_enu_mps": [20.0, 0.0, 0.0]}}]
    tri = still([0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [20.0, 20.0 * np.sqrt(3), 0.0])
    for mode, kept in (("paper", False), ("cbf", True)):
        _, _, s = fly(mode, vehicles=tri, obstacles=obstacles, duration_s=8.0)
        closest = min(x["min_m"] for x in s["obstacles"]["fast"].values())
        assert bool(closest > 5.0 + 0.1) is kept, (mode, closest)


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
        assert bool(lowest > cfg.mission.min_height_m) is kept, (mode, lowest)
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
        _, _, s = fly(mode, vehicles=tri, obstacles=drop, duration_s=30.0)
        assert s["height"]["floor_kept"] is kept, (mode, s["height"])
        if kept:    # and delta_o with it: side-stepping, not riding the obstacle down
            assert min(v["min_m"] for v in s["obstacles"]["drop"].values()) > 5.0 + 0.1


@pytest.mark.slow
@pytest.mark.parametrize("desired", [44.0, 46.0, 48.0, 49.0, 49.5])
def test_admissible_formations_converge_with_no_edge_lost(desired):
    """Wherever admission accepts d_ij (< Delta - eps - margin): no edge lost, connected
    throughout, no pair within delta, final |d - d_ij| <= 0.1 m."""
    cfg = config.load("configs/paper-6dof.yaml", overrides=[f"formation.desired_m={desired}"])
    s = summarize(sim.run(cfg))
    assert s["connectivity"]["lost_edges"] == [] and s["connectivity"]["connected_throughout"]
    assert min(p["min_m"] for p in s["pairs"].values()) > 5.0
    assert all(abs(p["final_m"] - desired) <= 0.1 for p in s["pairs"].values())


def test_comparison_case_still_loses_its_link_with_the_layer_on():
    """The layer keeps initial edges only where (37) attracts them: the comparison potential (38)
    has no such edges, so its link is still lost as in the paper's Figure 7."""
    cfg = config.load("configs/paper-6dof.yaml", case="comparison")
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
    assert min(v["min_m"] for v in s["obstacles"]["drop"].values()) > 5.0 + 0.1
