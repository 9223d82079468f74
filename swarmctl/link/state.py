"""Vehicle state in the SWARM frame, built from autopilot telemetry (pure).

Positions come from GLOBAL_POSITION_INT (#33) projected with
:func:`swarmctl.frames.lla_to_enu` around the swarm origin: every autopilot's
LOCAL_POSITION_NED has its own EKF origin, so it is never used for the swarm
frame. Attitude comes from ATTITUDE_QUATERNION (#31) through
:func:`swarmctl.frames.rot_enu_flu_from_quat_ned_frd`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmctl import frames


@dataclass(frozen=True)
class VehicleState:
    """Snapshot of one vehicle. ``None`` = not received yet.

    Ages are seconds on the link's clock (monotonic wall time unless the link
    was given a simulator's clock) since the last message of that kind;
    ``link_age_s`` is since the last autopilot HEARTBEAT.
    """
    sysid: int
    flavour: str
    armed: bool = False
    mode: str = "UNKNOWN"
    custom_mode: int = 0
    system_status: int = 0
    landed_state: int | None = None          # MAV_LANDED_STATE (EXTENDED_SYS_STATE)
    p_enu_m: np.ndarray | None = None         # swarm frame
    v_enu_mps: np.ndarray | None = None
    lla: tuple[float, float, float] | None = None   # lat_deg, lon_deg, alt_m AMSL
    rel_alt_m: float | None = None            # above home (GLOBAL_POSITION_INT.relative_alt)
    r_enu_flu: np.ndarray | None = None       # body FLU -> swarm ENU
    omega_flu_rps: np.ndarray | None = None
    battery_v: float | None = None
    time_boot_ms: int | None = None           # vehicle clock (latest seen)
    link_age_s: float = float("inf")
    position_age_s: float = float("inf")
    attitude_age_s: float = float("inf")
    link_lost: bool = False

    @property
    def home_amsl_m(self) -> float | None:
        if self.lla is None or self.rel_alt_m is None:
            return None
        return self.lla[2] - self.rel_alt_m


def position_from_gpi(msg, origin_lla):
    """GLOBAL_POSITION_INT -> (p_enu_m, v_enu_mps, lla, rel_alt_m) in the swarm frame,
    or ``None`` for a message without a position (lat = lon = 0, which
    ArduPilot sends before its EKF has an origin).

    lat/lon degE7, alt mm AMSL, relative_alt mm, vx/vy/vz cm/s NED (z down).
    """
    if msg.lat == 0 and msg.lon == 0:
        return None
    lla = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
    p = frames.lla_to_enu_one(lla[0], lla[1], lla[2], origin_lla)
    v = np.array([msg.vy * 0.01, msg.vx * 0.01, -msg.vz * 0.01])   # NED -> ENU
    return p, v, lla, msg.relative_alt * 1e-3


def attitude_from_quat_msg(msg):
    """ATTITUDE_QUATERNION -> (R_enu_flu, omega_flu_rps), or ``None`` if the
    quaternion is not finite or far from unit norm (a broken sender)."""
    q = (float(msg.q1), float(msg.q2), float(msg.q3), float(msg.q4))
    n = math.sqrt(sum(x * x for x in q))
    if not math.isfinite(n) or abs(n - 1.0) > 0.1:
        return None
    r = frames.rot_enu_flu_from_quat_ned_frd_one(*q)
    w = np.array([msg.rollspeed, -msg.pitchspeed, -msg.yawspeed], dtype=float)  # FRD->FLU
    return r, w
