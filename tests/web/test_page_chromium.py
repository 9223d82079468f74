"""The live page as a person sees it: Debian's headless Chromium loads the page served
for a flying swarm and the test reads the rendered DOM.

One `swarmctl run configs/paper-6dof.yaml --speedup 1 --http` process flies the
swarm for two pages (bounded by --max-wall; real time, not lockstep: the pages are
read within its take-off, and a run that records only what the tests take is
written quickly when it is stopped at the end):
- its own page (`swarmctl run --http`);
- `swarmctl monitor --http`, attached as an observer to the run's Zenoh;
and `swarmctl replay OUT --http` shows a finished `swarmctl sim` of the scenario.

What a person sees is checked against what the server sent (an SSE client of the
test records every snapshot by its sequence number; the page shows the number of
the snapshot it drew) and against independent numbers: lambda2 of the triangle of
three heard links is 3 (unit weights), the replay's closest pair is computed here
from the recording's positions. Chromium missing is a failure, not a skip: CI
installs it (.ci/run).
"""
from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from .chromium import Browser, chromium_path

pytestmark = [pytest.mark.integration]
REPO = Path(__file__).resolve().parents[2]
CFG = "configs/paper-6dof.yaml"
SWARMCTL = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
VEHICLES = "g[data-vehicle-id]"
LINKS = "line[data-link]"


