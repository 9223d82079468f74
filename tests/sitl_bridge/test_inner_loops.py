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
from sitl_bridge import inner_loops as il
from sitl_bridge.inner_loops import input_shaping_angle
from swarmctl.config import AirframeCfg
from swarmctl.control.inner_loop import ArduInnerGains, Px4InnerGains
from swarmctl.frames import euler_zyx_to_rot, quat_to_rot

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
    with pytest.raises(ValueError, match=r"^att_law px4 / ardupilot needs torque_max_nm \(the "
                       r"torque at full command\) and inner_gains$"):
        dynamics.step_rigid_body(dynamics.initial_state([[0, 0, 10.0]]), [G], [[0, 0, 0]],
                                 replace(p, inner_gains=None), DT)


# --- the kernels one call at a time: exact values of the autopilots' formulas ---------------


def _q(euler):
    return np.array(il.euler_to_quat(*euler))


def _qx(a):
    return np.array([math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])


def _qz(a):
    return np.array([math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)])


def _mul(a, b):
    return np.array(il._qmul(*a, *b))


ATTS = [(0.0, 0.0, 0.0), (0.2, -0.1, 1.0), (-0.5, 0.4, -2.5), (0.05, 0.7, 3.0)]


@pytest.mark.parametrize("euler", ATTS)
def test_quaternion_helpers_are_the_rotations_of_frames(euler):
    """euler_to_quat is R = Rz Ry Rx (frames.euler_zyx_to_rot); the product is the composed
    rotation; _rotate is R v; _zaxis the third column of R (the thrust axis)."""
    q = _q(euler)
    r = euler_zyx_to_rot(np.array(euler))
    assert quat_to_rot(q) == pytest.approx(r, abs=1e-12)
    p = _q((0.3, 0.2, -0.7))
    assert quat_to_rot(_mul(q, p)) == pytest.approx(r @ euler_zyx_to_rot(np.array([0.3, 0.2, -0.7])),
                                                    abs=1e-12)
    assert np.array(il._rotate(*q, 0.3, -1.2, 2.0)) == pytest.approx(r @ [0.3, -1.2, 2.0], abs=1e-12)
    assert np.array(il._zaxis(*q)) == pytest.approx(r[:, 2], abs=1e-12)


def test_axis_angle_is_the_shorter_rotation_vector():
    """The rotation vector of a rotation by theta about n is theta n, whatever sign of the
    quaternion; past pi the shorter way round, (2 pi - theta)(-n); near identity 2 imag."""
    n = np.array([2.0, -3.0, 6.0]) / 7.0
    for theta in (0.4, 2.5):
        q = np.concatenate([[math.cos(theta / 2)], math.sin(theta / 2) * n])
        assert np.array(il._axis_angle(*q)) == pytest.approx(theta * n, abs=1e-12)
        assert np.array(il._axis_angle(*-q)) == pytest.approx(theta * n, abs=1e-12)
    q = np.concatenate([[math.cos(2.0)], math.sin(2.0) * n])          # 4 rad about n
    assert np.array(il._axis_angle(*q)) == pytest.approx(-(2 * math.pi - 4.0) * n, abs=1e-12)
    tiny = (1.0, 1e-13, -2e-13, 3e-13)
    assert np.array(il._axis_angle(*tiny)) == pytest.approx([2e-13, -4e-13, 6e-13], abs=1e-25)
    assert np.array(il._normalize(2.0, 0.0, -2.0, 1.0)) == pytest.approx([2 / 3, 0, -2 / 3, 1 / 3])


