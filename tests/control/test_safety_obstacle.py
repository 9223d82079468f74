"""The obstacle row of the safety layer (swarmctl/control/safety_obstacle.py) on its own:
the brake row h = sqrt(2 alpha (d - D_o)) + d' with dh/dt >= -gamma h, the side-step row
h = m + k alpha tau^2/2 - D_o held by dh/dt = drift + g . a >= -gamma h, which of the two
an obstacle gets, and the escapes a floor or a ceiling takes away."""
import numpy as np
import pytest

from swarmctl.control import safety_obstacle as so

D_O, ALPHA, GAMMA, MASS = 5.4, 3.2, 1.5, 0.5
DRAG = np.array([0.01, 0.02, 0.03])


def _row(r, w, v, room=np.inf, flat=False, room_up=np.inf):
    g0, g1, g2, c = so._obstacle_row(*r, *w, D_O, ALPHA, GAMMA, MASS, DRAG, np.asarray(v, float),
                                     room, flat, room_up)
    return np.array([g0, g1, g2]), c


def _brake(r, w, v):
    """The brake row from its physics: n . a >= need, need = min(-gamma h - alpha d'/root
    - (|w|^2 - d'^2)/d, alpha), a = (u - D v)/m; as g . u <= c with g = -n."""
    r, w, v = (np.asarray(x, float) for x in (r, w, v))
    d = np.linalg.norm(r)
    n = r / d
    dd = n @ w
    root = np.sqrt(2 * ALPHA * (d - D_O))
    h = root + dd
    need = min(-GAMMA * h - ALPHA * dd / root - (w @ w - dd * dd) / d, ALPHA)
    return -n, -(MASS * need + n @ (DRAG * v))


@pytest.mark.parametrize("r, w", [([12.0, 5.0, -3.0], [2.0, 1.0, 0.5]),     # receding
                                  ([-9.0, 4.0, 6.0], [0.0, 0.0, 0.0])])     # both still
def test_an_obstacle_that_is_not_closing_gets_the_brake_row(r, w):
    v = [0.5, -0.3, 0.2]
    g, c = _row(r, w, v)
    g_ref, c_ref = _brake(r, w, v)
    np.testing.assert_allclose(g, g_ref, atol=1e-12)
    assert c == pytest.approx(c_ref, rel=1e-9)


def test_a_slow_obstacle_near_dead_ahead_inside_the_slow_band_is_kept_off_by_distance():
    """7 m away (1.6 m beyond D_o, inside SLOW_BAND_M = 3 m), closing at 0.5 m/s with a
    2 m miss: the side-step (which only judges the closest approach, farther than D_o
    already) would ask less than the distance itself, so the brake row is used."""
    r, w, v = [-7.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]
    r[1] = 2.0
    g, c = _row(r, w, v)
    g_ref, c_ref = _brake(r, w, v)
    np.testing.assert_allclose(g, g_ref, atol=1e-12)
    assert c == pytest.approx(c_ref, rel=1e-9)


def _check_side_step(r, w, v, s=None, level=False):
    """The row is the side-step's for the judged relative velocity s (w unless given);
    ``level``: its vertical gradient dropped (the judged vertical velocity is the
    obstacle's)."""
    s = w if s is None else s
    g, c = _row(r, w, v, **({} if s is w else {"room": 4.0} if v[2] < 0 else {"room_up": 4.0}))
    h, g0, g1, g2, drift = so._side_step1(*r, *s, ALPHA, D_O, False, not (s is w) and v[2] > 0)
    dh = np.array([g0, g1, 0.0 if level else g2])
    rhs = min(-drift - GAMMA * h, ALPHA * np.linalg.norm(dh))
    np.testing.assert_allclose(g, -dh, atol=1e-12)
    assert c == pytest.approx(-(MASS * rhs + dh @ (DRAG * v)), rel=1e-9)


