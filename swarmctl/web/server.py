"""The live page's HTTP server: stdlib asyncio, server-sent events (SSE).

Why SSE and not WebSocket: the stream goes one way (server to page), SSE is plain
HTTP that every browser's ``EventSource`` reconnects by itself, and it needs no
framing code or dependency; the few page-to-server requests (the replay's slider)
are ordinary POSTs.

Routes::

    GET /                 index.html           GET /app.js, /style.css   the page's assets
    GET /events           text/event-stream: one ``snapshot`` event per tick (``hz``)
    GET /api/snapshot     the latest snapshot (JSON)
    GET /api/history      the health values' history (JSON, for the time plots)
    POST /api/control     JSON body handed to ``control`` (the replay's play/pause/seek)

Each tick the snapshot is built once (``get_snapshot()``), encoded once and the same
bytes go to every client; a client's queue holds at most ``QUEUE_FRAMES`` frames
(a slow client skips frames instead of growing memory), a client that goes away is
dropped at its next write. Bad requests get a 4xx and the connection is closed.
"""
from __future__ import annotations

import asyncio
import inspect
import json
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources

log = logging.getLogger(__name__)

ASSETS = {"/": ("index.html", "text/html; charset=utf-8"),
          "/index.html": ("index.html", "text/html; charset=utf-8"),
          "/app.js": ("app.js", "text/javascript; charset=utf-8"),
          "/style.css": ("style.css", "text/css; charset=utf-8")}
QUEUE_FRAMES = 4
MAX_HEADER_BYTES = 16 * 1024
MAX_BODY_BYTES = 16 * 1024
HEADER_TIMEOUT_S = 10.0
HISTORY_KEYS = ("t_s", "lambda2", "pair", "obstacle", "link")


def load_assets() -> dict[str, tuple[bytes, str]]:
    """The page's files, from the package (package data: works from a wheel, no internet)."""
    pkg = resources.files("swarmctl.web") / "assets"
    return {route: ((pkg / name).read_bytes(), ctype) for route, (name, ctype) in ASSETS.items()}


@dataclass
class History:
    """Bounded history of the health values (lambda2 and the three relative margins)."""

    maxlen: int = 1200
    rows: deque = field(default_factory=deque)

    def add(self, snap: dict) -> None:
        t = snap.get("t_s")
        if t is None:
            return
        if self.rows and t < self.rows[-1][0]:
            self.rows.clear()          # time went back (a replay's seek, a restarted swarm)
        elif self.rows and t == self.rows[-1][0]:
            return
        h = snap.get("health") or {}
        self.rows.append((t, h.get("lambda2"), (h.get("min_pair") or {}).get("margin"),
                          (h.get("min_obstacle") or {}).get("margin"),
                          (h.get("max_link") or {}).get("margin")))
        while len(self.rows) > self.maxlen:
            self.rows.popleft()

    def as_json(self) -> dict:
        cols = list(zip(*self.rows)) if self.rows else [()] * len(HISTORY_KEYS)
        return {k: list(c) for k, c in zip(HISTORY_KEYS, cols)}


