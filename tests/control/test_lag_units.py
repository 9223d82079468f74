"""control/lag.py's formulas by hand (fast: no flights).

Side step from rest at alpha against linear drag c: x(t) = alpha (ct - 1 + e^-ct)/c^2,
0.5 alpha t^2 without drag. (G'): v = R / (L + t*), x(t*) = D_o; (G) without drag:
t* = sqrt(2 D_o / alpha).
"""
import math

import numpy as np
import pytest

from swarmctl.control.lag import (first_order_lag_s, guaranteed_obstacle_speed_mps,
                                  linear_drag_per_s, side_step_m)


def test_side_step_without_and_with_drag():
    """alpha 2, 3 s: 9 m; with c = 1/s for 2 s: 2 (2 - 1 + e^-2) = 2.27067 m; a drag too
    small to matter (ct < 1e-4) is the drag-free formula."""
    assert side_step_m(2.0, 3.0) == pytest.approx(9.0)
    assert side_step_m(2.0, 2.0, 1.0) == pytest.approx(2 * (1 + math.exp(-2)))
    assert side_step_m(2.0, 1.0, 1e-5) == pytest.approx(1.0, rel=1e-5)
    assert side_step_m(2.0, 1.0, 2e-4) == pytest.approx(1.0, rel=1e-3)
    assert side_step_m(2.0, 1.0, 2e-4) < 1.0                     # drag only slows it


@pytest.mark.parametrize("args", [(50.0, 5.0, 0.0, 0.5), (50.0, 0.0, 2.5, 0.5),
                                  (0.0, 5.0, 2.5, 0.5), (50.0, 5.0, -1.0, 0.5),
                                  (-5.0, 5.0, 2.5, 0.5), (50.0, 5.0, float("nan"), 0.5)])
def test_no_push_no_clearance_or_no_range_guarantees_nothing(args):
    assert guaranteed_obstacle_speed_mps(*args) == 0.0


def test_the_head_on_limit_without_drag():
    """R 50, D_o 5, alpha 2.5: t* = sqrt(4) = 2 s; L 0.5: 50/2.5 = 20 m/s; a negative lag
    counts as none: 25 m/s; an infinite range: unbounded."""
    assert guaranteed_obstacle_speed_mps(50.0, 5.0, 2.5, 0.5) == pytest.approx(20.0, rel=1e-12)
    assert guaranteed_obstacle_speed_mps(50.0, 5.0, 2.5, -1.0) == pytest.approx(25.0, rel=1e-12)
    assert guaranteed_obstacle_speed_mps(math.inf, 5.0, 2.5, 0.5) == math.inf
    assert isinstance(guaranteed_obstacle_speed_mps(50.0, 5.0, 2.5, 0.5), float)


def test_the_head_on_limit_against_drag():
    """c = 1/s: 2.5 (t - 1 + e^-t) = 5 -> t* = 3 - e^-t* = 2.947531 s (fixed point);
    v = 50 / (0.5 + t*) = 14.5033 m/s. A long search (c = 5/s: t* = 10.2) doubles the
    bracket until it holds the root."""
    t = 3.0
    for _ in range(50):
        t = 3.0 - math.exp(-t)
    assert guaranteed_obstacle_speed_mps(50.0, 5.0, 2.5, 0.5, 1.0) == pytest.approx(
        50.0 / (0.5 + t), rel=1e-9)
    t5 = 2.0
    for _ in range(50):                      # 2.5 (5t - 1 + e^-5t)/25 = 5 -> 5t = 51 - e^-5t
        t5 = (51.0 - math.exp(-5 * t5)) / 5.0
    assert guaranteed_obstacle_speed_mps(50.0, 5.0, 2.5, 0.0, 5.0) == pytest.approx(
        50.0 / t5, rel=1e-9)


def _lagged(tau, n=200, dt=0.01):
    t = np.arange(n) * dt
    c = np.sin(t)[:, None] * np.ones((1, 2))
    m = np.zeros_like(c)
    for k in range(1, n):
        m[k] = m[k - 1] + dt * (c[k - 1] - m[k - 1]) / tau
    return c, m


def test_first_order_lag_refuses_short_or_mismatched_windows():
    c, m = _lagged(0.2)
    assert first_order_lag_s(0.01, c[:2], m[:2]) == (None, 0)
    assert first_order_lag_s(0.01, c, m[:, :1]) == (None, 0)
    assert first_order_lag_s(0.01, c[:3], m[:3])[0] is None


def test_first_order_lag_needs_ten_moving_samples():
    """A measurement that moves over its last 8 samples (9 with the central difference at
    the step): not enough; 10 moving: a fit; at rest throughout: 0 used."""
    c = np.ones((50, 1))
    m = np.zeros((50, 1))
    m[-8:, 0] = np.linspace(0.1, 0.8, 8)      # 0.1 per 0.01 s: 10 /s, fast enough
    tau, n = first_order_lag_s(0.01, c, m)
    assert tau is None and n == 9
    m[-9:, 0] = np.linspace(0.1, 0.9, 9)
    tau10, n10 = first_order_lag_s(0.01, c, m)
    assert n10 == 10 and tau10 is not None
    assert first_order_lag_s(0.01, c, np.zeros((50, 1))) == (None, 0)
    tau_r, n_r = first_order_lag_s(0.01, c, np.zeros((50, 1)), min_rate=-1.0)
    assert tau_r is None and n_r == 50                     # all count, no rate: no fit


def test_first_order_lag_fit_and_a_negative_fit_is_none():
    c, m = _lagged(0.2, n=400)
    tau, n = first_order_lag_s(0.01, c, m)
    assert tau == pytest.approx(0.2, rel=0.05) and n > 300
    ramp = np.linspace(0.1, 5.0, 50)[:, None]        # moving away from a zero command
    bad, n_bad = first_order_lag_s(0.01, np.zeros((50, 1)), ramp)
    assert bad is None and n_bad == 50


def test_linear_drag_refuses_short_windows_and_needs_twenty_moving_samples():
    v = np.ones((30, 1))
    a = np.zeros((30, 1))
    assert linear_drag_per_s(0.01, a, v[:, :0]) == (None, 0)
    assert linear_drag_per_s(0.01, a[:6], v[:6], lag_steps=2) == (None, 0)
    assert linear_drag_per_s(0.01, a[:7], v[:7], lag_steps=2)[1] == 4
    slow = v.copy()
    slow[:10] = 0.1                                    # 19 of the 28 inner samples move
    c, n = linear_drag_per_s(0.01, a, slow)
    assert n == 19 and c is None
    c2, n2 = linear_drag_per_s(0.01, a, v)
    assert n2 == 28 and c2 == pytest.approx(0.0, abs=1e-12)


def test_linear_drag_fit_with_a_lag():
    """v' = a_cmd(t - 5 dt) - 0.8 v, integrated: the fit told lag_steps = 5 gives 0.8."""
    dt, n, lag = 0.01, 600, 5
    t = np.arange(n) * dt
    a_cmd = (2.0 + np.sin(t))[:, None]
    v = np.zeros((n, 1))
    v[0] = 1.0
    for k in range(1, n):
        a = a_cmd[k - 1 - lag] if k - 1 - lag >= 0 else a_cmd[0]
        v[k] = v[k - 1] + dt * (a - 0.8 * v[k - 1])
    c, used = linear_drag_per_s(dt, a_cmd, v, lag_steps=lag)
    assert c == pytest.approx(0.8, rel=0.02) and used > 500
    c0, _ = linear_drag_per_s(dt, a_cmd, v, lag_steps=0)
    assert abs(c0 - 0.8) > abs(c - 0.8)