def test_low_pass_weight_and_motor_lag():
    """First-order low pass of one sample: dt / (dt + 1 / (2 pi f_c)); a cutoff of 0 is no
    filter. PX4 SIH's rotors: u += (1 - exp(-dt / tau)) (u_sp - u) on the torque; tau 0:
    the command itself, u * torque_max."""
    assert il._lpf_alpha(30.0, 0.002) == pytest.approx(0.002 / (0.002 + 1 / (2 * math.pi * 30.0)))
    assert il._lpf_alpha(0.0, 0.002) == 1.0 and il._lpf_alpha(-1.0, 0.002) == 1.0
    assert il._lpf_alpha(0.5, 0.002) == pytest.approx(0.002 / (0.002 + 1 / math.pi))
    s = np.zeros(il.N_STATE)
    tq = np.array([0.5, 0.6, 0.2])
    a = 1 - math.exp(-0.1)
    got = il._motor_lag(s, 1.0, -0.5, 0.25, tq, 0.02, 0.002)
    assert np.array(got) == pytest.approx(a * np.array([0.5, -0.3, 0.05]))
    got = il._motor_lag(s, 1.0, -0.5, 0.25, tq, 0.02, 0.002)
    assert np.array(got) == pytest.approx((1 - (1 - a) ** 2) * np.array([0.5, -0.3, 0.05]))
    s = np.zeros(il.N_STATE)
    assert np.array(il._motor_lag(s, 1.0, -0.5, 0.25, tq, 0.0, 0.002)) == pytest.approx(
        [0.5, -0.3, 0.05])
    assert s[9:12] == pytest.approx([0.5, -0.3, 0.05])


PX4 = Px4InnerGains(att_p=(1.0, 0.8, 0.4), yaw_weight=0.4, rate_max_radps=(100.0, 100.0, 100.0))


def _px4_rates(q, qd, gains=PX4):
    g = il.pack_gains((gains,))[0]
    return np.array(il.px4_rate_setpoint(*q, *qd, g))


@pytest.mark.parametrize("euler", ATTS)
@pytest.mark.parametrize("phi, psi", [(0.3, 0.5), (2.0, -1.0), (0.0, 0.8), (-0.6, 0.0)])
def test_px4_attitude_error_tilt_first_yaw_weighted(euler, phi, psi):
    """PX4 AttitudeControl::update: desired = current x (roll phi about body x, then yaw psi
    about the new z). The reduced attitude turns the thrust axis by phi about body x, the
    yaw left, psi, is scaled by MC_YAW_WEIGHT w: q_e = q_x(phi) q_z(w psi), e = 2 imag q_e =
    2 (cos(w psi/2) sin(phi/2), -sin(phi/2) sin(w psi/2), cos(phi/2) sin(w psi/2)), and
    rate_sp = (K_r e_x, K_p e_y, (K_y / w) e_z), whatever the vehicle's own attitude."""
    q = _q(euler)
    qd = _mul(_mul(q, _qx(phi)), _qz(psi))
    w = PX4.yaw_weight
    sp, cp = math.sin(phi / 2), math.cos(phi / 2)
    sy, cy = math.sin(w * psi / 2), math.cos(w * psi / 2)
    e = 2 * np.array([cy * sp, -sp * sy, cp * sy])
    k = np.array([1.0, 0.8, 0.4 / w])
    assert _px4_rates(q, qd) == pytest.approx(k * e, abs=1e-9)


def test_px4_attitude_error_of_a_pure_pitch_and_with_full_yaw_weight():
    """A pitch error theta about body y: rate_sp y = K_p 2 sin(theta/2). With w = 1 the
    yaw is not scaled: rate_sp = K 2 imag(q^-1 q_d) for any error (MC_YAW_P itself)."""
    q = _q((0.1, 0.2, 0.3))
    qy = np.array([math.cos(0.25), 0.0, math.sin(0.25), 0.0])
    assert _px4_rates(q, _mul(q, qy)) == pytest.approx([0, 0.8 * 2 * math.sin(0.25), 0], abs=1e-12)
    full = Px4InnerGains(att_p=(1.0, 0.8, 0.4), yaw_weight=1.0, rate_max_radps=(100.0,) * 3)
    qd = _q((-0.3, 0.5, 1.5))
    err = _mul(np.array([q[0], -q[1], -q[2], -q[3]]), qd)
    err = err if err[0] >= 0 else -err
    assert _px4_rates(q, qd, full) == pytest.approx(np.array([1.0, 0.8, 0.4]) * 2 * err[1:],
                                                    abs=1e-12)


def test_px4_upside_down_setpoint_is_full_attitude_control():
    """Thrust axes opposite (desired: rolled by pi): no reduced attitude exists, PX4 takes
    the full attitude error, yaw unweighted: q_e = q_x(pi) q_z(psi), rate_sp = (K_r 2
    cos(psi/2), -K_p 2 sin(psi/2), 0)."""
    qd = _mul(_qx(math.pi), _qz(0.6))
    assert _px4_rates(np.array([1.0, 0, 0, 0]), qd) == pytest.approx(
        [2 * math.cos(0.3), -0.8 * 2 * math.sin(0.3), 0.0], abs=1e-9)


