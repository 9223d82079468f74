"""MAVLink 2 signing of an emulated autopilot, as PX4 and ArduPilot do it.

An autopilot with a key (``VehicleSpec.signing_key``, or one given by
SETUP_SIGNING) signs everything it sends and drops what it hears unsigned or
badly signed (``swarmctl.link.signing.Signing``: the MAVLink C library's
checks, one timestamp stream per link id, sysid and compid), except the
messages its firmware lets in unsigned:

* PX4 (``src/modules/mavlink/mavlink_sign_control.cpp``, ``unsigned_messages``):
  RADIO_STATUS, ADSB_VEHICLE, COLLISION;
* ArduPilot (``libraries/GCS_MAVLink/GCS_Signing.cpp``, ``accept_list`` of
  ``accept_unsigned_callback``): RADIO_STATUS, RADIO. ArduPilot also takes
  everything on channel 0 (USB on a flight controller); the bridge has no USB
  link, so that exception is not emulated.

SETUP_SIGNING (#256) addressed to the vehicle sets the key and the timestamp
(a key of zeros with timestamp 0 turns signing off). With signing on, it only
gets here signed with the current key (it is not on either list), so a key is
changed or removed only by whoever holds it; with signing off, the first one
wins (trust on first use, as both autopilots). While armed it is refused, as
ArduPilot does ("ERROR: Won't setup signing when armed"), for both flavours.
"""
from __future__ import annotations

import logging

from swarmctl.link.signing import Signing, timestamp_now

log = logging.getLogger("sitl_bridge.signing")

MSG_RADIO_STATUS, MSG_RADIO, MSG_ADSB_VEHICLE, MSG_COLLISION = 109, 166, 246, 247
UNSIGNED_OK = {"px4": frozenset({MSG_RADIO_STATUS, MSG_ADSB_VEHICLE, MSG_COLLISION}),
               "ardupilot": frozenset({MSG_RADIO_STATUS, MSG_RADIO})}
SEV_ERROR, SEV_INFO = 3, 6


def link_signing(vehicle, link_id: int, timestamp: int = 0) -> Signing | None:
    """The signing state of one of ``vehicle``'s links (None: signing off)."""
    key = vehicle.signing_key
    if key is None:
        return None
    sg = Signing(key, link_id=link_id, accept_unsigned=UNSIGNED_OK[vehicle.flavour.name].__contains__)
    sg.timestamp = max(sg.timestamp, int(timestamp))
    return sg


def set_key(vehicle, key: bytes | None, timestamp: int = 0) -> None:
    """Give the vehicle a key (None: signing off) on all its links at once."""
    vehicle.signing_key = key
    for i, link in enumerate(vehicle.links):
        link.channel.set_signing(link_signing(vehicle, i, timestamp))


def on_setup_signing(vehicle, link, msg) -> None:
    """SETUP_SIGNING (#256): see the module docstring."""
    if msg.target_system != vehicle.sysid:
        vehicle.drop("wrong_target")
        return
    if vehicle.armed:
        vehicle.drop("setup_signing_armed")
        vehicle.statustext(SEV_ERROR, "ERROR: Won't setup signing when armed", "signing")
        return
    key = bytes(msg.secret_key)
    if not any(key) and msg.initial_timestamp == 0:
        set_key(vehicle, None)
        log.info("vehicle %d: signing off (SETUP_SIGNING with a blank key)", vehicle.id)
        return
    set_key(vehicle, key, max(int(msg.initial_timestamp), timestamp_now()))
    log.info("vehicle %d: signing key set by SETUP_SIGNING", vehicle.id)
