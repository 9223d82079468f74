"""Standalone raw-pymavlink client (run as a subprocess by the integration test).

Drives an ArduPilot-flavoured vehicle the way one would drive ArduCopter SITL:
wait for HEARTBEAT, request GLOBAL_POSITION_INT, set GUID_OPTIONS=8, GUIDED,
arm (retried), stream SET_ATTITUDE_TARGET with thrust above hover, report the
climb as JSON on stdout.  Usage: pymavlink_guided_climb.py tcp:127.0.0.1:PORT
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402


def main(url: str) -> None:
    m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    hb = m.wait_heartbeat(timeout=10)
    out = {"autopilot": hb.autopilot, "sysid": m.target_system}
    m.mav.command_long_send(m.target_system, 1, 511, 0, 33, 50000, 0, 0, 0, 0, 0)
    m.mav.param_set_send(m.target_system, 1, b"GUID_OPTIONS", 8, 6)
    pv = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
    out["guid_options"] = pv.param_value if pv else None
    m.mav.command_long_send(m.target_system, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0)
    deadline = time.time() + 15
    while time.time() < deadline:
        m.mav.command_long_send(m.target_system, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", condition="COMMAND_ACK.command==400",
                           blocking=True, timeout=1)
        if ack and ack.result == 0:
            break
        time.sleep(0.5)
    out["armed"] = bool(ack and ack.result == 0)
    alts, end = [], time.time() + 3.0
    next_sp = 0.0
    while time.time() < end:
        now = time.time()
        if now >= next_sp:
            m.mav.set_attitude_target_send(int((now % 1000) * 1000), m.target_system, 1, 7,
                                           [1, 0, 0, 0], 0, 0, 0, 0.6)
            next_sp = now + 0.02
        msg = m.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=0.02)
        if msg is not None and msg.get_type() == "GLOBAL_POSITION_INT":
            alts.append(msg.relative_alt / 1000.0)
        if msg is not None and msg.get_type() == "HEARTBEAT":
            out["mode"] = mavutil.mode_string_v10(msg)
    out["alt_first_m"], out["alt_last_m"], out["n_pos"] = alts[0], alts[-1], len(alts)
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
