"""SET_POSITION_TARGET_GLOBAL_INT (#86) and SET_POSITION_TARGET_LOCAL_NED (#84).

Only position targets are emulated: position given, velocity and acceleration
ignored (POSITION_TARGET_TYPEMASK bits 8..256 set, FORCE_SET clear), yaw used
unless YAW_IGNORE (1024). Whether the autopilot acts on one is the flavour's
rule (``Flavour.position_target_rule``): ArduCopter GUIDED does
(``GCS_MAVLINK_Copter::handle_message_set_position_target_*`` ->
``ModeGuided::set_destination``: fly there and hold it, no timeout); PX4's
offboard position setpoints are not emulated. Other masks (velocity,
acceleration) are valid but not implemented: counted in ``ignored``.

Frames (mavlink common.xml MAV_FRAME): GLOBAL / GLOBAL_INT (0, 5: altitude
AMSL), GLOBAL_RELATIVE_ALT / _INT (3, 6: above home); LOCAL_NED (1: from the
EKF origin = home, in the home's tangent plane), LOCAL_OFFSET_NED (7: from the
current position), BODY_NED / BODY_OFFSET_NED (8, 9: from the current position,
x/y rotated by the heading, yaw relative, as ArduCopter reads them). Terrain
frames (10, 11) are refused: the bridge has no terrain database.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmctl import frames

VEL_IGNORE, ACC_IGNORE, FORCE_SET, YAW_IGNORE = 8 | 16 | 32, 64 | 128 | 256, 512, 1024
POS_IGNORE = 1 | 2 | 4
GLOBAL_AMSL, GLOBAL_REL = {0, 5}, {3, 6}
LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED = 1, 7, 8, 9
SEV_WARNING = 4


@dataclass(frozen=True)
class PositionTarget:
    p_enu_m: tuple            # swarm ENU
    yaw_enu_rad: float | None  # None: keep the heading
    t_rx_s: float


def _position_only(mask: int) -> bool:
    return (not mask & POS_IGNORE and (mask & VEL_IGNORE) == VEL_IGNORE
            and (mask & ACC_IGNORE) == ACC_IGNORE and not mask & FORCE_SET)


def _accept(v, link, msg, p_enu_m, yaw_enu_rad) -> None:
    reason = v.flavour.position_target_rule(v)
    if reason is not None:
        v.drop("rejected_setpoint", reason)
        v.statustext(SEV_WARNING, "Rejected position target: " + reason, "prule")
        return
    v.set_position_target(PositionTarget(tuple(float(x) for x in p_enu_m), yaw_enu_rad, v.t_s))


def _checked(v, msg, values) -> bool:
    if msg.target_system != v.sysid or msg.target_component not in (0, 1):
        v.drop("wrong_target")
        return False
    if not _position_only(msg.type_mask):
        v.ignored[msg.get_type() + " (not position-only)"] += 1
        return False
    if not all(math.isfinite(x) for x in values):
        v.drop("invalid_field", f"non-finite {msg.get_type()}")
        return False
    return True


def _yaw_used(msg) -> bool:
    return not msg.type_mask & YAW_IGNORE


def on_global_int(v, link, msg) -> None:
    yaw = msg.yaw if _yaw_used(msg) else 0.0
    if not _checked(v, msg, (msg.alt, yaw)):
        return
    lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
    if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
        v.drop("invalid_field", f"lat/lon {lat}, {lon}")
        return
    if msg.coordinate_frame in GLOBAL_AMSL:
        alt_amsl = msg.alt
    elif msg.coordinate_frame in GLOBAL_REL:
        alt_amsl = msg.alt + float(v.bridge.home_lla[v.index][2])
    else:
        v.drop("rejected_setpoint", f"frame {msg.coordinate_frame} unsupported")
        return
    p = frames.lla_to_enu_one(lat, lon, alt_amsl, v.bridge.options.origin_lla)
    _accept(v, link, msg, p, (math.pi / 2 - yaw) if _yaw_used(msg) else None)


def on_local_ned(v, link, msg) -> None:
    yaw = msg.yaw if _yaw_used(msg) else 0.0
    if not _checked(v, msg, (msg.x, msg.y, msg.z, yaw)):
        return
    a, b = v.bridge.home_affine
    a_i, b_i = a[v.index], b[v.index]
    f = msg.coordinate_frame
    if f == LOCAL_NED:
        p_home = np.array([msg.y, msg.x, -msg.z])                  # NED -> ENU, home plane
        p = np.linalg.solve(a_i, p_home - b_i)
        yaw_enu = math.pi / 2 - yaw
    elif f in (LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED):
        n, e = msg.x, msg.y
        yaw_enu = math.pi / 2 - yaw
        if f != LOCAL_OFFSET_NED:    # body frames: x forward, y right, yaw relative
            psi = math.pi / 2 - v.yaw_enu_rad
            n, e = n * math.cos(psi) - e * math.sin(psi), n * math.sin(psi) + e * math.cos(psi)
            yaw_enu = v.yaw_enu_rad - yaw
        p = np.asarray(v.p_enu_m, float) + np.linalg.solve(a_i, np.array([e, n, -msg.z]))
    else:
        v.drop("rejected_setpoint", f"frame {f} unsupported")
        return
    _accept(v, link, msg, p, yaw_enu if _yaw_used(msg) else None)


HANDLERS = {86: on_global_int, 84: on_local_ned}
