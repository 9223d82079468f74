"""Command protocol (COMMAND_LONG/INT -> COMMAND_ACK), modes, parameters, timesync.

https://mavlink.io/en/services/command.html, .../parameter.html,
.../timesync.html. Results follow the flavour (PX4 tends to DENIED, ArduPilot
to FAILED for refusals); unknown commands get MAV_RESULT_UNSUPPORTED.
Handlers take ``(vehicle, link, msg)``; replies go to the asking link, state
changes (PARAM_VALUE after a set) to every link.
"""
from __future__ import annotations

import math

from sitl_bridge import packets
from sitl_bridge.flavours import (AUTOPILOT_VERSION, GPS_GLOBAL_ORIGIN, HOME_POSITION,
                                  MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED,
                                  MAV_RESULT_UNSUPPORTED)

CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_DO_SET_MODE = 21, 22, 176
CMD_ARM_DISARM, CMD_GET_HOME_POSITION = 400, 410
CMD_SET_MESSAGE_INTERVAL, CMD_REQUEST_MESSAGE, CMD_REQUEST_CAPABILITIES = 511, 512, 520
FORCE_DISARM_MAGIC = 21196
SEV_WARNING, SEV_INFO = 4, 6


def _ack(v, link, msg, command, result):
    link.send(packets.command_ack(command, result, msg.get_srcSystem(), msg.get_srcComponent()))


def on_command_long(v, link, msg):
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return
    p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    _ack(v, link, msg, msg.command, run_command(v, link, msg.command, p))


def on_command_int(v, link, msg):
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return
    p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
    _ack(v, link, msg, msg.command, run_command(v, link, msg.command, p))


def run_command(v, link, command: int, p: tuple) -> int:
    f = v.flavour
    if command == CMD_ARM_DISARM:
        return _arm_disarm(v, p)
    if command == CMD_DO_SET_MODE:
        if not all(math.isfinite(x) for x in p[:3]):
            v.drop("invalid_field", "DO_SET_MODE params")
            return MAV_RESULT_DENIED
        return request_mode(v, f.mode_from_do_set_mode(p[0], p[1], p[2]))
    if command == CMD_NAV_TAKEOFF:
        return _takeoff(v, p[6])
    if command == CMD_NAV_LAND:
        if not v.armed or v.landed:
            return MAV_RESULT_DENIED if f.name == "px4" else MAV_RESULT_FAILED
        v.set_mode("AUTO.LAND" if f.name == "px4" else "LAND")
        return MAV_RESULT_ACCEPTED
    if command == CMD_SET_MESSAGE_INTERVAL:
        if not math.isfinite(p[0]) or not math.isfinite(p[1]):
            v.drop("invalid_field", "SET_MESSAGE_INTERVAL params")
            return MAV_RESULT_DENIED
        ok = link.streams.set_interval(int(p[0]), p[1], v.t_s)
        return MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED
    if command in (CMD_REQUEST_MESSAGE, CMD_REQUEST_CAPABILITIES, CMD_GET_HOME_POSITION):
        msg_id = {CMD_REQUEST_CAPABILITIES: AUTOPILOT_VERSION,
                  CMD_GET_HOME_POSITION: 242}.get(command, p[0])
        if not math.isfinite(msg_id):
            v.drop("invalid_field", "REQUEST_MESSAGE id")
            return MAV_RESULT_DENIED
        reply = v.bridge.message_for(v, int(msg_id))
        if reply is None and int(msg_id) in (HOME_POSITION, GPS_GLOBAL_ORIGIN):
            return MAV_RESULT_FAILED        # not set yet (before the emulated EKF is ready)
        if reply is None:
            return MAV_RESULT_UNSUPPORTED
        link.send(reply)
        return MAV_RESULT_ACCEPTED
    v.drop("unsupported_command", str(command))
    return MAV_RESULT_UNSUPPORTED


def _arm_disarm(v, p) -> int:
    f = v.flavour
    refused = f.arm_refused_result
    if p[0] == 1.0:
        if v.armed:
            return MAV_RESULT_ACCEPTED
        if not v.ready():
            v.statustext(SEV_WARNING, f.not_ready_text, "arm")
            return refused
        if not f.modes[v.mode].armable:
            v.statustext(SEV_WARNING, f.mode_not_armable_text, "arm")
            return refused
        why = f.arm_refusal(v)
        if why is not None:
            v.statustext(SEV_WARNING, why, "arm")
            return refused
        v.arm()
        return MAV_RESULT_ACCEPTED
    if p[0] == 0.0:
        if v.armed and not v.landed and p[1] != FORCE_DISARM_MAGIC:
            v.statustext(SEV_WARNING, f.in_air_disarm_text, "disarm")
            return refused
        v.disarm("command")
        return MAV_RESULT_ACCEPTED
    v.drop("invalid_field", f"ARM_DISARM param1={p[0]}")
    return MAV_RESULT_DENIED


def request_mode(v, mode: str | None) -> int:
    f = v.flavour
    if mode is None:
        return MAV_RESULT_UNSUPPORTED if f.name == "px4" else MAV_RESULT_FAILED
    if mode == "OFFBOARD" and not f.offboard_available(v):
        v.statustext(SEV_WARNING, "Switching to Offboard is currently not available", "offb")
        return MAV_RESULT_DENIED
    if mode == "AUTO.TAKEOFF":
        return _takeoff(v, math.nan)
    v.in_failsafe = False
    v.set_mode(mode)
    return MAV_RESULT_ACCEPTED


