"""Pure builders of the MAVLink messages an autopilot sends (common.xml).

No I/O and no sequence numbers: each function returns a pymavlink message
object, or for the telemetry streamed every frame (ATTITUDE,
ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT) its payload
already packed with pymavlink's struct (:class:`Packed`, no message object);
``channel.MavlinkChannel`` frames either for one link. Telemetry comes from a
:class:`TelemetrySnapshot`, computed once per frame for all vehicles (one
kernel, ``telemetry.snapshot``) and read here row by row.
"""
from __future__ import annotations

import os
from typing import NamedTuple

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

# SYS_STATUS sensor bits (MAV_SYS_STATUS_SENSOR): gyro, accel, mag, baro, GPS,
# angular rate control, attitude, yaw position, z/altitude, xy position, motor outputs, AHRS
SENSORS_PRESENT = (1 | 2 | 4 | 8 | 32 | 1024 | 2048 | 4096 | 8192 | 16384 | 32768 | 2097152)
MAV_LANDED_STATE_ON_GROUND, MAV_LANDED_STATE_IN_AIR = 1, 2
MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_LANDING = 3, 4
MAV_VTOL_STATE_MC = 3


class Packed(NamedTuple):
    """One message as its payload in pymavlink's wire layout (untrimmed)."""

    msg_id: int
    crc_extra: int
    payload: bytes


def _packed(cls, *fields) -> Packed:
    """``cls``'s payload of ``fields``; only for messages whose wire order is their
    declaration order (no field reordering by size; checked in the tests)."""
    return Packed(cls.id, cls.crc_extra, cls.unpacker.pack(*fields))


class TelemetrySnapshot:
    """Per-frame telemetry of all vehicles, one row per vehicle (plain Python lists).

    ``floats[i]`` / ``ints[i]`` are vehicle i's numbers, laid out by the
    ``F_*`` / ``I_*`` columns below (slices for vectors).
    """

    __slots__ = ("time_boot_ms", "time_usec", "floats", "ints")

    def __init__(self, time_boot_ms: int, time_usec: int, floats: list, ints: list):
        self.time_boot_ms, self.time_usec, self.floats, self.ints = (time_boot_ms, time_usec,
                                                                     floats, ints)


# float columns: LOCAL_POSITION_NED position / velocity (m, m/s, home tangent plane),
# NED/FRD ZYX Euler angles (rad), FRD body rates (rad/s), NED/FRD quaternion (wxyz),
# ground speed, climb rate (m/s), AMSL altitude (m)
F_P_NED, F_V_NED, F_EULER, F_OMEGA, F_Q = (slice(0, 3), slice(3, 6), slice(6, 9),
                                           slice(9, 12), slice(12, 16))
F_GROUNDSPEED, F_CLIMB, F_ALT_AMSL, N_FLOAT_COLS = 16, 17, 18, 19
# int columns: lat, lon (1e-7 deg), AMSL / home-relative altitude (mm), NED velocity (cm/s),
# heading (cdeg), throttle (%)
I_LAT, I_LON, I_ALT, I_REL_ALT, I_V_NED, I_HDG, I_THROTTLE, N_INT_COLS = (
    0, 1, 2, 3, slice(4, 7), 7, 8, 9)


def heartbeat(base_mode: int, custom_mode: int, system_status: int, autopilot: int):
    return mavlink.MAVLink_heartbeat_message(2, autopilot, base_mode, custom_mode, system_status, 3)


SENSOR_GPS, SENSOR_GEOFENCE, SENSOR_PREARM_CHECK = 32, 1 << 20, 1 << 28


def sys_status(present: int, enabled: int, health: int):
    """SYS_STATUS with the flavour's sensor bit masks (``Flavour.sys_status_bits``)."""
    return mavlink.MAVLink_sys_status_message(present, enabled, health, 150,
                                              16200, 500, 90, 0, 0, 0, 0, 0, 0, 0, 0, 0)


def attitude(s: TelemetrySnapshot, i: int) -> Packed:
    f = s.floats[i]
    return _packed(mavlink.MAVLink_attitude_message, s.time_boot_ms, *f[F_EULER], *f[F_OMEGA])


def attitude_quaternion(s: TelemetrySnapshot, i: int) -> Packed:
    f = s.floats[i]
    return _packed(mavlink.MAVLink_attitude_quaternion_message, s.time_boot_ms, *f[F_Q],
                   *f[F_OMEGA], 0.0, 0.0, 0.0, 0.0)   # repr_offset_q: none


def local_position_ned(s: TelemetrySnapshot, i: int) -> Packed:
    f = s.floats[i]
    return _packed(mavlink.MAVLink_local_position_ned_message, s.time_boot_ms, *f[F_P_NED],
                   *f[F_V_NED])


