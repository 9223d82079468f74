"""Virtual input -> thrust and attitude setpoint, eq (27), with actuator-aware saturation.

The thrust vector is F = u + m g e3 = T R e3 (from (2)). (27) has a valid
attitude only while F_z = u_z + m g > 0; the saturation below always returns
one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frames import euler_zyx_to_rot

G_MPS2 = 9.81


@dataclass(frozen=True)
class ThrustLimits:
    """Actuator envelope of one airframe (scalars or (N,) arrays)."""

    thrust_min_n: np.ndarray | float
    thrust_max_n: np.ndarray | float
    tilt_max_rad: np.ndarray | float


def force_to_attitude(u_n, mass_kg, yaw_rad):
    """(27): total thrust T and (roll, pitch, yaw) for virtual input u at yaw psi.

    Only meaningful where u_z + m g > 0; call :func:`saturate` first.
    """
    u = np.asarray(u_n, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    psi = np.broadcast_to(np.asarray(yaw_rad, dtype=float), u.shape[:-1])
    fz = u[..., 2] + m * G_MPS2
    thrust = np.sqrt(u[..., 0] ** 2 + u[..., 1] ** 2 + fz ** 2)
    sp, cp = np.sin(psi), np.cos(psi)
    roll = np.arcsin(np.clip((u[..., 0] * sp - u[..., 1] * cp) / thrust, -1.0, 1.0))
    pitch = np.arctan((u[..., 0] * cp + u[..., 1] * sp) / fz)
    return thrust, np.stack([roll, pitch, psi], axis=-1)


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
    u = np.asarray(u_n, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    t_min = np.asarray(limits.thrust_min_n, dtype=float)
    t_max = np.asarray(limits.thrust_max_n, dtype=float)
    fz = u[..., 2] + m * G_MPS2
    fz_sat = np.clip(fz, t_min, t_max)
    fxy = u[..., :2]
    nxy = np.sqrt(np.einsum("...c,...c->...", fxy, fxy))
    cap = np.minimum(fz_sat * np.tan(limits.tilt_max_rad),
                     np.sqrt(np.maximum(t_max ** 2 - fz_sat ** 2, 0.0)))
    scale = np.where(nxy > cap, cap / np.maximum(nxy, 1e-12), 1.0)
    out = np.empty_like(u)
    out[..., :2] = fxy * scale[..., None]
    out[..., 2] = fz_sat - m * G_MPS2
    return SaturatedForce(out, fz != fz_sat, nxy > cap * (1 + 1e-12))


def setpoint_from_force(u_n, mass_kg, yaw_rad, limits: ThrustLimits | None):
    """Saturate (if limits are given) and apply (27).

    Returns (thrust_n, euler_des_rad, SaturatedForce).
    """
    if limits is None:
        u = np.asarray(u_n, dtype=float)
        sat = SaturatedForce(u, np.zeros(u.shape[:-1], bool), np.zeros(u.shape[:-1], bool))
    else:
        sat = saturate(u_n, mass_kg, limits)
    thrust, euler = force_to_attitude(sat.u_n, mass_kg, yaw_rad)
    return thrust, euler, sat