def _takeoff(v, alt_param: float) -> int:
    """PX4: param7 is AMSL (NaN: MIS_TAKEOFF_ALT above home); ArduPilot: metres above home."""
    f = v.flavour
    home_z = float(v.home_enu_m[2])
    if f.name == "px4":
        if not v.armed:
            v.statustext(SEV_WARNING, "Takeoff denied: disarmed", "tko")
            return MAV_RESULT_DENIED
        home_alt = v.bridge.home_lla[v.index][2]
        rel = v.params["MIS_TAKEOFF_ALT"] if not math.isfinite(alt_param) else alt_param - home_alt
        v.set_mode("AUTO.TAKEOFF")
        v.takeoff_z_enu_m = home_z + max(rel, 0.5)
        return MAV_RESULT_ACCEPTED
    if v.mode not in ("GUIDED", "GUIDED_NOGPS") or not v.armed or not v.landed:
        return MAV_RESULT_FAILED
    if not math.isfinite(alt_param) or not 0.0 < alt_param < 1000.0:
        v.drop("invalid_field", "takeoff altitude")
        return MAV_RESULT_FAILED
    v.hold_here()
    v.takeoff_z_enu_m = home_z + alt_param
    return MAV_RESULT_ACCEPTED


def on_set_mode(v, link, msg):
    """SET_MODE (#11), deprecated but still sent by some GCSes/pymavlink."""
    if msg.target_system != v.sysid:
        v.drop("wrong_target")
        return
    f = v.flavour
    if f.name == "px4":
        cm = msg.custom_mode
        mode = f.mode_from_do_set_mode(msg.base_mode, (cm >> 16) & 0xFF, (cm >> 24) & 0xFF)
    else:
        mode = f.mode_from_do_set_mode(msg.base_mode, msg.custom_mode, 0)
    result = request_mode(v, mode)
    link.send(packets.command_ack(11, result, msg.get_srcSystem(), msg.get_srcComponent()))


def _param_value(v, name):
    return packets.param_value(*v.params.wire(name))


def on_param_request_list(v, link, msg):
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return
    for name in v.params.names():
        link.send(_param_value(v, name))


def on_param_request_read(v, link, msg):
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return
    names = v.params.names()
    if msg.param_index >= 0:
        if msg.param_index >= len(names):
            v.drop("unknown_param", str(msg.param_index))
            return
        name = names[msg.param_index]
    else:
        name = _param_name(msg.param_id)
        if v.params.definition(name) is None:
            v.drop("unknown_param", name)
            return
    link.send(_param_value(v, name))


def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.rstrip("\x00")


def on_param_set(v, link, msg):
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return
    name = _param_name(msg.param_id)
    if v.params.definition(name) is None:
        v.drop("unknown_param", name)
        return
    if not v.params.set_from_wire(name, msg.param_value, msg.param_type):
        v.drop("invalid_field", f"PARAM_SET {name}={msg.param_value}")
        v.statustext(SEV_WARNING, f"Param {name}: value rejected", "param")
        link.send(_param_value(v, name))   # the unchanged value: the GCS sees it did not take
        return
    v.broadcast(_param_value(v, name))


def on_request_data_stream(v, link, msg):
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return
    if not link.streams.set_group(msg.req_stream_id, float(msg.req_message_rate),
                                  bool(msg.start_stop), v.t_s):
        v.drop("unsupported_stream", str(msg.req_stream_id))


def on_timesync(v, link, msg):
    """TIMESYNC request (tc1 == 0): reply with our boot time in ns and their ts1."""
    if msg.tc1 == 0:
        link.send(packets.timesync_reply(int(v.t_s * 1e9), msg.ts1))


FTP_ACK, FTP_NAK, FTP_ERR_FILE_NOT_FOUND = 128, 129, 10


def on_file_transfer_protocol(v, link, msg):
    """MAVLink FTP (#110): no file system here. Sessions reset with ACK, everything
    else NAK FileNotFound, so a GCS (MAVProxy's @PARAM/param.pck) falls back at once."""
    if msg.target_system not in (0, v.sysid) or msg.target_component not in (0, 1):
        v.drop("wrong_target")
        return
    req = bytes(msg.payload)
    seq, session, opcode = req[0] | (req[1] << 8), req[2], req[3]
    reply = bytearray(251)
    reply[0], reply[1] = (seq + 1) & 0xFF, ((seq + 1) >> 8) & 0xFF
    reply[2], reply[5] = session, opcode
    if opcode in (1, 2):      # TerminateSession, ResetSessions
        reply[3] = FTP_ACK
    else:
        reply[3], reply[4], reply[12] = FTP_NAK, 1, FTP_ERR_FILE_NOT_FOUND
    link.send(packets.mavlink.MAVLink_file_transfer_protocol_message(
        0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)))


HANDLERS = {
    110: on_file_transfer_protocol,
    76: on_command_long, 75: on_command_int, 11: on_set_mode,
    21: on_param_request_list, 20: on_param_request_read, 23: on_param_set,
    66: on_request_data_stream, 111: on_timesync,
}