def test_px4_rate_setpoint_is_clipped_per_axis_at_mc_ratemax():
    """MC_ROLLRATE_MAX / MC_PITCHRATE_MAX / MC_YAWRATE_MAX clip each axis on its own."""
    g = Px4InnerGains(att_p=(6.5, 6.5, 2.8), yaw_weight=1.0, rate_max_radps=(1.0, 0.5, 0.25))
    q = np.array([1.0, 0, 0, 0])
    qd = _q((1.0, 0.9, 0.0))
    assert _px4_rates(q, qd, g)[:2] == pytest.approx([1.0, 0.5])
    assert _px4_rates(q, _q((-1.0, -0.9, -0.8)), g) == pytest.approx([-1.0, -0.5, -0.25])


def test_px4_zero_yaw_weight_ignores_the_heading_error():
    """MC_YAW_WEIGHT = 0: only the thrust axis is controlled; the yaw gain is kept as is
    (no division by the weight) and a pure heading error asks for no rate."""
    g = Px4InnerGains(att_p=(1.0, 0.8, 0.4), yaw_weight=0.0, rate_max_radps=(100.0,) * 3)
    row = il.pack_gains((g,))[0]
    assert row[2] == 0.4 and row[3] == 0.0
    assert _px4_rates(np.array([1.0, 0, 0, 0]), _qz(1.0), g) == pytest.approx([0, 0, 0], abs=1e-15)


def test_pack_gains_rows_are_the_autopilots_parameters():
    """The packed row of each law: PX4 yaw P / MC_YAW_WEIGHT, rate P/I/D x MC_*RATE_K, the
    integrator limits, IMU_DGYRO_CUTOFF; ArduPilot's fields in order; None: a zero row."""
    p = Px4InnerGains(att_p=(6.5, 6.0, 2.8), yaw_weight=0.4, rate_max_radps=(3.0, 2.0, 1.0),
                      rate_p=(0.15, 0.12, 0.2), rate_i=(0.2, 0.3, 0.1), rate_d=(0.003, 0.004, 0.001),
                      rate_k=(1.0, 2.0, 0.5), int_lim=(0.3, 0.25, 0.2), dgyro_cutoff_hz=25.0)
    a = ArduInnerGains()
    rows = il.pack_gains((p, a, None))
    assert rows.shape == (3, il.N_GAINS)
    want = np.zeros(il.N_GAINS)
    want[0:3], want[3], want[4:7] = (6.5, 6.0, 7.0), 0.4, (3.0, 2.0, 1.0)
    want[7:10], want[10:13], want[13:16] = (0.15, 0.24, 0.1), (0.2, 0.6, 0.05), (0.003, 0.008, 0.0005)
    want[16:19], want[23] = (0.3, 0.25, 0.2), 25.0
    assert rows[0] == pytest.approx(want)
    want = np.zeros(il.N_GAINS)
    want[0:3], want[3], want[4:7] = a.ang_p, a.input_tc_s, a.accel_max_radps2
    want[7:10], want[10:13], want[13:16], want[16:19] = a.rate_p, a.rate_i, a.rate_d, a.imax
    want[19:22], want[22:25], want[25:28], want[28:31] = (a.filt_t_hz, a.filt_e_hz, a.filt_d_hz,
                                                          a.rate_max_radps)
    assert rows[1] == pytest.approx(want)
    assert not rows[2].any()


RATE_GAINS = Px4InnerGains(rate_p=(0.15, 0.12, 0.2), rate_i=(0.2, 0.3, 0.1),
                           rate_d=(0.003, 0.004, 0.001), rate_k=(1.0, 2.0, 0.5),
                           int_lim=(0.3, 0.25, 0.2), dgyro_cutoff_hz=25.0)
TQ = np.array([0.5, 0.6, 0.2])
Q_ON = _q((0.2, -0.1, 1.0))          # the vehicle on its setpoint: rate_sp = 0, e = -omega
W1, W2 = np.array([0.4, -0.3, 0.2]), np.array([0.1, 0.2, -0.3])


def _px4_step(g_row, s, w, tau=0.0, q=Q_ON, qd=Q_ON, dt=0.002):
    return np.array(il.px4_torque_one(*q, *w, *qd, g_row, s, TQ, tau, dt))


