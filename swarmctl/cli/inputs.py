"""Checks of what a user types, before anything is opened or sent (pure, no I/O
except looking whether a serial device exists, and, asked to, whether a page's
address can be listened on). Each refusal is a
``UsageError`` whose message names the option and the bad value (exit 2)."""
from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from pathlib import Path

from ..config.models import MAX_VEHICLE_ID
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


# Bounds of the numeric options (one place; each option's help names its range)
MAX_SPEEDUP = 1000.0          # `run --speedup`: the SITL bridge refuses more (sitl-bridge --speedup)
MAX_WALL_S = 1e6              # wall-time bounds of a run (11.6 days)
MAX_OPERATION_S = 1e7         # how long an agent, a monitor or a watch runs (115 days)
MAX_VEHICLE_TIME_S = 1e7      # an absolute vehicle time (--at): seconds since boot
MAX_WAIT_S = 3600.0           # timeouts, start delays, holds, refresh periods
MAX_BLEND_S = 3600.0          # formation set --duration: the agents' rule (bus.commands), unimported
MAX_DISTANCE_M = 1e4          # d_ij, spacings, radii: beyond any radio range of a swarm
MAX_COORDINATE_M = 1e6        # |x|, |y|, |z| of a point or a velocity in the swarm frame
MAX_SPEED_MPS = 150.0         # formation speeds: the fastest airframe.max_speed_mps allowed
MAX_OBSTACLE_SPEED_MPS = 1000.0   # an operator obstacle may be an aircraft
MAX_LINK_TIMEOUT_S = 600.0
MAX_BAUD = 10_000_000
ALERT_FRACTION_MAX = 10.0     # watch / monitor --alert-fraction: of a margin's bound


@dataclass(frozen=True)
class Number:
    """argparse ``type=`` of every numeric option: a finite number in [lo, hi] (``lo_open``:
    > lo), an integer with ``integer``. A refusal is argparse's one line naming the option,
    ``argument --speedup: '1e9' is out of range: must be > 0 and <= 1000``, exit 2.
    ``check(text, what)`` applies the same rule to a number inside a compound value
    (``--pair 1-2=30``) as a ``UsageError``."""

    lo: float
    hi: float
    lo_open: bool = False
    integer: bool = False
    unit: str = ""

    @property
    def __name__(self) -> str:        # argparse names the type in some of its messages
        return "integer" if self.integer else "number"

    def range_text(self) -> str:
        def num(x: float) -> str:
            return str(int(x)) if x == int(x) else f"{x:g}"
        u = f" {self.unit}" if self.unit else ""
        return f"{'>' if self.lo_open else '>='} {num(self.lo)} and <= {num(self.hi)}{u}"

    def _parse(self, text) -> float | int:
        s = str(text).strip()
        try:
            x = float(s)
        except ValueError:
            raise ValueError(f"{str(text)!r} is not {'an integer' if self.integer else 'a number'}"
                             ) from None
        if not math.isfinite(x):
            raise ValueError(f"{str(text)!r} is not a finite number")
        if self.integer and x != int(x):
            raise ValueError(f"{str(text)!r} is not an integer")
        if (x <= self.lo if self.lo_open else x < self.lo) or x > self.hi:
            raise ValueError(f"{str(text)!r} is out of range: must be {self.range_text()}")
        return int(x) if self.integer else x

    def __call__(self, text) -> float | int:
        try:
            return self._parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    def check(self, text, what: str) -> float | int:
        try:
            return self._parse(text)
        except ValueError as exc:
            raise UsageError(f"{what}: {exc}") from None


ALERT_FRACTION = Number(0.0, ALERT_FRACTION_MAX)
VEHICLE_ID = Number(1, MAX_VEHICLE_ID, integer=True)
DISTANCE = Number(0.0, MAX_DISTANCE_M, lo_open=True, unit="m")


def seconds(hi: float, *, zero: bool = False) -> Number:
    """A duration option: > 0 (``zero``: >= 0) and <= ``hi`` seconds."""
    return Number(0.0, hi, lo_open=not zero, unit="s")


def add_start_options(p) -> None:
    """``--start-in`` / ``--at`` of the commands that start something on the vehicles."""
    p.add_argument("--start-in", type=seconds(MAX_WAIT_S, zero=True), default="1",
                   help="start this long after receipt (default 1 s)")
    p.add_argument("--at", type=Number(0.0, MAX_VEHICLE_TIME_S, unit="s"),
                   help="start at this absolute vehicle time (shared time base only)")


seconds_arg = seconds(MAX_WAIT_S)     # argparse ``type=`` of the operator commands' --timeout


COORDINATE = Number(-MAX_COORDINATE_M, MAX_COORDINATE_M)


def vec3(text: str, what: str) -> list[float]:
    """X,Y,Z: three finite numbers, each within +-MAX_COORDINATE_M."""
    parts = str(text).replace(" ", "").split(",")
    if len(parts) != 3:
        raise UsageError(f"{what}: expected X,Y,Z, got {str(text).strip()!r}")
    return [float(COORDINATE.check(p, what)) for p in parts]


def vehicle_ids(items) -> list[int] | None:
    """``--vehicle 1 --vehicle 2,3`` -> [1, 2, 3]; None when not given (all)."""
    if not items:
        return None
    out = []
    for t in items:
        for part in str(t).split(","):
            if not part.strip().isdigit():
                raise UsageError(f"--vehicle {part!r}: expected a vehicle id (integer)")
            out.append(VEHICLE_ID.check(part, "--vehicle"))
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
