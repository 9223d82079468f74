"""Vehicle dynamics: the point-mass model (3) and the full model (1)+(4)-(5).

Pure and vectorised over N vehicles. The full model integrates the rigid
body in quaternion form (J omega_dot + omega x J omega = tau, the same
physics as the Euler-angle form (4)-(5) without its pitch singularity) with
RK4, and runs the attitude tracking controller (30)/(35) as the inner loop on
every step: step it at >= 500 Hz.

The point-mass model is the scalar kernel ``swarmctl.domain.airframe.point_mass_rk4_1``
(one RK4 step of one axis), which ``step_point_mass`` and the fused loop of
``swarmctl.sim`` call; ``AirframeParams`` lives there too (re-exported here). The full model is one numba kernel (``_step_kernel``: explicit loops over
vehicles and steps, scalar state in registers) that calls the scalar torque
kernel of ``swarmctl.control.attitude``; ``step_rigid_body`` and
``step_rigid_body_n`` are thin wrappers. Optional parameters (None) reach the
kernel as flags with placeholder arrays, so it has a single signature.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numba
import numpy as np

from sitl_bridge import inner_loops
from sitl_bridge.inner_loops import ardupilot_torque_one, euler_to_quat, px4_torque_one
from swarmctl.control.attitude import as_kernel_array as _f64
from swarmctl.control.attitude import attitude_torque_one
from swarmctl.domain.airframe import AirframeParams, point_mass_rk4_1
from swarmctl.frames import quat_to_rot, rot_to_euler_zyx, rot_to_quat

G_MPS2 = 9.81
#: ``AirframeParams.att_law`` -> the kernel's per-vehicle law code
LAW_CODES = {"pd": 0, "finite_time": 1, "px4": 2, "ardupilot": 3}


@dataclass(frozen=True)
class RigidBodyState:
    p_enu_m: np.ndarray       # (N,3)
    v_enu_mps: np.ndarray     # (N,3)
    q_enu_flu: np.ndarray     # (N,4) wxyz, body FLU -> ENU
    omega_flu_rps: np.ndarray  # (N,3)
    thrust_n: np.ndarray      # (N,) produced thrust (after motor lag)
    on_ground: np.ndarray     # (N,) bool
    # (N, inner_loops.N_STATE) the px4 / ardupilot inner loops' state (integrators, shaped
    # target, lagged torque); None: fresh (zeros)
    ctrl: np.ndarray | None = None

    @property
    def r_enu_flu(self) -> np.ndarray:
        """(N,3,3) FLU -> ENU: ``frames.quat_to_rot`` of ``q_enu_flu``, in one kernel call."""
        return quat_to_rot(self.q_enu_flu)

    @property
    def euler_rad(self) -> np.ndarray:
        return rot_to_euler_zyx(self.r_enu_flu)


def initial_state(p_enu_m, v_enu_mps=None, yaw_rad=None, hover_thrust_n=None) -> RigidBodyState:
    """Level vehicles at ``p`` with velocity ``v`` (default at rest)."""
    p = np.array(p_enu_m, dtype=float).reshape(-1, 3)
    n = p.shape[0]
    v = np.zeros((n, 3)) if v_enu_mps is None else np.array(v_enu_mps, float).reshape(n, 3)
    yaw = np.zeros(n) if yaw_rad is None else np.broadcast_to(np.asarray(yaw_rad, float), (n,))
    q = np.zeros((n, 4))
    q[:, 0] = np.cos(yaw / 2)
    q[:, 3] = np.sin(yaw / 2)
    t = np.zeros(n) if hover_thrust_n is None else np.broadcast_to(
        np.asarray(hover_thrust_n, float), (n,)).copy()
    return RigidBodyState(p, v, q, np.zeros((n, 3)), t, np.zeros(n, bool))


# --- the point-mass model (3): the kernel of swarmctl.domain.airframe over N vehicles ------
@numba.njit(cache=True)
def _point_mass_kernel(p, v, u, mass, drag, dt, n_steps):
    """``n_steps`` RK4 steps of (3) for every vehicle with u held, in place."""
    for i in range(p.shape[0]):
        for c in range(3):
            pc, vc = p[i, c], v[i, c]
            for _ in range(n_steps):
                pc, vc = point_mass_rk4_1(pc, vc, u[i, c], mass[i], drag[i, c], dt)
            p[i, c], v[i, c] = pc, vc


def step_point_mass(p, v, u_n, params: AirframeParams, dt_s: float):
    """One RK4 step of (3) with u held constant over the step."""
    p_next = np.array(p, dtype=np.float64, order="C")
    v_next = np.array(v, dtype=np.float64, order="C")
    n = p_next.shape[0]
    _point_mass_kernel(p_next, v_next, _f64(u_n, (n, 3)), _f64(params.mass_kg, (n,)),
                       _f64(params.drag_nspm, (n, 3)), float(dt_s), 1)
    return p_next, v_next


# --- the kernel: one implementation of (1), the rigid body, motor lag and ground contact ---
@numba.njit(cache=True, inline="always")
def _quat_to_euler(qw, qx, qy, qz):
    """ZYX Euler angles of a (not necessarily unit) quaternion.

    Scalar form of ``rot_to_euler_zyx(quat_to_rot(q))`` of swarmctl.frames
    (checked against it in tests/sitl_bridge/test_dynamics.py).
    """
    s = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    r21 = 2 * (qy * qz + qw * qx) * s
    r22 = 1 - 2 * (qx * qx + qy * qy) * s
    r20 = 2 * (qx * qz - qw * qy) * s
    r10 = 2 * (qx * qy + qw * qz) * s
    r00 = 1 - 2 * (qy * qy + qz * qz) * s
    return np.arctan2(r21, r22), -np.arcsin(min(max(r20, -1.0), 1.0)), np.arctan2(r10, r00)


@numba.njit(cache=True, inline="always")
def _derivative(vx, vy, vz, qw, qx, qy, qz, w0, w1, w2, th, t0, t1, t2, t_cmd,
                m, j0, j1, j2, d0, d1, d2, lag, tau_s):
    """(1) and the rigid-body form of (4)-(5) for one vehicle.

    Returns (v_dot[3], q_dot[4], omega_dot[3], thrust_dot).
    """
    # body z axis (thrust direction) in ENU from the quaternion
    b0 = 2 * (qx * qz + qw * qy)
    b1 = 2 * (qy * qz - qw * qx)
    b2 = 1 - 2 * (qx * qx + qy * qy)
    ax = (th * b0 - d0 * vx) / m
    ay = (th * b1 - d1 * vy) / m
    az = (th * b2 - d2 * vz) / m - G_MPS2
    # q_dot = 0.5 q (x) (0, omega)
    qdw = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    qdx = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    qdy = 0.5 * (qw * w1 - qx * w2 + qz * w0)
    qdz = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    # J omega_dot = tau - omega x J omega
    h0, h1, h2 = j0 * w0, j1 * w1, j2 * w2
    wd0 = (t0 - (w1 * h2 - w2 * h1)) / j0
    wd1 = (t1 - (w2 * h0 - w0 * h2)) / j1
    wd2 = (t2 - (w0 * h1 - w1 * h0)) / j2
    td = (t_cmd - th) / tau_s if lag else 0.0
    return ax, ay, az, qdw, qdx, qdy, qdz, wd0, wd1, wd2, td


@numba.njit(cache=True)
def _step_kernel(p, v, q, w, th, t_cmd_in, euler_des, mass, inertia, drag, kp, kd,
                 law, zeta1, has_tmax, tmax, lag, tau_s, has_tqmax, tqmax,
                 has_ground, ground_z, dt, n_steps, torque_out, on_ground_out, gains, ctrl,
                 has_ext, a_ext):
    """``n_steps`` RK4 steps of every vehicle with the setpoint held, in place.

    p, v, w, euler_des, inertia, drag, tqmax, torque_out: (N,3); q: (N,4);
    th, t_cmd_in, mass, kp, kd, tmax, tau_s: (N,); on_ground_out: (N,) bool.
    law: (N,) int (``LAW_CODES``); gains, ctrl: (N, 32) the px4 / ardupilot inner loops'
    packed gains and state (updated in place). The torque of (30)/(35), or of the
    autopilot's loops, is computed at the start of each step and held.
    ``a_ext`` (N,3), if ``has_ext``: an external acceleration (wind) held over the call,
    added after each RK4 step (exact for a constant input; the split with the drag term is
    second order in dt).
    """
    h = dt
    for i in range(p.shape[0]):
        m = mass[i]
        j0, j1, j2 = inertia[i, 0], inertia[i, 1], inertia[i, 2]
        d0, d1, d2 = drag[i, 0], drag[i, 1], drag[i, 2]
        ts = tau_s[i]
        tc = t_cmd_in[i]
        if has_tmax:
            tc = min(max(tc, 0.0), tmax[i])
        px, py, pz = p[i, 0], p[i, 1], p[i, 2]
        vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
        qw, qx, qy, qz = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
        t = th[i] if lag else tc
        t0 = t1 = t2 = 0.0
        resting = False
        code = law[i]
        dq0, dq1, dq2, dq3 = euler_to_quat(euler_des[i, 0], euler_des[i, 1], euler_des[i, 2])
        motor_tau = ts if lag else 0.0
        for _ in range(n_steps):
            if code == 2:
                t0, t1, t2 = px4_torque_one(qw, qx, qy, qz, w0, w1, w2, dq0, dq1, dq2, dq3,
                                            gains[i], ctrl[i], tqmax[i], motor_tau, h)
            elif code == 3:
                t0, t1, t2 = ardupilot_torque_one(qw, qx, qy, qz, w0, w1, w2, dq0, dq1, dq2, dq3,
                                                  gains[i], ctrl[i], tqmax[i], motor_tau, h)
            else:
                e0, e1, e2 = _quat_to_euler(qw, qx, qy, qz)
                t0, t1, t2 = attitude_torque_one(
                    e0, e1, e2, w0, w1, w2, euler_des[i, 0], euler_des[i, 1], euler_des[i, 2],
                    j0, j1, j2, kp[i], kd[i], code == 1, zeta1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            if has_tqmax:
                t0 = min(max(t0, -tqmax[i, 0]), tqmax[i, 0])
                t1 = min(max(t1, -tqmax[i, 1]), tqmax[i, 1])
                t2 = min(max(t2, -tqmax[i, 2]), tqmax[i, 2])
            # RK4; stage k evaluated at x + c_k h k_{k-1}
            a1x, a1y, a1z, q1w, q1x, q1y, q1z, u10, u11, u12, s1 = _derivative(
                vx, vy, vz, qw, qx, qy, qz, w0, w1, w2, t, t0, t1, t2, tc,
                m, j0, j1, j2, d0, d1, d2, lag, ts)
            c = 0.5 * h
            v2x, v2y, v2z = vx + c * a1x, vy + c * a1y, vz + c * a1z
            a2x, a2y, a2z, q2w, q2x, q2y, q2z, u20, u21, u22, s2 = _derivative(
                v2x, v2y, v2z, qw + c * q1w, qx + c * q1x, qy + c * q1y, qz + c * q1z,
                w0 + c * u10, w1 + c * u11, w2 + c * u12, t + c * s1, t0, t1, t2, tc,
                m, j0, j1, j2, d0, d1, d2, lag, ts)
            v3x, v3y, v3z = vx + c * a2x, vy + c * a2y, vz + c * a2z
            a3x, a3y, a3z, q3w, q3x, q3y, q3z, u30, u31, u32, s3 = _derivative(
                v3x, v3y, v3z, qw + c * q2w, qx + c * q2x, qy + c * q2y, qz + c * q2z,
                w0 + c * u20, w1 + c * u21, w2 + c * u22, t + c * s2, t0, t1, t2, tc,
                m, j0, j1, j2, d0, d1, d2, lag, ts)
            v4x, v4y, v4z = vx + h * a3x, vy + h * a3y, vz + h * a3z
            a4x, a4y, a4z, q4w, q4x, q4y, q4z, u40, u41, u42, s4 = _derivative(
                v4x, v4y, v4z, qw + h * q3w, qx + h * q3x, qy + h * q3y, qz + h * q3z,
                w0 + h * u30, w1 + h * u31, w2 + h * u32, t + h * s3, t0, t1, t2, tc,
                m, j0, j1, j2, d0, d1, d2, lag, ts)
            g = h / 6
            px += g * (vx + 2 * v2x + 2 * v3x + v4x)
            py += g * (vy + 2 * v2y + 2 * v3y + v4y)
            pz += g * (vz + 2 * v2z + 2 * v3z + v4z)
            vx += g * (a1x + 2 * a2x + 2 * a3x + a4x)
            vy += g * (a1y + 2 * a2y + 2 * a3y + a4y)
            vz += g * (a1z + 2 * a2z + 2 * a3z + a4z)
            qw += g * (q1w + 2 * q2w + 2 * q3w + q4w)
            qx += g * (q1x + 2 * q2x + 2 * q3x + q4x)
            qy += g * (q1y + 2 * q2y + 2 * q3y + q4y)
            qz += g * (q1z + 2 * q2z + 2 * q3z + q4z)
            qn = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw / qn, qx / qn, qy / qn, qz / qn
            w0 += g * (u10 + 2 * u20 + 2 * u30 + u40)
            w1 += g * (u11 + 2 * u21 + 2 * u31 + u41)
            w2 += g * (u12 + 2 * u22 + 2 * u32 + u42)
            if lag:
                t += g * (s1 + 2 * s2 + 2 * s3 + s4)
            if has_ext:
                px += 0.5 * h * h * a_ext[i, 0]
                py += 0.5 * h * h * a_ext[i, 1]
                pz += 0.5 * h * h * a_ext[i, 2]
                vx += h * a_ext[i, 0]
                vy += h * a_ext[i, 1]
                vz += h * a_ext[i, 2]
            # inelastic contact with z = ground_z; a landed vehicle sits level
            resting = False
            if has_ground and pz <= ground_z:
                pz = ground_z
                vz = max(vz, 0.0)
                if t <= m * G_MPS2:
                    resting = True
                    vx = vy = vz = 0.0
                    w0 = w1 = w2 = 0.0
                    # keep heading, drop tilt: a vehicle on its skids is level
                    yaw = np.arctan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz))
                    qw, qx, qy, qz = np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)
                    if code >= 2:    # on the ground the autopilot's loops restart
                        ctrl[i, :] = 0.0
        p[i, 0], p[i, 1], p[i, 2] = px, py, pz
        v[i, 0], v[i, 1], v[i, 2] = vx, vy, vz
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = qw, qx, qy, qz
        w[i, 0], w[i, 1], w[i, 2] = w0, w1, w2
        th[i] = t
        torque_out[i, 0], torque_out[i, 1], torque_out[i, 2] = t0, t1, t2
        on_ground_out[i] = resting


def step_rigid_body_n(state: RigidBodyState, thrust_cmd_n, euler_des_rad,
                      params: AirframeParams, dt_s: float, n_steps: int,
                      accel_ext_enu_mps2=None):
    """``n_steps`` RK4 steps of the full model with the setpoint held.

    The same as ``n_steps`` calls of :func:`step_rigid_body` (what the sim and
    the bridge run between position-controller updates), in one kernel call.
    Returns ``(next_state, torque_nm)`` with the torque of the last step.
    ``accel_ext_enu_mps2`` (N,3): an external acceleration held over the call, e.g. the
    wind force / m of ``swarmctl.domain.wind`` (None: none).
    """
    n_steps = int(n_steps)
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    n = params.n
    p = np.array(state.p_enu_m, dtype=np.float64, order="C")
    v = np.array(state.v_enu_mps, dtype=np.float64, order="C")
    q = np.array(state.q_enu_flu, dtype=np.float64, order="C")
    w = np.array(state.omega_flu_rps, dtype=np.float64, order="C")
    th = np.empty(n)
    th[:] = state.thrust_n            # broadcasts a scalar thrust
    zeros_n, zeros_n3 = np.zeros(n), np.zeros((n, 3))
    lag = params.thrust_tau_s is not None
    has_tmax = params.thrust_max_n is not None
    has_tqmax = params.torque_max_nm is not None
    law = law_codes(params.att_law, n)
    autopilot = bool((law >= 2).any())
    if autopilot and (not has_tqmax or params.inner_gains is None):
        raise ValueError("att_law px4 / ardupilot needs torque_max_nm (the torque at full "
                         "command) and inner_gains")
    gains = (inner_loops.pack_gains(params.inner_gains) if autopilot
             else np.zeros((n, inner_loops.N_GAINS)))
    ctrl = (np.zeros((n, inner_loops.N_STATE)) if state.ctrl is None
            else np.array(state.ctrl, dtype=np.float64, order="C"))
    has_ground = params.ground_z_m is not None
    torque = np.empty((n, 3))
    on_ground = np.zeros(n, dtype=np.bool_)
    _step_kernel(
        p, v, q, w, th, _f64(thrust_cmd_n, (n,)), _f64(euler_des_rad, (n, 3)),
        _f64(params.mass_kg, (n,)), _f64(params.inertia_kgm2, (n, 3)),
        _f64(params.drag_nspm, (n, 3)), _f64(params.att_kp, (n,)), _f64(params.att_kd, (n,)),
        law, float(params.att_zeta1),
        has_tmax, _f64(params.thrust_max_n, (n,)) if has_tmax else zeros_n,
        lag, _f64(params.thrust_tau_s, (n,)) if lag else zeros_n,
        has_tqmax, _f64(params.torque_max_nm, (n, 3)) if has_tqmax else zeros_n3,
        has_ground, float(params.ground_z_m) if has_ground else 0.0,
        float(dt_s), n_steps, torque, on_ground, gains, ctrl,
        accel_ext_enu_mps2 is not None,
        zeros_n3 if accel_ext_enu_mps2 is None else _f64(accel_ext_enu_mps2, (n, 3)))
    return RigidBodyState(p, v, q, w, th, on_ground, ctrl), torque


def law_codes(att_law, n: int) -> np.ndarray:
    """(N,) kernel law codes of ``att_law``: one name for all vehicles or one per vehicle."""
    names = [att_law] * n if isinstance(att_law, str) else list(att_law)
    if len(names) != n:
        raise ValueError(f"att_law: {len(names)} laws for {n} vehicles")
    try:
        return np.array([LAW_CODES[x] for x in names], dtype=np.int64)
    except KeyError as exc:
        raise ValueError(f"att_law {exc.args[0]!r}: one of {', '.join(LAW_CODES)}") from None


def step_rigid_body(state: RigidBodyState, thrust_cmd_n, euler_des_rad,
                    params: AirframeParams, dt_s: float):
    """One RK4 step of the full model with the inner attitude loop.

    ``euler_des_rad`` (N,3) is the ENU/FLU ZYX attitude setpoint from (27).
    Returns ``(next_state, torque_nm)``; the torque of (30)/(35) is computed
    at the start of the step and held (a digital inner loop).
    """
    return step_rigid_body_n(state, thrust_cmd_n, euler_des_rad, params, dt_s, 1)


def with_thrust(state: RigidBodyState, thrust_n) -> RigidBodyState:
    """Copy of ``state`` with a different produced thrust (e.g. at start-up)."""
    return replace(state, thrust_n=np.asarray(thrust_n, dtype=float).copy())


__all__ = ["AirframeParams", "RigidBodyState", "initial_state", "step_point_mass",
           "step_rigid_body", "step_rigid_body_n", "with_thrust", "rot_to_quat"]