def test_px4_rate_loop_p_i_d_of_two_steps():
    """PX4 RateControl::update on the attitude setpoint (rate_sp = 0, e = -omega), P, I, D
    already x MC_*RATE_K: the first step starts the rate history at the measured rate (no
    D kick): u = P e, I += (1 - (e / 400 deg/s)^2) I e dt; the second: omega_dot = (omega_2
    - omega_1) / dt low-passed at IMU_DGYRO_CUTOFF (weight dt / (dt + 1/(2 pi f))),
    u = P e + I_int - D omega_dot_f; torque = u x torque_max."""
    g = il.pack_gains((RATE_GAINS,))[0]
    p, i, d = np.array([0.15, 0.24, 0.1]), np.array([0.2, 0.6, 0.05]), np.array([0.003, 0.008, 0.0005])
    s, dt = np.zeros(il.N_STATE), 0.002
    e1 = -W1
    assert _px4_step(g, s, W1) == pytest.approx(p * e1 * TQ, abs=1e-12)
    i1 = (1 - (e1 / math.radians(400.0)) ** 2) * i * e1 * dt
    assert s[0:3] == pytest.approx(i1, abs=1e-15)
    alpha = dt / (dt + 1 / (2 * math.pi * 25.0))
    acc = alpha * (W2 - W1) / dt
    e2 = -W2
    assert _px4_step(g, s, W2) == pytest.approx((p * e2 + i1 - d * acc) * TQ, abs=1e-12)
    assert s[6:9] == pytest.approx(acc) and s[3:6] == pytest.approx(W2)
    assert s[0:3] == pytest.approx(i1 + (1 - (e2 / math.radians(400.0)) ** 2) * i * e2 * dt,
                                   abs=1e-15)
    _px4_step(g, s, W1)                   # the low pass keeps its memory: acc_f += a (x - acc_f)
    assert s[6:9] == pytest.approx(acc + alpha * ((W1 - W2) / dt - acc))


def test_px4_rate_loop_saturation_integrator_and_motor_lag():
    """Anti-windup: no integration while the allocator saturates in the error's direction
    (u >= 1, e > 0 or u <= -1, e < 0), the command clipped to +-1; the integral clipped at
    MC_*R_INT_LIM and at 400 deg/s of error not grown at all (factor 1 - 1 = 0), at 200
    deg/s by 0.75; with SIH's rotor lag the torque is (1 - exp(-dt/tau)) of the command."""
    big = il.pack_gains((Px4InnerGains(rate_p=(5.0, 5.0, 0.01), rate_i=(1.0, 1.0, 1.0),
                                       rate_d=(0.0, 0.0, 0.0)),))[0]
    s = np.zeros(il.N_STATE)
    e = np.array([0.5, -0.5, math.radians(200.0)])
    assert _px4_step(big, s, -e) == pytest.approx([TQ[0], -TQ[1], 0.01 * e[2] * TQ[2]], abs=1e-12)
    assert s[0] == 0.0 and s[1] == 0.0
    assert s[2] == pytest.approx(0.75 * e[2] * 0.002)
    s = np.zeros(il.N_STATE)
    _px4_step(big, s, [0.0, 0.0, -math.radians(400.0)])
    assert s[2] == 0.0
    # saturated, but the error unwinds it: the integral moves (and is clipped at 0.3)
    s = np.zeros(il.N_STATE)
    s[0], s[28] = 1.5, 1.0
    _px4_step(big, s, [0.01, 0.0, 0.0])
    assert s[0] == pytest.approx(0.3)
    s = np.zeros(il.N_STATE)
    strong_i = il.pack_gains((Px4InnerGains(rate_p=(0.0, 0.0, 0.0), rate_i=(1e4, 1e4, 1e4),
                                            int_lim=(0.3, 0.2, 0.1)),))[0]
    _px4_step(strong_i, s, [-0.1, 0.1, -0.1])
    assert s[0:3] == pytest.approx([0.3, -0.2, 0.1])
    g = il.pack_gains((RATE_GAINS,))[0]
    s = np.zeros(il.N_STATE)
    got = _px4_step(g, s, W1, tau=0.02)
    assert got == pytest.approx((1 - math.exp(-0.1)) * np.array([0.15, 0.24, 0.1]) * -W1 * TQ)


