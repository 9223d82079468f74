"""Benchmark (not a test): the swarm as separate processes, a `sitl-bridge --lockstep`
process and P `swarmctl fleet` processes (each flying a share of the vehicles' agents),
on Zenoh over loopback TCP and MAVLink over loopback UDP: what a second core gives.

The grid of bench/scale.py (spacing 0.6 Delta, no obstacles). Over the formation
phase (from every agent engaged to the first fleet process done), from the bridge's
status lines (vehicle time) and /proc (CPU of every process):

- real-time factor: vehicle seconds / wall seconds;
- CPU seconds of all processes per vehicle second, and of the bridge's alone;
- the bridge's lockstep timeouts (frames stepped before every setpoint came, after
  ``LOCKSTEP_TIMEOUT_S`` of wall time, as `swarmctl run` waits).

    python bench/fleet_processes.py [--sizes 30 100] [--processes 1 2] [--duration 10]
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(HERE / "bench"))
import scale  # noqa: E402

from swarmctl import ports  # noqa: E402

STATUS = re.compile(r"t=([0-9.]+)s frames=\d+ .*lockstep_timeouts=(\d+)")
TICK_S = os.sysconf("SC_CLK_TCK")
# the bridge's wait for a frame's last setpoint, as `swarmctl run` gives its own bridge (the
# CLI's default 0.1 s let a slow 100-vehicle fleet's frames run on without its setpoints)
LOCKSTEP_TIMEOUT_S = 1.0


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK_S


class BridgeLog:
    """The bridge's status lines as (wall, vehicle t, lockstep timeouts), read as they come."""

    def __init__(self, proc: subprocess.Popen, path: Path):
        self.points: list[tuple[float, float, int]] = []
        self.serving = threading.Event()
        self._file = open(path, "w")
        threading.Thread(target=self._read, args=(proc.stderr,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in iter(stream.readline, ""):
            self._file.write(line)
            if "serving" in line:
                self.serving.set()
            m = STATUS.search(line)
            if m:
                self.points.append((time.monotonic(), float(m[1]), int(m[2])))


def measure(n: int, processes: int, duration_s: float, workdir: Path) -> dict:
    base = yaml.safe_load(open(HERE / "configs/paper-6dof.yaml"))
    cfg_path = workdir / f"grid{n}.yaml"
    cfg_path.write_text(yaml.safe_dump(scale.grid_tree(n, base, duration_s)))
    udp, udp_local = ports.free_udp_block(n), ports.free_udp_block(n)
    zenoh = f"tcp/127.0.0.1:{ports.free_tcp_port()}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", str(cfg_path), "--lockstep",
         "--udp-base", str(udp), "--udp-local-base", str(udp_local), "--no-tcp",
         "--status-every", "0.25", "--lockstep-timeout", str(LOCKSTEP_TIMEOUT_S)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, cwd=HERE)
    blog = BridgeLog(bridge, workdir / f"bridge{n}-{processes}.log")
    fleets: list[subprocess.Popen] = []
    logs: list[Path] = []
    try:
        if not blog.serving.wait(120):
            raise RuntimeError("the bridge did not start")
        ids = list(range(1, n + 1))
        shares = [ids[k::processes] for k in range(processes)]
        for k, share in enumerate(shares):
            logs.append(workdir / f"fleet{n}-{processes}-{k}.log")
            zen = ["--listen", zenoh] if k == 0 else ["--zenoh", zenoh]
            fleets.append(subprocess.Popen(
                [sys.executable, "-m", "swarmctl.cli.main", "fleet", "--config", str(cfg_path),
                 "--vehicles", ",".join(map(str, share)),
                 "--mavlink-base", f"udpin:127.0.0.1:{{id+{udp - 1}}}", *zen,
                 "--allow-param-set", "--auto-arm", "--duration", str(duration_s),
                 "--link-timeout", "120"],
                stdout=subprocess.DEVNULL, stderr=open(logs[-1], "w"), env=env, cwd=HERE))
            if k == 0:
                time.sleep(2.0)          # the listening session up before the others connect
        deadline = time.monotonic() + 1800
        start = end = None
        while all(f.poll() is None for f in fleets):
            if time.monotonic() > deadline:
                raise RuntimeError("no end within the bound")
            if start is None:
                engaged = sum(p.read_text().count("controller engaged") for p in logs)
                if engaged >= n and blog.points:
                    start = (blog.points[-1], [_cpu_s(p.pid) for p in [bridge, *fleets]])
            elif blog.points[-1][0] > start[0][0]:
                end = (blog.points[-1], [_cpu_s(p.pid) for p in [bridge, *fleets]])
            time.sleep(0.1)
        if start is None or end is None:
            raise RuntimeError("the formation was not measured: " + " | ".join(
                p.read_text()[-300:] for p in logs))
    finally:
        for p in fleets + [bridge]:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in fleets + [bridge]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    (w0, t0, to0), (w1, t1, to1) = start[0], end[0]
    return {"n": n, "processes": processes, "vehicle_s": t1 - t0, "rtf": (t1 - t0) / (w1 - w0),
            "cpu_per_vehicle_s": (sum(end[1]) - sum(start[1])) / (t1 - t0),
            "bridge_cpu_per_vehicle_s": (end[1][0] - start[1][0]) / (t1 - t0),
            "lockstep_timeouts": to1 - to0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 100])
    ap.add_argument("--processes", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    print("| vehicles | fleet processes | formation s measured | real-time factor | "
          "CPU s per vehicle s (all processes) | of it the bridge's | lockstep timeouts |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            for k in args.processes:
                r = measure(n, k, args.duration, Path(tmp))
                print(f"| {n} | {k} | {r['vehicle_s']:.1f} | {r['rtf']:.2f}x | "
                      f"{r['cpu_per_vehicle_s']:.2f} | {r['bridge_cpu_per_vehicle_s']:.2f} | "
                      f"{r['lockstep_timeouts']} |", flush=True)


if __name__ == "__main__":
    main()
