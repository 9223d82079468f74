"""Mission protocol (https://mavlink.io/en/services/mission.html): download only.

The bridge has no mission, fence or rally storage; it answers the requests a
ground station makes on connect, as the autopilots do with nothing stored:

- MISSION_REQUEST_LIST (#43) -> MISSION_COUNT (#44) with the flavour's count
  for that mission_type (``Flavour.mission_count``: PX4 0 for mission, fence
  and rally; ArduPilot 1 for the mission, whose item 0 is always home, 0 for
  fence and rally). ``None`` (a type the autopilot does not list) ->
  MISSION_ACK UNSUPPORTED.
- MISSION_REQUEST_INT (#51) / MISSION_REQUEST (#40) -> MISSION_ITEM_INT (#73)
  / MISSION_ITEM (#39) for a stored item (ArduPilot's home), else MISSION_ACK
  INVALID_SEQUENCE.
- MISSION_CLEAR_ALL (#45) -> MISSION_ACK ACCEPTED (nothing to clear).
- MISSION_COUNT (#44) from a GCS starts an upload: MISSION_ACK DENIED and a
  STATUSTEXT (missions are not emulated).
- MISSION_ACK (#47) from a GCS ends its download: nothing to do.
"""
from __future__ import annotations

from sitl_bridge import packets

MAV_MISSION_ACCEPTED, MAV_MISSION_UNSUPPORTED = 0, 3
MAV_MISSION_INVALID_SEQUENCE, MAV_MISSION_DENIED = 13, 14
MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT = 0, 16
SEV_WARNING = 4
mavlink = packets.mavlink


def _ack(link, msg, result: int, mission_type: int) -> None:
    link.send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                  result, mission_type))


def _for_me(v, msg) -> bool:
    if not v.for_me(msg.target_system, msg.target_component):
        v.drop("wrong_target")
        return False
    return True


def on_request_list(v, link, msg) -> None:
    if not _for_me(v, msg):
        return
    count = v.flavour.mission_count(msg.mission_type)
    if count is None:
        _ack(link, msg, MAV_MISSION_UNSUPPORTED, msg.mission_type)
        return
    link.send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                    count, msg.mission_type))


def _item(v, link, msg, as_int: bool) -> None:
    if not _for_me(v, msg):
        return
    count = v.flavour.mission_count(msg.mission_type) or 0
    if not 0 <= msg.seq < count:
        _ack(link, msg, MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
        return
    # the only stored item of any flavour: ArduPilot's home, mission item 0
    lat, lon, alt = v.bridge.home_lla[v.index]
    x, y = (int(round(lat * 1e7)), int(round(lon * 1e7))) if as_int else (float(lat), float(lon))
    cls = mavlink.MAVLink_mission_item_int_message if as_int else mavlink.MAVLink_mission_item_message
    link.send(cls(msg.get_srcSystem(), msg.get_srcComponent(), msg.seq, MAV_FRAME_GLOBAL,
                  MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, x, y, float(alt),
                  msg.mission_type))


def on_request_int(v, link, msg) -> None:
    _item(v, link, msg, as_int=True)


def on_request(v, link, msg) -> None:
    _item(v, link, msg, as_int=False)


def on_clear_all(v, link, msg) -> None:
    if _for_me(v, msg):
        _ack(link, msg, MAV_MISSION_ACCEPTED, msg.mission_type)


def on_count(v, link, msg) -> None:
    if _for_me(v, msg):
        v.statustext(SEV_WARNING, "Mission upload denied: missions are not emulated", "mission")
        _ack(link, msg, MAV_MISSION_DENIED, msg.mission_type)


def on_ack(v, link, msg) -> None:
    """A GCS's ACK ending its download: nothing to do."""


HANDLERS = {43: on_request_list, 51: on_request_int, 40: on_request, 45: on_clear_all,
            44: on_count, 47: on_ack}