def test_sqrt_controller_is_ap_maths():
    """AP_Math sqrt_controller: P e within a^2/p... of zero (linear_dist = a / p^2),
    sqrt(2 a (|e| - linear_dist / 2)) beyond, signed; no limit: P e; the rate never
    overshoots the error in one step (|e| / dt), dt = 0: no such cap."""
    assert il.sqrt_controller(1.0, 2.0, 8.0, 0.0) == pytest.approx(2.0)
    assert il.sqrt_controller(4.0, 2.0, 8.0, 0.0) == pytest.approx(math.sqrt(48.0))
    assert il.sqrt_controller(-4.0, 2.0, 8.0, 0.0) == pytest.approx(-math.sqrt(48.0))
    assert il.sqrt_controller(4.0, 2.0, 0.0, 0.0) == pytest.approx(8.0)
    assert il.sqrt_controller(0.001, 1000.0, 0.0, 0.002) == pytest.approx(0.5)
    assert il.sqrt_controller(-0.001, 1000.0, 0.0, 0.002) == pytest.approx(-0.5)
    assert il.sqrt_controller(0.001, 1000.0, 0.0, 0.0) == pytest.approx(1.0)
    # a small acceleration limit is a limit too: linear_dist = 0.5 / 4
    assert il.sqrt_controller(1.0, 2.0, 0.5, 0.0) == pytest.approx(math.sqrt(0.9375))


def test_input_shaping_angle_rate_and_acceleration_limits():
    """AC_AttitudeControl::input_shaping_angle: desired rate sqrt_controller(e, 1 / INPUT_TC,
    ACCEL_MAX) (INPUT_TC at least 0.01 s), clipped at RATE_MAX when set, then moved from the
    target's rate by at most ACCEL_MAX dt."""
    assert il.input_shaping_angle(0.1, 0.2, 0.0, 0.0, 0.0, 0.0) == pytest.approx(0.5)
    assert il.input_shaping_angle(0.01, 0.001, 0.0, 0.0, 0.0, 0.0) == pytest.approx(1.0)
    assert il.input_shaping_angle(0.1, 0.2, 0.0, 0.0, 0.3, 0.0) == pytest.approx(0.3)
    assert il.input_shaping_angle(-0.1, 0.2, 0.0, 0.0, 0.3, 0.0) == pytest.approx(-0.3)
    assert il.input_shaping_angle(0.5, 0.2, 10.0, 0.2, 0.0, 0.01) == pytest.approx(0.3)
    assert il.input_shaping_angle(-0.5, 0.2, 10.0, 0.2, 0.0, 0.01) == pytest.approx(0.1)
    assert il.input_shaping_angle(0.0, 0.2, 10.0, 0.0, 0.0, 0.01) == 0.0
    assert il.input_shaping_angle(0.5, 0.2, 0.5, 0.2, 0.0, 0.01) == pytest.approx(0.205)
    assert il.input_shaping_angle(0.1, 0.2, 0.0, 0.0, 0.5, 0.0) == pytest.approx(0.5)


ARDU = ArduInnerGains(input_tc_s=0.15, accel_max_radps2=(19.0, 17.0, 4.7), ang_p=(4.5, 4.0, 3.5),
                      rate_p=(0.135, 0.12, 0.18), rate_i=(0.135, 0.1, 0.018),
                      rate_d=(0.0036, 0.003, 0.001), imax=(0.5, 0.4, 0.3),
                      filt_t_hz=(20.0, 15.0, 10.0), filt_e_hz=(5.0, 4.0, 2.5),
                      filt_d_hz=(20.0, 10.0, 8.0))


def _lp(f, dt=0.002):
    return dt / (dt + 1 / (2 * math.pi * np.asarray(f)))


def _ardu_step(g_row, s, w, q=Q_ON, qd=Q_ON, tau=0.0, dt=0.002):
    return np.array(il.ardupilot_torque_one(*q, *w, *qd, g_row, s, TQ, tau, dt))


