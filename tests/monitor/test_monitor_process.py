"""`swarmctl monitor` as a process beside a deployment without `swarmctl run`: a
`sitl-bridge` process (PX4 flavour, real time, MAVLink UDP) and three `swarmctl agent`
processes on Zenoh TCP, the operator CLI as further processes.

What it checks:
- the monitor's health line agrees with the bridge's truth: every line's closest pair
  (and, with the operator obstacle, the obstacle margin) equals the one computed from
  the GLOBAL_POSITION_INT the autopilot sent at the vehicle time of the states the
  monitor used (the agents' tlogs), within 5 cm: the states carry that very message's
  position (lat/lon 1e-7 deg ~ 1.1 cm, converted by the same frames code), so all that
  may differ is one 20 ms frame of the bridge at the < 1.5 m/s of this flight (3 cm);
  its lambda2 in formation is that of the truth's graph (6) (no loss is configured:
  every pair in the band is heard);
- an operator obstacle placed 0.3 m outside delta_o of a held vehicle raises the
  obstacle alert in events.jsonl (margin 6 %; the held vehicle then steps its hold point
  aside to D_o + 1 m = 6.4 m, margin 28 %, so the monitor alerts below 40 %), removing it
  clears it;
  the agents' commands and lifecycle changes are in events.jsonl, learnt from
  their status lines;
- `swarmctl watch --once` against an agent's endpoint prints that health line;
- `--http`: the live page's snapshot shows the three vehicles and their three links;
- on SIGTERM the monitor writes summary.json and report.md of what it observed.
"""
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from swarmctl import frames, ports

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
CFG = "configs/paper-6dof.yaml"
SWARMCTL = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
ORIGIN = (47.397742, 8.545594, 488.0)
DELTA_O_M = 5.0
TRUTH_TOL_M = 0.05


def _popen(args, log: Path):
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=open(log, "w"), cwd=REPO,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def _wait(pred, timeout_s: float, what: str, logs=()):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        got = pred()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"{what}: not in {timeout_s:g} s\n"
                         + "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in logs))


