"""Live page update rate with 100 vehicles (docs/performance.md "Live page").

Three numbers, for a moving swarm of N vehicles on a jittered grid (spacing 0.6 Delta,
each hearing every vehicle within Delta, 2 obstacles, status details for all):

1. snapshot: what one server tick costs, ``live_snapshot`` + JSON encoding, with the
   monitor's health line passed in (what `swarmctl monitor` and `run` do while their
   line is fresh) and computed inside (none fresh); the rate it allows;
2. server: a real ``LiveServer`` on loopback pushing at ``--hz`` to ``--clients`` SSE
   clients for ``--seconds``: frames received per second per client (the lowest),
   and the server's CPU (process time / wall, clients run in their own process);
3. ``--chromium``: Debian's headless Chromium on the page: snapshots received and
   frames drawn per second as the page counts them, mean and worst draw time.

    python bench/live_page.py --vehicles 100 --hz 10 --clients 10 --seconds 10
    python bench/live_page.py --vehicles 100 --hz 10 --clients 0 --seconds 10 --chromium
"""
from __future__ import annotations

import argparse
import asyncio
import json
import math
import multiprocessing as mp
import os
import resource
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from swarmctl.monitor import Limits, ObstacleSample, VehicleSample, health_line  # noqa: E402
from swarmctl.web.server import LiveServer  # noqa: E402
from swarmctl.web.snapshot import live_snapshot  # noqa: E402

DELTA_M, DELTA_BIG_M, DELTA_O_M, EPS_M = 5.0, 50.0, 5.0, 0.1


