"""One MAVLink 2 conversation of one vehicle: encoder, parser, counters.

A channel owns the sequence number of its link (MAVLink: per link), packs
messages from ``packets`` with the vehicle's sysid/compid (pymavlink messages
through pymavlink, ``packets.Packed`` payloads through :func:`frame_v2`),
bundles them into datagrams for UDP (PX4 also packs several messages into one
datagram), and parses incoming bytes robustly: anything that does not decode
is returned as a drop reason, never raised. With signing on
(:meth:`MavlinkChannel.set_signing`, see ``sitl_bridge.signing``) every frame
sent is signed and frames that fail the check are left out of ``decode``'s
messages, their reasons in ``take_rejected``.
"""
from __future__ import annotations

from sitl_bridge.packets import Packed, mavlink
from swarmctl.link.signing import IFLAG_SIGNED, Signing
from swarmctl.link.fastwire import frame_payload
from swarmctl.link.wire import MavlinkDecoder

MAX_DATAGRAM_BYTES = 1400
AUTOPILOT_COMPONENT = 1
def frame_v2(p: Packed, seq: int, sysid: int, compid: int, incompat_flags: int = 0) -> bytes:
    """:func:`frame_payload` of a :class:`packets.Packed`."""
    return frame_payload(p.msg_id, p.crc_extra, p.payload, seq, sysid, compid, incompat_flags)


class MavlinkChannel:
    def __init__(self, sysid: int, compid: int = AUTOPILOT_COMPONENT):
        self._encoder = mavlink.MAVLink(None, sysid, compid)
        self._decoder = MavlinkDecoder(mavlink)
        self._pending: list[bytes] = []
        self.tx_msgs = 0
        self.signing: Signing | None = None
        self._rejected: list[str] = []

    def set_signing(self, signing: Signing | None) -> None:
        """Sign and check with ``signing`` from now on (None: neither)."""
        self.signing = signing
        enc = self._encoder
        if signing is None:
            enc.signing.sign_outgoing = False
            enc.signing.secret_key = None
        else:
            signing.attach(enc)

    # --- out ----------------------------------------------------------------
    def encode(self, msg) -> None:
        """Queue one message (pymavlink message or ``packets.Packed``) with the next seq."""
        enc = self._encoder
        sg = self.signing
        if type(msg) is Packed:
            if sg is None:
                self._pending.append(frame_v2(msg, enc.seq, enc.srcSystem, enc.srcComponent))
            else:
                self._pending.append(sg.sign(frame_v2(msg, enc.seq, enc.srcSystem,
                                                      enc.srcComponent, IFLAG_SIGNED)))
        else:
            if sg is not None:
                sg.before_pack(enc)
            self._pending.append(msg.pack(enc))
        enc.seq = (enc.seq + 1) & 0xFF
        self.tx_msgs += 1

    def encode_payload(self, msg_id: int, crc_extra: int, payload: bytes) -> None:
        """Queue one message given as its untrimmed payload (the per-frame telemetry):
        what :meth:`encode` does with ``Packed(msg_id, crc_extra, payload)``."""
        enc = self._encoder
        seq = enc.seq
        sg = self.signing
        if sg is None:
            self._pending.append(frame_payload(msg_id, crc_extra, payload, seq, enc.srcSystem,
                                               enc.srcComponent))
        else:
            self._pending.append(sg.sign(frame_payload(msg_id, crc_extra, payload, seq,
                                                       enc.srcSystem, enc.srcComponent,
                                                       IFLAG_SIGNED)))
        enc.seq = (seq + 1) & 0xFF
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
        (see :class:`swarmctl.link.wire.MavlinkDecoder`); with signing on, only
        the frames that pass its check."""
        msgs, bad = self._decoder.decode(data, datagram)
        sg = self.signing
        if sg is None or not msgs:
            return msgs, bad
        kept = []
        for m in msgs:
            why = sg.check(m.get_msgbuf(), m.get_msgId(), m.get_srcSystem(), m.get_srcComponent())
            if why is None:
                kept.append(m)
            else:
                self._rejected.append(why)
        return kept, bad

    def take_rejected(self) -> list[str]:
        """Signing reject reasons since the last call."""
        out, self._rejected = self._rejected, []
        return out
