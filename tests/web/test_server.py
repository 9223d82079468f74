"""The live page's server over real loopback sockets: SSE rate, 4xx on bad requests,
many clients, clients that vanish, bounded history."""
from __future__ import annotations

import asyncio
import json

import pytest

from swarmctl.monitor import Limits, VehicleSample
from swarmctl.web.server import LiveServer, parse_host_port
from swarmctl.web.snapshot import live_snapshot

LIM = Limits(1.0, 10.0, 1.0, 0.1, 5.0, frozenset({(1, 2)}))


class _Swarm:
    """A snapshot source whose time advances 0.1 s per call (what the page is pushed)."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 0.1
        return live_snapshot(t_s=self.t, limits=LIM, vehicles=[
            VehicleSample(1, (0.0, 0.0, 5.0), heard=frozenset({2})),
            VehicleSample(2, (4.0, 0.0, 5.0), heard=frozenset({1}))])


async def _started(**kw) -> tuple[LiveServer, asyncio.Task]:
    srv = LiveServer(kw.pop("get_snapshot", _Swarm()), "127.0.0.1", 0, **kw)
    await srv.start()
    return srv, asyncio.create_task(srv.run())


async def _stop(task: asyncio.Task) -> None:
    task.cancel()
    try:
        await task
    except asyncio.CancelledError:
        pass


async def _request(port: int, raw: bytes) -> tuple[int, bytes]:
    r, w = await asyncio.open_connection("127.0.0.1", port)
    w.write(raw)
    await w.drain()
    async with asyncio.timeout(5):
        data = await r.read()
    w.close()
    status = int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/1.1 ") else 0
    return status, data.split(b"\r\n\r\n", 1)[-1]


async def _events(port: int, n: int, timeout_s: float = 5.0) -> list[dict]:
    """The first ``n`` snapshot events of one SSE client (bounded in time)."""
    r, w = await asyncio.open_connection("127.0.0.1", port)
    w.write(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
    out = []
    try:
        async with asyncio.timeout(timeout_s):
            head = await r.readuntil(b"\r\n\r\n")
            assert b"text/event-stream" in head
            while len(out) < n:
                block = await r.readuntil(b"\n\n")
                for line in block.decode().splitlines():
                    if line.startswith("data: "):
                        out.append(json.loads(line[6:]))
    finally:
        w.close()
    return out


def test_sse_pushes_at_least_5_snapshots_per_second():
    """At hz = 10 the stream carries >= 5 snapshots per second, measured on the events'
    own server timestamps (not the test's sleeps), each a new swarm state in order."""
    async def main():
        srv, task = await _started(hz=10.0)
        try:
            ev = await _events(srv.port, 12)
        finally:
            await _stop(task)
        return ev
    ev = asyncio.run(main())
    ev = ev[1:]   # the first is the latest snapshot, sent on connect
    rate = (len(ev) - 1) / (ev[-1]["server_time_s"] - ev[0]["server_time_s"])
    assert rate >= 5.0, rate
    assert [e["seq"] for e in ev] == list(range(ev[0]["seq"], ev[0]["seq"] + len(ev)))
    assert all(b["t_s"] > a["t_s"] for a, b in zip(ev, ev[1:]))
    assert ev[0]["schema"] == "swarmctl.live/1" and len(ev[0]["links"]) == 1


def test_bad_requests_get_4xx_and_the_server_keeps_serving():
    """Unknown paths 404, unknown methods 405, garbage 400, oversized header 431, a POST
    of controls to a page without controls 404, bad JSON to one with controls 400; the
    page is still served afterwards."""
    async def main():
        srv, task = await _started(hz=20.0, control=lambda req: {"ok": req["x"] + 1})
        bare, bare_task = await _started(hz=20.0)
        p = srv.port
        try:
            got = {
                "unknown": await _request(p, b"GET /nope HTTP/1.1\r\n\r\n"),
                "traversal": await _request(p, b"GET /../pyproject.toml HTTP/1.1\r\n\r\n"),
                "method": await _request(p, b"DELETE / HTTP/1.1\r\n\r\n"),
                "garbage": await _request(p, b"\x00\xff nonsense\r\n\r\n"),
                "huge": await _request(p, b"GET / HTTP/1.1\r\nX: " + b"a" * 40000 + b"\r\n\r\n"),
                "nocontrol": await _request(bare.port, b"POST /api/control HTTP/1.1\r\n"
                                                       b"Content-Length: 2\r\n\r\n{}"),
                "badjson": await _request(p, b"POST /api/control HTTP/1.1\r\n"
                                             b"Content-Length: 3\r\n\r\n{x]"),
                "badfield": await _request(p, b"POST /api/control HTTP/1.1\r\n"
                                              b"Content-Length: 8\r\n\r\n{\"x\":\"a\"}"),
                "control": await _request(p, b"POST /api/control HTTP/1.1\r\n"
                                             b"Content-Length: 7\r\n\r\n{\"x\":1}"),
                "page": await _request(p, b"GET / HTTP/1.1\r\n\r\n"),
                "js": await _request(p, b"GET /app.js HTTP/1.1\r\n\r\n"),
                "snapshot": await _request(p, b"GET /api/snapshot HTTP/1.1\r\n\r\n"),
            }
        finally:
            await _stop(task)
            await _stop(bare_task)
        return got, srv.bad_requests
    got, bad = asyncio.run(main())
    status = {k: v[0] for k, v in got.items()}
    assert status == {"unknown": 404, "traversal": 404, "method": 405, "garbage": 400,
                      "huge": 431, "nocontrol": 404, "badjson": 400, "badfield": 400,
                      "control": 200, "page": 200, "js": 200, "snapshot": 200}
    assert json.loads(got["control"][1]) == {"ok": 2}
    assert b'id="map"' in got["page"][1] and b"EventSource" in got["js"][1]
    assert json.loads(got["snapshot"][1])["schema"] == "swarmctl.live/1"
    assert bad == 7


def test_many_clients_get_the_same_frames_and_vanished_ones_cost_nothing():
    """30 pages at once all receive the stream; 20 that drop their connection without a
    word are forgotten by the server (no queue left behind) while the rest keep receiving."""
    async def main():
        srv, task = await _started(hz=20.0)
        try:
            conns = [await asyncio.open_connection("127.0.0.1", srv.port) for _ in range(30)]
            for _, w in conns:
                w.write(b"GET /events HTTP/1.1\r\n\r\n")
            async with asyncio.timeout(5):
                while len(srv.clients) < 30:
                    await asyncio.sleep(0.01)
            for _, w in conns[:20]:
                w.transport.abort()
            async with asyncio.timeout(5):
                while len(srv.clients) > 10:
                    await asyncio.sleep(0.01)
            seqs = []
            async with asyncio.timeout(5):
                for r, _ in conns[20:]:
                    seq = []
                    while len(seq) < 3:
                        line = await r.readline()
                        if line.startswith(b"id: "):
                            seq.append(int(line[4:]))
                    seqs.append(seq)
            left = len(srv.clients)
            for _, w in conns[20:]:
                w.close()
        finally:
            await _stop(task)
        return left, seqs
    left, seqs = asyncio.run(main())
    assert left == 10
    assert all(s == sorted(s) and len(set(s)) == 3 for s in seqs)


def test_history_is_bounded_and_restarts_when_time_goes_back():
    """The time plots' history keeps the last ``history_len`` rows of (t, lambda2, pair,
    obstacle, link margins); a jump back in time (a replay's seek) starts it over."""
    src = _Swarm()

    async def main():
        srv = LiveServer(src, "127.0.0.1", 0, hz=10.0, history_len=5)
        for _ in range(9):
            await srv.tick()
        full = srv.history.as_json()
        src.t = 0.0
        await srv.tick()
        return full, srv.history.as_json()
    full, after = asyncio.run(main())
    assert full["t_s"] == pytest.approx([0.5, 0.6, 0.7, 0.8, 0.9])
    assert full["pair"][-1] == pytest.approx(3.0)        # (4 - 1) / 1
    assert full["link"][-1] == pytest.approx(0.6)        # (10 - 4) / 10
    assert after["t_s"] == pytest.approx([0.1])


@pytest.mark.parametrize("text,want", [("127.0.0.1:8080", ("127.0.0.1", 8080)),
                                       (":0", ("127.0.0.1", 0)),
                                       ("[::1]:9000", ("::1", 9000))])
def test_parse_host_port(text, want):
    """--http HOST:PORT; an empty host is loopback."""
    assert parse_host_port(text) == want


@pytest.mark.parametrize("text", ["8080", "host:http", "1.2.3.4:70000"])
def test_parse_host_port_rejects(text):
    """A bad --http value is a one-line ValueError naming it."""
    with pytest.raises(ValueError, match="--http"):
        parse_host_port(text)
