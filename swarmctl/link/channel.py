"""One MAVLink channel: a pymavlink connection, a reader thread, an optional tlog.

Any pymavlink connection string works (``udpin:0.0.0.0:14540``,
``udpout:127.0.0.1:14550``, ``tcp:127.0.0.1:5760``, ``/dev/ttyUSB0`` with a
baud rate). The reader thread decodes frames with pymavlink's robust parser
and hands batches of messages to the asyncio loop with
``call_soon_threadsafe``; the hand-over queue is bounded (oldest dropped,
counted). Bad frames (CRC errors, garbage) are counted, never raised.

The tlog is the standard telemetry-log format read by pymavlink's
``mavlogfile``, MAVExplorer and QGC: for every frame, an 8-byte big-endian
timestamp in microseconds since the Unix epoch, then the raw frame; both
received and sent frames are written.
"""
from __future__ import annotations

import asyncio
import collections
import logging
import os
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

os.environ.setdefault("MAVLINK20", "1")  # before the first pymavlink import

from pymavlink import mavutil  # noqa: E402

log = logging.getLogger(__name__)

# Our default identity: a GCS-class component (MAV_COMP_ID_MISSIONPLANNER).
DEFAULT_SOURCE_SYSTEM = 255
DEFAULT_SOURCE_COMPONENT = 190


@dataclass
class ChannelCounters:
    rx_msgs: int = 0
    tx_msgs: int = 0
    bad_frames: int = 0          # BAD_DATA from the parser (CRC, garbage)
    dropped: int = 0             # hand-over queue overflow
    unknown_msgs: int = 0        # valid frames of ids outside the dialect (logged, not handed on)
    handler_errors: int = 0      # exceptions raised by the message handler
    io_errors: int = 0           # socket / serial errors while reading or writing


class Channel:
    """Owns one pymavlink connection. Use from one asyncio loop.

    ``await ch.open(handler)`` connects (in a worker thread: TCP connect and
    serial open block) and starts the reader; ``handler(msg)`` then runs on
    the loop for every decoded message. ``ch.send(msg)`` packs and writes a
    ``MAVLink_*_message`` (thread-safe). ``await ch.close()`` stops all.
    """

    def __init__(self, conn_str: str, *, baud: int = 57600,
                 source_system: int = DEFAULT_SOURCE_SYSTEM,
                 source_component: int = DEFAULT_SOURCE_COMPONENT,
                 tlog_path: str | os.PathLike | None = None, queue_max: int = 4096,
                 poll_s: float = 0.05) -> None:
        self.conn_str = conn_str
        self.baud = int(baud)
        self.source_system = int(source_system)
        self.source_component = int(source_component)
        self.tlog_path = Path(tlog_path) if tlog_path else None
        self.counters = ChannelCounters()
        self.peer_closed = False
        self.reconnects = 0
        self.reconnect_s = 1.0
        self._queue_max = int(queue_max)
        self._poll_s = float(poll_s)
        self._queue: collections.deque = collections.deque()
        self._qlock = threading.Lock()
        self._wlock = threading.Lock()
        self._pending = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn = None
        self._tlog = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._handler: Callable | None = None

    # --- lifecycle --------------------------------------------------------
    async def open(self, handler: Callable) -> None:
        """Connect and start reading; ``handler(msg)`` is called on this loop."""
        self._loop = asyncio.get_running_loop()
        self._handler = handler
        self._conn = await asyncio.to_thread(self._make_conn)
        if self.tlog_path is not None:
            self.tlog_path.parent.mkdir(parents=True, exist_ok=True)
            self._tlog = open(self.tlog_path, "wb")
        self._thread = threading.Thread(target=self._reader, daemon=True,
                                        name=f"mavlink-reader {self.conn_str}")
        self._thread.start()

    def _make_conn(self):
        kw = dict(source_system=self.source_system, source_component=self.source_component,
                  autoreconnect=False)
        if self.conn_str.startswith("tcp:"):
            kw.update(retries=2, reconnect_delay=0.2)
        conn = mavutil.mavlink_connection(self.conn_str, baud=self.baud, **kw)
        conn.mav.robust_parsing = True
        if isinstance(conn, mavutil.mavtcp):
            # pymavlink prints and spins on EOF; record it instead.
            def _closed(*_a):
                self.peer_closed = True
            conn.handle_eof = _closed
            conn.handle_disconnect = _closed
        return conn

    async def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 2.0)
        if self._conn is not None:
            try:
                self._conn.close()
            except Exception:  # noqa: BLE001 - closing a dead socket
                pass
        if self._tlog is not None:
            with self._wlock:
                self._tlog.close()
                self._tlog = None

    # --- sending ------------------------------------------------------------
    def send(self, msg) -> None:
        """Pack ``msg`` with our sysid/compid and the next sequence number and
        write it; errors are counted, not raised."""
        if self._conn is None:
            raise RuntimeError("channel not open")
        with self._wlock:
            try:
                self._conn.mav.send(msg)
            except Exception:  # noqa: BLE001 - socket/serial failure
                self.counters.io_errors += 1
                return
            self.counters.tx_msgs += 1
            if self._tlog is not None:
                self._tlog_write(msg.get_msgbuf())

    def _tlog_write(self, buf: bytes) -> None:  # caller holds _wlock
        usec = int(time.time() * 1e6)
        self._tlog.write(struct.pack(">Q", usec) + bytes(buf))

    # --- reading (thread) ----------------------------------------------------
    def _reader(self) -> None:
        conn = self._conn
        while not self._stop.is_set():
            if self.peer_closed:
                self._reconnect_tcp()
                continue
            try:
                msg = conn.recv_msg()
            except Exception:  # noqa: BLE001 - never let a frame kill the link
                self.counters.io_errors += 1
                time.sleep(self._poll_s)
                continue
            if msg is None:
                try:
                    conn.select(self._poll_s)
                except Exception:  # noqa: BLE001
                    time.sleep(self._poll_s)
                continue
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                self.counters.bad_frames += 1
                continue
            if self._tlog is not None:
                with self._wlock:
                    if self._tlog is not None:
                        self._tlog_write(msg.get_msgbuf())
            if mtype.startswith("UNKNOWN"):
                self.counters.unknown_msgs += 1
                continue
            self.counters.rx_msgs += 1
            self._enqueue(msg)

    def _reconnect_tcp(self) -> None:
        """TCP peer closed (e.g. SITL restarted): one connect attempt per
        ``reconnect_s``; the vehicle link sees HEARTBEATs again when it works."""
        if self._stop.wait(self.reconnect_s):
            return
        conn = self._conn
        try:
            if conn.port is not None:
                conn.port.close()
            conn.retries = 1               # pymavlink: a single attempt, no sleep
            conn.do_connect()
        except OSError:
            return
        conn.fd = conn.port.fileno()
        self.reconnects += 1
        self.peer_closed = False

    def _enqueue(self, msg) -> None:
        with self._qlock:
            if len(self._queue) >= self._queue_max:
                self._queue.popleft()
                self.counters.dropped += 1
            self._queue.append(msg)
            if self._pending:
                return
            self._pending = True
        try:
            self._loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # loop closed
            self._stop.set()

    def _drain(self) -> None:
        with self._qlock:
            batch = list(self._queue)
            self._queue.clear()
            self._pending = False
        for msg in batch:
            try:
                self._handler(msg)
            except Exception:  # noqa: BLE001 - a handler bug must not stop reading
                self.counters.handler_errors += 1
                log.exception("message handler failed on %s", msg.get_type())
