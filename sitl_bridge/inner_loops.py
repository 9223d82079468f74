"""The autopilots' inner loops as scalar numba kernels: attitude target -> torque (N m).

Pure, no I/O. ``sitl_bridge.dynamics`` calls :func:`px4_torque_one` or
:func:`ardupilot_torque_one` for a vehicle of ``att_law`` px4 / ardupilot once per
physics step (the autopilot's loop rate is the physics rate), with that vehicle's row
of packed gains (:func:`pack_gains`) and its row of controller state, which persists
across calls in ``RigidBodyState.ctrl``. The structures and their sources are in
``swarmctl.control.inner_loop``; all quaternions here are (w, x, y, z), body FLU ->
ENU (both autopilots' maths is covariant: written in NED/FRD, it holds in ENU/FLU).

The normalized torque command u (-1..1 per axis, what PX4's control allocator and
ArduCopter's motor mixer take) becomes torque ``u * torque_max_nm`` (the airframe's
torque at full command), after the motors' first-order lag when the airframe has one
(PX4 SIH: each rotor ``u += dt / SIH_T_TAU (u_sp - u)``, ``Sih::read_motors``).
"""
from __future__ import annotations

import functools
import math

import numba
import numpy as np

from swarmctl.control.inner_loop import ArduInnerGains, Px4InnerGains

N_GAINS = 32
N_STATE = 32
# state row: integrator 0-2, previous rate 3-5, filtered omega_dot / D term 6-8, lagged
# torque 9-11, shaped attitude target 12-15 (ArduPilot), its rate 16-18, filtered rate
# target 19-21, filtered rate error 22-24, previous error 25-27, initialised 28


def pack_gains(gains: tuple) -> np.ndarray:
    """(N, N_GAINS) rows of per-vehicle gains (None: a paper law; a zero row)."""
    return _pack(tuple(gains)).copy()


@functools.lru_cache(maxsize=64)
def _pack(gains: tuple) -> np.ndarray:
    out = np.zeros((len(gains), N_GAINS))
    for i, g in enumerate(gains):
        r = out[i]
        if isinstance(g, Px4InnerGains):
            w = min(max(g.yaw_weight, 0.0), 1.0)
            r[0:3] = g.att_p
            if w > 1e-4:          # AttitudeControl::setProportionalGain: yaw gain / yaw weight
                r[2] = g.att_p[2] / w
            r[3] = w
            r[4:7] = g.rate_max_radps
            k = np.asarray(g.rate_k)
            r[7:10] = k * g.rate_p
            r[10:13] = k * g.rate_i
            r[13:16] = k * g.rate_d
            r[16:19] = g.int_lim
            r[23] = g.dgyro_cutoff_hz
        elif isinstance(g, ArduInnerGains):
            r[0:3] = g.ang_p
            r[3] = g.input_tc_s
            r[4:7] = g.accel_max_radps2
            r[7:10] = g.rate_p
            r[10:13] = g.rate_i
            r[13:16] = g.rate_d
            r[16:19] = g.imax
            r[19:22] = g.filt_t_hz
            r[22:25] = g.filt_e_hz
            r[25:28] = g.filt_d_hz
            r[28:31] = g.rate_max_radps
    return out


# --- quaternion helpers (scalar) ------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@numba.njit(cache=True, inline="always")
def _rotate(q0, q1, q2, q3, v0, v1, v2):
    """q v q^-1 for a unit q."""
    a0, a1, a2, a3 = _qmul(q0, q1, q2, q3, 0.0, v0, v1, v2)
    _, x, y, z = _qmul(a0, a1, a2, a3, q0, -q1, -q2, -q3)
    return x, y, z


@numba.njit(cache=True, inline="always")
def _zaxis(q0, q1, q2, q3):
    return 2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)


@numba.njit(cache=True, inline="always")
def _canonical(q0, q1, q2, q3):
    if q0 < 0:
        return -q0, -q1, -q2, -q3
    return q0, q1, q2, q3


@numba.njit(cache=True, inline="always")
def _normalize(q0, q1, q2, q3):
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return q0 / n, q1 / n, q2 / n, q3 / n


