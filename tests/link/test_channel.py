"""One MAVLink channel (swarmctl/link/channel.py): whom a udpin link listens to and sends
to, what it counts, what it logs.

Channels open real sockets on 127.0.0.1 free ports. Datagrams "from" an address are
handed to the channel's datagram entry (``_on_datagram``) as the event loop's protocol
does, so the sender address is the test's choice; what the channel sends is read from
real sockets. Rules (module docstring of channel.py): a udpin link talks to ONE peer,
the given ``peer`` or the first sender of an autopilot HEARTBEAT (component 1, not a
GCS, of ``lock_sysid`` if given); until then it sends nothing and hands on only
HEARTBEATs; afterwards other senders are foreign (their frames claiming the
autopilot's sysid are spoofed); a learned peer moves only while ``relock_allowed`` and
only to a sender of such a HEARTBEAT; a given peer never moves. The tlog is 8 bytes of
big-endian microseconds since the epoch, then the frame, for every frame both ways.
"""
from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import struct
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl.link import packets as pk  # noqa: E402
from swarmctl.link.channel import Channel  # noqa: E402
from swarmctl.link.signing import Signing  # noqa: E402
from swarmctl.ports import free_port  # noqa: E402

A = ("127.0.0.1", 40001)          # "the autopilot"
B = ("127.0.0.1", 40002)          # another sender


def frame(msg, sysid=3, compid=1, key=None) -> bytes:
    enc = mav.MAVLink(None, sysid, compid)
    if key is not None:
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = int(time.time() * 1e5)
    return msg.pack(enc)


def hb(sysid=3, compid=1, autopilot=3, key=None) -> bytes:
    return frame(mav.MAVLink_heartbeat_message(2, autopilot, 0, 0, 4, 3), sysid, compid, key)


def status(sysid=3, compid=1) -> bytes:
    return frame(mav.MAVLink_sys_status_message(*([0] * 13)), sysid, compid)


def run(coro, timeout_s=20.0):
    async def main():
        return await asyncio.wait_for(coro, timeout_s)
    return asyncio.run(main())


async def opened(url, **kw):
    got = []
    ch = Channel(url, **kw)
    await ch.open(lambda m: got.append((m.get_type(), m.get_srcSystem())))
    return ch, got


def receiver():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s


def nothing_waits(s) -> bool:
    s.settimeout(0.05)
    try:
        s.recv(512)
    except (TimeoutError, socket.timeout):
        return True
    return False


# --- construction --------------------------------------------------------------------------
def test_the_peer_comes_from_the_url_or_the_argument_and_is_then_fixed():
    ch = Channel("udpin:127.0.0.1:0?peer=127.0.0.1:14580")
    assert ch.peer == ("127.0.0.1", 14580) and ch.peer_fixed and ch.kind == "udpin"
    ch = Channel("udpin:127.0.0.1:0?peer=127.0.0.1:14580", peer="127.0.0.1:14590")
    assert ch.peer == ("127.0.0.1", 14590)
    ch = Channel("udpin:127.0.0.1:0", peer=["10.0.0.2", 5])
    assert ch.peer == ("10.0.0.2", 5) and ch.peer_fixed
    ch = Channel("udpin:127.0.0.1:0")
    assert ch.peer is None and not ch.peer_fixed and ch.relock_allowed is False
    for url in ("udpout:127.0.0.1:1?peer=127.0.0.1:2", "tcp:127.0.0.1:5760?peer=127.0.0.1:2"):
        with pytest.raises(ValueError, match="peer= is for udpin links only"):
            Channel(url)
    with pytest.raises(ValueError, match="unknown option"):
        Channel("udpin:127.0.0.1:0?baud=1")


def test_before_open_nothing_can_be_sent_and_input_cannot_be_told():
    ch = Channel("udpin:127.0.0.1:0")
    with pytest.raises(RuntimeError, match="^channel not open$"):
        ch.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    assert ch.input_pending() is True


# --- locking onto the autopilot ------------------------------------------------------------
def test_before_the_lock_only_heartbeats_are_handed_on_and_nothing_is_sent():
    async def body():
        ch, got = await opened("udpin:127.0.0.1:0")
        try:
            ch._on_datagram(status() + hb(autopilot=8), A)       # a GCS's beat: no lock
            assert ch.peer is None and got == [("HEARTBEAT", 3)]
            assert ch.counters.unlocked_datagrams == 1 and ch.counters.rx_msgs == 1
            ch.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))   # to nobody
            ch._on_datagram(hb(compid=154) + status(), A)          # a gimbal's beat
            assert ch.peer is None and ch.counters.unlocked_datagrams == 2
            ch._on_datagram(status() + hb(), A)                    # the autopilot's
            assert ch.peer == A and ch.lock_sysid == 3
            assert got[-2:] == [("SYS_STATUS", 3), ("HEARTBEAT", 3)]
            assert ch.counters.unlocked_datagrams == 2 and ch.counters.relocks == 0
        finally:
            await ch.close()
    run(body())