class LiveServer:
    """One page server; ``await start()``, then ``await run()`` pushes until cancelled."""

    def __init__(self, get_snapshot: Callable, host: str = "127.0.0.1", port: int = 8080,
                 hz: float = 10.0, history_len: int = 1200,
                 get_history: Callable[[], dict] | None = None,
                 control: Callable[[dict], dict] | None = None):
        if not (hz > 0 and math.isfinite(hz)):
            raise ValueError(f"hz must be > 0, got {hz!r}")
        self.get_snapshot, self.host, self.port, self.hz = get_snapshot, host, int(port), hz
        self.get_history, self.control = get_history, control
        self.history = History(int(history_len))
        self.assets = load_assets()
        self.clients: set[asyncio.Queue] = set()
        self.latest: bytes = b"null"
        self.seq = 0
        self.frames_sent = 0
        self.bad_requests = 0
        self._server: asyncio.base_events.Server | None = None
        self._handlers: set[asyncio.Task] = set()
        self._closing = False

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._client, self.host, self.port,
                                                  limit=MAX_HEADER_BYTES)
        self.port = self._server.sockets[0].getsockname()[1]   # port 0: the one given

    async def close(self, wait_s: float = 1.0) -> None:
        """Stop listening; open streams end (their pages reconnect to whatever serves
        next), requests in flight get ``wait_s`` to finish before they are cancelled."""
        if self._server is None:
            return
        self._closing = True
        self._server.close()
        self._server = None
        for q in list(self.clients):
            _offer(q, None)
        pending = [t for t in self._handlers if t is not asyncio.current_task()]
        if pending:
            _, late = await asyncio.wait(pending, timeout=wait_s)
            for t in late:
                t.cancel()
            if late:
                await asyncio.wait(late, timeout=wait_s)

    async def run(self) -> None:
        """Build, encode and push one snapshot per tick until cancelled."""
        period = 1.0 / self.hz
        nxt = time.monotonic()
        try:
            while True:
                await self.tick()
                nxt += period
                delay = nxt - time.monotonic()
                if delay < -period:          # fell behind (a slow snapshot): no burst after
                    nxt, delay = time.monotonic(), 0.0
                await asyncio.sleep(max(delay, 0.0))
        finally:
            await self.close()

    async def tick(self) -> None:
        try:
            snap = self.get_snapshot()
            if inspect.isawaitable(snap):
                snap = await snap
        except Exception as exc:   # the page keeps its last frame; the swarm is not ours to stop
            log.warning("live page: snapshot failed: %s", exc)
            return
        if snap is None:
            return
        self.seq += 1
        snap = {**snap, "seq": self.seq, "server_time_s": round(time.time(), 4)}
        self.history.add(snap)
        self.latest = json.dumps(snap, separators=(",", ":"), allow_nan=False).encode()
        frame = b"event: snapshot\nid: %d\ndata: %s\n\n" % (self.seq, self.latest)
        for q in list(self.clients):
            _offer(q, frame)

    # ------------------------------------------------------------------ HTTP
    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        task = asyncio.current_task()
        self._handlers.add(task)
        try:
            await self._handle(reader, writer)
        except (ConnectionError, asyncio.IncompleteReadError, TimeoutError):
            pass
        except asyncio.CancelledError:
            if not self._closing:
                raise
            # cancelled by close(): ends as done, not cancelled (asyncio's stream callback
            # of 3.11 raises on a cancelled handler task)
        except Exception as exc:   # never let one request take the server down
            log.warning("live page: request failed: %s", exc)
        finally:
            self._handlers.discard(task)
            writer.close()
            try:
                async with asyncio.timeout(1.0):
                    await writer.wait_closed()
            except (ConnectionError, OSError, TimeoutError, asyncio.CancelledError):
                pass

    async def _handle(self, reader, writer) -> None:
        try:
            async with asyncio.timeout(HEADER_TIMEOUT_S):
                head = await reader.readuntil(b"\r\n\r\n")
        except asyncio.LimitOverrunError:
            return await self._error(writer, 431, "request header too large")
        except asyncio.IncompleteReadError:
            return
        try:
            lines = head.decode("latin-1").split("\r\n")
            method, target, version = lines[0].split(" ")
            if not version.startswith("HTTP/1."):
                raise ValueError(version)
            headers = {}
            for ln in lines[1:]:
                if ln:
                    k, _, v = ln.partition(":")
                    headers[k.strip().lower()] = v.strip()
        except ValueError:
            return await self._error(writer, 400, "malformed request")
        path = target.split("?", 1)[0]
        if method not in ("GET", "HEAD", "POST"):
            return await self._error(writer, 405, f"method {method} not allowed")
        if method == "POST":
            if path != "/api/control":
                return await self._error(writer, 405 if path in self._get_routes() else 404,
                                         f"no POST on {path}")
            return await self._post_control(reader, writer, headers)
        if path == "/events":
            return await self._events(writer, method == "HEAD")
        if path in self.assets:
            body, ctype = self.assets[path]
        elif path == "/api/snapshot":
            body, ctype = self.latest, "application/json"
        elif path == "/api/history":
            hist = self.get_history() if self.get_history else self.history.as_json()
            body, ctype = json.dumps(hist, separators=(",", ":"), allow_nan=False).encode(), \
                "application/json"
        else:
            return await self._error(writer, 404, f"not found: {path}")
        await self._send(writer, 200, body, ctype, head_only=method == "HEAD")

    def _get_routes(self):
        return {*self.assets, "/events", "/api/snapshot", "/api/history"}

    async def _post_control(self, reader, writer, headers) -> None:
        if self.control is None:
            return await self._error(writer, 404, "this page has no controls")
        try:
            n = int(headers.get("content-length", "0"))
        except ValueError:
            return await self._error(writer, 400, "bad Content-Length")
        if not 0 <= n <= MAX_BODY_BYTES:
            return await self._error(writer, 413, "body too large")
        try:
            async with asyncio.timeout(HEADER_TIMEOUT_S):
                raw = await reader.readexactly(n)
            req = json.loads(raw or b"{}")
            if not isinstance(req, dict):
                raise ValueError("not an object")
            reply = self.control(req)
        except (ValueError, TypeError) as exc:
            return await self._error(writer, 400, f"bad control request: {exc}")
        await self._send(writer, 200, json.dumps(reply).encode(), "application/json")

    async def _events(self, writer, head_only: bool) -> None:
        writer.write(b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\n"
                     b"Cache-Control: no-cache\r\nConnection: close\r\n"
                     b"X-Accel-Buffering: no\r\n\r\n")
        if head_only:
            return await writer.drain()
        q: asyncio.Queue = asyncio.Queue(QUEUE_FRAMES)
        # the latest snapshot first: the page draws at once instead of after a tick
        writer.write(b"retry: 1000\n\n")
        if self.latest != b"null":
            writer.write(b"event: snapshot\nid: %d\ndata: %s\n\n" % (self.seq, self.latest))
        self.clients.add(q)
        try:
            await writer.drain()
            while True:
                frame = await q.get()
                if frame is None:
                    return
                writer.write(frame)
                await writer.drain()
                self.frames_sent += 1
        finally:
            self.clients.discard(q)

    async def _error(self, writer, status: int, text: str) -> None:
        self.bad_requests += 1
        await self._send(writer, status, (text + "\n").encode(), "text/plain; charset=utf-8")

    @staticmethod
    async def _send(writer, status: int, body: bytes, ctype: str, head_only: bool = False):
        reason = _REASONS.get(status, "")
        writer.write(f"HTTP/1.1 {status} {reason}\r\nContent-Type: {ctype}\r\n"
                     f"Content-Length: {len(body)}\r\nCache-Control: no-cache\r\n"
                     f"Connection: close\r\n\r\n".encode() + (b"" if head_only else body))
        await writer.drain()