@numba.njit(cache=True, inline="always")
def _axis_angle(q0, q1, q2, q3):
    """Rotation vector (rad) of a unit quaternion, the shorter way round."""
    q0, q1, q2, q3 = _canonical(q0, q1, q2, q3)
    s = math.sqrt(q1 * q1 + q2 * q2 + q3 * q3)
    if s < 1e-12:
        return 2 * q1, 2 * q2, 2 * q3
    k = 2 * math.atan2(s, q0) / s
    return k * q1, k * q2, k * q3


@numba.njit(cache=True, inline="always")
def euler_to_quat(roll, pitch, yaw):
    """ZYX Euler angles -> (w, x, y, z): q = q_z(yaw) q_y(pitch) q_x(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr)


@numba.njit(cache=True, inline="always")
def _clip(x, lim):
    return min(max(x, -lim), lim)


@numba.njit(cache=True, inline="always")
def _lpf_alpha(cutoff_hz, dt):
    """First-order low-pass weight of one sample (0 cutoff: no filter, weight 1)."""
    if cutoff_hz <= 0:
        return 1.0
    rc = 1.0 / (2 * math.pi * cutoff_hz)
    return dt / (dt + rc)


@numba.njit(cache=True, inline="always")
def _motor_lag(s, u0, u1, u2, tq_max, tau_s, dt):
    """Torque after the rotors' first-order lag: state s[9:12] (N m)."""
    t0, t1, t2 = u0 * tq_max[0], u1 * tq_max[1], u2 * tq_max[2]
    if tau_s > 0:
        a = 1.0 - math.exp(-dt / tau_s)
        s[9] += a * (t0 - s[9])
        s[10] += a * (t1 - s[10])
        s[11] += a * (t2 - s[11])
        return s[9], s[10], s[11]
    s[9], s[10], s[11] = t0, t1, t2
    return t0, t1, t2


# --- PX4 ---------------------------------------------------------------------------------
@numba.njit(cache=True)
def px4_rate_setpoint(q0, q1, q2, q3, d0, d1, d2, d3, g):
    """``AttitudeControl::update`` (PX4 mc_att_control): body rate setpoint (rad/s).

    Reduced attitude qd_red turns the body z axis onto the desired one, the remaining
    yaw rotation is scaled by the yaw weight w, e = 2 imag(canonical(q^-1 qd)), and
    rate_sp = K e per axis (K_yaw already divided by w), clipped at MC_*RATE_MAX.
    """
    ez0, ez1, ez2 = _zaxis(q0, q1, q2, q3)
    fz0, fz1, fz2 = _zaxis(d0, d1, d2, d3)
    # quaternion from e_z to e_z_d (matrix::Quaternion(src, dst))
    c0, c1, c2 = ez1 * fz2 - ez2 * fz1, ez2 * fz0 - ez0 * fz2, ez0 * fz1 - ez1 * fz0
    dot = ez0 * fz0 + ez1 * fz1 + ez2 * fz2
    r0, r1, r2, r3 = dot, c0, c1, c2
    r0 += math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    if r0 < 1e-9:       # opposite thrust axes: full attitude control
        r0, r1, r2, r3 = d0, d1, d2, d3
    else:
        r0, r1, r2, r3 = _normalize(r0, r1, r2, r3)
        r0, r1, r2, r3 = _qmul(r0, r1, r2, r3, q0, q1, q2, q3)
    y0, y1, y2, y3 = _qmul(r0, -r1, -r2, -r3, d0, d1, d2, d3)
    y0, y1, y2, y3 = _canonical(y0, y1, y2, y3)
    y0, y3 = min(max(y0, -1.0), 1.0), min(max(y3, -1.0), 1.0)
    w = g[3]
    e0, e1, e2, e3 = _qmul(r0, r1, r2, r3, math.cos(w * math.acos(y0)), 0.0, 0.0,
                           math.sin(w * math.asin(y3)))
    e0, e1, e2, e3 = _qmul(q0, -q1, -q2, -q3, e0, e1, e2, e3)
    e0, e1, e2, e3 = _canonical(e0, e1, e2, e3)
    return (_clip(2 * e1 * g[0], g[4]), _clip(2 * e2 * g[1], g[5]), _clip(2 * e3 * g[2], g[6]))