def test_with_a_lock_sysid_only_that_vehicles_heartbeat_locks():
    async def body():
        ch, got = await opened("udpin:127.0.0.1:0", lock_sysid=5)
        try:
            ch._on_datagram(hb(sysid=3), A)
            assert ch.peer is None and ch.lock_sysid == 5
            ch._on_datagram(hb(sysid=5), B)
            assert ch.peer == B and ch.lock_sysid == 5
        finally:
            await ch.close()
    run(body())


def test_after_the_lock_other_senders_are_foreign_and_their_claims_spoofed():
    async def body():
        ch, got = await opened("udpin:127.0.0.1:0")
        try:
            ch._on_datagram(hb(sysid=3), A)
            n = len(got)
            ch._on_datagram(hb(sysid=3) + status(sysid=3) + status(sysid=9), B)
            c = ch.counters
            assert (c.foreign_datagrams, c.spoofed_frames) == (1, 2)
            assert len(got) == n and ch.peer == A
            ch._on_datagram(status(), A)
            assert got[-1] == ("SYS_STATUS", 3)
        finally:
            await ch.close()
    run(body())


def test_a_learned_peer_moves_while_relock_is_allowed_to_an_autopilot_heartbeat_only():
    async def body():
        ch, got = await opened("udpin:127.0.0.1:0")
        try:
            ch._on_datagram(hb(sysid=3), A)
            ch.relock_allowed = True
            n = len(got)
            ch._on_datagram(status(sysid=3) + status(sysid=4), B)   # telemetry only
            c = ch.counters
            assert ch.peer == A and (c.foreign_datagrams, c.spoofed_frames, c.relocks) == (1, 1, 0)
            assert len(got) == n
            ch._on_datagram(hb(sysid=4), B)                          # another vehicle's beat
            assert ch.peer == A and c.foreign_datagrams == 2 and c.spoofed_frames == 1
            ch._on_datagram(hb(sysid=3, autopilot=8), B)             # not an autopilot's
            assert ch.peer == A and c.foreign_datagrams == 3 and c.spoofed_frames == 2
            ch._on_datagram(status() + hb(sysid=3), B)               # the autopilot, moved
            assert ch.peer == B and c.relocks == 1 and ch.lock_sysid == 3
            assert got[-2:] == [("SYS_STATUS", 3), ("HEARTBEAT", 3)]
            ch.relock_allowed = False
            ch._on_datagram(hb(sysid=3), A)                          # the old address now
            assert ch.peer == B and c.foreign_datagrams == 4 and c.relocks == 1
        finally:
            await ch.close()
    run(body())


def test_a_given_peer_never_moves_even_while_relock_is_allowed():
    """The audit's careless edit: a peer given by the operator is the autopilot's address;
    another sender's HEARTBEAT never takes it over."""
    async def body():
        ch, got = await opened("udpin:127.0.0.1:0", peer=f"{A[0]}:{A[1]}")
        try:
            ch.relock_allowed = True
            ch._on_datagram(hb(sysid=3), B)
            c = ch.counters
            assert ch.peer == A and c.relocks == 0 and c.foreign_datagrams == 1
            assert got == []
            ch._on_datagram(hb(sysid=3), A)
            assert got == [("HEARTBEAT", 3)]
        finally:
            await ch.close()
    run(body())


def test_sends_go_to_the_locked_peer_only():
    async def body():
        rx = receiver()
        peer = rx.getsockname()
        ch, got = await opened("udpin:127.0.0.1:0")
        try:
            ch.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            assert nothing_waits(rx)
            assert ch.counters.tx_msgs == 1                          # packed, sent nowhere
            ch._on_datagram(hb(), peer)
            ch.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            rx.settimeout(5.0)
            data = await asyncio.to_thread(rx.recv, 512)
            assert data[0] == 0xFD and data[7] == 0                  # a HEARTBEAT frame
            assert (data[5], data[6]) == (255, 190)                  # from us, a GCS
        finally:
            await ch.close()
            rx.close()
    run(body())


def test_signing_decides_which_heartbeat_locks():
    key = bytes(range(32))

    async def body():
        ch, got = await opened("udpin:127.0.0.1:0", signing=Signing(key))
        try:
            ch._on_datagram(hb(), A)                                 # unsigned: refused
            assert ch.peer is None and got == []
            ch._on_datagram(hb(key=bytes(32)), A)                    # another key
            assert ch.peer is None and got == []
            ch._on_datagram(hb(key=key), B)
            assert ch.peer == B and got == [("HEARTBEAT", 3)]
            assert ch.signing.rejected["unsigned"] == 1
        finally:
            await ch.close()
    run(body())


