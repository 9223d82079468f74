"""The emulated autopilot's own controllers, one numba kernel over N vehicles.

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

import numba
import numpy as np

from swarmctl import frames
from swarmctl.control.attitude import as_kernel_array as _f64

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


@numba.njit(cache=True, inline="always")
def angle_boost(throttle, cos_tilt, cos_tilt_target):
    """ArduCopter's boosted throttle, capped at 1 (the motors' limit)."""
    inverted = min(max(10.0 * cos_tilt, 0.0), 1.0)
    return min(throttle * inverted / min(max(cos_tilt_target, 0.1), 1.0), 1.0)


@numba.njit(cache=True, inline="always")
def attitude_from_thrust_axis(b3x, b3y, b3z, yaw_enu_rad):
    """ZYX ENU/FLU Euler angles whose body z is the unit vector ``b3`` and heading ``yaw``.

    b2 = b3 x (cos yaw, sin yaw, 0) normalised, b1 = b2 x b3, R = [b1 b2 b3].
    """
    cy, sy = np.cos(yaw_enu_rad), np.sin(yaw_enu_rad)
    b2x, b2y, b2z = -b3z * sy, b3z * cy, b3x * sy - b3y * cy
    nb2 = max(np.sqrt(b2x * b2x + b2y * b2y + b2z * b2z), 1e-9)
    b2x, b2y, b2z = b2x / nb2, b2y / nb2, b2z / nb2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    return frames.rot_to_euler_one((b1x, b2x, b3x, b1y, b2y, b3y, b1z, b2z, b3z))


@numba.njit(cache=True, inline="always")
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@numba.njit(cache=True)
def _commands_kernel(kind, q_target, level, throttle_in, boost, climb, p_target, v_up_max,
                     v_dn_max, yaw_target, p, v, r, mass, drag, n_per_throttle, thrust_max,
                     pos_p, vel_p, climb_p, vel_xy_max, tilt_max, thrust_out, euler_out):
    """Per vehicle: thrust (N) and ENU/FLU ZYX attitude setpoint of its demand kind.

    Shapes as in :class:`DemandArrays`; p, v (N,3); r (N,3,3); mass,
    n_per_throttle, thrust_max (N,); drag (N,3). See :func:`autopilot_commands`.
    """
    a_xy_max = G_MPS2 * np.tan(tilt_max)
    for i in range(kind.shape[0]):
        ri = r[i]
        _, _, yaw_now = frames.rot_to_euler_one((ri[0, 0], ri[0, 1], ri[0, 2], ri[1, 0], ri[1, 1],
                                             ri[1, 2], ri[2, 0], ri[2, 1], ri[2, 2]))
        cos_tilt = ri[2, 2]
        k = kind[i]
        thrust = 0.0
        e0, e1, e2 = 0.0, 0.0, yaw_now          # idle: level at the current heading
        if k == ATT_THRUST or k == ATT_CLIMB:
            e0, e1, e2 = frames.rot_to_euler_one(frames.rot_swap_enu_flu_ned_frd(frames.quat_to_rot_one(
                q_target[i, 0], q_target[i, 1], q_target[i, 2], q_target[i, 3])))
            if level[i]:
                e0, e1 = 0.0, 0.0
        if k == ATT_THRUST:
            thrust = throttle_in[i]
            if boost[i]:
                cos_tilt_target = np.cos(e0) * np.cos(e1)    # R[2,2] of ZYX angles
                thrust = angle_boost(thrust, cos_tilt, cos_tilt_target)
            thrust *= n_per_throttle[i]
        elif k == ATT_CLIMB:
            vz = v[i, 2]
            a_z = climb_p * (climb[i] - vz)
            f_z = mass[i] * (G_MPS2 + _clip(a_z, -0.7 * G_MPS2, G_MPS2)) + drag[i, 2] * vz
            thrust = f_z / _clip(cos_tilt, 0.5, 1.0)
        elif k == POSITION:
            vdx = pos_p * (p_target[i, 0] - p[i, 0])
            vdy = pos_p * (p_target[i, 1] - p[i, 1])
            vdz = pos_p * (p_target[i, 2] - p[i, 2])
            s = min(1.0, vel_xy_max / max(np.sqrt(vdx * vdx + vdy * vdy), 1e-9))
            vdx, vdy = vdx * s, vdy * s
            vdz = _clip(vdz, -v_dn_max[i], v_up_max[i])
            ax, ay = vel_p * (vdx - v[i, 0]), vel_p * (vdy - v[i, 1])
            az = vel_p * (vdz - v[i, 2])
            s = min(1.0, a_xy_max / max(np.sqrt(ax * ax + ay * ay), 1e-9))
            ax, ay = ax * s, ay * s
            az = _clip(az, -0.7 * G_MPS2, G_MPS2)
            m = mass[i]
            fx = m * ax + drag[i, 0] * v[i, 0]
            fy = m * ay + drag[i, 1] * v[i, 1]
            fz = m * (az + G_MPS2) + drag[i, 2] * v[i, 2]
            f_norm = np.sqrt(fx * fx + fy * fy + fz * fz)
            fn = max(f_norm, 1e-9)
            e0, e1, e2 = attitude_from_thrust_axis(fx / fn, fy / fn, fz / fn, yaw_target[i])
            thrust = f_norm
        thrust_out[i] = _clip(thrust, 0.0, thrust_max[i])
        euler_out[i, 0], euler_out[i, 1], euler_out[i, 2] = e0, e1, e2


def autopilot_commands(d: DemandArrays, p_enu_m, v_enu_mps, r_enu_flu, mass_kg, drag_nspm,
                       n_per_throttle, thrust_max_n, gains: HoldGains = HoldGains()):
    """Thrust command (N,) in N, attitude setpoint (N,3) and weight (N,) for every vehicle.

    Per demand kind (module docstring): IDLE level at the current heading, no
    thrust; ATT_THRUST / ATT_CLIMB the target's attitude (heading only if
    ``level``) with throttle (optionally angle-boosted) x ``n_per_throttle``,
    or ``m (g + clip(k (climb - v_z), -0.7 g, g)) + D_z v_z`` over the tilt
    cosine (clipped to [0.5, 1]); POSITION the cascade p -> v (xy speed and
    up/down limits) -> a (tilt and vertical limits) -> force ``m (a + g e3) +
    D v``, whose direction and the yaw target give the attitude. The thrust
    is clipped to [0, ``thrust_max_n``] (None: unbounded). One kernel call.
    """
    n = d.kind.shape[0]
    tmax = np.full(n, np.inf) if thrust_max_n is None else _f64(thrust_max_n, (n,))
    thrust, euler = np.empty(n), np.empty((n, 3))
    _commands_kernel(
        np.ascontiguousarray(d.kind, np.int64), _f64(d.q_target_ned_frd, (n, 4)),
        np.ascontiguousarray(d.level, np.bool_), _f64(d.throttle, (n,)),
        np.ascontiguousarray(d.boost, np.bool_), _f64(d.climb_mps, (n,)),
        _f64(d.p_target_enu_m, (n, 3)), _f64(d.v_up_max_mps, (n,)), _f64(d.v_dn_max_mps, (n,)),
        _f64(d.yaw_target_enu_rad, (n,)), _f64(p_enu_m, (n, 3)), _f64(v_enu_mps, (n, 3)),
        _f64(r_enu_flu, (n, 3, 3)), _f64(mass_kg, (n,)), _f64(drag_nspm, (n, 3)),
        _f64(n_per_throttle, (n,)), tmax, float(gains.pos_p_per_s), float(gains.vel_p_per_s),
        float(gains.climb_p_per_s), float(gains.vel_xy_max_mps), float(gains.tilt_max_rad),
        thrust, euler)
    return thrust, euler, np.asarray(mass_kg, float) * G_MPS2
