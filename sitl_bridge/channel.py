"""One MAVLink 2 conversation of one vehicle: encoder, parser, counters.

A channel owns the sequence number of its link (MAVLink: per link), packs
messages from ``packets`` with the vehicle's sysid/compid (pymavlink messages
through pymavlink, ``packets.Packed`` payloads through :func:`frame_v2`),
bundles them into datagrams for UDP (PX4 also packs several messages into one
datagram), and parses incoming bytes robustly: anything that does not decode
is returned as a drop reason, never raised.
"""
from __future__ import annotations

import struct

from sitl_bridge.packets import Packed, mavlink
from swarmctl.link.wire import MavlinkDecoder

MAX_DATAGRAM_BYTES = 1400
AUTOPILOT_COMPONENT = 1
_V2_HEADER = struct.Struct("<BBBBBBHB")   # after the magic: len, flags x2, seq, sys, comp, id
_CRC = struct.Struct("<H")


def frame_v2(p: Packed, seq: int, sysid: int, compid: int) -> bytes:
    """The MAVLink 2 frame of a packed payload, byte for byte as pymavlink's
    ``MAVLink_message._pack`` builds it: trailing zero bytes of the payload
    trimmed (at least one kept), CRC-16/MCRF4XX over header, payload and the
    message's CRC extra; unsigned (the bridge does not sign)."""
    payload = p.payload.rstrip(b"\0") or p.payload[:1]
    head = _V2_HEADER.pack(len(payload), 0, 0, seq, sysid, compid, p.msg_id & 0xFFFF,
                           p.msg_id >> 16)
    body = head + payload
    crc = mavlink.x25crc(body + bytes((p.crc_extra,))).crc
    return b"\xfd" + body + _CRC.pack(crc)


class MavlinkChannel:
    def __init__(self, sysid: int, compid: int = AUTOPILOT_COMPONENT):
        self._encoder = mavlink.MAVLink(None, sysid, compid)
        self._decoder = MavlinkDecoder(mavlink)
        self._pending: list[bytes] = []
        self.tx_msgs = 0

    # --- out ----------------------------------------------------------------
    def encode(self, msg) -> None:
        """Queue one message (pymavlink message or ``packets.Packed``) with the next seq."""
        enc = self._encoder
        if type(msg) is Packed:
            self._pending.append(frame_v2(msg, enc.seq, enc.srcSystem, enc.srcComponent))
        else:
            self._pending.append(msg.pack(enc))
        enc.seq = (enc.seq + 1) & 0xFF
        self.tx_msgs += 1

    def has_pending(self) -> bool:
        return bool(self._pending)

    def take_stream(self) -> bytes:
        out = b"".join(self._pending)
        self._pending.clear()
        return out

    def take_datagrams(self) -> list[bytes]:
        """Pending messages packed into datagrams of at most ~1400 bytes."""
        grams, cur, size = [], [], 0
        for m in self._pending:
            if size + len(m) > MAX_DATAGRAM_BYTES and cur:
                grams.append(b"".join(cur))
                cur, size = [], 0
            cur.append(m)
            size += len(m)
        if cur:
            grams.append(b"".join(cur))
        self._pending.clear()
        return grams

    # --- in -----------------------------------------------------------------
    def decode(self, data: bytes, datagram: bool = False) -> tuple[list, int]:
        """Messages parsed from ``data`` and the number of undecodable frames
        (see :class:`swarmctl.link.wire.MavlinkDecoder`)."""
        return self._decoder.decode(data, datagram)
