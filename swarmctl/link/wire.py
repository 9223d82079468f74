"""MAVLink bytes -> messages, robustly (pure; one parser per link direction).

Shared by the agent's :class:`swarmctl.link.channel.Channel` and the SITL
bridge's per-link channel, so both edges treat bad bytes the same way:
anything that does not decode is counted, never raised.
"""
from __future__ import annotations


class MavlinkDecoder:
    """Wraps a pymavlink ``MAVLink`` parser of ``dialect`` (robust parsing on).

    ``decode(data, datagram)`` returns ``(messages, bad_frames)``; BAD_DATA
    (CRC errors, garbage) is counted in ``bad_frames`` and left out. A
    message never spans UDP datagrams, so with ``datagram=True`` a truncated
    tail is dropped (counted) instead of being glued to the next datagram.
    Unknown message ids (``UNKNOWN_<id>``) are returned; callers decide.
    """

    def __init__(self, dialect) -> None:
        self._dialect = dialect
        self._parser = self._new_parser()

    def _new_parser(self):
        p = self._dialect.MAVLink(None, 0, 0)
        p.robust_parsing = True
        return p

    def decode(self, data: bytes, datagram: bool = False) -> tuple[list, int]:
        parser = self._parser
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:   # pymavlink raises on a few malformed frames even when robust
            self._parser = self._new_parser()
            return [], 1
        bad = 0
        if datagram and parser.buf_len() > 0:
            parser.buf = bytearray()
            parser.buf_index = 0
            parser.expected_length = self._dialect.HEADER_LEN_V1 + 2
            bad += 1
        good = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                bad += 1
            else:
                good.append(m)
        return good, bad
