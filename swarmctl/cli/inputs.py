"""Checks of what a user types, before anything is opened or sent (pure, no I/O
except looking whether a serial device exists, and, asked to, whether a page's
address can be listened on). Each refusal is a
``UsageError`` whose message names the option and the bad value (exit 2)."""
from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from .errors import UsageError

# Zenoh locators: PROTOCOL/ADDRESS[?metadata][#config]; the IP transports need HOST:PORT
_ZENOH_IP = ("tcp", "udp", "tls", "quic", "ws")
_ZENOH_OTHER = ("unixsock-stream", "unixpipe", "serial", "vsock")
_HOST_PORT = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.\-]+):(\d{1,5})$")
_MAVLINK_NET = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
_MAVLINK_FORMS = "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device (/dev/ttyUSB0)"


def zenoh_endpoint(text: str, option: str = "--zenoh") -> str:
    """A Zenoh endpoint as Zenoh parses it (``tcp/127.0.0.1:7447``), else UsageError."""
    ep = str(text).strip()
    proto, sep, rest = ep.partition("/")
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    hint = f"{option} {text!r}: expected PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447"
    if not sep or not address:
        raise UsageError(hint)
    if proto in _ZENOH_IP:
        m = _HOST_PORT.match(address)
        if m is None:
            raise UsageError(hint)
        if not 0 < int(m.group(2)) < 65536:
            raise UsageError(f"{option} {text!r}: port {m.group(2)} is not in 1..65535")
    elif proto not in _ZENOH_OTHER:
        raise UsageError(f"{option} {text!r}: unknown protocol {proto!r} "
                         f"(tcp, udp, tls, quic, ws, {', '.join(_ZENOH_OTHER)})")
    return ep


def mavlink_url(text: str, option: str = "--mavlink") -> str:
    """A pymavlink connection string we can open: ``udpin:0.0.0.0:14540``,
    ``tcp:127.0.0.1:5760`` or an existing serial device (``/dev/ttyUSB0[,BAUD]``); a udpin
    link may name its autopilot's address: ``udpin:0.0.0.0:14540?peer=10.0.0.2:14580``."""
    url = str(text).strip()
    kind, sep, rest = url.partition(":")
    if sep and kind in _MAVLINK_NET:
        from ..link.wire import parse_addr, split_url
        try:
            rest, opts = split_url(rest)
            if "peer" in opts:
                parse_addr(opts["peer"], "peer")
        except ValueError as exc:
            raise UsageError(f"{option} {text!r}: {exc}") from None
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise UsageError(f"{option} {text!r}: expected {kind}:HOST:PORT (port 1..65535)")
        if "?" in url and kind not in ("udpin", "udp"):
            raise UsageError(f"{option} {text!r}: ?peer= is for udpin links only")
        return url
    device = url.split(",", 1)[0]
    if device.startswith("/") or re.match(r"^COM\d+$", device, re.IGNORECASE):
        if device.startswith("/") and not Path(device).exists():
            raise UsageError(f"{option} {text!r}: no such serial device {device}")
        return url
    raise UsageError(f"{option} {text!r}: expected {_MAVLINK_FORMS}")


def zenoh_error_text(exc: BaseException) -> str:
    """Zenoh's error without its Rust wrapper and build-machine source paths."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    m = re.search(r'msg: "(.*?)"', text)
    if m:
        text = m.group(1)
    text = re.sub(r"\s+at /\S+?\.rs:\d+\.?", "", text)
    return text.rstrip(". ")


def number(text, what: str) -> float:
    """A finite float from the command line."""
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(x):
        raise UsageError(f"{what}: {text!r} is not a finite number")
    return x


def positive(text, what: str) -> float:
    x = number(text, what)
    if not x > 0:
        raise UsageError(f"{what}: {text!r} must be > 0")
    return x


def non_negative(text, what: str) -> float:
    x = number(text, what)
    if x < 0:
        raise UsageError(f"{what}: {text!r} must be >= 0")
    return x


def seconds_arg(text: str) -> float:
    """argparse ``type=`` for timeouts: a finite number of seconds > 0."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number of seconds > 0")
    return x


def vec3(text: str, what: str) -> list[float]:
    parts = str(text).replace(" ", "").split(",")
    if len(parts) != 3:
        raise UsageError(f"{what}: expected X,Y,Z, got {text!r}")
    return [number(p, what) for p in parts]


def vehicle_ids(items) -> list[int] | None:
    """``--vehicle 1 --vehicle 2,3`` -> [1, 2, 3]; None when not given (all)."""
    if not items:
        return None
    out = []
    for t in items:
        for part in str(t).split(","):
            if not part.strip().isdigit():
                raise UsageError(f"--vehicle {part!r}: expected a vehicle id (integer)")
            out.append(int(part))
    return out


def http_address(text: str, option: str = "--http", listen: bool = False) -> tuple[str, int]:
    """``HOST:PORT`` of a live page's server (port 0: a free one), or one error line;
    ``listen``: also that the page can listen there now (a bind tried and closed)."""
    from ..web.server import listen_refusal, parse_host_port
    try:
        host, port = parse_host_port(text, option)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    why = listen_refusal(host, port) if listen else None
    if why is not None:
        raise UsageError(f"{option} {text}: cannot serve the live page there: {why}")
    return host, port
