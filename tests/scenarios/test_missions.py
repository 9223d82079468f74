"""Formation missions flown in `swarmctl sim` (6-DOF, actuator limits, safety layer): the ring
of configs/ring10.yaml on a shorter route with one turn and an obstacle crossing it."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from swarmctl import config, sim
from swarmctl.domain.mission import plan

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def flown():
    tree = yaml.safe_load((ROOT / "configs" / "ring10.yaml").read_text())
    tree["mission"]["route"] = {"waypoints_enu_m": [[150.0, 0.0, 30.0], [150.0, 90.0, 30.0]],
                                "speed_mps": 6.0, "start_s": 8.0}
    tree["obstacles"] = [{"id": "north", "path": {"type": "constant",
                                                  "start_enu_m": [90.0, -90.0, 30.0],
                                                  "velocity_enu_mps": [0.0, 3.0, 0.0]}}]
    tree["sim"]["duration_s"] = 62.0
    cfg = config.from_tree(tree, "ring10-short")
    return cfg, sim.run(cfg)


def test_ring_flies_its_route_level_without_losing_an_edge(flown):
    """Theorem 1 in the moving frame: no initial edge reaches Delta, no pair comes within
    delta, no obstacle within delta_o; the centroid follows r(t) within 5 m after 20 s and
    rests on the goal within 1 m; plane horizontal holds every vehicle within 0.5 m of r_z
    once formed (after 10 s)."""
    cfg, rec = flown
    m = plan(cfg)
    t, p, o = rec.t_s, rec.p_enu_m, rec.obstacle_p_enu_m
    n = p.shape[1]
    i, j = np.triu_indices(n, 1)
    d = np.linalg.norm(p[:, i] - p[:, j], axis=2)
    p0 = cfg.start_positions()
    edge = np.linalg.norm(p0[i] - p0[j], axis=1) < cfg.geometry.comm_radius_m - cfg.geometry.eps_m
    assert edge.sum() == 20                                  # 10 sides + 10 second neighbours
    assert d[:, edge].max() < cfg.geometry.comm_radius_m
    assert d.min() > cfg.geometry.min_separation_m
    assert np.linalg.norm(p[:, :, None] - o[:, None], axis=3).min() > \
        cfg.geometry.obstacle_min_separation_m
    ref = np.array([m.reference(x)[0] for x in t])
    err = np.linalg.norm(p.mean(axis=1) - ref, axis=1)
    assert err[t >= 20].max() < 5.0
    goal = np.array([150.0, 90.0, 30.0])
    assert np.linalg.norm(p[-1].mean(axis=0) - goal) < 1.0
    assert m.route.end_s < t[-1] - 3.0                       # the route did end in the run
    assert np.abs(p[t >= 10, :, 2] - ref[t >= 10, None, 2]).max() < 0.5
    # the obstacle came through the ring: it did make vehicles dodge
    assert np.linalg.norm(p[:, :, None] - o[:, None], axis=3).min() < cfg.geometry.obstacle_active_m
