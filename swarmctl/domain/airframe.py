"""Airframe parameters and the point-mass model (3), shared by the simulator, the bridge
and the fleet.

``AirframeParams`` holds the physical parameters of N airframes (the arrays
``sitl_bridge.dynamics`` integrates and ``swarmctl.domain.model`` derives from a
config). ``point_mass_rk4_1`` is one RK4 step of (3) along one axis: the scalar
numba kernel that ``sitl_bridge.dynamics.step_point_mass`` and the fused loop
of ``swarmctl.sim`` call.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np


@dataclass(frozen=True)
class AirframeParams:
    """Physical parameters, arrays over the N vehicles."""

    mass_kg: np.ndarray          # (N,)
    inertia_kgm2: np.ndarray     # (N,3) diagonal of J_i
    drag_nspm: np.ndarray        # (N,3) diagonal of D_i
    att_kp: np.ndarray           # (N,) alpha_5
    att_kd: np.ndarray           # (N,) alpha_6
    # "pd" (30) | "finite_time" (35) | "px4" | "ardupilot" (swarmctl.control.inner_loop):
    # one name for all vehicles, or a tuple of one per vehicle
    att_law: str | tuple = "pd"
    att_zeta1: float = 0.8
    thrust_max_n: np.ndarray | None = None  # (N,); None: unbounded
    thrust_tau_s: np.ndarray | None = None  # (N,); None: no motor lag
    torque_max_nm: np.ndarray | None = None  # (N,3); None: unbounded
    ground_z_m: float | None = None
    # (N,) per-vehicle gains of the px4 / ardupilot laws (Px4InnerGains, ArduInnerGains;
    # None for a vehicle on a paper law); None: no vehicle flies an autopilot's loops
    inner_gains: tuple | None = None

    @property
    def n(self) -> int:
        return int(np.asarray(self.mass_kg).shape[0])


# --- the point-mass model (3): scalar kernels, one axis (the axes are decoupled) ---------------
@numba.njit(cache=True, inline="always")
def _point_mass_accel(v, u, m, d):
    """(3): m p_dd = -D p_dot + u, one axis."""
    return (u - d * v) / m


@numba.njit(cache=True, inline="always")
def point_mass_rk4_1(p, v, u, m, d, dt):
    """One RK4 step of (3) along one axis with u held: (p_next, v_next)."""
    k1 = _point_mass_accel(v, u, m, d)
    k2 = _point_mass_accel(v + 0.5 * dt * k1, u, m, d)
    k3 = _point_mass_accel(v + 0.5 * dt * k2, u, m, d)
    k4 = _point_mass_accel(v + dt * k3, u, m, d)
    p_next = p + dt / 6.0 * (v + 2 * (v + 0.5 * dt * k1) + 2 * (v + 0.5 * dt * k2)
                             + (v + dt * k3))
    v_next = v + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return p_next, v_next
