"""The safety layer's math: barrier derivatives by finite differences, the QP's answer
(unchanged when safe, feasible, inside the envelope, minimal), the pair split."""
import numpy as np
import pytest

import safety_reference as ref
from swarmctl.control import safety
from swarmctl.control.thrust import ThrustLimits, saturate

M, G = 0.5, 9.81
LIMITS = (0.05 * M * G, 2.0 * M * G, np.radians(35.0))
PARAMS = safety.SafetyParams(comm_limit_m=49.6, separation_m=5.4, obstacle_clearance_m=5.4,
                             gamma_ps=1.0, lookahead_s=0.0)
DRAG = np.full(3, 0.01)


def _filter(p, v, u, pairs=((), ()), attract=(), obs_p=np.zeros((0, 3)), obs_v=np.zeros((0, 3)),
            floor=None, params=PARAMS):
    n = len(p)
    floor = np.full(n, np.nan) if floor is None else floor
    return safety.safety_filter(np.array(p, float), np.array(v, float), np.array(u, float),
                                np.array(pairs[0], int), np.array(pairs[1], int),
                                np.array(attract, bool), obs_p, obs_v, floor, M,
                                np.tile(DRAG, (n, 1)), *LIMITS, params)


def test_side_step_barrier_rate_matches_finite_differences():
    """dh/dt = dh/dr . w + dh/dw . a along r' = w, w' = a, checked against a step of the
    motion itself (h = m + k alpha tau^2/2 - D_o)."""
    rng = np.random.default_rng(3)
    alpha, dt = 3.8, 1e-5
    checked = 0
    for _ in range(200):
        r = rng.normal(0, 20, 3)
        w = -r / np.linalg.norm(r) * rng.uniform(1, 30) + rng.normal(0, 3, 3)   # approaching
        if r @ w >= 0:
            continue
        a = rng.normal(0, 4, 3)
        h0, g0, g1, g2, drift = safety._side_step1(*r, *w, alpha, 5.4)
        miss = np.linalg.norm(r - (r @ w) / (w @ w) * w)
        if miss < 0.1:                                    # |r_perp| has a kink on the line
            continue
        r1, w1 = r + w * dt + 0.5 * a * dt ** 2, w + a * dt
        h1 = safety._side_step_h(*r1, *w1, alpha, 5.4)[0]
        assert (h1 - h0) / dt == pytest.approx(drift + np.dot([g0, g1, g2], a), rel=1e-3, abs=1e-3)
        checked += 1
    assert checked > 100


def test_a_full_side_push_holds_the_side_step_barrier():
    """Pushing at alpha along r_perp does not lower h while |w|^2 >= alpha m k/(1 - k): the
    barrier is one the vehicle can hold, with authority to spare."""
    alpha, k = 3.8, safety.SIDE_STEP_SHARE
    for speed, miss in ((4.0, 3.0), (8.0, 5.0), (30.0, 1.0)):
        assert speed ** 2 >= alpha * miss * k / (1 - k)
        r, w = np.array([-40.0, miss, 0.0]), np.array([speed, 0.0, 0.0])
        _, g0, g1, g2, drift = safety._side_step1(*r, *w, alpha, 5.4)
        push = alpha * np.array([0.0, 1.0, 0.0])          # r_perp points +y
        assert drift + np.dot([g0, g1, g2], push) >= 0.0


def test_a_safe_nominal_input_passes_unchanged():
    u = np.array([[0.3, -0.2, 0.1], [-0.3, 0.2, -0.1]])
    out = _filter([[0, 0, 0], [30, 0, 0]], np.zeros((2, 3)), u, pairs=([0], [1]), attract=[True])
    assert not out.active.any()
    assert np.array_equal(out.u_n, u)


