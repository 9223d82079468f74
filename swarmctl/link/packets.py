"""Pure builders of MAVLink message objects (no I/O, no clock).

Every function returns a ``MAVLink_*_message`` of the generated dialect
``pymavlink.dialects.v20.ardupilotmega`` (a superset of common.xml); the
channel packs and sends it. Field meanings are those of mavlink common.xml
(https://mavlink.io/en/messages/common.html); the numbers used here are
listed in /work/shared/protocol-notes.md and docs/link.md.
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")  # before the first pymavlink import

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl import frames  # noqa: E402

# --- MAVLink numbers (common.xml) -------------------------------------------
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4

MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

# SET_ATTITUDE_TARGET.type_mask bits (ATTITUDE_TARGET_TYPEMASK)
TYPEMASK_BODY_ROLL_RATE_IGNORE = 1
TYPEMASK_BODY_PITCH_RATE_IGNORE = 2
TYPEMASK_BODY_YAW_RATE_IGNORE = 4
TYPEMASK_THRUST_BODY_SET = 32
TYPEMASK_THROTTLE_IGNORE = 64
TYPEMASK_ATTITUDE_IGNORE = 128
TYPEMASK_IGNORE_BODY_RATES = 7

# Message ids the link asks for with SET_MESSAGE_INTERVAL.
MSG_HEARTBEAT = 0
MSG_SYS_STATUS = 1
MSG_ATTITUDE = 30
MSG_ATTITUDE_QUATERNION = 31
MSG_LOCAL_POSITION_NED = 32
MSG_GLOBAL_POSITION_INT = 33
MSG_AUTOPILOT_VERSION = 148
MSG_EXTENDED_SYS_STATE = 245
MSG_GPS_GLOBAL_ORIGIN = 49
MSG_VFR_HUD = 74
MSG_ATTITUDE_TARGET = 83

# MAV_PARAM_TYPE
PARAM_TYPE_INT32 = 6
PARAM_TYPE_REAL32 = 9

_NAN = float("nan")


def heartbeat(onboard: bool = False) -> mav.MAVLink_heartbeat_message:
    """HEARTBEAT (#0) of a GCS (type 6) or an onboard computer (type 18).

    autopilot MAV_AUTOPILOT_INVALID (8): we are not a flight controller, so
    MAVSDK/QGC/pymavlink do not mistake us for a vehicle. Send at 1 Hz.
    """
    return mav.MAVLink_heartbeat_message(
        type=MAV_TYPE_ONBOARD_CONTROLLER if onboard else MAV_TYPE_GCS,
        autopilot=MAV_AUTOPILOT_INVALID, base_mode=0, custom_mode=0,
        system_status=MAV_STATE_ACTIVE, mavlink_version=3)


def quat_ned_frd(r_enu_flu: np.ndarray | None = None,
                 q_ned_frd: np.ndarray | None = None) -> np.ndarray:
    """The MAVLink attitude quaternion (w, x, y, z), unit norm, w >= 0.

    Exactly one of ``r_enu_flu`` (swarm-frame rotation matrix, body FLU ->
    ENU) or ``q_ned_frd`` (already a MAVLink quaternion) is given; the
    conversion is :func:`swarmctl.frames.quat_ned_frd_from_rot_enu_flu`.
    The result is renormalised because ArduPilot rejects quaternions whose
    norm is off by more than ~1e-3.
    """
    if (r_enu_flu is None) == (q_ned_frd is None):
        raise ValueError("give exactly one of r_enu_flu or q_ned_frd")
    if r_enu_flu is not None:
        q = frames.quat_ned_frd_from_rot_enu_flu(np.asarray(r_enu_flu, float))
    else:
        q = np.asarray(q_ned_frd, dtype=float)
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n < 1e-6:
        raise ValueError(f"degenerate attitude quaternion {q!r}")
    return q / n


def set_attitude_target(target_system: int, target_component: int,
                        q_ned_frd_wxyz: np.ndarray, thrust_norm: float,
                        type_mask: int = TYPEMASK_IGNORE_BODY_RATES,
                        time_boot_ms: int = 0,
                        body_rates_frd_rps: tuple[float, float, float] = (0.0, 0.0, 0.0),
                        ) -> mav.MAVLink_set_attitude_target_message:
    """SET_ATTITUDE_TARGET (#82): attitude q (LOCAL_NED -> BODY_FRD) + thrust.

    ``type_mask`` comes from the flavour (7 = ignore the three body rates);
    THROTTLE_IGNORE (64) is refused because both PX4 and ArduPilot then drop
    the thrust and ArduPilot drops the whole message. ``thrust_norm`` is the
    normalized thrust in [0, 1] (clipped here); its meaning per flavour is in
    :mod:`swarmctl.link.flavours`. The ``thrust_body`` extension is not in the
    pymavlink dialect and is ignored by ArduPilot anyway.
    """
    q, t = _attitude_target_fields(q_ned_frd_wxyz, thrust_norm, type_mask)
    return mav.MAVLink_set_attitude_target_message(
        time_boot_ms=int(time_boot_ms) & 0xFFFFFFFF, target_system=target_system,
        target_component=target_component, type_mask=type_mask,
        q=[float(x) for x in q],
        body_roll_rate=float(body_rates_frd_rps[0]),
        body_pitch_rate=float(body_rates_frd_rps[1]),
        body_yaw_rate=float(body_rates_frd_rps[2]),
        thrust=t)


_SET_ATTITUDE_TARGET = mav.MAVLink_set_attitude_target_message


def set_attitude_target_payload(target_system: int, target_component: int,
                                q_ned_frd_wxyz: np.ndarray, thrust_norm: float,
                                type_mask: int = TYPEMASK_IGNORE_BODY_RATES,
                                time_boot_ms: int = 0) -> tuple[int, int, bytes]:
    """:func:`set_attitude_target` (body rates zero) as (msg id, CRC extra, untrimmed
    payload) for ``Channel.send_payload``: the payload bytes pymavlink packs for that
    message, without building its message object (the per-frame setpoint)."""
    q, t = _attitude_target_fields(q_ned_frd_wxyz, thrust_norm, type_mask)
    c = _SET_ATTITUDE_TARGET
    return c.id, c.crc_extra, c.unpacker.pack(
        int(time_boot_ms) & 0xFFFFFFFF, float(q[0]), float(q[1]), float(q[2]), float(q[3]),
        0.0, 0.0, 0.0, t, target_system, target_component, type_mask)


def _attitude_target_fields(q_ned_frd_wxyz, thrust_norm, type_mask: int):
    """The checked quaternion and the clipped thrust of a SET_ATTITUDE_TARGET."""
    if type_mask & TYPEMASK_THROTTLE_IGNORE:
        raise ValueError("THROTTLE_IGNORE (64) set: the autopilot would drop the thrust")
    if type_mask & TYPEMASK_ATTITUDE_IGNORE:
        raise ValueError("ATTITUDE_IGNORE (128) set: this link sends attitudes")
    rates = type_mask & TYPEMASK_IGNORE_BODY_RATES
    if rates not in (0, TYPEMASK_IGNORE_BODY_RATES):
        raise ValueError("partial body-rate mask: ArduPilot rejects it (ignore all three or none)")
    q = quat_ned_frd(q_ned_frd=q_ned_frd_wxyz)
    t = float(thrust_norm)
    if not math.isfinite(t):
        raise ValueError(f"thrust {thrust_norm!r} is not finite")
    return q, min(max(t, 0.0), 1.0)


MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
# POSITION_TARGET_TYPEMASK: velocity, acceleration and yaw rate ignored (position + yaw)
POSITION_TARGET_POSITION_YAW = 8 | 16 | 32 | 64 | 128 | 256 | 2048


def set_position_target_global_int(target_system: int, target_component: int, lat_deg: float,
                                   lon_deg: float, rel_alt_m: float, yaw_ned_rad: float,
                                   time_boot_ms: int = 0,
                                   ) -> mav.MAVLink_set_position_target_global_int_message:
    """SET_POSITION_TARGET_GLOBAL_INT (#86): a position (+ heading) target,
    altitude above home (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), velocity,
    acceleration and yaw rate ignored. ArduCopter GUIDED flies there and holds
    it with no timeout (ModeGuided::set_destination)."""
    values = (lat_deg, lon_deg, rel_alt_m, yaw_ned_rad)
    if not all(math.isfinite(float(x)) for x in values):
        raise ValueError(f"position target {values!r} is not finite")
    if not (abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0):
        raise ValueError(f"latitude/longitude {lat_deg}, {lon_deg} out of range")
    return mav.MAVLink_set_position_target_global_int_message(
        int(time_boot_ms) & 0xFFFFFFFF, target_system, target_component,
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_TARGET_POSITION_YAW,
        int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), float(rel_alt_m),
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(yaw_ned_rad), 0.0)


def command_long(target_system: int, target_component: int, command: int,
                 params: tuple[float, ...] = (), confirmation: int = 0,
                 ) -> mav.MAVLink_command_long_message:
    """COMMAND_LONG (#76) with up to 7 params (missing ones are 0).

    ``confirmation`` is 0 on the first send and incremented on each resend.
    """
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    if len(p) != 7:
        raise ValueError("COMMAND_LONG has 7 params")
    return mav.MAVLink_command_long_message(target_system, target_component, command,
                                            confirmation & 0xFF, *p)


def arm(target_system: int, target_component: int = 1, force: bool = False,
        confirmation: int = 0) -> mav.MAVLink_command_long_message:
    """MAV_CMD_COMPONENT_ARM_DISARM (400) param1=1; param2=21196 forces it."""
    return command_long(target_system, target_component, MAV_CMD_COMPONENT_ARM_DISARM,
                        (1.0, 21196.0 if force else 0.0), confirmation)


def disarm(target_system: int, target_component: int = 1, force: bool = False,
           confirmation: int = 0) -> mav.MAVLink_command_long_message:
    """MAV_CMD_COMPONENT_ARM_DISARM (400) param1=0; param2=21196 forces it in flight."""
    return command_long(target_system, target_component, MAV_CMD_COMPONENT_ARM_DISARM,
                        (0.0, 21196.0 if force else 0.0), confirmation)


def do_set_mode(target_system: int, target_component: int, custom_main: float,
                custom_sub: float = 0.0, confirmation: int = 0,
                ) -> mav.MAVLink_command_long_message:
    """MAV_CMD_DO_SET_MODE (176): param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1).

    ArduPilot: param2 = mode number. PX4: param2 = main mode, param3 = sub
    mode (what MAVSDK sends; e.g. OFFBOARD = (6, 0)).
    """
    return command_long(target_system, target_component, MAV_CMD_DO_SET_MODE,
                        (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_main),
                         float(custom_sub)), confirmation)


def set_message_interval(target_system: int, target_component: int, message_id: int,
                         rate_hz: float, confirmation: int = 0,
                         ) -> mav.MAVLink_command_long_message:
    """MAV_CMD_SET_MESSAGE_INTERVAL (511): param1 msg id, param2 interval [us].

    ``rate_hz <= 0`` stops the stream (interval -1).
    """
    interval_us = -1.0 if rate_hz <= 0 else 1e6 / float(rate_hz)
    return command_long(target_system, target_component, MAV_CMD_SET_MESSAGE_INTERVAL,
                        (float(message_id), interval_us), confirmation)


def request_message(target_system: int, target_component: int, message_id: int,
                    confirmation: int = 0) -> mav.MAVLink_command_long_message:
    """MAV_CMD_REQUEST_MESSAGE (512): param1 msg id, sent once."""
    return command_long(target_system, target_component, MAV_CMD_REQUEST_MESSAGE,
                        (float(message_id),), confirmation)


def nav_takeoff(target_system: int, target_component: int, param7_alt_m: float,
                confirmation: int = 0) -> mav.MAVLink_command_long_message:
    """MAV_CMD_NAV_TAKEOFF (22). param7 altitude: its reference is the
    flavour's (ArduPilot: above home; PX4: AMSL), see ``Flavour.takeoff_param7``.
    Yaw (param4) and lat/lon (param5/6) NaN = "current/unchanged".
    """
    return command_long(target_system, target_component, MAV_CMD_NAV_TAKEOFF,
                        (0.0, 0.0, 0.0, _NAN, _NAN, _NAN, float(param7_alt_m)), confirmation)


def nav_land(target_system: int, target_component: int, confirmation: int = 0,
             ) -> mav.MAVLink_command_long_message:
    """MAV_CMD_NAV_LAND (21) at the current position (lat/lon/alt NaN)."""
    return command_long(target_system, target_component, MAV_CMD_NAV_LAND,
                        (0.0, 0.0, 0.0, _NAN, _NAN, _NAN, _NAN), confirmation)


def _param_id(name: str) -> bytes:
    b = name.encode("ascii")
    if not 0 < len(b) <= 16:
        raise ValueError(f"param id {name!r} must be 1..16 ASCII characters")
    return b


def param_request_read(target_system: int, target_component: int, name: str,
                       ) -> mav.MAVLink_param_request_read_message:
    """PARAM_REQUEST_READ (#20) by name (param_index -1)."""
    return mav.MAVLink_param_request_read_message(target_system, target_component,
                                                  _param_id(name), -1)


def param_request_list(target_system: int, target_component: int,
                       ) -> mav.MAVLink_param_request_list_message:
    """PARAM_REQUEST_LIST (#21): the autopilot streams all PARAM_VALUEs."""
    return mav.MAVLink_param_request_list_message(target_system, target_component)


def param_set(target_system: int, target_component: int, name: str, wire_value: float,
              param_type: int) -> mav.MAVLink_param_set_message:
    """PARAM_SET (#23). ``wire_value`` is already encoded for the flavour
    (``Flavour.encode_param``: bytewise for PX4 ints, a plain float for
    ArduPilot); the autopilot answers with PARAM_VALUE."""
    return mav.MAVLink_param_set_message(target_system, target_component, _param_id(name),
                                         float(wire_value), int(param_type))


def timesync(tc1_ns: int, ts1_ns: int) -> mav.MAVLink_timesync_message:
    """TIMESYNC (#111). A request has tc1=0 and ts1=our time [ns]; the answer
    to a request (tc1=0, ts1=t) is tc1=our time, ts1=t."""
    return mav.MAVLink_timesync_message(int(tc1_ns), int(ts1_ns))


MSG_SETUP_SIGNING = 256
MSG_RADIO_STATUS = 109


def setup_signing(target_system: int, target_component: int, secret_key: bytes,
                  initial_timestamp: int) -> mav.MAVLink_setup_signing_message:
    """SETUP_SIGNING (#256): the autopilot stores ``secret_key`` and signs from then on
    (the key travels in clear: provision over a trusted link only)."""
    return mav.MAVLink_setup_signing_message(target_system, target_component, list(secret_key),
                                             int(initial_timestamp))