_REASONS = {200: "OK", 400: "Bad Request", 404: "Not Found", 405: "Method Not Allowed",
            413: "Payload Too Large", 431: "Request Header Fields Too Large"}


def _offer(q: asyncio.Queue, frame) -> None:
    """Put without waiting; a full queue (a slow client) loses its oldest frame."""
    while True:
        try:
            q.put_nowait(frame)
            return
        except asyncio.QueueFull:
            try:
                q.get_nowait()
            except asyncio.QueueEmpty:
                pass


async def serve_live(get_snapshot: Callable, host: str = "127.0.0.1", port: int = 8080,
                     hz: float = 10.0, *, history_len: int = 1200,
                     get_history: Callable[[], dict] | None = None,
                     control: Callable[[dict], dict] | None = None,
                     ready: Callable[[LiveServer], None] | None = None) -> None:
    """Serve the live page on ``host:port`` (loopback by default; port 0: a free one) and
    push ``get_snapshot()`` (a ``live_snapshot`` dict, ``None`` for nothing yet; may be a
    coroutine function) to every open page ``hz`` times a second, until cancelled.

    ``history_len``: how many health rows the time plots keep; ``get_history``: the
    plots' series instead (a replay's whole run); ``control``: handler of the page's
    POST /api/control (the replay's play/pause/seek); ``ready(server)``: called once
    listening (``server.url``, ``server.port``)."""
    server = LiveServer(get_snapshot, host, port, hz, history_len, get_history, control)
    await server.start()
    if ready is not None:
        ready(server)
    await server.run()


def parse_host_port(text: str, what: str = "--http") -> tuple[str, int]:
    """``HOST:PORT`` (``[v6]:PORT``, or ``:PORT`` for loopback) -> (host, port); ValueError
    with a one-line reason otherwise."""
    host, sep, port = str(text).rpartition(":")
    if not sep:
        raise ValueError(f"{what} {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8080")
    host = host.strip("[]") or "127.0.0.1"
    try:
        p = int(port)
    except ValueError:
        raise ValueError(f"{what} {text!r}: port {port!r} is not a number") from None
    if not 0 <= p <= 65535:
        raise ValueError(f"{what} {text!r}: port {p} is not in 0-65535")
    return host, p


def listen_refusal(host: str, port: int) -> str | None:
    """Why ``LiveServer`` could not listen on (host, port) now (None: it can): a bind with
    the options ``asyncio.start_server`` uses, closed at once, so a run can refuse a busy
    page address before it announces anything."""
    import socket
    if port == 0:
        return None
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except OSError as exc:
        return exc.strerror or str(exc)
    for family, kind, proto, _, addr in infos:
        sock = socket.socket(family, kind, proto)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(addr)
        except OSError as exc:
            return exc.strerror or str(exc)
        finally:
            sock.close()
    return None


__all__ = ["History", "LiveServer", "listen_refusal", "load_assets", "parse_host_port",
           "serve_live"]
