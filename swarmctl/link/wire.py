"""MAVLink bytes -> messages, robustly (pure; one parser per link direction);
link URLs and addresses.

Shared by the agent's :class:`swarmctl.link.channel.Channel` and the SITL
bridge's per-link channel, so both edges treat bad bytes the same way:
anything that does not decode is counted, never raised.
"""
from __future__ import annotations

import socket

from .fastwire import FrameDecoder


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
        self._frames = FrameDecoder(dialect)

    def _new_parser(self):
        p = self._dialect.MAVLink(None, 0, 0)
        p.robust_parsing = True
        return p

    def decode(self, data: bytes, datagram: bool = False) -> tuple[list, int]:
        parser = self._parser
        if parser.buf_len() == 0:     # whole good MAVLink 2 frames: the same messages, faster
            msgs = self._frames.decode(data)
            if msgs is not None:
                return msgs, 0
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


MSG_HEARTBEAT = 0
MAV_AUTOPILOT_INVALID = 8


def split_url(conn_str: str) -> tuple[str, dict[str, str]]:
    """``udpin:0.0.0.0:14540?peer=10.0.0.2:14580`` -> (``udpin:0.0.0.0:14540``,
    ``{"peer": "10.0.0.2:14580"}``); ValueError on an unknown or empty option."""
    base, sep, query = conn_str.partition("?")
    opts: dict[str, str] = {}
    if sep:
        for part in query.split("&"):
            key, eq, value = part.partition("=")
            if key != "peer" or not eq or not value:
                raise ValueError(f"{conn_str!r}: unknown option {part!r} (known: peer=HOST:PORT)")
            opts[key] = value
    return base, opts


def async_kind(conn_str: str) -> str | None:
    """'udpin' | 'udpout' | 'tcp' for links served on the asyncio loop, else None."""
    for prefix, kind in (("udpin:", "udpin"), ("udp:", "udpin"), ("udpout:", "udpout"),
                         ("tcp:", "tcp")):
        if conn_str.startswith(prefix):
            return kind
    return None


def host_port(conn_str: str) -> tuple[str, int]:
    """(host, port) of a KIND:HOST:PORT connection string (a ValueError names it)."""
    rest = split_url(conn_str)[0].split(":", 1)[1]
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{conn_str!r}: expected KIND:HOST:PORT, e.g. udpin:0.0.0.0:14540")
    return host, int(port)


def parse_addr(text: str, what: str = "address") -> tuple[str, int]:
    """``HOST:PORT`` -> (IPv4 address, port); ValueError naming ``what``."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise ValueError(f"{what} {text!r}: expected HOST:PORT, e.g. 127.0.0.1:14580")
    try:
        return socket.gethostbyname(host), int(port)
    except OSError:
        raise ValueError(f"{what} {text!r}: unknown host {host!r}") from None


def is_autopilot_heartbeat(msg, sysid: int | None) -> bool:
    """A flight controller's HEARTBEAT (component 1, not sysid 0, not a GCS's
    MAV_AUTOPILOT_INVALID), of ``sysid`` if given: what a link locks onto."""
    return (msg.get_msgId() == MSG_HEARTBEAT and msg.get_srcComponent() == 1
            and msg.get_srcSystem() != 0 and msg.autopilot != MAV_AUTOPILOT_INVALID
            and (sysid is None or msg.get_srcSystem() == sysid))



def exposure_warning(url: str, signed: bool, peer: str | None = None) -> str | None:
    """What to warn about a link listening beyond loopback without signing (None: nothing):
    a udpin link without a given peer is taken by whoever speaks first, and without
    signing anyone who reaches the autopilot's address is believed."""
    base, opts = split_url(url)
    kind, _, rest = base.partition(":")
    if kind not in ("udpin", "udp") or signed:
        return None
    host = rest.rpartition(":")[0]
    if host.startswith("127.") or host in ("localhost", "::1"):
        return None
    who = ("the first sender of an autopilot HEARTBEAT is taken as the vehicle"
           if peer is None and "peer" not in opts else
           "frames from the autopilot's address are believed unchecked")
    return (f"MAVLink link {url} listens beyond loopback without signing: {who}; "
            "set vehicles[].signing_key_file (docs/security.md)")
