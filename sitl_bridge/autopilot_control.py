"""The emulated autopilot's own controllers, vectorised over N vehicles.

Pure maths, no I/O, no clock. Each vehicle's flight mode selects one
*demand kind*; this module turns the demands into what the rigid body
takes (thrust in N, ENU/FLU ZYX attitude setpoint; the inner attitude loop
(30)/(35) then runs inside ``dynamics.step_rigid_body``):

- ``IDLE``: motors at idle (disarmed, or armed and landed without lift).
- ``ATT_THRUST``: the received attitude target with a normalized throttle
  mapped through the airframe's *true* hover throttle, optionally with
  ArduCopter's angle boost (ArduCopter 4.x
  ``AC_AttitudeControl_Multi::get_throttle_boosted``: ``throttle *
  clip(10 cos_tilt, 0, 1) / clip(cos_tilt_target, 0.1, 1)``, the first factor
  from the current tilt, the boost from the target's thrust angle; the motors
  then cap the throttle at 1).
- ``ATT_CLIMB``: the received attitude with a climb-rate demand (ArduCopter
  GUIDED without GUID_OPTIONS bit 3), closed by a vertical velocity loop.
- ``POSITION``: cascaded position -> velocity -> acceleration controller for
  hold, takeoff and land (land = position target far below, speed-limited).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmctl import frames

G_MPS2 = 9.81
IDLE, ATT_THRUST, ATT_CLIMB, POSITION = 0, 1, 2, 3


@dataclass(frozen=True)
class HoldGains:
    pos_p_per_s: float = 1.0
    vel_p_per_s: float = 3.0
    climb_p_per_s: float = 4.0
    vel_xy_max_mps: float = 5.0
    tilt_max_rad: float = float(np.radians(35.0))


@dataclass
class DemandArrays:
    """Per-vehicle demands written by the vehicle state machines each frame."""

    kind: np.ndarray            # (N,) int
    q_target_ned_frd: np.ndarray  # (N,4) wxyz MAVLink attitude target (unit)
    level: np.ndarray           # (N,) bool: use only the target's heading (level hold)
    throttle: np.ndarray        # (N,) normalized 0..1 (ATT_THRUST)
    boost: np.ndarray           # (N,) bool: apply angle boost (ArduCopter)
    climb_mps: np.ndarray       # (N,) up-positive climb demand (ATT_CLIMB)
    p_target_enu_m: np.ndarray  # (N,3) (POSITION)
    v_up_max_mps: np.ndarray    # (N,)
    v_dn_max_mps: np.ndarray    # (N,)
    yaw_target_enu_rad: np.ndarray  # (N,)

    @staticmethod
    def zeros(n: int) -> "DemandArrays":
        q = np.zeros((n, 4))
        q[:, 0] = 1.0
        return DemandArrays(np.zeros(n, int), q, np.zeros(n, bool), np.zeros(n), np.zeros(n, bool),
                            np.zeros(n), np.zeros((n, 3)), np.ones(n), np.ones(n), np.zeros(n))


def angle_boost(throttle, cos_tilt, cos_tilt_target):
    """ArduCopter's boosted throttle, capped at 1 (the motors' limit)."""
    inverted = np.clip(10.0 * cos_tilt, 0.0, 1.0)
    return np.minimum(throttle * inverted / np.clip(cos_tilt_target, 0.1, 1.0), 1.0)


def attitude_from_thrust_axis(b3_enu, yaw_enu_rad):
    """ZYX ENU/FLU Euler angles whose body z is ``b3_enu`` and heading ``yaw``."""
    b1c = np.stack([np.cos(yaw_enu_rad), np.sin(yaw_enu_rad), np.zeros_like(yaw_enu_rad)], -1)
    b2 = np.cross(b3_enu, b1c)
    b2 /= np.maximum(np.linalg.norm(b2, axis=-1, keepdims=True), 1e-9)
    b1 = np.cross(b2, b3_enu)
    r = np.stack([b1, b2, b3_enu], axis=-1)
    return frames.rot_to_euler_zyx(r)


def autopilot_commands(d: DemandArrays, p_enu_m, v_enu_mps, r_enu_flu, mass_kg, drag_nspm,
                       n_per_throttle, thrust_max_n, gains: HoldGains = HoldGains()):
    """Thrust command (N,) in N and attitude setpoint (N,3) for every vehicle."""
    n = d.kind.shape[0]
    euler_now = frames.rot_to_euler_zyx(r_enu_flu)
    cos_tilt = r_enu_flu[:, 2, 2]
    weight_n = mass_kg * G_MPS2
    thrust = np.zeros(n)
    euler = euler_now.copy()
    euler[:, :2] = 0.0   # idle: level at the current heading

    att = (d.kind == ATT_THRUST) | (d.kind == ATT_CLIMB)
    if np.any(att):
        e = frames.rot_to_euler_zyx(frames.rot_enu_flu_from_quat_ned_frd(d.q_target_ned_frd[att]))
        e[d.level[att], :2] = 0.0
        euler[att] = e

    k = d.kind == ATT_THRUST
    if np.any(k):
        cos_tilt_target = np.cos(euler[k, 0]) * np.cos(euler[k, 1])   # R[2,2] of ZYX angles
        thr = np.where(d.boost[k], angle_boost(d.throttle[k], cos_tilt[k], cos_tilt_target),
                       d.throttle[k])
        thrust[k] = thr * n_per_throttle[k]

    k = d.kind == ATT_CLIMB
    if np.any(k):
        a_z = gains.climb_p_per_s * (d.climb_mps[k] - v_enu_mps[k, 2])
        f_z = mass_kg[k] * (G_MPS2 + np.clip(a_z, -0.7 * G_MPS2, G_MPS2)) \
            + drag_nspm[k, 2] * v_enu_mps[k, 2]
        thrust[k] = f_z / np.clip(cos_tilt[k], 0.5, 1.0)

    k = d.kind == POSITION
    if np.any(k):
        e = d.p_target_enu_m[k] - p_enu_m[k]
        v_des = gains.pos_p_per_s * e
        vxy = np.linalg.norm(v_des[:, :2], axis=1, keepdims=True)
        v_des[:, :2] *= np.minimum(1.0, gains.vel_xy_max_mps / np.maximum(vxy, 1e-9))
        v_des[:, 2] = np.clip(v_des[:, 2], -d.v_dn_max_mps[k], d.v_up_max_mps[k])
        a = gains.vel_p_per_s * (v_des - v_enu_mps[k])
        a_xy_max = G_MPS2 * np.tan(gains.tilt_max_rad)
        axy = np.linalg.norm(a[:, :2], axis=1, keepdims=True)
        a[:, :2] *= np.minimum(1.0, a_xy_max / np.maximum(axy, 1e-9))
        a[:, 2] = np.clip(a[:, 2], -0.7 * G_MPS2, G_MPS2)
        f = mass_kg[k, None] * (a + np.array([0.0, 0.0, G_MPS2])) + drag_nspm[k] * v_enu_mps[k]
        f_norm = np.linalg.norm(f, axis=1)
        b3 = f / np.maximum(f_norm, 1e-9)[:, None]
        euler[k] = attitude_from_thrust_axis(b3, d.yaw_target_enu_rad[k])
        thrust[k] = f_norm

    thrust = np.clip(thrust, 0.0, thrust_max_n)
    return thrust, euler, weight_n