def test_ardupilot_rate_pid_of_two_steps():
    """On its attitude target (rate target 0), AC_PID update_all per axis: target low-passed
    at FLTT from the measured rate (relax: the filters start at the vehicle's rate), error
    at FLTE (the first sample taken as is), D = d(error)/dt low-passed at FLTD, I += I e dt
    clipped at IMAX; u = P e + I + D D_f, torque = u x torque_max."""
    g = il.pack_gains((ARDU,))[0]
    p, i, d = np.array(ARDU.rate_p), np.array(ARDU.rate_i), np.array(ARDU.rate_d)
    at, ae, ad = _lp(ARDU.filt_t_hz), _lp(ARDU.filt_e_hz), _lp(ARDU.filt_d_hz)
    s, dt = np.zeros(il.N_STATE), 0.002
    tgt1 = W1 * (1 - at)
    e1 = tgt1 - W1
    i1 = i * e1 * dt
    assert _ardu_step(g, s, W1) == pytest.approx((p * e1 + i1) * TQ, abs=1e-12)
    assert s[12:16] == pytest.approx(Q_ON) and s[28] == 2.0
    tgt2 = tgt1 * (1 - at)
    e2 = e1 + ae * (tgt2 - W2 - e1)
    d2 = ad * (e2 - e1) / dt
    i2 = i1 + i * e2 * dt
    assert _ardu_step(g, s, W2) == pytest.approx((p * e2 + i2 + d * d2) * TQ, abs=1e-12)
    assert s[19:22] == pytest.approx(tgt2) and s[22:25] == pytest.approx(e2)
    assert s[6:9] == pytest.approx(d2) and s[0:3] == pytest.approx(i2)
    tgt3 = tgt2 * (1 - at)
    e3 = e2 + ae * (tgt3 - W1 - e2)
    _ardu_step(g, s, W1)
    assert s[6:9] == pytest.approx(d2 + ad * ((e3 - e2) / dt - d2))


def test_ardupilot_integrator_and_output_limits():
    """ATC_RAT_*_IMAX clips the integral per axis, the output is the mixer's +-1."""
    g = il.pack_gains((ArduInnerGains(rate_p=(50.0, 50.0, 50.0), rate_i=(1e5, 1e5, 1e5),
                                      imax=(0.01, 0.02, 0.03)),))[0]
    s = np.zeros(il.N_STATE)
    got = _ardu_step(g, s, np.array([0.4, -0.3, 0.2]))
    assert s[0:3] == pytest.approx([-0.01, 0.02, -0.03])
    assert got == pytest.approx([-TQ[0], TQ[1], -TQ[2]])


def _rotvec(v):
    v = np.asarray(v, float)
    a = float(np.linalg.norm(v))
    return np.concatenate([[math.cos(a / 2)], math.sin(a / 2) / a * v])


def test_ardupilot_target_shaping_ramps_at_accel_max_and_turns_in_the_body_frame():
    """input_quaternion from rest (the target starts at the vehicle's attitude): per axis
    of the rotation vector to the desired attitude, the target's rate ramps by at most
    ATC_ACCEL_*_MAX dt (ATC_RATE_Y_MAX caps yaw first), and the target turns by that rate
    x dt in its own frame: t' = t x exp(omega_t dt)."""
    gains = ArduInnerGains(accel_max_radps2=(19.0, 17.0, 4.7), rate_max_radps=(0.0, 0.0, 0.005))
    g = il.pack_gains((gains,))[0]
    q = _q((0.1, 0.05, 0.3))
    qd = _mul(q, _rotvec([0.5, -0.4, 0.3]))
    s = np.zeros(il.N_STATE)
    _ardu_step(g, s, np.zeros(3), q=q, qd=qd)
    rate = np.array([19.0 * 0.002, -17.0 * 0.002, 0.005])
    assert s[16:19] == pytest.approx(rate, abs=1e-12)
    assert s[12:16] == pytest.approx(_mul(q, _rotvec(rate * 0.002)), abs=1e-12)


@pytest.mark.parametrize("accel, ang_p, rate_max, lim", [
    ((4.0, 2.0, 2.0), (4.5, 4.0, 3.5), (0.0, 0.0, 0.8), (2.0, 1.0, 1.0)),
    ((0.0, 300.0, 0.1), (4.5, 10.0, 3.5), (0.0, 0.0, 0.0),
     (math.radians(40.0), math.radians(720.0), math.radians(10.0)))])
