"""The actuation lag and the obstacle speed the safety layer guarantees (control/lag.py):
a vehicle whose acceleration follows its setpoint with a first-order lag and a dead time,
flown head-on at a point obstacle through the real safety kernel."""
import math

import numpy as np
import pytest

from swarmctl.control.lag import first_order_lag_s, guaranteed_obstacle_speed_mps
from swarmctl.control.safety import SafetyParams, envelope_accel_mps2, safety_filter
from swarmctl.control.thrust import G_MPS2

MASS = 0.5
T_MIN, T_MAX, TILT = 0.05 * MASS * G_MPS2, 2.0 * MASS * G_MPS2, math.radians(35.0)
D_O = 5.4            # delta_o + eps + margin of configs/paper-6dof.yaml
RANGE = 50.0
ALPHA = 0.7 * float(envelope_accel_mps2(MASS, T_MIN, T_MAX, TILT)[0])


def closest_head_on(w_mps, tau_s, dead_s, look_s, dt=0.02, sub=10, drag_per_s=0.0,
                    miss_m=0.0):
    """Closest approach of a point obstacle closing head-on at ``w_mps`` (``miss_m`` to
    the side) on a vehicle at rest whose acceleration lags the filter's by ``tau_s`` (first
    order) after ``dead_s``, against linear drag ``drag_per_s`` the filter knows of."""
    sp = SafetyParams(comm_limit_m=49.6, separation_m=5.4, obstacle_clearance_m=D_O,
                      lookahead_s=look_s, obstacle_range_m=RANGE, hear_range_m=50.0)
    p, v, a = np.zeros(3), np.zeros(3), np.zeros(3)
    po, vo = np.array([RANGE + 5.0, miss_m, 0.0]), np.array([-w_mps, 0.0, 0.0])
    drag = np.full(3, drag_per_s * MASS)
    queue, best, h = [], math.inf, dt / sub
    none = np.zeros(0, int)
    while po[0] > -20.0:
        r = safety_filter(p[None], v[None], np.zeros((1, 3)), none, none, np.zeros(0, bool),
                          po[None], vo[None], np.array([np.nan]), MASS, drag, T_MIN,
                          T_MAX, TILT, sp)
        queue.append(r.u_n[0] / MASS)
        k = int(round(dead_s / dt))
        cmd = queue[-1 - k] if len(queue) > k else np.zeros(3)
        for _ in range(sub):
            a += (cmd - a) * h / tau_s
            v += (a - drag_per_s * v) * h
            p += v * h
            po = po + vo * h
            best = min(best, float(np.linalg.norm(p - po)))
    return best


def test_the_fit_recovers_a_first_order_lag():
    """A thrust axis that follows its command as x' = (c - x)/tau: the fit gives tau."""
    dt, tau = 0.02, 0.19
    t = np.arange(0.0, 6.0, dt)
    c = np.stack([0.3 * np.sign(np.sin(1.3 * t)), 0.2 * np.sin(0.7 * t)], 1)
    x = np.zeros_like(c)
    for k in range(1, len(t)):       # exact discretisation of the first-order lag
        x[k] = c[k - 1] + (x[k - 1] - c[k - 1]) * math.exp(-dt / tau)
    got, n = first_order_lag_s(dt, c, x)
    assert n > 100 and got == pytest.approx(tau, rel=0.1)
    assert first_order_lag_s(dt, np.zeros((50, 2)), np.zeros((50, 2)))[0] is None   # at rest


def test_the_guaranteed_speed_is_the_head_on_limit():
    """(G): R / (L + sqrt(2 D_o / alpha)); slower with more lag, infinite range unbounded."""
    w = guaranteed_obstacle_speed_mps(50.0, 5.4, 3.8, 0.3)
    assert w == pytest.approx(50.0 / (0.3 + math.sqrt(2 * 5.4 / 3.8)))
    assert guaranteed_obstacle_speed_mps(50.0, 5.4, 3.8, 0.1) > w
    assert guaranteed_obstacle_speed_mps(math.inf, 5.4, 3.8, 0.3) == math.inf
    assert guaranteed_obstacle_speed_mps(50.0, 5.4, 0.0, 0.3) == 0.0
    # (G') against PX4 SIH's drag (1 N s/m on 1 kg): x(t*) = D_o, slower than without
    c = 1.0
    wd = guaranteed_obstacle_speed_mps(50.0, 5.4, 3.8, 0.3, c)
    t_star = 50.0 / wd - 0.3
    assert 3.8 * (c * t_star - 1 + math.exp(-c * t_star)) / c ** 2 == pytest.approx(5.4)
    assert wd < w
    assert guaranteed_obstacle_speed_mps(50.0, 5.4, 3.8, 0.3, 1e-9) == pytest.approx(w)


