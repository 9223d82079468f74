"""A minimal GCS/offboard client for in-process tests (pymavlink's generated dialect)."""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

GCS_SYSID, GCS_COMPID = 245, 190
LEVEL_Q = (1.0, 0.0, 0.0, 0.0)


class Client:
    """Packs messages for a bridge link and parses what the vehicle sent back."""

    def __init__(self, link, target_system: int):
        self.link = link
        self.target = target_system
        self.enc = mavlink.MAVLink(None, GCS_SYSID, GCS_COMPID)
        self.dec = mavlink.MAVLink(None, 0, 0)
        self.dec.robust_parsing = True
        self.inbox: list = []

    def pack(self, msg) -> bytes:
        b = msg.pack(self.enc)
        self.enc.seq = (self.enc.seq + 1) & 0xFF
        return b

    def send(self, msg) -> None:
        self.link.to_vehicle(self.pack(msg))

    def poll(self) -> list:
        msgs = self.dec.parse_buffer(self.link.drain()) or []
        msgs = [m for m in msgs if m.get_type() != "BAD_DATA"]
        self.inbox.extend(msgs)
        return msgs

    def of_type(self, name: str) -> list:
        self.poll()
        return [m for m in self.inbox if m.get_type() == name]

    def clear(self) -> None:
        self.poll()
        self.inbox.clear()

    # messages ----------------------------------------------------------------
    def attitude_target_msg(self, q=LEVEL_Q, thrust=0.5, type_mask=7, target=None, t_ms=0):
        return mavlink.MAVLink_set_attitude_target_message(
            t_ms, self.target if target is None else target, 1, type_mask, q, 0.0, 0.0, 0.0, thrust)

    def attitude_target(self, **kw) -> None:
        self.send(self.attitude_target_msg(**kw))

    def command(self, command: int, *params: float, target=None) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(
            self.target if target is None else target, 1, command, 0, *p))

    def last_ack(self, command: int):
        acks = [m for m in self.of_type("COMMAND_ACK") if m.command == command]
        return acks[-1].result if acks else None

    def param_set(self, name: str, value: float, mav_type: int = 9) -> None:
        self.send(mavlink.MAVLink_param_set_message(self.target, 1, name.encode(), value, mav_type))

    def arm(self) -> None:
        self.command(400, 1.0)

    def set_mode_px4_offboard(self) -> None:
        self.command(176, 1.0, 6.0, 0.0)

    def set_mode_ardupilot(self, custom_mode: int) -> None:
        self.command(176, 1.0, float(custom_mode))


POSITION_ONLY_MASK = 8 | 16 | 32 | 64 | 128 | 256 | 2048   # velocity, acceleration, yaw rate ignored


def position_target_global_int(target, lat_deg, lon_deg, alt_m, frame=6, yaw_rad=0.0,
                               type_mask=POSITION_ONLY_MASK):
    return mavlink.MAVLink_set_position_target_global_int_message(
        0, target, 1, frame, type_mask, int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)),
        alt_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rad, 0.0)


def position_target_local_ned(target, x, y, z, frame=1, yaw_rad=0.0, type_mask=POSITION_ONLY_MASK):
    return mavlink.MAVLink_set_position_target_local_ned_message(
        0, target, 1, frame, type_mask, x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rad, 0.0)
