"""control/lag.py's formulas by hand (fast: no flights).

Side step from rest at alpha against linear drag c: x(t) = alpha (ct - 1 + e^-ct)/c^2,
0.5 alpha t^2 without drag. (G'): v = R / (L + t*), x(t*) = D_o; (G) without drag:
t* = sqrt(2 D_o / alpha).
"""
import math

import numpy as np
import pytest

from swarmctl.control.lag import (
    first_order_lag_s,
    guaranteed_obstacle_speed_mps,
    linear_drag_per_s,
    side_step_m,
)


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


def test_side_step_at_ct_1e4_is_the_drag_formula():
    """The drag-free shortcut is for ct < 1e-4 only: at ct = 1e-4 (c = 1e-4 /s, 1 s) the
    drag formula applies, x = alpha t^2 / 2 (1 - ct / 3 + (ct)^2 / 12 - ...), 3.3e-5
    short of the drag-free 1 m."""
    x = side_step_m(2.0, 1.0, 1e-4)
    assert x == pytest.approx(1.0 - 1e-4 / 3.0 + 1e-8 / 12.0, rel=1e-7)


def test_the_head_on_limit_for_small_quantities():
    """(G) holds below 1 in each quantity: alpha 0.5, D_o 0.25, R 0.5, no lag:
    t* = sqrt(2 * 0.25 / 0.5) = 1 s, 0.5 m/s; and a t* below 1 s: alpha 8, D_o 1:
    t* = 0.5 s, R 10: 20 m/s."""
    assert guaranteed_obstacle_speed_mps(0.5, 0.25, 0.5, 0.0) == pytest.approx(0.5, rel=1e-12)
    assert guaranteed_obstacle_speed_mps(10.0, 1.0, 8.0, 0.0) == pytest.approx(20.0, rel=1e-12)


def test_the_head_on_limit_against_a_strong_drag():
    """alpha 1, D_o 1, c = 2 /s: (2t - 1 + e^-2t) / 4 = 1 -> t* = (5 - e^-2t*) / 2 =
    2.4966 s, well beyond the drag-free sqrt(2) s; R 10, L 0.5: 10 / (0.5 + t*)."""
    t = 2.5
    for _ in range(50):
        t = (5.0 - math.exp(-2.0 * t)) / 2.0
    assert guaranteed_obstacle_speed_mps(10.0, 1.0, 1.0, 0.5, 2.0) == pytest.approx(
        10.0 / (0.5 + t), rel=1e-9)


def test_first_order_lag_counts_a_three_sample_window():
    """Three samples are the shortest window with a rate at each: all three move at
    10 /s, so 3 are used (too few for a fit)."""
    c = np.ones((3, 1))
    m = np.array([[0.0], [0.1], [0.2]])
    assert first_order_lag_s(0.01, c, m) == (None, 3)


def test_first_order_lag_only_counts_samples_faster_than_min_rate():
    """A ramp of exactly 2 /s (1 per 0.5 s, exact in binary): at min_rate 2 no sample is
    faster, none is used; at min_rate 1.99 all 20 are."""
    m = np.arange(20.0)[:, None]
    c = m + 0.5
    assert first_order_lag_s(0.5, c, m, min_rate=2.0) == (None, 0)
    assert first_order_lag_s(0.5, c, m, min_rate=1.99)[1] == 20


def test_first_order_lag_of_a_slow_motion():
    """m' = (c - m) / tau at a small rate: m moves at 0.1 /s, c leads it by
    tau m' = 0.3 * 0.1, so the fit is tau = 0.3 s exactly, however small sum(m'^2)
    (0.2 here) is."""
    m = (0.1 * np.arange(20.0))[:, None]
    c = m + 0.03
    tau, n = first_order_lag_s(1.0, c, m)
    assert n == 20 and tau == pytest.approx(0.3, rel=1e-9)


def test_first_order_lag_of_a_measurement_that_is_its_command():
    """c = m while moving: no error, tau = 0, which is not positive: no lag fitted."""
    m = (0.1 * np.arange(20.0))[:, None]
    assert first_order_lag_s(1.0, m.copy(), m) == (None, 20)


def test_first_order_lag_of_float32_telemetry_is_the_float64_fit():
    """MAVLink carries float32: the fit is of the samples' values, done in double
    precision, so float32 arrays give bit for bit the fit of their float64 copies."""
    c, m = _lagged(0.2, n=400)
    c32, m32 = c.astype(np.float32), m.astype(np.float32)
    got = first_order_lag_s(0.01, c32, m32)
    assert got[0] is not None
    assert got == first_order_lag_s(0.01, c32.astype(float), m32.astype(float))


def test_linear_drag_without_a_lag_pairs_each_acceleration_with_its_command():
    """By default (no lag) the model a = a_cmd(t) - c v is read at one sample: a
    command built as central difference + 0.8 v gives c = 0.8 exactly."""
    dt = 0.05
    t = np.arange(100) * dt
    v = (1.0 + 0.5 * np.sin(t))[:, None]
    cmd = np.zeros_like(v)
    cmd[1:-1] = (v[2:] - v[:-2]) / (2 * dt) + 0.8 * v[1:-1]
    c, n = linear_drag_per_s(dt, cmd, v)
    assert n == 98 and c == pytest.approx(0.8, rel=1e-12)


def test_linear_drag_only_counts_samples_faster_than_min_speed():
    """At exactly min_speed_mps (0.5 m/s) a sample is not faster: none is used."""
    assert linear_drag_per_s(0.01, np.zeros((30, 1)), np.full((30, 1), 0.5)) == (None, 0)


def test_linear_drag_fits_twenty_moving_samples():
    """20 moving samples are enough: v steps from 0.1 to 1 m/s between samples 8 and 10
    with no command, acceleration 0.9 / 0.02 = 45 m/s^2 at sample 9 and 0 at the other
    19: c = -45 * 1 / (20 * 1^2) = -2.25 /s."""
    v = np.ones((30, 1))
    v[:9] = 0.1
    c, n = linear_drag_per_s(0.01, np.zeros((30, 1)), v)
    assert n == 20 and c == pytest.approx(-2.25, rel=1e-12)


def test_linear_drag_of_a_window_with_a_lost_command_is_none():
    """A NaN in the commanded acceleration (a lost sample) makes the fit NaN: no drag
    is returned rather than a NaN one (the samples that moved are still counted)."""
    a = np.zeros((30, 1))
    a[5] = np.nan
    c, n = linear_drag_per_s(0.01, a, np.ones((30, 1)))
    assert c is None and n == 28


def test_linear_drag_of_float32_telemetry_is_the_float64_fit():
    """float32 velocities (MAVLink's) are fitted in double precision: bit for bit the fit
    of their float64 copies."""
    dt, n = 0.02, 300
    t = np.arange(n) * dt
    cmd = np.stack([2.0 + np.sin(t), 1.5 * np.cos(0.5 * t)], 1)
    v = np.zeros_like(cmd)
    v[0] = 1.0
    for k in range(1, n):
        v[k] = v[k - 1] + dt * (cmd[k - 1] - 0.8 * v[k - 1])
    v32 = v.astype(np.float32)
    got = linear_drag_per_s(dt, cmd, v32)
    assert got[0] is not None
    assert got == linear_drag_per_s(dt, cmd, v32.astype(float))