def global_position_int(s: TelemetrySnapshot, i: int) -> Packed:
    k = s.ints[i]
    return _packed(mavlink.MAVLink_global_position_int_message, s.time_boot_ms, k[I_LAT],
                   k[I_LON], k[I_ALT], k[I_REL_ALT], *k[I_V_NED], k[I_HDG])


_ATT = mavlink.MAVLink_attitude_message
_ATT_Q = mavlink.MAVLink_attitude_quaternion_message
_LPOS = mavlink.MAVLink_local_position_ned_message
_GPOS = mavlink.MAVLink_global_position_int_message


def _attitude_payload(s: TelemetrySnapshot, i: int, _pack=_ATT.unpacker.pack) -> bytes:
    f = s.floats[i]
    return _pack(s.time_boot_ms, f[6], f[7], f[8], f[9], f[10], f[11])


def _attitude_quaternion_payload(s: TelemetrySnapshot, i: int,
                                 _pack=_ATT_Q.unpacker.pack) -> bytes:
    f = s.floats[i]
    return _pack(s.time_boot_ms, f[12], f[13], f[14], f[15], f[9], f[10], f[11],
                 0.0, 0.0, 0.0, 0.0)


def _local_position_ned_payload(s: TelemetrySnapshot, i: int, _pack=_LPOS.unpacker.pack) -> bytes:
    f = s.floats[i]
    return _pack(s.time_boot_ms, f[0], f[1], f[2], f[3], f[4], f[5])


def _global_position_int_payload(s: TelemetrySnapshot, i: int, _pack=_GPOS.unpacker.pack) -> bytes:
    k = s.ints[i]
    return _pack(s.time_boot_ms, k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7])


#: The high-rate telemetry as payload builders: msg id -> (crc_extra, fn(snapshot, i) ->
#: untrimmed payload bytes), the same bytes as the ``Packed`` builders above (column
#: indices written out: F_EULER 6:9, F_OMEGA 9:12, F_Q 12:16, F_P_NED 0:3, F_V_NED 3:6;
#: I_LAT..I_HDG 0..7), for ``MavlinkChannel.encode_payload``.
PAYLOADS = {
    _ATT.id: (_ATT.crc_extra, _attitude_payload),
    _ATT_Q.id: (_ATT_Q.crc_extra, _attitude_quaternion_payload),
    _LPOS.id: (_LPOS.crc_extra, _local_position_ned_payload),
    _GPOS.id: (_GPOS.crc_extra, _global_position_int_payload),
}


def vfr_hud(s: TelemetrySnapshot, i: int):
    f, k = s.floats[i], s.ints[i]
    return mavlink.MAVLink_vfr_hud_message(f[F_GROUNDSPEED], f[F_GROUNDSPEED], k[I_HDG] // 100,
                                           k[I_THROTTLE], f[F_ALT_AMSL], f[F_CLIMB])


def gps_global_origin(home_lla_e7mm: tuple[int, int, int], time_usec: int):
    lat, lon, alt = home_lla_e7mm
    return mavlink.MAVLink_gps_global_origin_message(lat, lon, alt, time_usec)


def home_position(home_lla_e7mm: tuple[int, int, int], time_usec: int):
    """Home is the EKF origin: local position (0, 0, 0)."""
    lat, lon, alt = home_lla_e7mm
    return mavlink.MAVLink_home_position_message(lat, lon, alt, 0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0),
                                                 0.0, 0.0, 0.0, time_usec)


def extended_sys_state(landed_state: int):
    return mavlink.MAVLink_extended_sys_state_message(MAV_VTOL_STATE_MC, landed_state)


def attitude_target(time_boot_ms: int, q_ned_frd, throttle: float):
    return mavlink.MAVLink_attitude_target_message(time_boot_ms, 7, q_ned_frd, 0.0, 0.0, 0.0,
                                                   throttle)


def autopilot_version(capabilities: int, flight_sw_version: int, uid: int):
    return mavlink.MAVLink_autopilot_version_message(
        capabilities, flight_sw_version, 0, 0, 0, (0,) * 8, (0,) * 8, (0,) * 8, 0, 0, uid,
        (0,) * 18)


def timesync_reply(now_ns: int, ts1: int):
    return mavlink.MAVLink_timesync_message(now_ns, ts1)


def statustext(severity: int, text: str):
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50], 0, 0)


def command_ack(command: int, result: int, target_system: int, target_component: int):
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, target_system,
                                               target_component)


def param_value(param_id: str, value: float, mav_type: int, count: int, index: int):
    return mavlink.MAVLink_param_value_message(param_id.encode("ascii"), value, mav_type, count,
                                               index)