@pytest.mark.parametrize("tau_s,dead_s", [(0.1, 0.04), (0.2, 0.1), (0.3, 0.1)])
def test_the_guaranteed_speed_holds_for_a_lagged_vehicle(tau_s, dead_s):
    """With the lookahead at the lag + dead time (+ one step), an obstacle at the
    guaranteed speed stays within 0.1 m of the barrier's clearance D_o (so beyond
    delta_o + eps = 5.1 m), and one 20 % faster gets inside delta_o = 5 m: the guarantee
    is the vehicle's real limit, not a number far below it."""
    look = tau_s + dead_s + 0.02
    w = guaranteed_obstacle_speed_mps(RANGE, D_O, ALPHA, look)
    assert w > 20.0
    assert closest_head_on(w, tau_s, dead_s, look) > D_O - 0.1
    assert closest_head_on(1.2 * w, tau_s, dead_s, look) < 5.0


def test_a_lookahead_without_the_lag_gives_the_margin_away():
    """The same lagged vehicle (0.3 s + 0.1 s) with the lookahead of a fast one (0.1 s):
    the obstacle at 95 % of the speed guaranteed with the lag counted gets 0.2 m deeper
    than the barrier allows."""
    look = 0.3 + 0.1 + 0.02
    w = 0.95 * guaranteed_obstacle_speed_mps(RANGE, D_O, ALPHA, look)
    assert closest_head_on(w, 0.3, 0.1, 0.1) < D_O - 0.15 < closest_head_on(w, 0.3, 0.1, look)


@pytest.mark.parametrize("drag_per_s,miss_m", [(0.65, 0.0), (1.0, 0.5)])
def test_the_guaranteed_speed_holds_against_drag(drag_per_s, miss_m):
    """(G') with the linear drag of ArduCopter SITL's copter (0.65 /s) and PX4 SIH's
    (1 /s): an obstacle at the guaranteed speed, dead ahead or 0.5 m off, stays beyond
    D_o - 0.1 m; without the drag counted, (G) promises 20-30 % more."""
    look = 0.2 + 0.1 + 0.02
    w = guaranteed_obstacle_speed_mps(RANGE, D_O, ALPHA, look, drag_per_s)
    assert w < 0.85 * guaranteed_obstacle_speed_mps(RANGE, D_O, ALPHA, look)
    assert closest_head_on(w, 0.2, 0.1, look, drag_per_s=drag_per_s, miss_m=miss_m) > D_O - 0.1


def test_the_drag_fit_recovers_linear_drag_behind_a_lag():
    """v' = a_cmd(t - 0.2 s) - c v with c = 0.8 /s: the fit, told the lag, gives c."""
    from swarmctl.control.lag import linear_drag_per_s
    dt, c, lag = 0.02, 0.8, 10
    t = np.arange(0.0, 8.0, dt)
    cmd = np.stack([2.0 * np.sign(np.sin(0.9 * t)), 1.5 * np.cos(0.5 * t)], 1)
    v = np.zeros_like(cmd)
    for k in range(1, len(t)):
        a = (cmd[k - 1 - lag] if k - 1 >= lag else 0.0) - c * v[k - 1]
        v[k] = v[k - 1] + a * dt
    got, n = linear_drag_per_s(dt, cmd, v, lag_steps=lag)
    assert n > 100 and got == pytest.approx(c, rel=0.1)
    assert linear_drag_per_s(dt, cmd, np.zeros_like(cmd))[0] is None      # at rest


@pytest.mark.parametrize("w_mps", [0.5, 1.0, 3.0, 5.0])
@pytest.mark.parametrize("miss_m", [0.0, 1.0])
def test_a_slow_obstacle_dead_ahead_is_kept_off_by_distance(w_mps, miss_m):
    """A slow obstacle flown at a vehicle that wants to stay put (u_nom = 0, a hold):
    the side-step judges only the closest approach, which looks easy while the time to
    it is long, so without the distance row the obstacle got to 0-2 m before the vehicle
    moved; with it the vehicle backs off and keeps D_o (within 0.1 m)."""
    assert closest_head_on(w_mps, 0.1, 0.04, 0.16, miss_m=miss_m) > D_O - 0.1