@numba.njit(cache=True)
def px4_torque_one(q0, q1, q2, q3, w0, w1, w2, d0, d1, d2, d3, g, s, tq_max, motor_tau_s, dt):
    """Torque (N m) of PX4's attitude + rate controllers for one vehicle, one step.

    ``RateControl::update``: u = P e + I_int - D omega_dot (P, I, D already x MC_*RATE_K),
    omega_dot the derivative of the rate low-passed at IMU_DGYRO_CUTOFF; the integral
    grows by (1 - (e / 400 deg/s)^2) I e dt, clipped at MC_*R_INT_LIM, and not while
    the allocator saturates (|u| >= 1). ``s`` is updated in place.
    """
    if s[28] == 0.0:
        s[3], s[4], s[5] = w0, w1, w2
        s[28] = 1.0
    r0, r1, r2 = px4_rate_setpoint(q0, q1, q2, q3, d0, d1, d2, d3, g)
    a = _lpf_alpha(g[23], dt)
    out = np.empty(3)
    rates = (w0, w1, w2)
    sps = (r0, r1, r2)
    for k in range(3):
        acc = (rates[k] - s[3 + k]) / dt
        s[6 + k] += a * (acc - s[6 + k])
        s[3 + k] = rates[k]
        e = sps[k] - rates[k]
        u = g[7 + k] * e + s[k] - g[13 + k] * s[6 + k]
        if not ((u >= 1.0 and e > 0) or (u <= -1.0 and e < 0)):
            f = e / math.radians(400.0)
            f = max(0.0, 1.0 - f * f)
            s[k] = _clip(s[k] + f * g[10 + k] * e * dt, g[16 + k])
        out[k] = _clip(u, 1.0)
    return _motor_lag(s, out[0], out[1], out[2], tq_max, motor_tau_s, dt)


# --- ArduPilot -----------------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def sqrt_controller(error, p, second_ord_lim, dt):
    """AP_Math ``sqrt_controller``: linear P near zero, sqrt(2 a |e|) beyond a^2/p... ."""
    if second_ord_lim <= 0:
        rate = error * p
    else:
        linear_dist = second_ord_lim / (p * p)
        if error > linear_dist:
            rate = math.sqrt(2 * second_ord_lim * (error - linear_dist / 2))
        elif error < -linear_dist:
            rate = -math.sqrt(2 * second_ord_lim * (-error - linear_dist / 2))
        else:
            rate = error * p
    if dt > 0:
        rate = _clip(rate, abs(error) / dt)
    return rate


@numba.njit(cache=True, inline="always")
def input_shaping_angle(error, input_tc, accel_max, target_rate, max_rate, dt):
    """``AC_AttitudeControl::input_shaping_angle``: the target's next angular rate."""
    desired = sqrt_controller(error, 1.0 / max(input_tc, 0.01), accel_max, dt)
    if max_rate > 0:
        desired = _clip(desired, max_rate)
    if accel_max > 0:
        dv = accel_max * dt
        return min(max(desired, target_rate - dv), target_rate + dv)
    return desired


_ACCEL_RP_CONTROLLER_MIN = math.radians(40.0)     # AC_ATTITUDE_ACCEL_RP_CONTROLLER_MIN_RADSS
_ACCEL_RP_CONTROLLER_MAX = math.radians(720.0)
_ACCEL_Y_CONTROLLER_MIN = math.radians(10.0)
_ACCEL_Y_CONTROLLER_MAX = math.radians(120.0)


