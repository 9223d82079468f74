"""The paper scenario (configs/paper-6dof.yaml, 6-DOF) in ArduCopter SITL's 8 m/s wind from
the west with 2 m/s turbulence (the ``wind`` case): with the disturbance observer and the
centroid anchor (docs/paper-mapping.md item 32) Theorem 1's invariants hold, the formation
converges and stays where it was put; without them it drifts downwind."""
import numpy as np
import pytest

from swarmctl import config, sim
from swarmctl.report import summarize

WINDOW_S = 60.0


@pytest.fixture(scope="module", params=["wind", "wind-no-observer"])
def flown(request):
    cfg = config.load("configs/paper-6dof.yaml", case=request.param)
    return request.param, cfg, sim.run(cfg)


def _centroid_window(rec):
    c = rec.p_enu_m.mean(axis=1)
    w = rec.t_s >= rec.t_s[-1] - WINDOW_S
    return c, w


def test_invariants_kept_in_wind(flown):
    case, cfg, rec = flown
    s = summarize(rec)
    assert s["connectivity"]["lost_edges"] == []             # (1)
    assert s["connectivity"]["connected_throughout"]
    assert not s["violations"]["separation"] and not s["violations"]["obstacle"]   # (2), (3)


def test_observer_holds_the_formation_where_it_was_put(flown):
    case, cfg, rec = flown
    c, w = _centroid_window(rec)
    put = rec.p_enu_m[0].mean(axis=0)               # the take-off centroid
    i, j = np.triu_indices(rec.n_vehicles, 1)
    d = np.linalg.norm(rec.p_enu_m[-1, i] - rec.p_enu_m[-1, j], axis=1)
    if case == "wind":
        assert np.linalg.norm(c[w] - put, axis=1).max() <= 1.0
        assert np.abs(d - cfg.formation.desired_m).max() <= 0.5
    else:   # the paper's law alone: the whole formation goes downwind (east) at metres/s
        drift = c[w][-1] - c[w][0]
        assert drift[0] > 100.0 and np.linalg.norm(c[-1] - put) > 500.0