def _start(args: list[str], log: Path, pattern: str, timeout_s: float = 90.0):
    """A swarmctl process and the URL it prints (matching ``pattern``) on stdout."""
    proc = subprocess.Popen(SWARMCTL + args, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=open(log, "w"), text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    found = {}
    proc.lines = []

    def read():
        for line in proc.stdout:
            proc.lines.append(line)
            m = re.search(pattern + r" .*?(http://\S+)", line)
            if m and "url" not in found:
                found["url"] = m.group(1)
    threading.Thread(target=read, daemon=True).start()
    end = time.monotonic() + timeout_s
    while "url" not in found:
        if proc.poll() is not None or time.monotonic() > end:
            _stop(proc)
            raise AssertionError(f"{args[0]} printed no page URL: {log.read_text()[-2000:]}")
        time.sleep(0.05)
    return proc, found["url"]


def _stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout_s: float = 60.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
    return proc.returncode


class _Recorder:
    """An SSE client beside the browser: every snapshot the server sent, by seq."""

    def __init__(self, url: str):
        host, port = re.match(r"http://([^:/]+):(\d+)/", url).groups()
        self.sock = socket.create_connection((host, int(port)), timeout=10)
        self.sock.sendall(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        self.snaps: dict[int, dict] = {}
        self.running = True
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        buf = b""
        while self.running:
            try:
                chunk = self.sock.recv(1 << 16)
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while b"\n\n" in buf:
                block, buf = buf.split(b"\n\n", 1)
                for line in block.split(b"\n"):
                    if line.startswith(b"data: "):
                        s = json.loads(line[6:])
                        self.snaps[s["seq"]] = s

    def close(self):
        self.running = False
        self.sock.close()


def _dom(b: Browser) -> dict:
    return b.evaluate("""(() => {
      const q = (s) => document.querySelectorAll(s).length, e = (id) => document.getElementById(id);
      return {vehicles: q('g[data-vehicle-id]'), links: q('line[data-link]'),
              rows: q('tr[data-row-vehicle-id]'),
              link_keys: [...document.querySelectorAll('line[data-link]')].map(x => x.dataset.link).sort(),
              seq: Number(e('snapshot-t').dataset.seq), t: e('snapshot-t').dataset.value,
              lambda2: e('lambda2').textContent, lambda2_value: e('lambda2').dataset.value,
              min_pair: e('min-pair').dataset.value, min_pair_text: e('min-pair').textContent,
              min_obstacle: e('min-obstacle').dataset.value, max_link: e('max-link').dataset.value,
              modes: [...document.querySelectorAll('tr[data-row-vehicle-id] td:nth-child(3)')].map(x => x.textContent),
              alerts: q('#alerts li'), connection: e('connection').dataset.state};
    })()""")


SHOWN = ("document.querySelectorAll('g[data-vehicle-id]').length === 3 && "
         "document.querySelectorAll('line[data-link]').length === 3 && "
         "document.getElementById('lambda2').dataset.value !== ''")


def _check_live_page(url: str, shot: Path) -> dict:
    """Load the page, wait until it shows the swarm, compare with what was sent."""
    rec = _Recorder(url)
    try:
        with Browser(url) as b:
            b.wait_for(SHOWN, timeout_s=60)
            dom = _dom(b)
            for _ in range(50):            # the drawn snapshot among those the test recorded
                if dom["seq"] in rec.snaps:
                    break
                time.sleep(0.1)
                dom = _dom(b)
            b.screenshot(shot)
    finally:
        rec.close()
    assert shot.stat().st_size > 10_000
    snap = rec.snaps[dom["seq"]]
    h = snap["health"]
    assert (dom["vehicles"], dom["links"], dom["rows"]) == (3, 3, 3)
    assert dom["link_keys"] == ["1-2", "1-3", "2-3"]
    # three heard links: the complete graph K3, whose Laplacian has lambda2 = 3
    assert dom["lambda2"] == "3.000" and float(dom["lambda2_value"]) == pytest.approx(3.0)
    assert float(dom["lambda2_value"]) == h["lambda2"]
    assert float(dom["min_pair"]) == h["min_pair"]["m"]
    assert float(dom["min_obstacle"]) == h["min_obstacle"]["m"]
    assert float(dom["max_link"]) == h["max_link"]["m"]
    assert f"{h['min_pair']['m']:.2f} m" in dom["min_pair_text"]
    # the closest pair, from the positions the page was sent
    p = {v["id"]: np.array(v["p_enu_m"]) for v in snap["vehicles"]}
    closest = min(np.linalg.norm(p[a] - p[b]) for a, b in ((1, 2), (1, 3), (2, 3)))
    assert h["min_pair"]["m"] == pytest.approx(closest, abs=2e-3)
    assert all(m not in ("", "–") for m in dom["modes"])      # the autopilots' modes
    assert dom["connection"] == "open"
    return snap


def _need_chromium():
    if chromium_path() is None:
        pytest.fail("chromium is not installed (Debian: apt-get install -y chromium); CI "
                    "installs it in .ci/run")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished run to replay: `swarmctl sim` of 6 s of the same scenario, started at
    once (beside the flying swarm's take-off); the test waits for it when it needs it."""
    _need_chromium()
    out = tmp_path_factory.mktemp("sim")
    proc = subprocess.Popen(SWARMCTL + ["sim", CFG, "--duration", "6", "--no-progress",
                                        "--out", str(out)], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=open(out.parent / "sim.log", "w"))
    yield {"proc": proc, "out": out}
    _stop(proc)


@pytest.fixture(scope="module")
def flying(tmp_path_factory, finished):
    """`swarmctl run --http` of the paper's 6-DOF scenario in real time, stopped at the end
    (the tests run in any order: none of them stops it)."""
    _need_chromium()
    out = tmp_path_factory.mktemp("run")
    proc, url = _start(["run", CFG, "--speedup", "1", "--duration", "600", "--max-wall", "150",
                        "--http", "127.0.0.1:0", "--out", str(out)], out.parent / "run.log",
                       "swarmctl run: live page at")
    yield {"proc": proc, "url": url, "out": out}
    _stop(proc)


def _get_json(url: str):
    with urllib.request.urlopen(url, timeout=5) as r:
        return json.load(r)


def _zenoh_of(proc) -> str:
    """The run's Zenoh hub endpoint, from its start line (`... zenoh tcp/127.0.0.1:PORT`)."""
    for line in proc.lines:
        m = re.search(r"swarmctl run: swarm \S+: zenoh (\S+)", line)
        if m:
            return m.group(1)
    raise AssertionError(f"no Zenoh endpoint printed: {proc.lines}")


def test_run_page_shows_the_flying_swarm(flying, tmp_path):
    """`swarmctl run --http`: 3 vehicles, their 3 heard links, lambda2 = 3 and the health
    values of the snapshot the page drew; the table shows each autopilot's mode."""
    snap = _check_live_page(flying["url"], tmp_path / "run-page.png")
    assert snap["source"] == "swarmctl run"


def test_monitor_page_shows_the_flying_swarm(flying, tmp_path):
    """`swarmctl monitor --http` attached to the run's Zenoh (an observer, as beside any
    deployment): the same checks on the monitor's own page."""
    ep = _zenoh_of(flying["proc"])
    proc, url = _start(["monitor", "--config", CFG, "--zenoh", ep, "--http", "127.0.0.1:0"],
                       tmp_path / "monitor.log", "swarmctl monitor: live page at")
    try:
        # the monitor hears a swarm it joins within a few status periods (bounded, so a
        # monitor that hears nothing fails in seconds, not after the page's wait)
        end = time.monotonic() + 10
        while len((_get_json(url + "api/snapshot") or {}).get("vehicles", ())) < 3:
            assert time.monotonic() < end, "the monitor heard fewer than 3 vehicles in 10 s"
            time.sleep(0.2)
        _check_live_page(url, tmp_path / "monitor-page.png")
    finally:
        _stop(proc)


def test_replay_page_shows_the_run_at_the_slider_time(finished, tmp_path):
    """`swarmctl replay OUT --http` of a finished run: seeking to a time shows the
    recorded sample at it (closest pair, links and lambda2 from timeseries.npz, read
    here); the page's play button plays (the shown time advances)."""
    from swarmctl.report.recording import Recording
    assert finished["proc"].wait(120) == 0
    rec = Recording.load_npz(finished["out"] / "timeseries.npz")
    k = len(rec.t_s) // 2
    t = float(rec.t_s[k])
    proc, url = _start(["replay", str(finished["out"]), "--http", "127.0.0.1:0", "--paused"],
                       tmp_path / "replay.log", "swarmctl replay: .* at")
    try:
        req = urllib.request.Request(url + "api/control", json.dumps({"seek_s": t}).encode(),
                                     {"Content-Type": "application/json"})
        assert json.load(urllib.request.urlopen(req, timeout=5))["t_s"] == pytest.approx(t, abs=1e-3)
        with Browser(url) as b:
            b.wait_for(f"Math.abs(Number(document.getElementById('snapshot-t').dataset.value) - {t})"
                       " < 1e-3 && document.querySelectorAll('g[data-vehicle-id]').length === 3",
                       timeout_s=20)
            dom = _dom(b)
            b.screenshot(tmp_path / "replay-page.png")
            p = rec.p_enu_m[k]
            d = {(a, c): float(np.linalg.norm(p[a] - p[c])) for a, c in ((0, 1), (0, 2), (1, 2))}
            in_band = sorted(f"{rec.vehicle_ids[a]}-{rec.vehicle_ids[c]}" for (a, c), x in d.items()
                             if rec.min_separation_m + rec.eps_m < x < rec.comm_radius_m - rec.eps_m)
            assert dom["link_keys"] == in_band and dom["vehicles"] == 3
            assert float(dom["min_pair"]) == pytest.approx(min(d.values()), abs=2e-3)
            assert float(dom["lambda2_value"]) == pytest.approx(float(rec.lambda2[k]), abs=1e-5)
            assert b.evaluate("!document.getElementById('replay').hidden")
            b.evaluate("document.getElementById('replay-play').click()")
            b.wait_for(f"Number(document.getElementById('snapshot-t').dataset.value) > {t} + 0.2",
                       timeout_s=10)
        assert (tmp_path / "replay-page.png").stat().st_size > 10_000
    finally:
        _stop(proc)