@numba.njit(cache=True)
def ardupilot_torque_one(q0, q1, q2, q3, w0, w1, w2, d0, d1, d2, d3, g, s, tq_max,
                         motor_tau_s, dt):
    """Torque (N m) of ArduCopter's attitude + rate controllers for one vehicle, one step.

    ``input_quaternion``: per axis of the rotation from the shaped target to the desired
    attitude, the target's rate follows ``input_shaping_angle``; the target turns by it.
    ``attitude_controller_run_quat``: rate = sqrt_controller(error of body to target,
    ATC_ANG_*_P, ATC_ACCEL_*_MAX / 2) + the target's rate in the body frame. The error is
    the full rotation vector (ArduCopter's ``thrust_heading_rotation_angles`` splits tilt
    and heading first: the same for the small heading errors flown here). Rate PID
    (AC_PID ``update_all``): target low-passed at FLTT, error at FLTE, D of the error
    at FLTD, I += I e dt clipped at IMAX; u clipped to +-1 (the mixer's range).
    """
    if s[28] == 0.0:        # the target starts at the vehicle's attitude (relax_attitude_controllers)
        s[12], s[13], s[14], s[15] = q0, q1, q2, q3
        s[16] = s[17] = s[18] = 0.0
        s[19], s[20], s[21] = w0, w1, w2
        s[28] = 1.0
    t0, t1, t2, t3 = s[12], s[13], s[14], s[15]
    # input shaping of the target toward the desired attitude (target frame)
    c0, c1, c2, c3 = _qmul(t0, -t1, -t2, -t3, d0, d1, d2, d3)
    x0, x1, x2 = _axis_angle(c0, c1, c2, c3)
    errs = (x0, x1, x2)
    for k in range(3):
        s[16 + k] = input_shaping_angle(errs[k], g[3], g[4 + k], s[16 + k], g[28 + k], dt)
    v0, v1, v2 = s[16] * dt, s[17] * dt, s[18] * dt
    ang = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if ang > 1e-12:
        h = math.sin(ang / 2) / ang
        t0, t1, t2, t3 = _qmul(t0, t1, t2, t3, math.cos(ang / 2), h * v0, h * v1, h * v2)
        t0, t1, t2, t3 = _normalize(t0, t1, t2, t3)
    s[12], s[13], s[14], s[15] = t0, t1, t2, t3
    # angle controller: body -> target
    b0, b1, b2, b3 = _qmul(q0, -q1, -q2, -q3, t0, t1, t2, t3)
    a0, a1, a2 = _axis_angle(b0, b1, b2, b3)
    f0, f1, f2 = _rotate(b0, b1, b2, b3, s[16], s[17], s[18])      # feedforward, body frame
    lim_rp = min(max(g[4] / 2, _ACCEL_RP_CONTROLLER_MIN), _ACCEL_RP_CONTROLLER_MAX)
    lim_p = min(max(g[5] / 2, _ACCEL_RP_CONTROLLER_MIN), _ACCEL_RP_CONTROLLER_MAX)
    lim_y = min(max(g[6] / 2, _ACCEL_Y_CONTROLLER_MIN), _ACCEL_Y_CONTROLLER_MAX)
    sp = (sqrt_controller(a0, g[0], lim_rp, dt) + f0, sqrt_controller(a1, g[1], lim_p, dt) + f1,
          sqrt_controller(a2, g[2], lim_y, dt) + f2)
    rates = (w0, w1, w2)
    out = np.empty(3)
    for k in range(3):
        tgt = sp[k]
        if g[28 + k] > 0:
            tgt = _clip(tgt, g[28 + k])
        s[19 + k] += _lpf_alpha(g[19 + k], dt) * (tgt - s[19 + k])
        e_raw = s[19 + k] - rates[k]
        e_prev = s[22 + k]
        if s[28] == 1.0:
            e_prev = e_raw
        e = e_prev + _lpf_alpha(g[22 + k], dt) * (e_raw - e_prev)
        s[22 + k] = e
        d_raw = (e - e_prev) / dt
        s[6 + k] += _lpf_alpha(g[25 + k], dt) * (d_raw - s[6 + k])
        s[k] = _clip(s[k] + g[10 + k] * e * dt, g[16 + k])
        out[k] = _clip(g[7 + k] * e + s[k] + g[13 + k] * s[6 + k], 1.0)
    s[28] = 2.0
    return _motor_lag(s, out[0], out[1], out[2], tq_max, motor_tau_s, dt)


__all__ = ["N_GAINS", "N_STATE", "ardupilot_torque_one", "euler_to_quat", "input_shaping_angle",
           "pack_gains", "px4_rate_setpoint", "px4_torque_one", "sqrt_controller"]