def test_a_fast_obstacle_far_away_gets_the_side_step_row():
    """40 m away closing at 25 m/s with a 3 m miss: braking cannot escape it (25^2/(2 alpha)
    >> 40 m), the side-step can: the row is -(dh/dw) . u <= -(m rhs + dh/dw . D v) with
    rhs = min(-drift - gamma h, alpha |dh/dw|) from _side_step1."""
    r, w, v = np.array([-40.0, 3.0, 0.0]), np.array([25.0, 0.0, 0.0]), np.array([1.0, 0.5, 0.0])
    _check_side_step(r, w, v)
    r3, w3, v3 = np.array([-40.0, 3.0, 2.0]), np.array([25.0, 0.0, -0.5]), np.array([1.0, 0.5, 0.3])
    _check_side_step(r3, w3, v3)                   # out of the plane: every component
    g, c = _row(r, w, v)
    h, g0, g1, g2, drift = so._side_step1(*r, *w, ALPHA, D_O)
    dh = np.array([g0, g1, g2])
    rhs = min(-drift - GAMMA * h, ALPHA * np.linalg.norm(dh))
    np.testing.assert_allclose(g, -dh, atol=1e-12)
    assert c == pytest.approx(-(MASS * rhs + dh @ (DRAG * v)), rel=1e-9)
    # the side-step's miss distance and time: m = 3 m, tau = 40/25 s
    h_only = so._side_step_h(*r, *w, ALPHA, D_O)
    assert h_only[0] == pytest.approx(3.0 + 0.5 * so.SIDE_STEP_SHARE * ALPHA * 1.6 ** 2 - D_O)
    assert h_only[1] == pytest.approx(1.6)


def test_over_a_floor_an_obstacle_above_cannot_be_braked_away_from():
    """An obstacle 6 m above (n_z = -1 from it to the vehicle) closing slowly: without a
    floor it gets the brake row (pushing down, away), with a floor the brake would fly into
    the ground, so the side-step row (judged with the vehicle's descent stopped) is used."""
    r, w, v = np.array([0.3, 0.0, -6.0]), np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -0.5])
    g_free, c_free = _row(r, w, v)
    g_ref, c_ref = _brake(r, w, v)
    np.testing.assert_allclose(g_free, g_ref, atol=1e-12)
    g, c = _row(r, w, v, room=4.0)
    assert not np.allclose(g, g_ref, atol=1e-3)
    s = w - np.array([0.0, 0.0, v[2]])            # the judged relative velocity
    _check_side_step(r, w, v, s, level=True)


def test_under_a_ceiling_an_obstacle_below_cannot_be_braked_away_from():
    """The mirror: an obstacle 6 m below closing slowly: brake row (up, away) without a
    ceiling; under one, the side-step (climb stopped), never pushing upward."""
    r, w, v = np.array([0.3, 0.0, 6.0]), np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 0.5])
    g_free, _ = _row(r, w, v)
    np.testing.assert_allclose(g_free, _brake(r, w, v)[0], atol=1e-12)
    g, c = _row(r, w, v, room_up=4.0)
    assert not np.allclose(g, g_free, atol=1e-3)
    assert g[2] == 0.0
    _check_side_step(r, w, v, w - np.array([0.0, 0.0, v[2]]), level=True)


def _side_step_ref(r, w, p_hat=None):
    """The side-step barrier and its derivatives from the formulas of _side_step1's
    docstring, written out here: tau = -r.w/|w|^2, p = r + tau w (m = |p|),
    h = m + k alpha tau^2/2 - D_o, dh/dw = tau p^ - k alpha tau (r + 2 tau w)/|w|^2,
    dh/dr . w = -k alpha tau. ``p_hat``: the escape direction where it is not p/|p|."""
    r, w = np.asarray(r, float), np.asarray(w, float)
    ww = w @ w
    tau = -(r @ w) / ww
    p = r + tau * w
    m = np.linalg.norm(p)
    ka = so.SIDE_STEP_SHARE * ALPHA
    p_hat = p / m if p_hat is None else np.asarray(p_hat, float)
    grad = tau * p_hat - ka * tau * (r + 2.0 * tau * w) / ww
    return m + 0.5 * ka * tau * tau - D_O, grad, -ka * tau


def _assert_side_step1(r, w, p_hat, no_up):
    h, g0, g1, g2, drift = so._side_step1(*r, *w, ALPHA, D_O, False, no_up)
    h_ref, grad_ref, drift_ref = _side_step_ref(r, w, p_hat)
    assert h == pytest.approx(h_ref, rel=1e-12)
    np.testing.assert_allclose([g0, g1, g2], grad_ref, rtol=1e-12, atol=1e-12)
    assert drift == pytest.approx(drift_ref, rel=1e-12)


