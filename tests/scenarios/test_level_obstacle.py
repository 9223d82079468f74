"""Level flight (`formation.plane: horizontal`) keeps its altitude while it avoids an obstacle:
the obstacle potential and the safety layer's obstacle barrier act in the horizontal plane
(docs/paper-mapping.md item 27), and a horizontal clearance above delta_o is a 3-D one.

Before, the barrier was 3-D: an obstacle slightly above the plane, coming head-on, made the
side-step escape go down (its miss vector is mostly vertical), against the altitude law; the
trio below then left its altitude by metres and the obstacle came within delta_o."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from swarmctl import config, sim
from swarmctl.control.safety import SafetyParams, safety_filter

ROOT = Path(__file__).resolve().parents[2]
ALT_M = 30.0


def _trio(obstacle_dz_m: float, speed_mps: float):
    tree = yaml.safe_load((ROOT / "configs" / "ring10.yaml").read_text())
    tree["formation"] = {"desired_m": 22.0, "plane": "horizontal", "altitude_m": ALT_M}
    tree["vehicles"] = [{"id": 1, "start_enu_m": [0.0, 0.0, ALT_M]},
                        {"id": 2, "start_enu_m": [22.0, 0.0, ALT_M]},
                        {"id": 3, "start_enu_m": [11.0, 19.05, ALT_M]}]
    tree["mission"] = {}
    # head-on at vehicle 1 from the west, obstacle_dz_m above the formation's altitude
    tree["obstacles"] = [{"id": "o", "path": {
        "type": "constant", "start_enu_m": [-20.0 - 4.0 * speed_mps, 0.0, ALT_M + obstacle_dz_m],
        "velocity_enu_mps": [speed_mps, 0.0, 0.0]}}]
    tree["sim"].update(duration_s=14.0, model="point-mass", dt_s=0.004, record_hz=50.0)
    return config.from_tree(tree, "level-obstacle")


def test_level_trio_dodges_an_obstacle_in_the_plane_and_keeps_its_altitude():
    """An obstacle at 8 m/s, 2.5 m above the plane, straight at vehicle 1: every vehicle
    stays within 0.5 m of the commanded altitude (it is in fact not moved vertically at
    all: the point-mass model follows u exactly and every vertical force is the altitude
    law's), the obstacle stays beyond delta_o in 3-D, and it did threaten (it came within
    d_o, the obstacle potential's range)."""
    cfg = _trio(2.5, 8.0)
    rec = sim.run(cfg)
    p, o = rec.p_enu_m, rec.obstacle_p_enu_m
    d = np.linalg.norm(p[:, :, None] - o[:, None], axis=3)
    assert np.abs(p[:, :, 2] - ALT_M).max() < 0.5
    assert d.min() > cfg.geometry.obstacle_min_separation_m
    assert d.min() < cfg.geometry.obstacle_active_m
    horizontal = np.linalg.norm(p[:, :, None, :2] - o[:, None, :, :2], axis=3)
    assert horizontal.min() > cfg.geometry.obstacle_min_separation_m   # kept in the plane


def test_level_obstacle_barrier_never_changes_the_vertical_force():
    """One vehicle, level, 0.1 m above its altitude; an obstacle 2.5 m above and 7 m ahead
    closing at 8 m/s: the filtered u differs from the nominal one (the barrier binds) only
    horizontally in level flight, while the 3-D barrier pushes down (its escape direction
    is the miss vector, mostly vertical)."""
    params = SafetyParams(comm_limit_m=49.0, separation_m=5.5, obstacle_clearance_m=5.5,
                          obstacle_range_m=15.0, hear_range_m=50.0)
    p = np.array([[0.0, 0.0, 30.1]])
    v = np.zeros((1, 3))
    u_nom = np.array([[0.0, 0.0, 0.05]])          # the altitude law's u_z, nothing else
    obs_p, obs_v = np.array([[-7.0, 0.0, 32.5]]), np.array([[8.0, 0.0, 0.0]])
    none = np.zeros(0, np.int64)

    def filt(flat):
        return safety_filter(p, v, u_nom, none, none, np.zeros(0, bool), obs_p, obs_v,
                             np.array([np.nan]), 0.5, np.full(3, 0.01), 0.05 * 0.5 * 9.81,
                             2.0 * 0.5 * 9.81, np.radians(35.0),
                             replace(params, horizontal_obstacles=flat))
    level, free = filt(True), filt(False)
    assert level.active[0] and free.active[0]
    assert np.linalg.norm(level.u_n[0, :2] - u_nom[0, :2]) > 0.1      # dodges sideways
    assert abs(level.u_n[0, 2] - u_nom[0, 2]) < 1e-6                 # no vertical part
    assert free.u_n[0, 2] < u_nom[0, 2] - 0.1                         # 3-D: pushed down
