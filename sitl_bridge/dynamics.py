"""Vehicle dynamics: the point-mass model (3) and the full model (1)+(4)-(5).

Pure and vectorised over N vehicles. The full model integrates the rigid
body in quaternion form (J omega_dot + omega x J omega = tau, the same
physics as the Euler-angle form (4)-(5) without its pitch singularity) with
RK4, and runs the attitude tracking controller (30)/(35) as the inner loop on
every call: call it at >= 500 Hz.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from swarmctl.control.attitude import attitude_torque
from swarmctl.frames import quat_to_rot, rot_to_euler_zyx, rot_to_quat

G_MPS2 = 9.81


@dataclass(frozen=True)
class AirframeParams:
    """Physical parameters, arrays over the N vehicles."""

    mass_kg: np.ndarray          # (N,)
    inertia_kgm2: np.ndarray     # (N,3) diagonal of J_i
    drag_nspm: np.ndarray        # (N,3) diagonal of D_i
    att_kp: np.ndarray           # (N,) alpha_5
    att_kd: np.ndarray           # (N,) alpha_6
    att_law: str = "pd"          # "pd" (30) | "finite_time" (35)
    att_zeta1: float = 0.8
    thrust_max_n: np.ndarray | None = None  # (N,); None: unbounded
    thrust_tau_s: np.ndarray | None = None  # (N,); None: no motor lag
    torque_max_nm: np.ndarray | None = None  # (N,3); None: unbounded
    ground_z_m: float | None = None

    @property
    def n(self) -> int:
        return int(np.asarray(self.mass_kg).shape[0])


@dataclass(frozen=True)
class RigidBodyState:
    p_enu_m: np.ndarray       # (N,3)
    v_enu_mps: np.ndarray     # (N,3)
    q_enu_flu: np.ndarray     # (N,4) wxyz, body FLU -> ENU
    omega_flu_rps: np.ndarray  # (N,3)
    thrust_n: np.ndarray      # (N,) produced thrust (after motor lag)
    on_ground: np.ndarray     # (N,) bool

    @property
    def r_enu_flu(self) -> np.ndarray:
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


def point_mass_derivative(v, u_n, mass_kg, drag_nspm):
    """(3): m p_dd = -D p_dot + u."""
    return (u_n - drag_nspm * v) / np.asarray(mass_kg, float)[:, None]


def step_point_mass(p, v, u_n, params: AirframeParams, dt_s: float):
    """One RK4 step of (3) with u held constant over the step."""
    m, d = params.mass_kg, params.drag_nspm
    k1v = point_mass_derivative(v, u_n, m, d)
    k2v = point_mass_derivative(v + 0.5 * dt_s * k1v, u_n, m, d)
    k3v = point_mass_derivative(v + 0.5 * dt_s * k2v, u_n, m, d)
    k4v = point_mass_derivative(v + dt_s * k3v, u_n, m, d)
    p_next = p + dt_s / 6.0 * (v + 2 * (v + 0.5 * dt_s * k1v) + 2 * (v + 0.5 * dt_s * k2v)
                               + (v + dt_s * k3v))
    v_next = v + dt_s / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return p_next, v_next


def _quat_mul_pure(q, w):
    """q (x) (0, w): quaternion times pure quaternion."""
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
    return np.stack([-qx * wx - qy * wy - qz * wz,
                     qw * wx + qy * wz - qz * wy,
                     qw * wy - qx * wz + qz * wx,
                     qw * wz + qx * wy - qy * wx], axis=-1)


def _rigid_body_derivative(v, q, omega, thrust, torque, thrust_cmd, params: AirframeParams):
    """(1) and the rigid-body form of (4)-(5)."""
    m = params.mass_kg[:, None]
    j = params.inertia_kgm2
    # body z axis (thrust direction) in ENU from the quaternion
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    b3 = np.stack([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx),
                   1 - 2 * (qx * qx + qy * qy)], axis=-1)
    acc = (thrust[:, None] * b3 - params.drag_nspm * v) / m
    acc[:, 2] -= G_MPS2
    q_dot = 0.5 * _quat_mul_pure(q, omega)
    omega_dot = (torque - np.cross(omega, j * omega)) / j
    if params.thrust_tau_s is None:
        t_dot = np.zeros_like(thrust)
    else:
        t_dot = (thrust_cmd - thrust) / params.thrust_tau_s
    return acc, q_dot, omega_dot, t_dot


def step_rigid_body(state: RigidBodyState, thrust_cmd_n, euler_des_rad,
                    params: AirframeParams, dt_s: float):
    """One RK4 step of the full model with the inner attitude loop.

    ``euler_des_rad`` (N,3) is the ENU/FLU ZYX attitude setpoint from (27).
    Returns ``(next_state, torque_nm)``; the torque of (30)/(35) is computed
    at the start of the step and held (a digital inner loop).
    """
    t_cmd = np.asarray(thrust_cmd_n, dtype=float)
    if params.thrust_max_n is not None:
        t_cmd = np.clip(t_cmd, 0.0, params.thrust_max_n)
    if params.thrust_tau_s is None:
        thrust0 = t_cmd.copy()
    else:
        thrust0 = state.thrust_n
    torque = attitude_torque(state.euler_rad, state.omega_flu_rps, euler_des_rad,
                             params.inertia_kgm2, params.att_kp, params.att_kd,
                             params.att_law, params.att_zeta1)
    if params.torque_max_nm is not None:
        torque = np.clip(torque, -params.torque_max_nm, params.torque_max_nm)

    p, v, q, w, th = state.p_enu_m, state.v_enu_mps, state.q_enu_flu, state.omega_flu_rps, thrust0
    h = dt_s
    a1, qd1, wd1, td1 = _rigid_body_derivative(v, q, w, th, torque, t_cmd, params)
    v2, q2, w2, t2 = v + 0.5 * h * a1, q + 0.5 * h * qd1, w + 0.5 * h * wd1, th + 0.5 * h * td1
    a2, qd2, wd2, td2 = _rigid_body_derivative(v2, q2, w2, t2, torque, t_cmd, params)
    v3, q3, w3, t3 = v + 0.5 * h * a2, q + 0.5 * h * qd2, w + 0.5 * h * wd2, th + 0.5 * h * td2
    a3, qd3, wd3, td3 = _rigid_body_derivative(v3, q3, w3, t3, torque, t_cmd, params)
    v4, q4, w4, t4 = v + h * a3, q + h * qd3, w + h * wd3, th + h * td3
    a4, qd4, wd4, td4 = _rigid_body_derivative(v4, q4, w4, t4, torque, t_cmd, params)

    p_n = p + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
    v_n = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    q_n = q + h / 6 * (qd1 + 2 * qd2 + 2 * qd3 + qd4)
    q_n /= np.linalg.norm(q_n, axis=1, keepdims=True)
    w_n = w + h / 6 * (wd1 + 2 * wd2 + 2 * wd3 + wd4)
    t_n = th + h / 6 * (td1 + 2 * td2 + 2 * td3 + td4) if params.thrust_tau_s is not None else th
    on_ground = np.zeros(p.shape[0], bool)
    if params.ground_z_m is not None:
        p_n, v_n, q_n, w_n, on_ground = _ground_contact(p_n, v_n, q_n, w_n, t_n, params)
    return RigidBodyState(p_n, v_n, q_n, w_n, t_n, on_ground), torque


def _ground_contact(p, v, q, w, thrust, params: AirframeParams):
    """Inelastic contact with the plane z = ground_z_m; a landed vehicle sits level."""
    z0 = params.ground_z_m
    below = p[:, 2] <= z0
    if not np.any(below):
        return p, v, q, w, below
    weight = params.mass_kg * G_MPS2
    resting = below & (thrust <= weight)
    p = p.copy()
    v = v.copy()
    p[below, 2] = z0
    v[below, 2] = np.maximum(v[below, 2], 0.0)
    if np.any(resting):
        v[resting] = 0.0
        w = w.copy()
        w[resting] = 0.0
        # keep heading, drop tilt: a vehicle on its skids is level
        r = quat_to_rot(q[resting])
        yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
        q = q.copy()
        q[resting] = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=-1)
    return p, v, q, w, resting


def with_thrust(state: RigidBodyState, thrust_n) -> RigidBodyState:
    """Copy of ``state`` with a different produced thrust (e.g. at start-up)."""
    return replace(state, thrust_n=np.asarray(thrust_n, dtype=float).copy())


__all__ = ["AirframeParams", "RigidBodyState", "initial_state", "step_point_mass",
           "step_rigid_body", "with_thrust", "rot_to_quat"]
