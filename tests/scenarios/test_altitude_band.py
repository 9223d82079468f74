"""formation.altitude_band_m on the paper's free 3-D formation (configs/paper-6dof.yaml,
6-DOF, `swarmctl sim`; docs/paper-mapping.md item 34): the band keeps the triangle that
the paper's law leaves tilted 29 m tall around its mission altitude, and brings it back
after an obstacle's upward escape; a ceiling bounds that escape."""
from __future__ import annotations

import json

import numpy as np
import pytest

from swarmctl import config, sim

GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof
BAND = [25.0, 35.0]
AIM_S = 40.0                           # the formation at rest, the obstacle starts


def _flown(overrides, duration_s, obstacle=None):
    obs = [] if obstacle is None else [obstacle]
    cfg = config.load("configs/paper-6dof.yaml",
                      overrides=[f"obstacles={json.dumps(obs)}", *overrides])
    return sim.run(cfg, duration_s=duration_s)


def _heights(rec):
    return rec.p_enu_m[:, :, 2] - GROUND_Z


def _aimed_at_the_highest(rec, speed_mps=12.0, below_m=2.0):
    """An obstacle from 40 m outside the formation, level, ``below_m`` under the highest
    vehicle's altitude at AIM_S, flown at it (it starts at AIM_S)."""
    k = int(np.searchsorted(rec.t_s, AIM_S))
    p = rec.p_enu_m[k]
    top = int(np.argmax(p[:, 2]))
    out = p[top, :2] - p.mean(axis=0)[:2]
    out /= np.linalg.norm(out)
    start = [p[top, 0] + 40 * out[0], p[top, 1] + 40 * out[1], p[top, 2] - below_m]
    vel = [-speed_mps * out[0], -speed_mps * out[1], 0.0]
    return {"id": "under", "t_start_s": AIM_S,
            "path": {"type": "constant", "start_enu_m": start, "velocity_enu_mps": vel}}


@pytest.fixture(scope="module")
def at_rest():
    """(the paper's law, with the band) at rest after AIM_S s, no obstacle."""
    return (_flown([], AIM_S), _flown([f"formation.altitude_band_m={BAND}"], AIM_S))


def test_the_band_holds_the_free_triangle_around_its_mission_altitude(at_rest):
    """The paper prescribes distances only: its triangle rests tilted, one vehicle 50 m
    above the ground and two near 22 m. In the band every vehicle rests between 25 and
    35 m, the formation at d_ij."""
    paper, band = at_rest
    hp, hb = _heights(paper)[-1], _heights(band)[-1]
    assert hp.max() > 45.0 and hp.min() < 25.0, hp
    assert BAND[0] <= hb.min() and hb.max() <= BAND[1], hb
    p = band.p_enu_m[-1]
    i, j = np.triu_indices(3, 1)
    assert np.abs(np.linalg.norm(p[i] - p[j], axis=1) - 40.0).max() < 0.05


@pytest.mark.parametrize("ceiling", [None, 39.0])
def test_an_upward_escape_returns_into_the_band_within_30s(at_rest, ceiling):
    """The obstacle's pass lifts the highest vehicle out of the band (to 47 m without a
    ceiling: the vertical escape is real); under a ceiling 39 m above home it stays below
    it; either way every vehicle is back inside the band within 30 s of the closest
    approach, delta_o kept."""
    obstacle = _aimed_at_the_highest(at_rest[1])
    extra = [] if ceiling is None else [f"mission.max_height_m={ceiling}"]
    rec = _flown([f"formation.altitude_band_m={BAND}", *extra], 110.0, obstacle)
    h = _heights(rec)
    gap = np.linalg.norm(rec.p_enu_m - rec.obstacle_p_enu_m[:, :1], axis=2).min(axis=1)
    k = int(np.argmin(gap))
    assert 5.0 < gap[k] < 15.0                  # outside delta_o, inside d_o
    pass_ = rec.t_s >= AIM_S
    if ceiling is None:
        assert h[pass_].max() > 45.0, h[pass_].max(axis=0)
    else:
        assert BAND[1] < h[pass_].max() < ceiling, h[pass_].max(axis=0)
    out = np.flatnonzero(((h < BAND[0]) | (h > BAND[1])).any(axis=1) & (rec.t_s >= rec.t_s[k]))
    assert len(out) and rec.t_s[out[-1]] - rec.t_s[k] <= 30.0
    assert rec.t_s[-1] - rec.t_s[out[-1]] > 30.0        # and inside it since
