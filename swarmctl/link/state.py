"""Vehicle state in the SWARM frame, built from autopilot telemetry (pure).

Positions come from GLOBAL_POSITION_INT (#33) projected with
:func:`swarmctl.frames.lla_to_enu` around the swarm origin: every autopilot's
LOCAL_POSITION_NED has its own EKF origin, so it is never used for the swarm
frame. Attitude comes from ATTITUDE_QUATERNION (#31) through
:func:`swarmctl.frames.rot_enu_flu_from_quat_ned_frd`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from swarmctl import frames


@dataclass(frozen=True)
class VehicleState:
    """Snapshot of one vehicle. ``None`` = not received yet.

    Ages are seconds on our monotonic clock since the last message of that
    kind; ``link_age_s`` is since the last autopilot HEARTBEAT.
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
    p = frames.lla_to_enu(lla[0], lla[1], lla[2], origin_lla)
    v = frames.ned_to_enu(np.array([msg.vx, msg.vy, msg.vz], dtype=float) * 0.01)
    return np.asarray(p, float), v, lla, msg.relative_alt * 1e-3


def attitude_from_quat_msg(msg):
    """ATTITUDE_QUATERNION -> (R_enu_flu, omega_flu_rps), or ``None`` if the
    quaternion is not finite or far from unit norm (a broken sender)."""
    q = np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float)
    n = float(np.linalg.norm(q))
    if not np.all(np.isfinite(q)) or abs(n - 1.0) > 0.1:
        return None
    r = frames.rot_enu_flu_from_quat_ned_frd(q)
    w = np.array([msg.rollspeed, -msg.pitchspeed, -msg.yawspeed], dtype=float)  # FRD->FLU
    return r, w


def with_ages(s: VehicleState, now: float, t_hb: float, t_pos: float, t_att: float,
              lost: bool) -> VehicleState:
    return replace(s, link_age_s=now - t_hb, position_age_s=now - t_pos,
                   attitude_age_s=now - t_att, link_lost=lost)