# --- what is counted, handed on and logged --------------------------------------------------
def test_bad_and_unknown_frames_are_counted_and_not_handed_on_a_handler_bug_is_counted(tmp_path):
    unknown = bytearray(hb())
    unknown[7:10] = (0xABCDEF).to_bytes(3, "little")    # an id outside the dialect
    broken = bytearray(status())
    broken[-1] ^= 0xFF

    async def body():
        got = []

        def handler(m):
            got.append(m.get_type())
            if m.get_type() == "SYS_STATUS":
                raise RuntimeError("handler bug")
        ch = Channel("udpout:127.0.0.1:9", tlog_path=tmp_path / "log" / "x.tlog")
        await ch.open(handler)
        try:
            ch._on_datagram(bytes(unknown), A)
            ch._on_datagram(hb() + status() + hb(), A)
            ch._on_datagram(bytes(broken), A)
            c = ch.counters
            assert got == ["HEARTBEAT", "SYS_STATUS", "HEARTBEAT"]
            assert (c.rx_msgs, c.unknown_msgs, c.handler_errors, c.bad_frames) == (3, 1, 1, 1)
        finally:
            await ch.close()
    run(body())
    log = (tmp_path / "log" / "x.tlog").read_bytes()
    frames = [bytes(unknown), hb(), status(), hb()]
    assert len(log) == sum(8 + len(f) for f in frames)        # the unknown one logged too


def test_the_tlog_holds_microsecond_big_endian_stamps_then_the_frames_both_ways(tmp_path):
    path = tmp_path / "t.tlog"

    async def body():
        rx = receiver()
        ch = Channel(f"udpout:127.0.0.1:{rx.getsockname()[1]}", tlog_path=path)
        await ch.open(lambda m: None)
        try:
            ch._on_datagram(hb(), A)
            ch.send(pk.heartbeat())
            sent = await asyncio.to_thread(rx.recv, 512)
        finally:
            await ch.close()
            rx.close()
        return sent
    t0 = time.time()
    sent = run(body())
    t1 = time.time()
    log = path.read_bytes()
    first = hb()
    (us1,) = struct.unpack(">Q", log[:8])
    assert log[8:8 + len(first)] == first
    rest = log[8 + len(first):]
    (us2,) = struct.unpack(">Q", rest[:8])
    assert rest[8:] == sent
    assert t0 * 1e6 - 1e6 <= us1 <= us2 <= t1 * 1e6 + 1e6


@pytest.mark.usefixtures("bounded_12s")   # a select that blocks fails
def test_a_datagram_waiting_in_the_socket_is_pending_input():
    async def body():
        port = free_port()
        ch = Channel(f"udpin:127.0.0.1:{port}")
        ch._on_datagram = lambda data, addr: None       # leave it unread... by the handler
        await ch.open(lambda m: None)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            assert ch.input_pending() is False
            ch._transport.pause_reading()
            tx.sendto(hb(), ("127.0.0.1", port))
            for _ in range(200):
                if ch.input_pending():
                    break
                await asyncio.sleep(0.01)
            assert ch.input_pending() is True
        finally:
            tx.close()
            await ch.close()
    run(body())


def test_sending_after_close_is_an_io_error_not_an_exception():
    async def body():
        ch = Channel("udpout:127.0.0.1:9")
        await ch.open(lambda m: None)
        await ch.close()
        ch.send(pk.heartbeat())
        ch.send_payload(*pk.set_attitude_target_payload(1, 1, [1.0, 0, 0, 0], 0.5, 7, 0))
        return ch.counters
    c = run(body())
    assert c.io_errors == 2 and c.tx_msgs == 0


def test_send_payload_frames_with_running_sequence_numbers():
    """Unsigned: the frame is built here (seq, sysid, compid of our encoder; the encoder's
    seq and counters advance as pymavlink's send does); with signing, pymavlink packs the
    message ``build`` gives."""
    async def body(signing):
        rx = receiver()
        ch = Channel(f"udpout:127.0.0.1:{rx.getsockname()[1]}", source_system=7,
                     source_component=191, signing=signing)
        await ch.open(lambda m: None)
        args = (1, 1, [1.0, 0.0, 0.0, 0.0], 0.5, 7, 1234)
        try:
            ch._mav.seq = 255
            ch.send_payload(*pk.set_attitude_target_payload(*args),
                            build=lambda: pk.set_attitude_target(*args))
            ch.send_payload(*pk.set_attitude_target_payload(*args),
                            build=lambda: pk.set_attitude_target(*args))
            a = await asyncio.to_thread(rx.recv, 512)
            b = await asyncio.to_thread(rx.recv, 512)
            return a, b, ch._mav.seq, ch._mav.total_packets_sent, ch._mav.total_bytes_sent
        finally:
            await ch.close()
            rx.close()
    a, b, seq, n, nbytes = run(body(None))
    assert (a[4], b[4], seq, n) == (255, 0, 1, 2)
    assert (a[5], a[6]) == (7, 191) and nbytes == len(a) + len(b)
    a, b, seq, n, _ = run(body(Signing(bytes(range(32)))))
    assert a[2] & 0x01 and len(a) == len(b) and (a[4], b[4]) == (255, 0)