def test_the_side_step_gradient_is_the_barriers_own_derivative():
    """Off the special cases (a miss of 0.5 m, not dead ahead, no ceiling): dh/dw is the
    derivative of h(r, w), checked against central differences of _side_step_h."""
    r, w = np.array([-25.0, 0.3, 0.4]), np.array([25.0, 0.0, 0.0])
    _assert_side_step1(r, w, None, False)
    eps = 1e-6
    num = [(so._side_step_h(*r, *(w + eps * e), ALPHA, D_O)[0]
            - so._side_step_h(*r, *(w - eps * e), ALPHA, D_O)[0]) / (2 * eps) for e in np.eye(3)]
    np.testing.assert_allclose(so._side_step1(*r, *w, ALPHA, D_O)[1:4], num, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_under_a_ceiling_an_obstacle_passing_below_is_escaped_level_across_its_path(side):
    """w = (8, 6, 0) m/s, the closest approach 3 m below and 1 m beside: under a ceiling
    (no_up) the escape is not upward but level and across w, q = (-0.6, 0.8, 0), to the
    side the miss already is (the other side: -q)."""
    w = np.array([8.0, 6.0, 0.0])
    q = np.array([-0.6, 0.8, 0.0]) * side
    p = q + np.array([0.0, 0.0, 3.0])
    r = p - 2.0 * w                               # tau = 2 s
    _assert_side_step1(r, w, q, True)
    _assert_side_step1(r, w, None, False)         # without a ceiling: along the miss, p/|p|


@pytest.mark.parametrize("w0", [0.0, 1e-3])
def test_under_a_ceiling_a_vertical_obstacle_dead_ahead_is_escaped_east(w0):
    """An obstacle coming straight down at the vehicle (w vertical, or within 1e-6 of
    vertical in |w_h|^2 / |w|^2): no level direction across w exists, so the dead-ahead
    rule's east is kept, with or without a ceiling."""
    w = np.array([w0, 0.0, 10.0])
    r = -2.0 * w                                   # dead ahead, tau = 2 s
    for no_up in (False, True):
        _, g0, g1, g2, _ = so._side_step1(*r, *w, ALPHA, D_O, False, no_up)
        _, grad_ref, _ = _side_step_ref(r, w, [1.0, 0.0, 0.0])
        np.testing.assert_allclose([g0, g1, g2], grad_ref, rtol=1e-12, atol=1e-12)


def test_a_descending_vehicle_with_no_floor_or_a_climbing_one_over_a_floor_is_judged_on_w():
    """Only a floor stops a descent: with no floor the side-step is judged on w itself
    even while the vehicle descends, and over a floor a climbing vehicle's w is not
    changed either (the floor stops nothing it does)."""
    r, w = np.array([-40.0, 3.0, 0.0]), np.array([25.0, 0.0, 0.0])
    for v, room in (([1.0, 0.5, -0.3], np.inf), ([1.0, 0.5, 0.5], 4.0)):
        v = np.array(v)
        g, c = _row(r, w, v, room=room)
        h, grad, drift = _side_step_ref(r, w)
        rhs = min(-drift - GAMMA * h, ALPHA * np.linalg.norm(grad))
        np.testing.assert_allclose(g, -grad, atol=1e-12)
        assert c == pytest.approx(-(MASS * rhs + grad @ (DRAG * v)), rel=1e-9)


def test_the_side_step_never_asks_for_more_than_a_full_push():
    """25 m away closing at 25 m/s with a 0.5 m miss out of the plane: the barrier is
    already negative (h = 0.5 + 0.8 - 5.4 m), so -drift - gamma h asks more than a full
    push alpha |dh/dw| can give; the row asks exactly the full push."""
    r, w, v = np.array([-25.0, 0.3, 0.4]), np.array([25.0, 0.0, 0.0]), np.array([1.0, 0.5, 0.3])
    h, grad, drift = _side_step_ref(r, w)
    assert -drift - GAMMA * h > ALPHA * np.linalg.norm(grad)
    g, c = _row(r, w, v)
    np.testing.assert_allclose(g, -grad, atol=1e-12)
    assert c == pytest.approx(-(MASS * ALPHA * np.linalg.norm(grad) + grad @ (DRAG * v)), rel=1e-9)