def test_ardupilot_angle_controller_sqrt_p_with_its_acceleration_bounds(accel, ang_p, rate_max, lim):
    """attitude_controller_run_quat: rate target = sqrt_controller(angle error, ATC_ANG_*_P,
    ACCEL_MAX / 2 bounded to [40, 720] deg/s^2 (roll, pitch) and [10, 120] deg/s^2 (yaw)),
    clipped at ATC_RATE_*_MAX when set. Target held (no rate, desired = target), FLTT off;
    every error here is in the sqrt part."""
    gains = ArduInnerGains(accel_max_radps2=accel, ang_p=ang_p, filt_t_hz=(0.0, 0.0, 0.0),
                           rate_max_radps=rate_max)
    g = il.pack_gains((gains,))[0]
    q = _q((0.1, 0.05, 0.3))
    err = np.array([0.8, -0.6, 0.9])
    t = _mul(q, _rotvec(err))
    s = np.zeros(il.N_STATE)
    s[12:16], s[28] = t, 2.0
    _ardu_step(g, s, np.zeros(3), q=q, qd=t)
    want = []
    for k in range(3):
        assert abs(err[k]) > lim[k] / ang_p[k] ** 2
        w = il.sqrt_controller(err[k], ang_p[k], lim[k], 0.002)
        want.append(min(max(w, -rate_max[k]), rate_max[k]) if rate_max[k] > 0 else w)
    assert s[19:22] == pytest.approx(want, abs=1e-9)
    if rate_max[2]:
        assert want[2] == rate_max[2]
    assert s[12:16] == pytest.approx(t, abs=1e-12)


def test_ardupilot_target_rate_is_fed_forward_in_the_body_frame():
    """The target's rate is fed forward rotated into the body frame: with the target yawed
    0.5 rad from the body, omega_t becomes R_z(0.5) omega_t in the body's axes, on top of
    the angle P; ACCEL_MAX slows the held target rate by ACCEL dt first (desired =
    target: no rate wanted)."""
    gains = ArduInnerGains(accel_max_radps2=(19.0, 17.0, 4.7), ang_p=(4.5, 4.0, 3.5),
                           filt_t_hz=(0.0, 0.0, 0.0))
    g = il.pack_gains((gains,))[0]
    q = _q((0.1, 0.05, 0.3))
    t = _mul(q, _qz(0.5))
    s = np.zeros(il.N_STATE)
    s[12:16], s[16:19], s[28] = t, (0.3, -0.2, 0.1), 2.0
    _ardu_step(g, s, np.zeros(3), q=q, qd=t)
    w = np.array([0.3 - 19.0 * 0.002, -0.2 + 17.0 * 0.002, 0.1 - 4.7 * 0.002])
    assert s[16:19] == pytest.approx(w, abs=1e-12)
    b = _mul(_qz(0.5), _rotvec(w * 0.002))
    a = il._axis_angle(*b)
    lim = (9.5, 8.5, math.radians(120.0))      # 4.7 / 2 above the 120 deg/s^2 bound
    c, sn = math.cos(0.5), math.sin(0.5)
    ff = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1.0]]) @ w     # exp(w dt) leaves w as it is
    want = [il.sqrt_controller(a[k], gains.ang_p[k], lim[k], 0.002) + ff[k] for k in range(3)]
    assert s[19:22] == pytest.approx(want, abs=1e-9)


def test_ardupilot_torque_goes_through_the_rotor_lag():
    """The same first-order rotor lag as PX4's: one step of the AC_PID output from rest
    reaches (1 - exp(-dt / tau)) of it."""
    g = il.pack_gains((ARDU,))[0]
    e1 = -W1 * _lp(ARDU.filt_t_hz)
    u = np.array(ARDU.rate_p) * e1 + np.array(ARDU.rate_i) * e1 * 0.002
    got = _ardu_step(g, np.zeros(il.N_STATE), W1, tau=0.02)
    assert got == pytest.approx((1 - math.exp(-0.1)) * u * TQ, abs=1e-15)


def test_px4_setpoint_is_the_same_for_either_sign_of_the_quaternion():
    """q_d and -q_d are the same attitude (the double cover): the same rate setpoint."""
    q = _q((0.2, -0.1, 1.0))
    qd = _mul(_mul(q, _qx(0.3)), _qz(-2.9))
    assert _px4_rates(q, -qd) == pytest.approx(_px4_rates(q, qd), abs=1e-12)
    assert _px4_rates(-q, qd) == pytest.approx(_px4_rates(q, qd), abs=1e-12)