class Swarm:
    """N vehicles circling slowly about a jittered grid; who hears whom: within Delta."""

    def __init__(self, n: int, seed: int = 1):
        rng = np.random.default_rng(seed)
        side = math.ceil(math.sqrt(n))
        g = np.array([(i % side, i // side) for i in range(n)], float) * 0.6 * DELTA_BIG_M
        self.base = np.c_[g + rng.uniform(-3, 3, g.shape), np.full(n, 30.0)]
        self.phase = rng.uniform(0, 2 * np.pi, n)
        self.ids = list(range(1, n + 1))
        i, j = np.triu_indices(n, 1)
        d0 = np.linalg.norm(self.base[i] - self.base[j], axis=1)
        linked = frozenset((self.ids[a], self.ids[b]) for a, b, dd in zip(i, j, d0)
                           if dd < 0.65 * DELTA_BIG_M)      # grid neighbours: initial links
        self.limits = Limits(DELTA_M, DELTA_BIG_M, DELTA_O_M, EPS_M, DELTA_BIG_M, linked)
        self.t0 = time.monotonic()

    def samples(self, t: float) -> dict:
        """live_snapshot's keyword arguments at time t (what a monitor holds)."""
        w = 0.2
        off = 3.0 * np.c_[np.cos(w * t + self.phase), np.sin(w * t + self.phase), np.zeros(len(self.ids))]
        vel = 3.0 * w * np.c_[-np.sin(w * t + self.phase), np.cos(w * t + self.phase), np.zeros(len(self.ids))]
        p = self.base + off
        d = np.linalg.norm(p[:, None] - p[None], axis=-1)
        vs, det = [], {}
        for k, vid in enumerate(self.ids):
            heard = [self.ids[m] for m in np.flatnonzero((d[k] < DELTA_BIG_M) & (d[k] > 0))]
            vs.append(VehicleSample(vid, tuple(p[k]), tuple(vel[k]), frozenset(heard),
                                    height_above_home_m=30.0))
            det[vid] = {"yaw_enu_rad": float(w * t + self.phase[k] + np.pi / 2), "mode": "OFFBOARD",
                        "armed": True, "phase": "formation",
                        "link_ages_s": {h: 0.05 for h in heard}, "hover_estimate": 0.5}
        c = self.base.mean(axis=0)
        obs = [ObstacleSample("o1", tuple(c + [20 * math.cos(0.1 * t), 0, 0]), (0, 0, 0), 2.0),
               ObstacleSample("o2", tuple(c + [0, 25, 0]), (0, -1, 0), 0.0)]
        return dict(t_s=t, vehicles=vs, limits=self.limits, obstacles=obs, details=det,
                    desired_m=30.0, swarm=f"bench{len(self.ids)}", source="bench")


class Frames:
    """A second of the swarm at 10 Hz, prepared once (samples and the monitor's health
    line), replayed in a loop: the server's tick costs what the page adds to a monitor."""

    def __init__(self, n: int, frames: int = 10):
        sw = Swarm(n)
        self.kw = []
        for k in range(frames):
            kw = sw.samples(0.1 * k)
            kw["line"] = health_line(kw["t_s"], kw["vehicles"], kw["obstacles"], kw["limits"])
            self.kw.append(kw)
        self.k = 0

    def snapshot(self) -> dict:
        self.k += 1
        return live_snapshot(**self.kw[self.k % len(self.kw)])


def bench_snapshot(n: int, repeat: int, given_line: bool) -> dict:
    fr = Frames(n)
    t_build, t_enc, size = [], [], 0
    for k in range(repeat):
        kw = dict(fr.kw[k % len(fr.kw)])
        if not given_line:
            kw["line"] = None
        a = time.perf_counter()
        s = live_snapshot(**kw)
        b = time.perf_counter()
        data = json.dumps(s, separators=(",", ":"), allow_nan=False).encode()
        c = time.perf_counter()
        t_build.append(b - a)
        t_enc.append(c - b)
        size = len(data)
    tick = np.median(np.add(t_build, t_enc))
    return {"links": len(s["links"]), "build_ms": 1e3 * np.median(t_build),
            "encode_ms": 1e3 * np.median(t_enc), "tick_ms": 1e3 * tick,
            "max_hz": 1.0 / tick, "bytes": size}


def _client(port: int, seconds: float, q) -> None:
    """One SSE client (own process): frames received and the span of their timestamps."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
    buf, times, end = b"", [], time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            chunk = s.recv(1 << 20)
        except socket.timeout:
            break
        if not chunk:
            break
        buf += chunk
        while b"\n\n" in buf:
            block, buf = buf.split(b"\n\n", 1)
            if block.startswith(b"event: snapshot"):
                times.append(time.monotonic())
    s.close()
    times = times[1:]      # the first is the latest snapshot, sent on connect
    q.put((len(times) - 1) / (times[-1] - times[0]) if len(times) > 2 else 0.0)


async def bench_server(n: int, hz: float, clients: int, seconds: float, chromium: bool) -> dict:
    fr = Frames(n)
    srv = LiveServer(fr.snapshot, "127.0.0.1", 0, hz=hz)
    await srv.start()
    task = asyncio.create_task(srv.run())
    ctx = mp.get_context("fork")       # plain socket clients: no re-import, starts at once
    q = ctx.Queue()
    procs = [ctx.Process(target=_client, args=(srv.port, seconds, q)) for _ in range(clients)]
    for p in procs:
        p.start()
    async with asyncio.timeout(30):     # every client connected
        while len(srv.clients) < clients:
            await asyncio.sleep(0.05)
    cpu0, w0, seq0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic(), srv.seq
    page = None
    if chromium:
        page = await asyncio.to_thread(_chromium, srv.url, seconds - 2.0)
    else:
        await asyncio.sleep(seconds - 2.0)
    cpu1, w1, seq1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic(), srv.seq
    rates = [await asyncio.to_thread(q.get, True, seconds + 30) for _ in procs]
    for p in procs:
        p.join(10)
    task.cancel()
    try:
        await task
    except asyncio.CancelledError:
        pass
    cpu = (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / (w1 - w0)
    return {"ticks_hz": (seq1 - seq0) / (w1 - w0), "client_hz_min": min(rates, default=math.nan),
            "client_hz_mean": float(np.mean(rates)) if rates else math.nan, "server_cpu": cpu,
            "page": page}


def _cpu_s(root: int) -> float:
    """CPU seconds (user + system) of process ``root`` and all its descendants (Linux)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / tick)
    keep = {root}
    for _ in range(8):      # a few generations: browser, zygotes, renderers
        keep |= {pid for pid, (ppid, _) in stats.items() if ppid in keep}
    return sum(stats[pid][1] for pid in keep if pid in stats)


def _chromium(url: str, seconds: float) -> dict:
    """The page's own counters over ``seconds``, and Chromium's CPU (all its processes)
    per frame drawn: CPU time, not wall, so a loaded machine does not inflate it."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "web"))
    from chromium import Browser
    with Browser(url) as b:
        b.wait_for("document.querySelectorAll('g[data-vehicle-id]').length > 0", timeout_s=30)
        time.sleep(2.5)            # one stats window of the page (2 s) without the start
        b.evaluate("window.liveStats.renderMsMax = 0")
        f0, c0, w0 = b.evaluate("window.liveStats.total"), _cpu_s(b.proc.pid), time.monotonic()
        time.sleep(max(seconds, 2.5))
        f1, c1, w1 = b.evaluate("window.liveStats.total"), _cpu_s(b.proc.pid), time.monotonic()
        st = json.loads(b.evaluate(
            "JSON.stringify(Object.assign({}, window.liveStats, {"
            "vehicles: document.querySelectorAll('g[data-vehicle-id]').length,"
            "links: document.querySelectorAll('line[data-link]').length}))"))
    st["frames_hz"] = (f1 - f0) / (w1 - w0)
    st["cpu_core"] = (c1 - c0) / (w1 - w0)
    st["cpu_ms_per_frame"] = 1e3 * (c1 - c0) / max(f1 - f0, 1)
    return st


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=100)
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--chromium", action="store_true")
    a = ap.parse_args()
    print("| vehicles | health line | links | build ms | encode ms | tick ms | max Hz | bytes |")
    print("|---|---|---|---|---|---|---|---|")
    for given in (True, False):
        s = bench_snapshot(a.vehicles, a.repeat, given)
        print(f"| {a.vehicles} | {'given' if given else 'computed'} | {s['links']} | "
              f"{s['build_ms']:.1f} | {s['encode_ms']:.1f} | {s['tick_ms']:.1f} | "
              f"{s['max_hz']:.0f} | {s['bytes']} |")
    r = asyncio.run(bench_server(a.vehicles, a.hz, a.clients, a.seconds, a.chromium))
    print()
    print("| push Hz | clients | ticks/s | frames/s per client (min / mean) | server CPU (core) |")
    print("|---|---|---|---|---|")
    print(f"| {a.hz:g} | {a.clients} | {r['ticks_hz']:.1f} | {r['client_hz_min']:.1f} / "
          f"{r['client_hz_mean']:.1f} | {r['server_cpu']:.2f} |")
    if r["page"]:
        p = r["page"]
        print()
        print("| Chromium: vehicles | links | snapshots/s | frames/s | script ms per frame "
              "(mean / max, wall) | Chromium CPU per frame ms | Chromium CPU (core) |")
        print("|---|---|---|---|---|---|---|")
        print(f"| {p['vehicles']} | {p['links']} | {p['snapRate']:.1f} | {p['frames_hz']:.1f} | "
              f"{p['renderMs']:.1f} / {p['renderMsMax']:.1f} | {p['cpu_ms_per_frame']:.0f} | "
              f"{p['cpu_core']:.2f} |")
    print(f"\n(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
