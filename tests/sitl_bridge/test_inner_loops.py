"""The px4 / ardupilot inner loops of the simulated vehicle respond as their gains imply.

Each expectation is computed from the autopilot's structure and parameters, not from
the kernel: PX4's attitude loop is a P of MC_ROLL_P on an integrating rate loop, so the
area between a step and the response is 1 / MC_ROLL_P whatever the rate loop does (the
velocity constant of the outer loop) and the body rate saturates at MC_ROLLRATE_MAX;
ArduCopter's input shaping is a first-order filter of ATC_INPUT_TC that the attitude
loop, with the target's rate fed forward, follows without a mean delay of its own.
"""
import math

import numpy as np
import pytest

from sitl_bridge import dynamics
from sitl_bridge.inner_loops import input_shaping_angle
from swarmctl.config import AirframeCfg

G = dynamics.G_MPS2
DT = 0.002


def _params(af: AirframeCfg) -> dynamics.AirframeParams:
    return dynamics.AirframeParams(
        mass_kg=np.array([af.mass_kg]), inertia_kgm2=np.array([af.inertia_kgm2]),
        drag_nspm=np.array([af.drag_nspm]), att_kp=np.array([af.att_kp]),
        att_kd=np.array([af.att_kd]), att_law=af.att_law,
        thrust_tau_s=np.array([af.motor_tau_s]) if af.motor_tau_s > 0 else None,
        torque_max_nm=np.array([af.torque_max_nm]) if af.torque_max_nm else None,
        inner_gains=(af.inner_gains(),) if af.inner_gains() else None)


def _roll_step(af: AirframeCfg, step_deg: float, seconds: float = 1.5):
    """Roll response (t, roll / step, roll rate) to a roll setpoint step at hover."""
    params = _params(af)
    st = dynamics.initial_state([[0.0, 0.0, 100.0]], hover_thrust_n=af.mass_kg * G)
    des = np.array([[math.radians(step_deg), 0.0, 0.0]])
    thrust = np.array([af.mass_kg * G])
    t, r, w = [0.0], [0.0], [0.0]
    for k in range(int(round(seconds / DT))):
        st, _ = dynamics.step_rigid_body_n(st, thrust, des, params, DT, 1)
        t.append((k + 1) * DT)
        r.append(st.euler_rad[0, 0] / math.radians(step_deg))
        w.append(st.omega_flu_rps[0, 0])
    return np.array(t), np.array(r), np.array(w)


def _mean_delay(t, r):
    """int (1 - theta / theta_d) dt: the response's mean delay behind the step."""
    return float(np.trapezoid(1.0 - r, t))


@pytest.mark.parametrize("roll_p", [6.5, 4.0])
def test_px4_small_step_lags_by_one_over_roll_p(roll_p):
    af = AirframeCfg.model_validate({"preset": "px4-sih", "att_params": {"MC_ROLL_P": roll_p}})
    t, r, _ = _roll_step(af, 10.0)
    assert _mean_delay(t, r) == pytest.approx(1.0 / roll_p, rel=0.06)
    assert r[-1] == pytest.approx(1.0, abs=0.02)


def test_px4_large_step_rides_the_roll_rate_limit():
    """60 deg asks MC_ROLL_P x 1.05 rad = 390 deg/s: the rate setpoint is held at
    MC_ROLLRATE_MAX (220 deg/s), which the rate loop tracks with its own small overshoot."""
    af = AirframeCfg.model_validate("px4-sih")
    _, _, w = _roll_step(af, 60.0, seconds=0.8)
    peak_dps = math.degrees(np.abs(w).max())
    assert 0.95 * 220.0 < peak_dps < 1.15 * 220.0
    free = AirframeCfg.model_validate({"preset": "px4-sih", "att_params": {"MC_ROLLRATE_MAX": 1000}})
    _, _, w_free = _roll_step(free, 60.0, seconds=0.8)
    assert math.degrees(np.abs(w_free).max()) > 1.3 * 220.0


def test_ardupilot_input_shaping_is_first_order_with_input_tc():
    """The shaping kernel alone, without its acceleration limit: error e' = -e / tc."""
    tc, dt = 0.15, 0.0025
    angle, rate = 0.0, 0.0
    target = math.radians(10.0)
    for _ in range(int(round(tc / dt))):
        rate = input_shaping_angle(target - angle, tc, 0.0, rate, 0.0, dt)
        angle += rate * dt
    # discrete first order: (1 - dt / tc)^n, within 1 % of 1 - 1/e
    assert angle / target == pytest.approx(1 - (1 - dt / tc) ** round(tc / dt), rel=1e-9)
    assert angle / target == pytest.approx(1 - math.exp(-1), abs=0.01)


@pytest.mark.parametrize("input_tc", [0.15, 0.3])
def test_ardupilot_vehicle_follows_the_shaped_target(input_tc):
    """Without the acceleration limit the vehicle's mean delay is ATC_INPUT_TC (the rate
    feedforward leaves the tracking loop none); with ATC_ACCEL_R_MAX (1100 deg/s^2) the
    target's rate ramps up first, adding about step / (2 tc accel_max)."""
    free = AirframeCfg.model_validate({"preset": "arducopter-sitl",
                                       "att_params": {"ATC_ACCEL_R_MAX": 0, "ATC_INPUT_TC": input_tc}})
    t, r, _ = _roll_step(free, 10.0, seconds=6 * input_tc + 0.5)
    assert _mean_delay(t, r) == pytest.approx(input_tc, rel=0.05)
    limited = AirframeCfg.model_validate({"preset": "arducopter-sitl",
                                          "att_params": {"ATC_INPUT_TC": input_tc}})
    t, r, _ = _roll_step(limited, 10.0, seconds=6 * input_tc + 0.5)
    extra = math.radians(10.0) / (2 * input_tc * math.radians(1100.0))
    assert input_tc < _mean_delay(t, r) < input_tc + extra + 0.01


def test_autopilot_law_without_its_gains_is_refused():
    af = AirframeCfg.model_validate("px4-sih")
    p = _params(af)
    from dataclasses import replace
    with pytest.raises(ValueError, match="torque_max_nm"):
        dynamics.step_rigid_body(dynamics.initial_state([[0, 0, 10.0]]), [G], [[0, 0, 0]],
                                 replace(p, inner_gains=None), DT)
