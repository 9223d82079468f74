"""Pure builders of the MAVLink messages an autopilot sends (common.xml).

No I/O and no sequence numbers: each function returns a pymavlink message
object; ``channel.MavlinkChannel`` encodes it for one link. Telemetry comes
from a :class:`TelemetrySnapshot`, computed once per frame for all vehicles
(vectorised, via ``swarmctl.frames``) and read here row by row.
"""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

# SYS_STATUS sensor bits (MAV_SYS_STATUS_SENSOR): gyro, accel, mag, baro, GPS,
# angular rate control, attitude, yaw position, z/altitude, xy position, motor outputs, AHRS
SENSORS_PRESENT = (1 | 2 | 4 | 8 | 32 | 1024 | 2048 | 4096 | 8192 | 16384 | 32768 | 2097152)
MAV_LANDED_STATE_ON_GROUND, MAV_LANDED_STATE_IN_AIR = 1, 2
MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_LANDING = 3, 4
MAV_VTOL_STATE_MC = 3


class TelemetrySnapshot:
    """Per-frame telemetry columns (Python lists, one entry per vehicle)."""

    __slots__ = ("time_boot_ms", "time_usec", "lat_e7", "lon_e7", "alt_mm", "rel_alt_mm",
                 "v_ned_cms", "hdg_cdeg", "p_local_ned_m", "v_local_ned_mps", "euler_ned_frd_rad",
                 "omega_frd_rps", "q_ned_frd", "groundspeed_mps", "climb_mps", "alt_amsl_m",
                 "throttle_pct")

    def __init__(self, **cols):
        for k in self.__slots__:
            setattr(self, k, cols[k])


def heartbeat(base_mode: int, custom_mode: int, system_status: int, autopilot: int):
    return mavlink.MAVLink_heartbeat_message(2, autopilot, base_mode, custom_mode, system_status, 3)


def sys_status(healthy: bool):
    health = SENSORS_PRESENT if healthy else SENSORS_PRESENT & ~32
    return mavlink.MAVLink_sys_status_message(SENSORS_PRESENT, SENSORS_PRESENT, health, 150,
                                              16200, 500, 90, 0, 0, 0, 0, 0, 0, 0, 0, 0)


def attitude(s: TelemetrySnapshot, i: int):
    e, w = s.euler_ned_frd_rad[i], s.omega_frd_rps[i]
    return mavlink.MAVLink_attitude_message(s.time_boot_ms, e[0], e[1], e[2], w[0], w[1], w[2])


def attitude_quaternion(s: TelemetrySnapshot, i: int):
    q, w = s.q_ned_frd[i], s.omega_frd_rps[i]
    return mavlink.MAVLink_attitude_quaternion_message(s.time_boot_ms, q[0], q[1], q[2], q[3],
                                                       w[0], w[1], w[2], (0, 0, 0, 0))


def local_position_ned(s: TelemetrySnapshot, i: int):
    p, v = s.p_local_ned_m[i], s.v_local_ned_mps[i]
    return mavlink.MAVLink_local_position_ned_message(s.time_boot_ms, p[0], p[1], p[2],
                                                      v[0], v[1], v[2])


def global_position_int(s: TelemetrySnapshot, i: int):
    v = s.v_ned_cms[i]
    return mavlink.MAVLink_global_position_int_message(
        s.time_boot_ms, s.lat_e7[i], s.lon_e7[i], s.alt_mm[i], s.rel_alt_mm[i],
        v[0], v[1], v[2], s.hdg_cdeg[i])


def vfr_hud(s: TelemetrySnapshot, i: int):
    return mavlink.MAVLink_vfr_hud_message(s.groundspeed_mps[i], s.groundspeed_mps[i],
                                           s.hdg_cdeg[i] // 100, s.throttle_pct[i],
                                           s.alt_amsl_m[i], s.climb_mps[i])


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