@contextlib.asynccontextmanager
async def _heartbeat_server():
    """A TCP server on a free 127.0.0.1 port that sends each connection one HEARTBEAT:
    yields (its port, the connections' writers, in order)."""
    conns = []

    async def serve(reader, writer):
        conns.append(writer)
        writer.write(hb())
        await writer.drain()
    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    try:
        yield server.sockets[0].getsockname()[1], conns
    finally:
        server.close()
        await server.wait_closed()


async def _until(cond, tries=500):
    """Poll ``cond`` every 10 ms, at most ``tries`` times (the test's alarm bounds it too)."""
    for _ in range(tries):
        if cond():
            return
        await asyncio.sleep(0.01)


# --- TCP ---------------------------------------------------------------------------------------
@pytest.mark.usefixtures("bounded_12s")   # a read loop that stops yielding fails
def test_tcp_reads_the_stream_and_reconnects_when_the_peer_closes():
    async def body():
        async with _heartbeat_server() as (port, conns):
            got = []
            ch = Channel(f"tcp:127.0.0.1:{port}")
            ch.reconnect_s = 0.05
            await ch.open(lambda m: got.append(m.get_type()))
            try:
                await _until(lambda: got)
                assert got == ["HEARTBEAT"] and ch.reconnects == 0
                conns[0].close()
                await _until(lambda: len(got) == 2)
                assert got == ["HEARTBEAT", "HEARTBEAT"]
                assert ch.reconnects == 1 and ch.peer_closed is False
                ch.send(pk.heartbeat())
                assert ch.counters.tx_msgs == 1 and ch.counters.io_errors == 0
            finally:
                await ch.close()
    run(body())


def test_tcp_connect_is_tried_three_times_then_refused():
    port = free_port(socket.SOCK_STREAM)

    async def body():
        ch = Channel(f"tcp:127.0.0.1:{port}")
        t0 = asyncio.get_running_loop().time()
        with pytest.raises(OSError):
            await ch.open(lambda m: None)
        return asyncio.get_running_loop().time() - t0
    assert run(body()) >= 2 * 0.2 - 0.05           # two pauses of TCP_CONNECT_RETRY_S