def _truth(tlog: Path, vid: int) -> tuple[np.ndarray, np.ndarray]:
    """(time_boot s, ENU positions) of every GLOBAL_POSITION_INT the autopilot sent."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog))
    t, p = [], []
    while (msg := m.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        if msg.get_srcSystem() == vid:
            t.append(msg.time_boot_ms * 1e-3)
            p.append(frames.lla_to_enu(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, ORIGIN))
    return np.array(t), np.array(p)


def _at(truth, t_s: float) -> np.ndarray:
    """The last truth sample at or before vehicle time t_s (what the state was built from)."""
    ts, ps = truth
    k = int(np.searchsorted(ts, t_s + 1e-4, side="right")) - 1
    assert k >= 0 and t_s - ts[k] < 0.1, (t_s, ts[max(k, 0)])
    return ps[k]


def test_monitor_beside_agent_processes_agrees_with_the_truth_and_alerts(tmp_path):
    udp, udp_local = ports.free_udp_block(3), ports.free_udp_block(3)
    zp = [ports.free_tcp_port() for _ in range(3)]
    swarm = f"mon{os.getpid()}"
    # start points 4-5 m above the ground (a short climb), no scenario obstacles
    common = ["--set", "obstacles=[]", "--set", f"swarm.name={swarm}",
              "--set", "vehicles.0.start_enu_m=[-40.0,-30.0,-26.0]",
              "--set", "vehicles.1.start_enu_m=[-15.0,-40.0,-25.0]",
              "--set", "vehicles.2.start_enu_m=[0.0,-40.0,-26.0]"]
    out = tmp_path / "mon"
    procs = [_popen([sys.executable, "-m", "sitl_bridge.cli", CFG, "--lockstep", "--udp-base", str(udp),
                     "--udp-local-base", str(udp_local), "--no-tcp", *common],
                    tmp_path / "bridge.log")]
    for k, vid in enumerate((1, 2, 3)):
        connect = [] if k == 0 else ["--zenoh", f"tcp/127.0.0.1:{zp[0]}"]
        procs.append(_popen(SWARMCTL + [
            "agent", "--config", CFG, "--vehicle", str(vid), "--mavlink",
            f"udpin:127.0.0.1:{udp + k}", "--listen", f"tcp/127.0.0.1:{zp[k]}", *connect,
            "--allow-param-set", "--auto-arm", "--tlog", str(tmp_path / f"v{vid}.tlog"), *common],
            tmp_path / f"agent{vid}.log"))
    mon_stdout = tmp_path / "monitor.out"
    mon = subprocess.Popen(SWARMCTL + [
        "monitor", "--config", CFG, "--zenoh", f"tcp/127.0.0.1:{zp[1]}", "--zenoh",
        f"tcp/127.0.0.1:{zp[2]}", "--out", str(out), "--rate", "4", "--duration", "120",
        "--http", "127.0.0.1:0", "--alert-fraction", "0.4", *common], stdout=open(mon_stdout, "w"),
        stderr=open(tmp_path / "monitor.log", "w"), cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    logs = sorted(tmp_path.glob("*.log"))

    def cli(*args):
        return subprocess.run(SWARMCTL + [*args, "--swarm", swarm, "--zenoh",
                                          f"tcp/127.0.0.1:{zp[0]}"],
                              capture_output=True, text=True, timeout=60, cwd=REPO)
    try:
        ev = out / "events.jsonl"
        _wait(lambda: sum("controller engaged" in e["text"] for e in _events(ev)) == 3, 60,
              "three agents in formation (seen by the monitor)", logs)
        # the live page's snapshot, served by the monitor: the three vehicles and links
        url = _wait(lambda: re.findall(r"live page at (http://\S+)", mon_stdout.read_text()), 10,
                    "the monitor's live page", logs)[0]
        snap = json.loads(urllib.request.urlopen(url + "api/snapshot", timeout=10).read())
        assert sorted(v["id"] for v in snap["vehicles"]) == [1, 2, 3], snap
        assert len(snap["links"]) == 3 and snap["health"]["vehicles_total"] == 3, snap
        r = cli("hold")                     # autopilot position hold: the vehicles stay put
        assert r.returncode == 0, r.stdout + r.stderr
        seen = []

        def held():
            rows = [json.loads(x) for x in cli("status", "--json").stdout.splitlines()]
            seen[:] = rows
            return [r for r in rows if r["vehicle"] == 3 and r["state"] == "hold"
                    and r["speed_mps"] is not None and r["speed_mps"] < 0.05]
        try:
            p3 = _wait(held, 20, "vehicle 3 held", logs)[0]["position_enu_m"]
        except AssertionError as exc:
            raise AssertionError(f"{exc}\nlast status: {seen}") from None
        box = [p3[0], p3[1] - (DELTA_O_M + 0.3), p3[2]]
        r = cli("obstacle", "add", "box", "--position=" + ",".join(f"{x:.3f}" for x in box))
        assert r.returncode == 0, r.stdout + r.stderr
        raised = _wait(lambda: [e for e in _events(ev) if e["kind"] == "alert"
                                and "to obstacle box" in e["text"]], 10, "obstacle alert", logs)
        assert "vehicle 3 to obstacle box" in raised[0]["text"], raised
        r = cli("obstacle", "remove", "box")
        assert r.returncode == 0, r.stdout + r.stderr
        _wait(lambda: [e for e in _events(ev) if e["kind"] == "alert_cleared"
                       and "to obstacle box" in e["text"]], 10, "obstacle alert cleared", logs)
        watch = subprocess.run(SWARMCTL + ["watch", "--once", "--swarm", swarm, "--zenoh",
                                           f"tcp/127.0.0.1:{zp[1]}"],
                               capture_output=True, text=True, timeout=60, cwd=REPO)
        mon.send_signal(signal.SIGTERM)
        mon.wait(timeout=40)
    finally:
        for p in [mon] + procs[1:] + procs[:1]:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in [mon] + procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    mlog = (tmp_path / "monitor.log").read_text()
    assert mon.returncode == 0, mlog[-3000:]
    assert "monitor ended: stopped by SIGTERM" in (out / "events.jsonl").read_text()

    # `swarmctl watch --once` against a real agent prints the monitor's health line
    assert watch.returncode == 0, watch.stderr
    health = next(x for x in watch.stdout.splitlines() if x.startswith("health:"))
    assert "no health line" not in health and "lambda2" in health, watch.stdout

    events = _events(out / "events.jsonl")
    texts = [e["text"] for e in events]
    assert any(e["kind"] == "command" and "obstacle_add" in e["text"] for e in events), texts
    assert any(e["kind"] == "lifecycle" and "formation -> hold" in e["text"] for e in events)

    # the health line vs the truth the autopilots sent
    truth = {vid: _truth(tmp_path / f"v{vid}.tlog", vid) for vid in (1, 2, 3)}
    lines = [json.loads(x) for x in (out / "health.jsonl").read_text().splitlines()]
    full = [ln for ln in lines if len(ln["state_t_s"]) == 3 and ln["vehicles_ok"] + len(
        ln["on_hold"]) == 3]
    assert len(full) >= 20, len(full)
    checked_obstacle = 0
    for ln in full:
        p = {vid: _at(truth[vid], ln["state_t_s"][str(vid)]) for vid in (1, 2, 3)}
        d = {(a, b): float(np.linalg.norm(p[a] - p[b])) for a, b in ((1, 2), (1, 3), (2, 3))}
        pair = min(d, key=d.get)
        assert abs(ln["min_pair_m"] - d[pair]) < TRUTH_TOL_M, (ln, d)
        if ln["min_obstacle"] is not None:
            assert ln["min_obstacle"] == [3, "box"], ln
            assert abs(ln["min_obstacle_m"] - math.dist(p[3], box)) < TRUTH_TOL_M, ln
            checked_obstacle += 1
        if ln["heard_edges"] == 3:
            # all three pairs in the band (delta + eps, Delta - eps) and heard: K3, lambda2 = 3
            assert all(5.1 < x < 49.9 for x in d.values()), d
            assert abs(ln["lambda2"] - 3.0) < 1e-6, ln
    assert checked_obstacle >= 1
    assert sum(ln["heard_edges"] == 3 for ln in full) >= 10

    # what it observed, written on SIGTERM
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_vehicles"] == 3 and summary["model"] == "mavlink"
    assert any("to obstacle box" in a for a in summary["monitor"]["alerts"])
    assert summary["monitor"]["counters"]["received"]["state"] > 100
    report = (out / "report.md").read_text()
    assert "What the monitor observed" in report and "to obstacle box" in report
    assert (out / "figures" / "pair_distances.png").exists()
