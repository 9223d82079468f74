"""The ceiling barrier of the safety layer (home + mission.max_height_m): the floor's
row mirrored, h = sqrt(2 alpha (z_ceil - margin - z)) - v_z, and the obstacle escapes
it takes away (braking up, the climb, a dead-ahead escape upward)."""
import numpy as np
import pytest

from swarmctl.control import safety

M, G = 0.5, 9.81
LIMITS = (0.05 * M * G, 2.0 * M * G, np.radians(35.0))
PARAMS = safety.SafetyParams(comm_limit_m=49.6, separation_m=5.4, obstacle_clearance_m=5.4,
                             gamma_ps=1.0, lookahead_s=0.0, floor_margin_m=1.0)
DRAG = np.full(3, 0.01)
ALPHA = PARAMS.brake_fraction * safety.envelope_accel_mps2(M, *LIMITS)[0]


def _filter(p, v, u, obs_p=np.zeros((0, 3)), obs_v=np.zeros((0, 3)), floor=np.nan,
            ceiling=None):
    n = len(p)
    return safety.safety_filter(np.array(p, float), np.array(v, float), np.array(u, float),
                                np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool),
                                np.asarray(obs_p, float).reshape(-1, 3),
                                np.asarray(obs_v, float).reshape(-1, 3), np.full(n, floor), M,
                                np.tile(DRAG, (n, 1)), *LIMITS, PARAMS,
                                ceiling_z_m=None if ceiling is None else np.full(n, ceiling))


def _fly(p, v, u_nom, t_s, dt=0.01, obstacle=None, **kw):
    """A point mass m a = u - D v under the filter; the path (k, 3) and obstacle distances."""
    p, v = np.array(p, float), np.array(v, float)
    path, dist = [], []
    for k in range(int(t_s / dt)):
        op = ov = np.zeros((0, 3))
        if obstacle is not None:
            op, ov = obstacle[0] + obstacle[1] * k * dt, obstacle[1]
            dist.append(float(np.linalg.norm(p - op)))
        u = _filter([p], [v], [u_nom(p, v)], obs_p=op, obs_v=ov, **kw).u_n[0]
        v = v + dt * (u - DRAG * v) / M
        p = p + dt * v
        path.append(p.copy())
    return np.array(path), np.array(dist)


def test_the_ceiling_row_is_the_floor_row_mirrored():
    """Climbing at 6 m/s, 5 m below the ceiling barrier: the layer asks for
    a_z = gamma (v_z - root) - alpha v_z / root (dh/dt = -gamma h), a braking
    acceleration; without a ceiling it leaves u alone."""
    p, v, u = [[0.0, 0.0, 10.0]], [[0.0, 0.0, 6.0]], [[0.0, 0.0, 0.0]]
    assert not _filter(p, v, u).active.any()
    out = _filter(p, v, u, ceiling=16.0)              # barrier at 16 - 1 (margin) = 15 m
    root = np.sqrt(2 * ALPHA * 5.0)
    need = max(PARAMS.gamma_ps * (root - 6.0) - ALPHA * 6.0 / root, -ALPHA)
    a_z = (out.u_n[0, 2] - DRAG[2] * 6.0) / M
    assert out.active[0] and out.infeasible[0] == 0
    assert a_z == pytest.approx(need, rel=1e-6) and a_z < -2.0
    assert out.ceiling_margin_m[0] == pytest.approx(6.0)


def test_a_vehicle_climbing_at_5_mps_stops_below_the_ceiling():
    """Nominal input: full climb (the potentials pulling up); the ceiling 20 m above.
    Without the ceiling it passes it; with it the vehicle stops below the ceiling."""
    def up(p, v):
        return np.array([0.0, 0.0, 0.8 * M * G])

    free, _ = _fly([0, 0, 0], [0, 0, 5.0], up, 8.0)
    assert free[:, 2].max() > 30.0
    path, _ = _fly([0, 0, 0], [0, 0, 5.0], up, 8.0, ceiling=20.0)
    assert path[:, 2].max() < 20.0
    assert path[-1, 2] > 17.0             # and sits near the barrier (ceiling - margin)


def test_dead_ahead_escape_under_a_ceiling_is_sideways_not_up():
    """A level obstacle dead ahead at 10 m/s: without a ceiling the side-step pushes up;
    with the ceiling 3 m above the vehicle it pushes level, across the obstacle's line."""
    p, v, u = [[0.0, 0.0, 20.0]], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]]
    op, ov = [[-30.0, 0.0, 20.0]], [[10.0, 0.0, 0.0]]
    free = _filter(p, v, u, op, ov, floor=0.0)
    assert free.active[0] and free.u_n[0, 2] > 0.3 and abs(free.u_n[0, 1]) < 1e-6
    out = _filter(p, v, u, op, ov, floor=0.0, ceiling=23.0)
    assert out.active[0] and out.infeasible[0] == 0
    assert abs(out.u_n[0, 1]) > 0.3 and out.u_n[0, 2] <= 1e-6


@pytest.mark.parametrize("dz", [0.0, 0.3])
def test_an_obstacle_flown_head_on_under_a_ceiling_is_escaped_sideways(dz):
    """Flown through: dead ahead (dz 0) or passing a little below (dz 0.3 m, today's
    escape: up), the vehicle under a ceiling 3 m above escapes level: it stays below the
    ceiling and farther than D_o from the obstacle."""
    def hover(p, v):
        return -2.0 * (p - np.array([0.0, 0.0, 20.0])) * M - 2.0 * v * M

    obstacle = (np.array([-40.0, 0.0, 20.0 - dz]), np.array([8.0, 0.0, 0.0]))
    path, dist = _fly([0, 0, 20.0], [0, 0, 0], hover, 8.0, obstacle=obstacle,
                      floor=0.0, ceiling=23.0)
    assert path[:, 2].max() < 23.0
    assert dist.min() > 5.4 - 0.3          # D_o, less the discretisation of this 100 Hz loop
    assert np.abs(path[:, 1]).max() > 4.0   # the escape was sideways
