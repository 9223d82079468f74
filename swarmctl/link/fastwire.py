"""Whole MAVLink 2 frames -> pymavlink message objects without the byte-wise parser, and
the frame of a payload (:func:`frame_payload`) without a message object.

pymavlink's ``MAVLink.parse_buffer`` walks its state machine once per frame and
its ``decode`` recomputes, per message, where each declared field sits in the
wire tuple (fields are sent sorted by type size). :func:`decode_frames` does the
same work for a buffer that holds only whole, well-formed MAVLink 2 frames of
known message ids with good CRCs: header and CRC checked as ``decode`` checks
them (CRC-16/MCRF4XX over header and payload plus the message's CRC extra), the
trimmed payload zero-extended, the field layout of each message type computed
once. The message objects are built by the dialect's own classes with the same
``_header``, ``_msgbuf``, ``_payload``, ``_crc`` and ``_signed`` (False: the
parser holds no key; signatures are checked by the caller's ``Signing``) as
pymavlink's ``decode`` sets. Anything else -- a MAVLink 1 frame, garbage, a bad
CRC, an unknown id, a payload longer than its message, reserved incompat flags,
a frame cut short -- returns None and the caller hands the whole buffer to
pymavlink's robust parser, so bad input is counted exactly as before.
"""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import ardupilotmega as _mavlink

MAGIC_V2 = 0xFD
IFLAG_SIGNED = 0x01
SIGNATURE_LEN = 13
HEADER_LEN = 10       # magic, len, incompat, compat, seq, sysid, compid, msgid (3 bytes)


def _arranger(cls):
    """``wire tuple -> constructor arguments`` of message class ``cls``, as
    ``MAVLink.decode`` arranges them: each declared field at ``sum(lengths[:order])``
    of the tuple (wire order sorts by type size), an array as a list of its
    ``lengths[order]`` values, a char array as one bytes item stripped of its NULs.
    Built once per type as one expression of integer indices."""
    lengths = cls.lengths
    parts = []
    for k, order in enumerate(cls.orders):
        start, n = sum(lengths[:order]), lengths[order]
        if cls.fieldtypes[k] == "char":
            parts.append(f"t[{start}].rstrip(b'\\x00')")
        elif n == 1:
            parts.append(f"t[{start}]")
        else:
            parts.append("[" + ", ".join(f"t[{start + j}]" for j in range(n)) + "]")
    return eval("lambda t: (" + "".join(p + ", " for p in parts) + ")")  # noqa: S307


class FrameDecoder:
    """The per-message-type layout cache of one dialect (module) for :meth:`decode`."""

    def __init__(self, dialect) -> None:
        self._dialect = dialect
        self._map = dialect.mavlink_map
        self._header = dialect.MAVLink_header
        mcrf = getattr(dialect, "mcrf4xx", None)
        if mcrf is not None:
            self._crc = lambda buf: mcrf(buf, 0xFFFF)
        else:                                   # pymavlink's pure-Python fallback
            self._crc = lambda buf: dialect.x25crc(buf).crc
        self._types: dict[int, tuple | None] = {}

    def _layout(self, msg_id: int):
        """(class, crc_extra byte, unpacker, size, arranger) of ``msg_id``, or None."""
        try:
            return self._types[msg_id]
        except KeyError:
            pass
        cls = self._map.get(msg_id)
        entry = None if cls is None else (cls, bytes((cls.crc_extra,)), cls.unpacker,
                                          cls.unpacker.size, _arranger(cls))
        self._types[msg_id] = entry
        return entry

    def decode(self, data) -> list | None:
        """The messages of ``data`` if it is whole good MAVLink 2 frames only, else None."""
        n = len(data)
        i = 0
        out = []
        while i < n:
            if data[i] != MAGIC_V2 or i + HEADER_LEN > n:
                return None
            mlen = data[i + 1]
            incompat = data[i + 2]
            if incompat & ~IFLAG_SIGNED:
                return None
            sig = SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0
            end = i + HEADER_LEN + mlen + 2 + sig
            if end > n:
                return None
            msg_id = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            entry = self._layout(msg_id)
            if entry is None:
                return None
            cls, extra, unpacker, size, arrange = entry
            if mlen > size:
                return None
            body_end = i + HEADER_LEN + mlen
            crc = data[body_end] | (data[body_end + 1] << 8)
            if self._crc(bytes(data[i + 1:body_end]) + extra) != crc:
                return None
            payload = bytes(data[i + HEADER_LEN:body_end])
            if mlen < size:
                payload += bytes(size - mlen)
            m = cls(*arrange(unpacker.unpack(payload)))
            msgbuf = bytearray(data[i:end])
            m._signed = False
            m._msgbuf = msgbuf
            m._payload = msgbuf[6:-(2 + sig)]
            m._crc = crc
            m._header = self._header(msg_id, incompat, data[i + 3], mlen, data[i + 4],
                                     data[i + 5], data[i + 6])
            out.append(m)
            i = end
        return out


# --- framing: the encoder side -----------------------------------------------------------
_V2_HEADER = struct.Struct("<BBBBBBHB")   # after the magic: len, flags x2, seq, sys, comp, id
_CRC = struct.Struct("<H")


_EXTRA = [bytes((x,)) for x in range(256)]     # CRC extra as the byte the CRC runs over
_mcrf4xx = getattr(_mavlink, "mcrf4xx", None)    # pymavlink's C CRC (fastcrc) if it has it


def _crc16(buf: bytes) -> int:
    """CRC-16/MCRF4XX from 0xFFFF, as pymavlink's ``x25crc``."""
    return _mcrf4xx(buf, 0xFFFF) if _mcrf4xx is not None else _mavlink.x25crc(buf).crc


def frame_payload(msg_id: int, crc_extra: int, payload: bytes, seq: int, sysid: int,
                  compid: int, incompat_flags: int = 0) -> bytes:
    """The MAVLink 2 frame of an untrimmed payload, byte for byte as pymavlink's
    ``MAVLink_message._pack`` builds it: trailing zero bytes of the payload
    trimmed (at least one kept), CRC-16/MCRF4XX over header, payload and the
    message's CRC extra. With ``IFLAG_SIGNED`` in ``incompat_flags`` the
    signature block is still to be appended (``Signing.sign``)."""
    trimmed = payload.rstrip(b"\0") or payload[:1]
    body = _V2_HEADER.pack(len(trimmed), incompat_flags, 0, seq, sysid, compid,
                           msg_id & 0xFFFF, msg_id >> 16) + trimmed
    return b"\xfd" + body + _CRC.pack(_crc16(body + _EXTRA[crc_extra]))