def test_px4_exactly_inverted_setpoint_rolls_positively():
    """q_d = (0, 1, 0, 0) exactly (rolled by pi): the error quaternion has w = 0, which
    PX4's canonical() keeps as it is (only w < 0 is flipped): a positive roll rate, at
    MC_ROLLRATE_MAX."""
    g = Px4InnerGains(att_p=(6.5, 6.5, 2.8), yaw_weight=0.4, rate_max_radps=(3.0, 3.0, 3.0))
    assert _px4_rates(np.array([1.0, 0, 0, 0]), np.array([0.0, 1.0, 0, 0]), g) == pytest.approx(
        [3.0, 0, 0])


@pytest.mark.parametrize("euler", [(-1.2, -0.46, -2.83), (2.61, 1.9, -2.98)])
def test_px4_heading_error_of_exactly_pi_gives_a_finite_yaw_rate(euler):
    """Desired = the attitude yawed by pi about body z: the yaw mix's sin(psi/2) rounds to
    1 + 2e-16 for these attitudes, which PX4 clips to [-1, 1] before asin: the rate
    setpoint is (0, 0, +-(K_y / w) 2 sin(w pi / 2)) (either way round), not NaN."""
    q = _q(euler)
    qd = _mul(q, np.array([0.0, 0.0, 0.0, 1.0]))
    got = _px4_rates(q, qd)
    assert np.isfinite(got).all()
    assert abs(got[2]) == pytest.approx(2 * math.sin(PX4.yaw_weight * math.pi / 2))
    assert got[:2] == pytest.approx([0, 0], abs=1e-12)


def test_px4_anti_windup_at_the_edges_of_saturation():
    """PX4 stops the integral exactly while u >= 1 with e > 0 (or u <= -1 with e < 0): at
    u = +-1 exactly and at u = +-1.5 it is held; with e = 0 or e of the other sign it still
    moves (here: pulled back to MC_*R_INT_LIM from a value preset beyond it)."""
    q = np.array([1.0, 0.0, 0.0, 0.0])            # rate_sp exactly 0: e = -omega exactly

    def step(p_gain, s0, w):
        g = il.pack_gains((Px4InnerGains(rate_p=(p_gain,) * 3, rate_i=(1.0,) * 3,
                                         rate_d=(0.0,) * 3, int_lim=(0.3,) * 3),))[0]
        s = np.zeros(il.N_STATE)
        s[0:3], s[28] = s0, 1.0
        s[3:6] = w
        _px4_step(g, s, np.array(w), q=q, qd=q)
        return s[0:3]
    assert step(2.0, (0.0, 0.0, 0.0), (-0.5, 0.5, 0.0))[:2].tolist() == [0.0, 0.0]   # u = +-1
    assert step(3.0, (0.0, 0.0, 0.0), (-0.5, 0.5, 0.0))[:2].tolist() == [0.0, 0.0]   # u = +-1.5
    # u >= 1 with e = 0, u <= -1 with e = 0: not held, clipped back to +-0.3
    assert step(0.01, (1.2, -1.2, 0.0), (0.0, 0.0, 0.0))[:2] == pytest.approx([0.3, -0.3])
    # u <= -1 with e > 0: not held
    assert step(0.01, (0.0, -1.5, 0.0), (0.0, -0.5, 0.0))[1] == pytest.approx(-0.3)


def test_ardupilot_target_turns_by_its_rate_exactly():
    """Without acceleration limits the shaped target's rate is e / INPUT_TC at once and the
    target turns by that rate x dt as the exponential of the rotation vector (cos |v|/2,
    sin(|v|/2) v / |v|), |v| ~ 7 mrad here."""
    gains = ArduInnerGains(accel_max_radps2=(0.0, 0.0, 0.0))
    g = il.pack_gains((gains,))[0]
    q = _q((0.1, 0.05, 0.3))
    err = np.array([0.5, -0.4, 0.3])
    s = np.zeros(il.N_STATE)
    _ardu_step(g, s, np.zeros(3), q=q, qd=_mul(q, _rotvec(err)))
    rate = err / gains.input_tc_s
    assert s[16:19] == pytest.approx(rate, abs=1e-12)
    assert s[12:16] == pytest.approx(_mul(q, _rotvec(rate * 0.002)), abs=1e-14)
