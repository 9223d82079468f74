"""Runs that cannot keep time say so, and agents that cannot step hand over (docs/operator.md,
"Pacing"). Both starvations are real and bounded:

- `swarmctl run --speedup 1000`: no host runs the bridge and three agents at 1000 x real
  time (here they make 1-3x), so the run's pacing is lost from its first window: an alert
  with the measured speedup in events.jsonl, a console line, the end line and the report.
- a `swarmctl fleet` process whose CPU the test takes away: stopped (SIGSTOP) for 90 ms of
  every 100 ms, as a host busy with other work would preempt it, while a real-time
  `sitl-bridge` process flies the world on. Its agents answer a fifth of their samples at
  most, below half of the 50 Hz they step at, and each hands its vehicle to the
  autopilot's own hold, which holds it there.
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from swarmctl import ports

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
CFG = "configs/paper-6dof.yaml"
# no obstacles, and the formation 10-15 m above the ground: a short take-off
COMMON = ["--set", "obstacles=[]", "--set", "sim.ground_z_m=-10"]


def test_a_run_that_cannot_keep_its_speedup_raises_its_pacing_alert(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", "run", CFG, "--speedup",
                        "1000", "--duration", "20", "--max-wall", "120", "--out", str(out),
                        *COMMON], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert "Traceback" not in r.stderr, r.stderr
    lost = [x for x in r.stderr.splitlines()
            if x.startswith("swarmctl run: warning: pacing lost: ")]
    assert lost and " s of wall time, 1000x asked (the host cannot keep up)" in lost[0], r.stderr
    achieved = float(lost[0].split("pacing lost: ")[1].split("x")[0])
    assert achieved < 900.0
    events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    alerts = [e for e in events if e["kind"] == "alert" and e["text"].startswith("pacing lost")]
    assert len(alerts) >= 1 and alerts[0]["text"] == lost[0].split("warning: ", 1)[1]
    pacing = json.loads((out / "summary.json").read_text())["pacing"]
    assert pacing["kept"] is False and pacing["speedup_asked"] == 1000.0
    assert pacing["worst_speedup"] < 900.0 and pacing["lost_wall_s"] > 0.0
    assert "**Pacing lost**" in (out / "report.md").read_text()
    assert "PACING LOST: down to" in (r.stdout + r.stderr)


def _wait_for(path: Path, text: str, proc, timeout_s: float, count: int = 1) -> str:
    t_end = time.monotonic() + timeout_s
    while True:
        got = path.read_text() if path.exists() else ""
        if got.count(text) >= count:
            return got
        assert proc.poll() is None, got[-3000:]
        assert time.monotonic() < t_end, f"no {count} x {text!r} in {timeout_s:g} s: {got[-3000:]}"
        time.sleep(0.1)


class Starver:
    """Takes the CPU from a process: SIGSTOP for ``off_s`` of every ``off_s + on_s``
    (bounded by ``max_s``; the process always left running)."""

    def __init__(self, pid: int, off_s: float = 0.09, on_s: float = 0.01, max_s: float = 60.0):
        self.pid, self.off_s, self.on_s, self.max_s = pid, off_s, on_s, max_s
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        t_end = time.monotonic() + self.max_s
        try:
            while not self.done.is_set() and time.monotonic() < t_end:
                os.kill(self.pid, signal.SIGSTOP)
                self.done.wait(self.off_s)
                os.kill(self.pid, signal.SIGCONT)
                self.done.wait(self.on_s)
        except ProcessLookupError:
            pass
        finally:
            try:
                os.kill(self.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        self.thread.join(5.0)


def test_starved_agents_hand_their_vehicles_to_the_autopilots_hold(tmp_path):
    udp, udp_local = ports.free_udp_block(3), ports.free_udp_block(3)
    zenoh_port = ports.free_tcp_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    bridge_log, fleet_log = tmp_path / "bridge.log", tmp_path / "fleet.log"
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", CFG, "--speedup", "1", "--udp-base", str(udp),
         "--udp-local-base", str(udp_local), "--no-tcp", *COMMON],
        stdout=subprocess.DEVNULL, stderr=open(bridge_log, "w"), env=env, cwd=REPO)
    fleet = None
    try:
        _wait_for(bridge_log, "serving 3 vehicles", bridge, 120)
        fleet = subprocess.Popen(
            [sys.executable, "-m", "swarmctl.cli.main", "fleet", "--config", CFG,
             "--vehicles", "1-3", "--mavlink-base", f"udpin:127.0.0.1:{{id+{udp - 1}}}",
             "--listen", f"tcp/127.0.0.1:{zenoh_port}", "--allow-param-set", "--auto-arm",
             *COMMON], stdout=subprocess.DEVNULL, stderr=open(fleet_log, "w"), env=env,
            cwd=REPO)
        _wait_for(fleet_log, "formation: controller engaged", fleet, 180, count=3)
        time.sleep(1.0)                               # a second of formation at full rate
        assert "control rate" not in fleet_log.read_text()
        with Starver(fleet.pid):
            text = _wait_for(fleet_log, "(control_rate_low)", fleet, 40, count=3)
        time.sleep(2.0)                               # the autopilots' hold, seen unstarved
        text = fleet_log.read_text()
    finally:
        for p in (fleet, bridge):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in (fleet, bridge):
            if p is None:
                continue
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    for vid in (1, 2, 3):
        assert f"vehicle {vid} lifecycle: formation -> hold (control_rate_low)" in text, \
            text[-3000:]
        said = [x for x in text.splitlines() if f"vehicle {vid} pacing: control rate " in x]
        assert said and "of vehicle time in formation, below 50% of the 50 Hz it steps at" \
            in said[0], said
        hz = float(said[0].split("control rate ")[1].split(" Hz")[0])
        assert hz < 25.0
    for fault in ("Traceback", "command_failed", "-> land", "-> link_lost"):
        assert fault not in text, (fault, text[-3000:])