@pytest.mark.usefixtures("bounded_12s")   # a read loop that stops yielding fails
def test_tcp_write_with_the_peer_gone_is_an_io_error():
    async def body():
        server = await asyncio.start_server(lambda r, w: w.close(), "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        ch = Channel(f"tcp:127.0.0.1:{port}")
        ch.reconnect_s = 10.0
        await ch.open(lambda m: None)
        try:
            for _ in range(500):
                if ch.peer_closed:
                    break
                await asyncio.sleep(0.01)
            assert ch.peer_closed
            ch.send(pk.heartbeat())
            return ch.counters.io_errors
        finally:
            await ch.close()
            server.close()
    assert run(body()) == 1


# --- the thread path's hand-over -------------------------------------------------------------
def test_the_hand_over_queue_drops_the_oldest_beyond_its_bound():
    async def body():
        got = []
        ch = Channel("udpbcast:127.0.0.1:9", queue_max=3)
        ch._loop = asyncio.get_running_loop()
        ch._handler = lambda m: got.append(m)
        for i in range(5):
            ch._enqueue(i)
        await asyncio.sleep(0.01)
        ch._enqueue(9)
        await asyncio.sleep(0.01)
        return got, ch.counters.dropped
    got, dropped = run(body())
    assert got == [2, 3, 4, 9] and dropped == 2


def test_a_handler_bug_on_the_thread_path_is_counted(caplog):
    """Each message whose handler raises on the thread path's hand-over is counted and
    logged with its type; the others are still handed on."""
    async def body():
        got = []

        class Msg:
            def __init__(self, i):
                self.i = i

            def get_type(self):
                return "HEARTBEAT"

        def handler(m):
            if m.i in (1, 3):
                raise RuntimeError("bug")
            got.append(m.i)
        ch = Channel("udpbcast:127.0.0.1:9")
        ch._loop = asyncio.get_running_loop()
        ch._handler = handler
        for i in range(4):
            ch._enqueue(Msg(i))
        await asyncio.sleep(0.01)
        return got, ch.counters.handler_errors
    with caplog.at_level("ERROR", logger="swarmctl.link.channel"):
        assert run(body()) == ([0, 2], 2)
    assert [r.getMessage() for r in caplog.records] == ["message handler failed on HEARTBEAT"] * 2


# --- the thread path (pymavlink's own connections) --------------------------------------------
@pytest.mark.usefixtures("bounded_12s")   # a read loop that stops yielding fails
def test_a_pymavlink_connection_is_read_by_a_thread_and_handed_to_the_loop(tmp_path):
    """``tcpin:`` is pymavlink's (no asyncio transport): a reader thread parses, counts
    bad and unknown frames, logs every frame to the tlog and hands the good ones to the
    handler on the loop; what we send goes back over the same connection, framed with
    our identity."""
    port = free_port(socket.SOCK_STREAM)
    unknown = bytearray(hb())
    unknown[7:10] = (0xABCDEF).to_bytes(3, "little")
    broken = bytearray(status())
    broken[-1] ^= 0xFF

    async def body():
        got = []
        ch = Channel(f"tcpin:127.0.0.1:{port}", source_system=9, source_component=191,
                     tlog_path=tmp_path / "thread.tlog", poll_s=0.01)
        assert ch.kind is None
        await ch.open(lambda m: got.append((m.get_type(), m.get_srcSystem())))
        cli = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        try:
            cli.sendall(hb() + bytes(unknown) + bytes(broken) + status(sysid=4))
            for _ in range(500):
                if len(got) == 2:
                    break
                await asyncio.sleep(0.01)
            c = ch.counters
            assert got == [("HEARTBEAT", 3), ("SYS_STATUS", 4)]
            assert (c.rx_msgs, c.unknown_msgs, c.bad_frames) == (2, 1, 1)
            ch.send(pk.heartbeat())
            data = await asyncio.to_thread(cli.recv, 512)
            assert data[0] == 0xFD and (data[5], data[6]) == (9, 191) and data[7] == 0
        finally:
            cli.close()
            await ch.close()
        return ch
    ch = run(body())
    assert ch.counters.tx_msgs == 1 and not ch._thread.is_alive()
    log = (tmp_path / "thread.tlog").read_bytes()
    frames = [hb(), bytes(unknown), status(sysid=4)]
    assert len(log) == sum(8 + len(f) for f in frames) + 8 + len(pk.heartbeat().pack(
        mav.MAVLink(None, 9, 191)))


# --- one datagram, whole frames; counters that count (added for the surviving mutants) -------
def test_every_udp_path_takes_a_datagram_as_whole_frames():
    """UDP carries whole MAVLink frames per datagram: a truncated frame at a datagram's end
    is bad at once (counted), never completed by the next datagram, which parses on its
    own -- on a udpout link, before the lock, from the peer, from a relocking sender and
    from a foreign one (whose spoofed frame is still seen)."""
    cut = status()[:12]

    async def body():
        ch, got = await opened("udpout:127.0.0.1:9")
        try:
            ch._on_datagram(cut, A)
            assert ch.counters.bad_frames == 1
            ch._on_datagram(status(), A)
            assert got == [("SYS_STATUS", 3)]
        finally:
            await ch.close()
        ch, got = await opened("udpin:127.0.0.1:0")
        try:
            ch._on_datagram(cut, A)                               # not locked yet
            assert ch.counters.bad_frames == 1
            ch._on_datagram(hb(), A)
            assert ch.peer == A
            ch._on_datagram(cut, A)                               # from the peer
            assert ch.counters.bad_frames == 2
            ch._on_datagram(status(), A)
            assert got[-1] == ("SYS_STATUS", 3)
            ch._on_datagram(cut, B)                               # foreign
            ch._on_datagram(status(), B)
            assert ch.counters.spoofed_frames == 1
            ch.relock_allowed = True
            ch._on_datagram(cut, B)                               # a relock candidate
            assert ch.counters.bad_frames == 3
            ch._on_datagram(hb(), B)
            assert ch.peer == B and ch.counters.relocks == 1
        finally:
            await ch.close()
    run(body())


def test_counters_add_up_over_datagrams(tmp_path):
    """Bad frames (CRC), unknown message ids, handler errors, sent frames and relocks are
    counted one by one across datagrams, not set to the last datagram's count."""
    unknown = bytearray(hb())
    unknown[7:10] = (0xABCDEF).to_bytes(3, "little")    # an id outside the dialect
    broken = bytearray(status())
    broken[-1] ^= 0xFF

    async def body():
        def handler(m):
            raise RuntimeError("handler bug")
        ch = Channel("udpin:127.0.0.1:0")
        await ch.open(handler)
        try:
            for _ in range(2):
                ch._on_datagram(bytes(broken), A)
                ch._on_datagram(bytes(unknown) + hb(), A)
                ch.send(pk.heartbeat())
            ch.relock_allowed = True
            ch._on_datagram(hb(), B)
            ch._on_datagram(hb(), A)
            return ch.counters
        finally:
            await ch.close()
    c = run(body())
    assert (c.bad_frames, c.unknown_msgs, c.handler_errors, c.tx_msgs) == (2, 2, 4, 2)
    assert c.relocks == 2 and c.rx_msgs == 4


def test_a_known_frame_after_an_unknown_one_in_the_datagram_is_handed_on():
    """A frame of an id outside the dialect is skipped; the next frame of the same
    datagram is still handed on."""
    unknown = bytearray(hb())
    unknown[7:10] = (0xABCDEF).to_bytes(3, "little")

    async def body():
        ch, got = await opened("udpout:127.0.0.1:9")
        try:
            ch._on_datagram(bytes(unknown) + status(), A)
            return got
        finally:
            await ch.close()
    assert run(body()) == [("SYS_STATUS", 3)]


def test_the_lock_and_a_handler_failure_are_logged(caplog):
    """The lock onto the autopilot's address, a re-lock and a failing handler are logged
    with the link, the sysid and the address (or the message type)."""
    async def body():
        def handler(m):
            if m.get_type() == "SYS_STATUS":
                raise RuntimeError("handler bug")
        ch = Channel("udpin:127.0.0.1:0")
        await ch.open(handler)
        try:
            ch._on_datagram(hb(), A)
            ch.relock_allowed = True
            ch._on_datagram(hb(), B)
            ch._on_datagram(status(), B)
        finally:
            await ch.close()
    with caplog.at_level("INFO", logger="swarmctl.link.channel"):
        run(body())
    msgs = [r.getMessage() for r in caplog.records]
    assert msgs == ["udpin:127.0.0.1:0: locked to autopilot sys3 at 127.0.0.1:40001",
                    "udpin:127.0.0.1:0: re-locked to autopilot sys3 at 127.0.0.1:40002",
                    "message handler failed on SYS_STATUS"]


def test_a_signing_channel_takes_the_ids_it_allows_unsigned():
    """Signing's accept_unsigned hook gets each frame's message id: RADIO_STATUS (#109)
    allowed unsigned passes, an unsigned HEARTBEAT does not."""
    key = bytes(range(32))
    radio = frame(mav.MAVLink_radio_status_message(200, 190, 100, 5, 3, 0, 0), 3, 68)

    async def body():
        sg = Signing(key, accept_unsigned={pk.MSG_RADIO_STATUS}.__contains__)
        ch, got = await opened("udpout:127.0.0.1:9", signing=sg)
        try:
            ch._on_datagram(radio + hb(), A)
            return got
        finally:
            await ch.close()
    assert run(body()) == [("RADIO_STATUS", 3)]


def test_a_signed_stream_is_tracked_per_sender_component():
    """Replay protection keeps one timestamp per (link id, sysid, compid): a frame signed
    a little earlier than another component's or another system's last one is no
    replay."""
    key = bytes(range(32))

    def signed(compid, ts, sysid=3):
        enc = mav.MAVLink(None, sysid, compid)
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = ts
        return mav.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(enc)

    async def body():
        ch, got = await opened("udpout:127.0.0.1:9", signing=Signing(key))
        try:
            now = ch.signing.timestamp
            ch._on_datagram(signed(1, now + 100), A)
            ch._on_datagram(signed(154, now + 50), A)
            ch._on_datagram(signed(1, now + 60, sysid=4), A)   # another system: its own
            ch._on_datagram(signed(1, now + 10), A)            # a replay of component 1
            return got, dict(ch.signing.rejected)
        finally:
            await ch.close()
    got, rejected = run(body())
    assert got == [("HEARTBEAT", 3), ("HEARTBEAT", 3), ("HEARTBEAT", 4)]
    assert rejected == {"replayed": 1}


def test_a_socket_being_closed_takes_no_more_frames():
    """A UDP transport the loop is closing takes no more frames: an I/O error, not a
    frame counted as sent."""
    async def body():
        ch = Channel("udpout:127.0.0.1:9")
        await ch.open(lambda m: None)
        try:
            ch._transport.close()                  # closing, not yet gone
            ch.send(pk.heartbeat())
            return ch.counters
        finally:
            await ch.close()
    c = run(body())
    assert (c.io_errors, c.tx_msgs) == (1, 0)


@pytest.mark.usefixtures("bounded_12s")   # a read loop that stops yielding fails
def test_tcp_is_a_stream_frames_split_across_reads_arrive_and_reconnects_count():
    """TCP has no datagram boundaries: a frame written in two pieces is one frame; a
    peer that closes twice is reconnected twice. The link dials the host given (a
    server on 127.0.0.2 only, not on localhost)."""
    async def body():
        conns = []

        async def serve(reader, writer):
            conns.append(writer)
            f = hb()
            writer.write(f[:7])
            await writer.drain()
            await asyncio.sleep(0.1)
            writer.write(f[7:])
            await writer.drain()
        server = await asyncio.start_server(serve, "127.0.0.2", 0)
        port = server.sockets[0].getsockname()[1]
        got = []
        ch = Channel(f"tcp:127.0.0.2:{port}")
        ch.reconnect_s = 0.05
        await ch.open(lambda m: got.append(m.get_type()))
        try:
            for n in (1, 2, 3):
                for _ in range(500):
                    if len(got) == n:
                        break
                    await asyncio.sleep(0.01)
                assert got == ["HEARTBEAT"] * n and ch.reconnects == n - 1
                conns[-1].close()
            return ch.counters.bad_frames
        finally:
            await ch.close()
            server.close()
            await server.wait_closed()
    assert run(body()) == 0


@pytest.mark.usefixtures("bounded_12s")   # a read loop that stops yielding fails
def test_a_tcp_reset_is_an_io_error_and_the_link_reconnects():
    """A TCP peer that resets (RST, e.g. SITL killed) is an I/O error, then a closed peer:
    the link reconnects and reads the new stream."""
    async def body():
        async with _heartbeat_server() as (port, conns):
            got = []
            ch = Channel(f"tcp:127.0.0.1:{port}")
            ch.reconnect_s = 0.05
            await ch.open(lambda m: got.append(m.get_type()))
            try:
                await _until(lambda: got)
                for n in (2, 3):
                    sock = conns[-1].get_extra_info("socket")
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                    conns[-1].transport.abort()                          # RST, not FIN
                    await _until(lambda: len(got) == n)
                return got, ch.counters.io_errors, ch.counters.bad_frames, ch.reconnects
            finally:
                await ch.close()
    assert run(body()) == (["HEARTBEAT"] * 3, 2, 0, 2)


def test_the_thread_path_checks_signatures_counts_and_frees_its_port_on_close():
    """pymavlink's tcpin read by the thread: with signing, the unsigned HEARTBEAT is
    refused and the signed SYS_STATUS handed on; bad frames add up; after close the
    port no longer accepts connections."""
    port = free_port(socket.SOCK_STREAM)
    key = bytes(range(32))
    broken = bytearray(status())
    broken[-1] ^= 0xFF

    async def body():
        got = []
        ch = Channel(f"tcpin:127.0.0.1:{port}", signing=Signing(key), poll_s=0.01)
        await ch.open(lambda m: got.append(m.get_type()))
        cli = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        try:
            cli.sendall(hb() + bytes(broken) + bytes(broken) + frame(mav.MAVLink_sys_status_message(*([0] * 13)), key=key))
            for _ in range(500):
                if got:
                    break
                await asyncio.sleep(0.01)
            await asyncio.sleep(0.05)
            return got, ch.counters.bad_frames
        finally:
            cli.close()
            await ch.close()
    got, bad = run(body())
    assert got == ["SYS_STATUS"] and bad >= 2      # the unsigned one is bad to pymavlink too
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2.0).close()


