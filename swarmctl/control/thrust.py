"""Virtual input -> thrust and attitude setpoint, eq (27), with actuator-aware saturation.

The thrust vector is F = u + m g e3 = T R e3 (from (2)). (27) has a valid
attitude only while F_z = u_z + m g > 0; the saturation below always returns
one.

(27) and the saturation are written once, as scalar numba kernels
(``_force_to_attitude1``, ``_saturate1``, ``setpoint1``) that the fused
point-mass loop of ``swarmctl.sim`` calls per vehicle and step; the public
functions are thin vectorised wrappers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..frames import euler_zyx_to_rot

G_MPS2 = 9.81


@dataclass(frozen=True)
class ThrustLimits:
    """Actuator envelope of one airframe (scalars or (N,) arrays)."""

    thrust_min_n: np.ndarray | float
    thrust_max_n: np.ndarray | float
    tilt_max_rad: np.ndarray | float


# --- scalar kernels: the one implementation of (27) and of the saturation -------------------
@numba.njit(cache=True, inline="always", error_model="numpy")
def _force_to_attitude1(ux, uy, uz, m, psi):
    """(27) for one vehicle: (T, roll, pitch)."""
    fz = uz + m * G_MPS2
    thrust = np.sqrt(ux ** 2 + uy ** 2 + fz ** 2)
    sp, cp = np.sin(psi), np.cos(psi)
    roll = np.arcsin(min(max((ux * sp - uy * cp) / thrust, -1.0), 1.0))
    pitch = np.arctan((ux * cp + uy * sp) / fz)
    return thrust, roll, pitch


@numba.njit(cache=True, inline="always", error_model="numpy")
def _saturate1(ux, uy, uz, m, t_min, t_max, tilt_max):
    """The envelope clip of :func:`saturate` for one vehicle:
    (ux, uy, uz, thrust_saturated, tilt_saturated)."""
    fz = uz + m * G_MPS2
    fz_sat = min(max(fz, t_min), t_max)
    nxy = np.sqrt(ux * ux + uy * uy)
    cap = min(fz_sat * np.tan(tilt_max), np.sqrt(max(t_max ** 2 - fz_sat ** 2, 0.0)))
    scale = cap / max(nxy, 1e-12) if nxy > cap else 1.0
    return ux * scale, uy * scale, fz_sat - m * G_MPS2, fz != fz_sat, nxy > cap * (1 + 1e-12)


@numba.njit(cache=True, inline="always", error_model="numpy")
def setpoint1(ux, uy, uz, m, psi, has_limits, t_min, t_max, tilt_max):
    """Saturate (if ``has_limits``) and apply (27): (ux, uy, uz, T, roll, pitch, sat_t, sat_a)."""
    sat_t = sat_a = False
    if has_limits:
        ux, uy, uz, sat_t, sat_a = _saturate1(ux, uy, uz, m, t_min, t_max, tilt_max)
    thrust, roll, pitch = _force_to_attitude1(ux, uy, uz, m, psi)
    return ux, uy, uz, thrust, roll, pitch, sat_t, sat_a


@numba.njit(cache=True, error_model="numpy")
def _setpoint_batch(mode, u, m, psi, t_min, t_max, tilt_max, u_out, thrust, euler, sat_t, sat_a):
    """mode 0: (27) only; 1: saturate only; 2: saturate then (27)."""
    for k in range(u.shape[0]):
        ux, uy, uz = u[k, 0], u[k, 1], u[k, 2]
        if mode == 1:
            u_out[k, 0], u_out[k, 1], u_out[k, 2], sat_t[k], sat_a[k] = _saturate1(
                ux, uy, uz, m[k], t_min[k], t_max[k], tilt_max[k])
            continue
        (u_out[k, 0], u_out[k, 1], u_out[k, 2], thrust[k], euler[k, 0], euler[k, 1],
         sat_t[k], sat_a[k]) = setpoint1(ux, uy, uz, m[k], psi[k], mode == 2,
                                         t_min[k], t_max[k], tilt_max[k])
        euler[k, 2] = psi[k]


def _batch(mode, u_n, mass_kg, yaw_rad=0.0, limits: "ThrustLimits | None" = None):
    u = np.asarray(u_n, dtype=np.float64)
    shape = u.shape[:-1]
    m = int(np.prod(shape, dtype=np.int64))

    def flat(a):
        a = np.asarray(a, dtype=np.float64)
        if a.ndim == 0:
            return np.full(m, float(a))
        if a.shape == shape and a.flags.c_contiguous and a.flags.writeable:
            return a.reshape(m)
        return np.array(np.broadcast_to(a, shape).reshape(m), order="C")
    lim = (limits.thrust_min_n, limits.thrust_max_n, limits.tilt_max_rad) if limits else (0, 0, 0)
    u_out, euler = np.empty((m, 3)), np.empty((m, 3))
    thrust = np.empty(m)
    sat_t, sat_a = np.zeros(m, np.bool_), np.zeros(m, np.bool_)
    uf = u.reshape(m, 3)
    if not (uf.flags.c_contiguous and uf.flags.writeable):
        uf = np.array(uf, order="C")
    _setpoint_batch(mode, uf, flat(mass_kg), flat(yaw_rad),
                    *(flat(x) for x in lim), u_out, thrust, euler, sat_t, sat_a)
    return (u_out.reshape(u.shape), thrust.reshape(shape), euler.reshape(u.shape),
            sat_t.reshape(shape), sat_a.reshape(shape))


def force_to_attitude(u_n, mass_kg, yaw_rad):
    """(27): total thrust T and (roll, pitch, yaw) for virtual input u at yaw psi.

    Only meaningful where u_z + m g > 0; call :func:`saturate` first.
    """
    _, thrust, euler, _, _ = _batch(0, u_n, mass_kg, yaw_rad)
    return thrust, euler


def attitude_to_force(thrust_n, euler_rad, mass_kg):
    """Inverse of (27), i.e. (2): u = T R e3 - m g e3."""
    r = euler_zyx_to_rot(euler_rad)
    f = np.asarray(thrust_n, dtype=float)[..., None] * r[..., :, 2]
    f[..., 2] -= np.asarray(mass_kg, dtype=float) * G_MPS2
    return f


@dataclass(frozen=True)
class SaturatedForce:
    u_n: np.ndarray            # saturated virtual input
    thrust_saturated: np.ndarray  # (N,) vertical demand clipped
    tilt_saturated: np.ndarray    # (N,) horizontal demand clipped


def saturate(u_n, mass_kg, limits: ThrustLimits) -> SaturatedForce:
    """Clip the thrust vector F = u + m g e3 into the actuator envelope.

    Vertical first: F_z in [T_min, T_max] (so a demand u_z + m g <= 0, where
    (27) has no attitude, becomes the minimum thrust, level). Then the
    horizontal part keeps its direction and is scaled to fit both the tilt
    limit (|F_xy| <= F_z tan(tilt_max)) and the thrust left
    (|F| <= T_max).
    """
    u, _, _, sat_t, sat_a = _batch(1, u_n, mass_kg, 0.0, limits)
    return SaturatedForce(u, sat_t, sat_a)


def setpoint_from_force_one(u_n, mass_kg: float, yaw_rad: float,
                            limits: tuple[float, float, float] | None):
    """:func:`setpoint_from_force` for one vehicle (the per-step path of an agent):
    ``limits`` = (thrust_min_n, thrust_max_n, tilt_max_rad) or None.

    Returns (u_sat_n (3,), thrust_n, euler_des_rad (3,), thrust_saturated, tilt_saturated).
    """
    lim = limits if limits is not None else (0.0, 0.0, 0.0)
    ux, uy, uz, thrust, roll, pitch, sat_t, sat_a = setpoint1(
        float(u_n[0]), float(u_n[1]), float(u_n[2]), float(mass_kg), float(yaw_rad),
        limits is not None, float(lim[0]), float(lim[1]), float(lim[2]))
    return (np.array([ux, uy, uz]), float(thrust), np.array([roll, pitch, float(yaw_rad)]),
            bool(sat_t), bool(sat_a))


def setpoint_from_force(u_n, mass_kg, yaw_rad, limits: ThrustLimits | None):
    """Saturate (if limits are given) and apply (27).

    Returns (thrust_n, euler_des_rad, SaturatedForce).
    """
    u, thrust, euler, sat_t, sat_a = _batch(2 if limits is not None else 0, u_n, mass_kg,
                                            yaw_rad, limits)
    return thrust, euler, SaturatedForce(u, sat_t, sat_a)
