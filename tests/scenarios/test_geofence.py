"""mission.fence on the paper's formation (configs/paper-6dof.yaml, 6-DOF, `swarmctl sim`;
docs/paper-mapping.md item 35): an obstacle flown from the formation's centroid out through
its farthest vehicle at 4 m/s pushes that vehicle past 27 m from the centre; inside a fence of
26 m (its barrier 1 m inside) every vehicle stays within the radius, delta_o kept."""
import json

import numpy as np
import pytest

from swarmctl import config, sim

CENTRE = (-18.33, -36.67)              # the take-off centroid
AIM_S = 40.0


def _flown(overrides, duration_s, obstacle=None):
    obs = [] if obstacle is None else [obstacle]
    cfg = config.load("configs/paper-6dof.yaml",
                      overrides=[f"obstacles={json.dumps(obs)}", *overrides])
    return cfg, sim.run(cfg, duration_s=duration_s)


def _from_centre(p):
    return np.hypot(p[..., 0] - CENTRE[0], p[..., 1] - CENTRE[1])


@pytest.fixture(scope="module")
def push():
    _, rest = _flown([], AIM_S)
    p = rest.p_enu_m[-1]
    k = int(np.argmax(_from_centre(p)))
    out = (p[k, :2] - CENTRE) / np.linalg.norm(p[k, :2] - CENTRE)
    return {"id": "push", "t_start_s": AIM_S,
            "path": {"type": "constant", "start_enu_m": [*CENTRE, float(p[k, 2])],
                     "velocity_enu_mps": [4.0 * out[0], 4.0 * out[1], 0.0]}}


@pytest.mark.parametrize("radius", [None, 26.0])
def test_the_fence_keeps_a_pushed_vehicle_inside(push, radius):
    extra = [] if radius is None else [
        f"mission.fence={{centre_enu_m: [{CENTRE[0]}, {CENTRE[1]}], radius_m: {radius}}}"]
    cfg, rec = _flown(extra, 90.0, push)
    after = rec.t_s >= AIM_S
    far = _from_centre(rec.p_enu_m[after]).max()
    gap = np.linalg.norm(rec.p_enu_m - rec.obstacle_p_enu_m[:, :1], axis=2)[after].min()
    assert gap > cfg.geometry.obstacle_min_separation_m
    if radius is None:
        assert far > 26.0 + 1.0, far      # beyond the fence of the other case
    else:
        assert far < radius, far