def test_a_real_datagram_reaches_the_handler_and_locks_its_sender():
    """A HEARTBEAT datagram sent over UDP to a udpin link is handed on, and its sender's
    address becomes the peer (the link answers there)."""
    async def body():
        port = free_port()
        ch, got = await opened(f"udpin:127.0.0.1:{port}")
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        tx.bind(("127.0.0.1", 0))
        try:
            tx.sendto(hb(), ("127.0.0.1", port))
            for _ in range(500):
                if got:
                    break
                await asyncio.sleep(0.01)
            return got, ch.peer, tx.getsockname()
        finally:
            tx.close()
            await ch.close()
    got, peer, addr = run(body())
    assert got == [("HEARTBEAT", 3)] and peer == addr


@pytest.mark.usefixtures("bounded_12s")   # a select that blocks fails
def test_input_pending_never_blocks():
    """The agent asks every control step whether telemetry waits: with nothing there the
    answer comes at once (a zero select timeout), 5 answers well within 3 s."""
    async def body():
        ch = Channel("udpin:127.0.0.1:0")
        await ch.open(lambda m: None)
        try:
            t0 = time.monotonic()
            answers = [ch.input_pending() for _ in range(5)]
            return answers, time.monotonic() - t0
        finally:
            await ch.close()
    answers, took_s = run(body())
    assert answers == [False] * 5 and took_s < 3.0


