"""One MAVLink channel: a connection, its parser, an optional tlog.

Any pymavlink connection string works (``udpin:0.0.0.0:14540``,
``udpout:127.0.0.1:14550``, ``tcp:127.0.0.1:5760``, ``/dev/ttyUSB0`` with a
baud rate). UDP (``udpin:``/``udp:``/``udpout:``) and TCP client (``tcp:``)
links are asyncio transports on the caller's loop: bytes are parsed where
they arrive and the handler runs at once, with no thread and no hand-over
(one runtime; per-message cost is what bounds the lockstep loop). Every other
kind (serial devices, ``tcpin:``, ``udpbcast:``...) is pymavlink's own
``mavfile`` read by a thread that hands batches of messages to the loop with
``call_soon_threadsafe`` through a bounded queue (oldest dropped, counted).
Both paths parse with :class:`swarmctl.link.wire.MavlinkDecoder` semantics:
bad frames (CRC errors, garbage) are counted, never raised.

A ``udpin`` link talks to ONE peer, its autopilot: the address given as
``?peer=HOST:PORT`` in the URL (or ``peer=``), else the first address whose
datagram carries an autopilot HEARTBEAT (component 1, not a GCS, of
``lock_sysid`` if given; with signing on, correctly signed). Until then it
sends nothing and hands on only HEARTBEATs (``unlocked_datagrams`` counts
the datagrams it could not use yet); after it, datagrams from any other address are not handed on
and nothing is sent to them (``foreign_datagrams``; their valid frames that
claim the autopilot's sysid also count as ``spoofed_frames``). pymavlink's own
``udpin`` instead answers every address that ever sent a valid frame. A learned
peer (not one given) can move: while ``relock_allowed`` (the vehicle link sets it
while the autopilot's HEARTBEATs are missing) an accepted HEARTBEAT of the locked
sysid from another address makes that address the peer (``relocks``): an
autopilot, or the router in front of it, restarted on another port or address.

With ``signing`` (:class:`swarmctl.link.signing.Signing`) every frame sent
is signed and every frame received is checked; rejected ones are counted by
reason in ``signing.rejected`` and not handed on.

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
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

os.environ.setdefault("MAVLINK20", "1")  # before the first pymavlink import

from pymavlink import mavutil  # noqa: E402

from swarmctl.aio import cancel_and_wait  # noqa: E402
from swarmctl.link.fastwire import frame_payload  # noqa: E402
from swarmctl.link.signing import Signing  # noqa: E402
from swarmctl.link.wire import (MavlinkDecoder, async_kind, host_port,  # noqa: E402
                                is_autopilot_heartbeat, parse_addr, split_url)

log = logging.getLogger(__name__)

# Our default identity: a GCS-class component (MAV_COMP_ID_MISSIONPLANNER).
DEFAULT_SOURCE_SYSTEM = 255
DEFAULT_SOURCE_COMPONENT = 190
TCP_CONNECT_TRIES = 3
TCP_CONNECT_RETRY_S = 0.2


class _LinkWriter:
    """The file pymavlink's encoder writes packed frames to."""

    def __init__(self, channel: "Channel") -> None:
        self._channel = channel

    def write(self, buf) -> None:
        self._channel._write(bytes(buf))


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, channel: "Channel") -> None:
        self._channel = channel

    def datagram_received(self, data: bytes, addr) -> None:
        self._channel._on_datagram(data, addr)

    def error_received(self, exc) -> None:   # ICMP port unreachable: the peer is not up yet
        pass


@dataclass
class ChannelCounters:
    rx_msgs: int = 0
    tx_msgs: int = 0
    bad_frames: int = 0          # BAD_DATA from the parser (CRC, garbage)
    dropped: int = 0             # hand-over queue overflow
    unknown_msgs: int = 0        # valid frames of ids outside the dialect (logged, not handed on)
    handler_errors: int = 0      # exceptions raised by the message handler
    io_errors: int = 0           # socket / serial errors while reading or writing
    foreign_datagrams: int = 0   # udpin: datagrams from an address that is not the autopilot's
    unlocked_datagrams: int = 0  # udpin: datagrams without an autopilot HEARTBEAT before the lock
    spoofed_frames: int = 0      # valid frames among them that claim the autopilot's sysid
    relocks: int = 0             # udpin: the learned peer moved (while relock_allowed)