def test_separating_pair_near_delta_is_braked_inside_the_envelope():
    """Two vehicles at 47 m opening at 6 m/s must brake now (they need 6^2/(2 A) = 2.4 m of
    their 2.6 m); each filtered u satisfies its share, lies in the envelope (saturation leaves
    it as is), and the pair's closing acceleration meets the full barrier condition."""
    p = np.array([[0.0, 0.0, 0.0], [47.0, 0.0, 0.0]])
    v = np.array([[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    u_nom = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])       # the potentials still push apart
    out = _filter(p, v, u_nom, pairs=([0], [1]), attract=[True])
    assert out.active.all() and (out.infeasible == 0).all()
    lim = ThrustLimits(*LIMITS)
    assert np.allclose(saturate(out.u_n, M, lim).u_n, out.u_n, atol=1e-9)
    a = (out.u_n - DRAG * v) / M
    n = (p[0] - p[1]) / 47.0
    alpha = PARAMS.brake_fraction * safety.envelope_accel_mps2(M, *LIMITS)[0]
    big_a = 2 * alpha
    dd = n @ (v[0] - v[1])
    root = np.sqrt(2 * big_a * (49.6 - 47.0))
    h = root - dd
    assert n @ (a[0] - a[1]) <= PARAMS.gamma_ps * h - big_a * dd / root + 1e-6
    assert (n @ a[0]) < 0 and (n @ a[1]) > 0              # both brake toward each other


def _reference_rows(p, v, k, pairs, attract, floor=None, params=PARAMS):
    """Vehicle k's barrier and envelope rows, written from the barriers' physics
    (tests/control/safety_reference.py), not from the kernel."""
    alpha = PARAMS.brake_fraction * safety.envelope_accel_mps2(M, *LIMITS)[0]
    alpha_up = PARAMS.brake_fraction * safety.envelope_accel_mps2(M, *LIMITS)[1]
    rows = []
    for connect in (True, False):
        for e, (i, j) in enumerate(zip(*pairs)):
            if k not in (i, j) or (connect and not attract[e]):
                continue
            o = j if i == k else i
            rows.append(ref.pair_row(p[k], v[k], p[o], v[o],
                                     params.comm_limit_m if connect else params.separation_m,
                                     alpha, alpha, params.gamma_ps, M, DRAG, connect))
    if floor is not None and np.isfinite(floor[k]):
        rows.append(ref.floor_row(p[k][2], v[k][2], floor[k], alpha_up, params.gamma_ps, M,
                                  DRAG[2]))
    return rows, ref.envelope_rows(M, *LIMITS)


@pytest.mark.parametrize("case", ["one link", "link and floor", "beyond the envelope"])
def test_the_answer_is_the_closest_feasible_input(case):
    """The filtered u of each vehicle is the QP's optimum, min |u - u_nom| over the barrier
    half-spaces and the envelope, found here by brute force (every active set of up to 3
    rows) on rows written from the barriers' physics. Cases: one connectivity row active
    (a pair at 47 m opening); that and the floor (vehicle 0 sinking 4 m above it); and a
    nominal input beyond the tilt envelope, so that a barrier and the envelope meet."""
    p = np.array([[0.0, 0.0, 10.0], [47.0, 3.0, 11.0]])
    v = np.array([[-2.0, 1.0, 0.0], [3.0, 0.0, 0.5]])
    u_nom = np.array([[-2.0, 1.5, 0.5], [0.0, 0.0, 0.0]])
    floor = None
    if case == "link and floor":
        v[0, 2], floor = -5.0, np.array([6.0, np.nan])
    elif case == "beyond the envelope":
        u_nom = np.array([[-2.0, 6.0, 0.5], [2.5, 0.0, 0.0]])
    pairs, attract = ([0], [1]), [True]
    out = _filter(p, v, u_nom, pairs=pairs, attract=attract, floor=floor)
    n_active = {"one link": 1, "link and floor": 2, "beyond the envelope": 2}[case]
    for k in (0, 1):
        barriers, envelope = _reference_rows(p, v, k, pairs, attract, floor)
        want, active_rows = ref.closest_feasible(u_nom[k], barriers + envelope)
        assert out.active[k] == (len(active_rows) > 0)
        np.testing.assert_allclose(out.u_n[k], want, atol=1e-5)
        if k == 0:              # the case is the one it says (rows: barriers, then envelope)
            assert len(active_rows) == n_active, active_rows
            assert (max(active_rows) >= len(barriers)) == (case == "beyond the envelope")


def test_floor_stops_a_descent_with_the_climb_it_has():
    """Sinking at 6 m/s, 5 m above the floor: braking needs 36/(2 alpha_up) m, so the layer
    asks for upward acceleration now; with no floor it leaves u alone."""
    p, v, u = [[0.0, 0.0, 10.0]], [[0.0, 0.0, -6.0]], [[0.0, 0.0, 0.0]]
    free = _filter(p, v, u)
    assert not free.active.any()
    out = _filter(p, v, u, floor=np.array([5.0]))
    alpha_up = PARAMS.brake_fraction * safety.envelope_accel_mps2(M, *LIMITS)[1]
    root = np.sqrt(2 * alpha_up * 5.0)
    need = -PARAMS.gamma_ps * (root - 6.0) + alpha_up * 6.0 / root   # dh/dt >= -gamma h
    a_z = (out.u_n[0, 2] - DRAG[2] * -6.0) / M
    assert out.active[0] and a_z == pytest.approx(need, rel=1e-6) and a_z > 3.0
    assert out.floor_margin_m[0] == pytest.approx(5.0)


def test_head_on_obstacle_is_side_stepped_not_braked():
    """A 25 m/s obstacle dead ahead at 40 m cannot be out-braked (25^2 / (2 alpha) >> 40 m):
    the layer pushes sideways, across the obstacle's line."""
    obs_p, obs_v = np.array([[-40.0, 0.0, 0.0]]), np.array([[25.0, 0.0, 0.0]])
    out = _filter([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]],
                  obs_p=obs_p, obs_v=obs_v)
    assert out.active[0]
    lateral = np.linalg.norm(out.u_n[0, 1:])
    assert lateral > 2.0 * abs(out.u_n[0, 0])


def test_envelope_accel_is_the_inscribed_ball_at_hover():
    omni, up = safety.envelope_accel_mps2(M, *LIMITS)
    assert omni == pytest.approx(G * np.sin(np.radians(35)) * np.cos(np.pi / 12))
    assert up == pytest.approx(2 * G * np.cos(np.radians(35)) - G)