def test_a_setpoint_payload_before_open_is_the_channel_not_open_error():
    """Nothing is framed before the link is open: the per-frame setpoint path says so as
    send does ("channel not open"), whatever its encoder state."""
    ch = Channel("udpout:127.0.0.1:9")
    args = (1, 1, [1.0, 0.0, 0.0, 0.0], 0.5, 7, 0)
    with pytest.raises(RuntimeError, match="^channel not open$"):
        ch.send_payload(*pk.set_attitude_target_payload(*args),
                        build=lambda: pk.set_attitude_target(*args))


@pytest.mark.usefixtures("bounded_12s")
def test_a_serial_link_opens_at_the_baud_asked_for_and_outlives_read_errors():
    """A serial device (here a pseudo-terminal) is opened by pymavlink at the given baud
    (SiK radios and autopilot TELEM ports default to 57600, pymavlink to 115200). A
    device that fails under the reader (the pty's other end closed: EIO) is counted as
    I/O errors, one per poll, and the reader keeps going; close ends it."""
    master, slave = os.openpty()

    async def body():
        ch = Channel(os.ttyname(slave), baud=57600, poll_s=0.01)
        await ch.open(lambda m: None)
        try:
            baud = ch._conn.port.baudrate
            await asyncio.sleep(0.05)               # the reader polls the idle device
            os.close(master)
            for _ in range(500):
                if ch.counters.io_errors >= 3:
                    break
                await asyncio.sleep(0.01)
            alive = ch._thread.is_alive()
            return baud, ch.counters.io_errors, alive
        finally:
            await ch.close()
            assert not ch._thread.is_alive()
    try:
        baud, io_errors, alive = run(body())
    finally:
        os.close(slave)
    assert baud == 57600 and io_errors >= 3 and alive


