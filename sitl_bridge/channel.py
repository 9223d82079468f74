"""One MAVLink 2 conversation of one vehicle: encoder, parser, counters.

A channel owns the sequence number of its link (MAVLink: per link), packs
messages from ``packets`` with the vehicle's sysid/compid, bundles them into
datagrams for UDP (PX4 also packs several messages into one datagram), and
parses incoming bytes robustly: anything that does not decode is returned as
a drop reason, never raised.
"""
from __future__ import annotations

from sitl_bridge.packets import mavlink
from swarmctl.link.wire import MavlinkDecoder

MAX_DATAGRAM_BYTES = 1400
AUTOPILOT_COMPONENT = 1


class MavlinkChannel:
    def __init__(self, sysid: int, compid: int = AUTOPILOT_COMPONENT):
        self._encoder = mavlink.MAVLink(None, sysid, compid)
        self._decoder = MavlinkDecoder(mavlink)
        self._pending: list[bytes] = []
        self.tx_msgs = 0

    # --- out ----------------------------------------------------------------
    def encode(self, msg) -> None:
        enc = self._encoder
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