class Channel:
    """Owns one MAVLink connection. Use from one asyncio loop.

    ``await ch.open(handler)`` connects (UDP/TCP on the loop; anything else
    through pymavlink in a worker thread, since serial open blocks) and
    starts reading; ``handler(msg)`` then runs on the loop for every decoded
    message. ``ch.send(msg)`` packs and writes a ``MAVLink_*_message``
    (from the loop; the thread path also from other threads).
    ``await ch.close()`` stops all.
    """

    def __init__(self, conn_str: str, *, baud: int = 57600,
                 source_system: int = DEFAULT_SOURCE_SYSTEM,
                 source_component: int = DEFAULT_SOURCE_COMPONENT,
                 tlog_path: str | os.PathLike | None = None, queue_max: int = 4096,
                 poll_s: float = 0.05, peer: tuple[str, int] | str | None = None,
                 lock_sysid: int | None = None, signing: Signing | None = None) -> None:
        base, opts = split_url(conn_str)
        self.conn_str = conn_str
        self._url = base
        if peer is None and "peer" in opts:
            peer = opts["peer"]
        self.peer: tuple[str, int] | None = (parse_addr(peer, "peer") if isinstance(peer, str)
                                             else (tuple(peer) if peer is not None else None))
        self.peer_fixed = self.peer is not None
        self.relock_allowed = False   # a learned udpin peer may move (see the module doc)
        self.lock_sysid = lock_sysid
        self.signing = signing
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
        # asyncio paths (UDP, TCP client)
        self.kind = async_kind(base)
        if self.peer is not None and self.kind != "udpin":
            raise ValueError(f"{conn_str!r}: peer= is for udpin links only")
        self._mav = None                      # encoder writing to _LinkWriter
        self._decoder: MavlinkDecoder | None = None
        self._foreign_decoder: MavlinkDecoder | None = None   # udpin: other senders' bytes
        self._transport = None                # UDP
        self._udp_dest = None                 # udpout
        self._tcp_reader = self._tcp_writer = None
        self._tcp_task: asyncio.Task | None = None
        self._closing = False

    def input_pending(self) -> bool:
        """Datagrams wait in the kernel for this UDP link (True where it cannot be told:
        TCP and serial links)."""
        if self._transport is None:
            return True
        return bool(select.select([self._transport.get_extra_info("socket")], [], [], 0)[0])

    # --- lifecycle --------------------------------------------------------
    async def open(self, handler: Callable) -> None:
        """Connect and start reading; ``handler(msg)`` is called on this loop."""
        self._loop = asyncio.get_running_loop()
        self._handler = handler
        if self.kind is not None:
            await self._open_async()
        else:
            self._conn = await asyncio.to_thread(self._make_conn)
        if self.tlog_path is not None:
            self.tlog_path.parent.mkdir(parents=True, exist_ok=True)
            self._tlog = open(self.tlog_path, "wb")
        if self.kind is not None:
            if self.kind == "tcp":
                self._tcp_task = asyncio.create_task(self._tcp_loop(),
                                                     name=f"mavlink-tcp {self.conn_str}")
            return
        self._thread = threading.Thread(target=self._reader, daemon=True,
                                        name=f"mavlink-reader {self.conn_str}")
        self._thread.start()

    def _make_conn(self):
        # serial and tcpin only: every udp*/tcp: URL is served on the asyncio loop
        conn = mavutil.mavlink_connection(self._url, baud=self.baud,
                                          source_system=self.source_system,
                                          source_component=self.source_component,
                                          autoreconnect=False)
        conn.mav.robust_parsing = True
        if self.signing is not None:
            self.signing.attach(conn.mav)
        return conn

    async def _open_async(self) -> None:
        host, port = host_port(self.conn_str)
        self._mav = mavutil.mavlink.MAVLink(_LinkWriter(self), self.source_system,
                                            self.source_component)
        if self.signing is not None:
            self.signing.attach(self._mav)
        self._decoder = MavlinkDecoder(mavutil.mavlink)
        self._foreign_decoder = MavlinkDecoder(mavutil.mavlink)
        if self.kind == "tcp":
            await self._tcp_connect(host, port, TCP_CONNECT_TRIES)
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if self.kind == "udpin":
                # no SO_REUSEADDR (pymavlink sets it): with it a second agent binds the same
                # port and the kernel hands it the autopilot's datagrams; UDP has no
                # TIME_WAIT, so a restarted agent binds again without it
                try:
                    sock.bind((host, port))
                except OSError as exc:     # the address, not only the errno
                    raise OSError(f"{self.conn_str}: cannot listen for the autopilot on UDP "
                                  f"{host}:{port}: {exc.strerror or exc} (another agent or "
                                  f"program has that port?)") from None
            else:
                self._udp_dest = (socket.gethostbyname(host), port)
            sock.setblocking(False)
            self._transport, _ = await self._loop.create_datagram_endpoint(
                lambda: _UdpProtocol(self), sock=sock)
        except BaseException:
            sock.close()
            raise

    async def _tcp_connect(self, host: str, port: int, tries: int) -> None:
        for attempt in range(tries):
            try:
                self._tcp_reader, self._tcp_writer = await asyncio.open_connection(host, port)
                return
            except OSError:
                if attempt == tries - 1:
                    raise
                await asyncio.sleep(TCP_CONNECT_RETRY_S)

    async def _tcp_loop(self) -> None:
        """Read the TCP stream; when the peer closes (SITL restarted), one
        connect attempt per ``reconnect_s`` until it is back."""
        host, port = host_port(self.conn_str)
        while not self._closing:
            if self._tcp_reader is None:
                await asyncio.sleep(self.reconnect_s)
                try:
                    await self._tcp_connect(host, port, 1)
                except OSError:
                    continue
                self.reconnects += 1
                self.peer_closed = False
            try:
                data = await self._tcp_reader.read(65536)
            except OSError:
                self.counters.io_errors += 1
                data = b""
            if not data:
                self.peer_closed = True
                self._tcp_writer.close()
                self._tcp_reader = self._tcp_writer = None
                continue
            self._on_bytes(data, datagram=False)

    def _write(self, buf: bytes) -> None:
        """Encoder output (async paths); raising OSError counts an io error."""
        if self.kind == "tcp":
            if self._tcp_writer is None:
                raise ConnectionError("TCP peer closed")
            self._tcp_writer.write(buf)
        elif self._transport is None or self._transport.is_closing():
            raise ConnectionError("channel closed")
        elif self.kind == "udpout":
            self._transport.sendto(buf, self._udp_dest)
        elif self.peer is not None:          # udpin: only the autopilot, once known
            self._transport.sendto(buf, self.peer)

    def _on_datagram(self, data: bytes, addr) -> None:
        if self.kind != "udpin":
            self._on_bytes(data, datagram=True)
        elif self.peer is None:
            self._on_bytes(data, datagram=True, lock_addr=addr)
        elif addr == self.peer:
            self._on_bytes(data, datagram=True)
        elif self.relock_allowed and not self.peer_fixed:
            self._on_bytes(data, datagram=True, lock_addr=addr, relock=True)
        else:
            self._on_foreign(data)

    def _on_foreign(self, data: bytes) -> None:
        """A datagram from another address than the autopilot's: counted, never used."""
        self.counters.foreign_datagrams += 1
        msgs, _bad = self._foreign_decoder.decode(data, True)
        sysid = self.lock_sysid
        for m in msgs:
            if m.get_srcSystem() == sysid:
                self.counters.spoofed_frames += 1

    def _accepted(self, msgs: list) -> list:
        """The frames signing lets through (all without signing)."""
        sg = self.signing
        if sg is None:
            return msgs
        return [m for m in msgs
                if sg.check(m.get_msgbuf(), m.get_msgId(), m.get_srcSystem(),
                            m.get_srcComponent()) is None]

    def _on_bytes(self, data: bytes, datagram: bool, lock_addr=None, relock=False) -> int:
        """Parse and dispatch on the loop; returns the number of valid frames.
        ``lock_addr``: an unlocked udpin link's sender, which becomes the peer if the
        datagram carries an (accepted) autopilot HEARTBEAT; until then only HEARTBEATs
        are handed on (they say who is there), the rest is foreign. ``relock``: the
        link was locked; the sender takes over only with such a HEARTBEAT, else the
        datagram is foreign."""
        msgs, bad = self._decoder.decode(data, datagram)
        self.counters.bad_frames += bad
        msgs = self._accepted(msgs)
        if lock_addr is not None:
            hb = next((m for m in msgs if is_autopilot_heartbeat(m, self.lock_sysid)), None)
            if hb is not None:
                self.peer = lock_addr
                self.lock_sysid = hb.get_srcSystem()
                self.counters.relocks += relock
                log.info("%s: %s autopilot sys%d at %s:%d", self.conn_str,
                         "re-locked to" if relock else "locked to", self.lock_sysid, *lock_addr)
            elif relock:
                self.counters.foreign_datagrams += 1
                self.counters.spoofed_frames += sum(
                    m.get_srcSystem() == self.lock_sysid for m in msgs)
                return 0
            else:   # perhaps the autopilot's telemetry before its first HEARTBEAT: not foreign
                self.counters.unlocked_datagrams += 1
                msgs = [m for m in msgs if m.get_msgId() == 0]   # HEARTBEAT
        for msg in msgs:
            if self._tlog is not None:
                self._tlog_write(msg.get_msgbuf())
            if msg.get_type().startswith("UNKNOWN"):
                self.counters.unknown_msgs += 1
                continue
            self.counters.rx_msgs += 1
            try:
                self._handler(msg)
            except Exception:  # noqa: BLE001 - a handler bug must not stop reading
                self.counters.handler_errors += 1
                log.exception("message handler failed on %s", msg.get_type())
        return len(msgs)

    async def close(self) -> None:
        self._stop.set()
        self._closing = True
        if self._tcp_task is not None:
            await cancel_and_wait(self._tcp_task)
            self._tcp_task = None
        if self._tcp_writer is not None:
            self._tcp_writer.close()
            self._tcp_reader = self._tcp_writer = None
        if self._transport is not None:
            self._transport.close()
            self._transport = None
            await asyncio.sleep(0)     # its socket closes on this loop pass: the port is free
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
        mav = self._mav if self._mav is not None else (self._conn.mav if self._conn else None)
        if mav is None:
            raise RuntimeError("channel not open")

        def pack() -> bytes:
            if self.signing is not None:
                self.signing.before_pack(mav)
            mav.send(msg)
            return msg.get_msgbuf()
        self._emit(pack)

    def send_payload(self, msg_id: int, crc_extra: int, payload: bytes, build=None) -> None:
        """``send`` of one message given as its untrimmed payload, framed here byte for
        byte as pymavlink packs it (the per-frame setpoint, without a message object).
        A signing link (or one without its own encoder) sends ``build()``'s message
        through ``send`` instead: pymavlink signs it."""
        mav = self._mav
        if mav is None or self.signing is not None or mav.signing.sign_outgoing:
            self.send(build())
            return

        def pack() -> bytes:
            buf = frame_payload(msg_id, crc_extra, payload, mav.seq, mav.srcSystem,
                                mav.srcComponent)
            mav.file.write(buf)          # what pymavlink's MAVLink.send does after packing
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
            mav.total_bytes_sent += len(buf)
            return buf
        self._emit(pack)

    def _emit(self, pack) -> None:
        """Run ``pack`` (frames and writes one message, returns its bytes) under the write
        lock; count it, or the I/O error, and log it to the tlog."""
        with self._wlock:
            try:
                buf = pack()
            except Exception:  # noqa: BLE001 - socket/serial failure
                self.counters.io_errors += 1
                return
            self.counters.tx_msgs += 1
            if self._tlog is not None:
                self._tlog_write(buf)

    def _tlog_write(self, buf: bytes) -> None:  # caller holds _wlock
        usec = int(time.time() * 1e6)
        self._tlog.write(struct.pack(">Q", usec) + bytes(buf))

    # --- reading (thread) ----------------------------------------------------
    def _reader(self) -> None:
        conn = self._conn
        while not self._stop.is_set():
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
            if self.signing is not None and not self._accepted([msg]):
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