def test_the_thread_path_takes_the_ids_signing_allows_unsigned():
    """A serial (thread path) link with signing hands on an unsigned RADIO_STATUS that
    Signing allows (SiK radios cannot sign it), as the UDP path does, and refuses an
    unsigned HEARTBEAT by its own check (counted as such). pymavlink's own signature
    check used to drop every unsigned frame there as bad data first."""
    port = free_port(socket.SOCK_STREAM)
    key = bytes(range(32))
    radio = frame(mav.MAVLink_radio_status_message(200, 190, 100, 5, 3, 0, 0), 3, 68)

    async def body():
        got = []
        sg = Signing(key, accept_unsigned={pk.MSG_RADIO_STATUS}.__contains__)
        ch = Channel(f"tcpin:127.0.0.1:{port}", signing=sg, poll_s=0.01)
        await ch.open(lambda m: got.append(m.get_type()))
        cli = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        try:
            cli.sendall(hb() + radio + hb(key=key))
            for _ in range(500):
                if len(got) == 2:
                    break
                await asyncio.sleep(0.01)
            return got, dict(sg.rejected), ch.counters.bad_frames
        finally:
            cli.close()
            await ch.close()
    got, rejected, bad = run(body())
    assert got == ["RADIO_STATUS", "HEARTBEAT"] and rejected == {"unsigned": 1} and bad == 0



@pytest.mark.usefixtures("bounded_12s")
def test_tcp_keeps_trying_until_the_peer_is_back():
    """SITL restarted: its port refuses for a while; the link tries once per reconnect_s
    and reconnects when the port listens again."""
    async def body():
        conns = []

        async def serve(reader, writer):
            conns.append(writer)
            writer.write(hb())
            await writer.drain()
        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        got = []
        ch = Channel(f"tcp:127.0.0.1:{port}")
        ch.reconnect_s = 0.05
        await ch.open(lambda m: got.append(m.get_type()))
        try:
            for _ in range(500):
                if got:
                    break
                await asyncio.sleep(0.01)
            server.close()                                 # no more listening, then EOF
            await server.wait_closed()
            conns[0].close()
            await asyncio.sleep(0.3)                       # refused meanwhile: several tries
            server = await asyncio.start_server(serve, "127.0.0.1", port)
            for _ in range(500):
                if len(got) == 2:
                    break
                await asyncio.sleep(0.01)
            return got, ch.reconnects
        finally:
            await ch.close()
            server.close()
            await server.wait_closed()
    assert run(body()) == (["HEARTBEAT", "HEARTBEAT"], 1)


def test_closing_twice_is_harmless_and_a_udp_close_takes_one_loop_pass(tmp_path):
    """close() may run twice (a link's own close, then its owner's cleanup): the second
    finds nothing left to close, on UDP (with a tlog) and on TCP. Closing a UDP link
    takes one loop pass (its socket closes on it), not a second per link."""
    async def body():
        server = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        took = []
        try:
            for url in ("udpout:127.0.0.1:9", f"tcp:127.0.0.1:{port}"):
                ch = Channel(url, tlog_path=tmp_path / "c.tlog")
                await ch.open(lambda m: None)
                t0 = time.monotonic()
                await ch.close()
                took.append(time.monotonic() - t0)
                await ch.close()
        finally:
            server.close()
        return took
    assert run(body())[0] < 0.5


def test_the_tlog_directory_tree_is_made_when_missing(tmp_path):
    """A tlog path in directories that do not exist yet (a per-run folder) is created."""
    path = tmp_path / "runs" / "r1" / "x.tlog"

    async def body():
        ch = Channel("udpout:127.0.0.1:9", tlog_path=path)
        await ch.open(lambda m: None)
        ch.send(pk.heartbeat())
        await ch.close()
    run(body())
    assert path.stat().st_size > 8


def test_channel_defaults_and_a_bad_peer_named():
    """Defaults: 57600 baud (SiK radios, autopilot TELEM ports), a 4096-message hand-over
    queue, 50 ms polls of the reader thread, one TCP reconnect attempt a second. A peer
    that is no HOST:PORT is refused naming the option."""
    ch = Channel("udpin:127.0.0.1:0")
    assert (ch.baud, ch._queue_max, ch._poll_s, ch.reconnect_s) == (57600, 4096, 0.05, 1.0)
    with pytest.raises(ValueError, match="^peer 'nohostport': expected HOST:PORT"):
        Channel("udpin:127.0.0.1:0", peer="nohostport")


def test_the_reader_thread_never_keeps_the_process_alive():
    """The thread that reads pymavlink's connection is a daemon: a program that ends
    without closing the link still exits."""
    port = free_port(socket.SOCK_STREAM)

    async def body():
        ch = Channel(f"tcpin:127.0.0.1:{port}", poll_s=0.01)
        await ch.open(lambda m: None)
        try:
            return ch._thread.daemon
        finally:
            await ch.close()
    assert run(body()) is True
