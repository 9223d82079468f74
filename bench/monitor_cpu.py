"""Benchmark (not a test): CPU of `swarmctl monitor` observing N vehicles over real Zenoh.

A publisher process stands in for N agents: each vehicle's binary state at the
controller's rate (``controller.rate_hz``, 50 Hz in the shipped configs) and its
JSON status at ``mission.status_hz`` (2 Hz), with what real statuses carry (heard ids
and link ages of every neighbour within Delta, d_ij of every other vehicle, its last
8 events). The monitor is the real `swarmctl monitor` process (health lines at its
default 2 Hz, recording at 10 Hz), connected to the publisher over TCP loopback. Its
CPU is read from /proc (user + system) over a window after a warm-up; the publisher's
is reported too (it is not the monitor's), and so is that of a bare Zenoh subscriber
of the same keys that only drains its rings, beside it (the floor any Python observer
of this traffic pays: Zenoh's own threads receiving 5000 samples a second).

    python bench/monitor_cpu.py [--vehicles 100] [--window 20] [--warmup 5] [--reconfiguring]

The window starts once a health line counts every vehicle ok (the monitor hears all).

Goal: < 0.2 of one core for 100 vehicles.
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent.parent
CLK = os.sysconf("SC_CLK_TCK")


def config_for(n: int, path: Path) -> dict:
    """n vehicles on a grid at 0.6 Delta spacing (each hears its grid neighbours)."""
    tree = yaml.safe_load((HERE / "configs" / "paper-6dof.yaml").read_text())
    tree = copy.deepcopy(tree)
    side = int(np.ceil(np.sqrt(n)))
    spacing = 0.6 * tree["geometry"]["comm_radius_m"]
    tree["vehicles"] = [{"id": k + 1, "start_enu_m": [(k % side) * spacing,
                                                      (k // side) * spacing, 0.0]}
                        for k in range(n)]
    tree["formation"] = {"desired_m": spacing}
    tree["obstacles"] = []
    tree["swarm"]["name"] = f"bench{os.getpid()}"
    path.write_text(yaml.safe_dump(tree))
    return tree


def publisher(cfg_path: str, port: int, seconds: float, reconfiguring: bool) -> None:
    """The N agents' publications, paced on wall time (run in a child process)."""
    from swarmctl import config
    from swarmctl.bus import codec, records
    from swarmctl.bus.codec import VehicleState
    from swarmctl.bus.records import VehicleStatus
    from swarmctl.bus.session import local_peer_spec, open_session, state_key, status_key
    import zenoh

    cfg = config.load(cfg_path)
    ids = cfg.vehicle_ids
    p0 = cfg.start_positions() + np.array([0.0, 0.0, 20.0])
    d = np.linalg.norm(p0[:, None] - p0[None], axis=-1)
    delta = cfg.geometry.comm_radius_m
    heard = {v: [ids[j] for j in np.flatnonzero((d[k] < delta) & (d[k] > 0))]
             for k, v in enumerate(ids)}
    sess = open_session(local_peer_spec(port))
    cc = zenoh.CongestionControl.DROP
    spub = {v: sess.declare_publisher(state_key(cfg.swarm.name, v), congestion_control=cc,
                                      express=True) for v in ids}
    tpub = {v: sess.declare_publisher(status_key(cfg.swarm.name, v), congestion_control=cc)
            for v in ids}
    rate, status_hz = cfg.controller.rate_hz, cfg.mission.status_hz
    # statuses carry d_ij where it differs from the config: none in a steady formation,
    # every other vehicle's while a `formation set` blends (--reconfiguring)
    reconf = {v: {str(o): 31.0 for o in ids if o != v} for v in ids} if reconfiguring else {}
    events = [{"n": n, "t_s": float(n), "kind": "lifecycle",
               "text": f"vehicle 1: an event of typical length, number {n} ({'x' * 40})"}
              for n in range(8)]
    t0 = time.monotonic()
    tick, seq, states, statuses = 0, 0, 0, 0
    next_status = t0
    print("publishing", flush=True)
    while (now := time.monotonic()) - t0 < seconds:
        t = now - t0
        off = np.array([np.sin(0.2 * t), np.cos(0.2 * t), 0.0])
        for k, v in enumerate(ids):
            spub[v].put(codec.encode_vehicle_state(VehicleState(
                v, seq, t, tuple(p0[k] + off), (0.2 * off[1], -0.2 * off[0], 0.0))))
        states += len(ids)
        seq += 1
        if now >= next_status:
            next_status += 1.0 / status_hz
            for k, v in enumerate(ids):
                tpub[v].put(records.encode_status(VehicleStatus(
                    vehicle_id=v, state="formation", t_s=t, flavour="px4", mode="OFFBOARD",
                    armed=True, neighbours_heard=len(heard[v]),
                    position_enu_m=tuple(p0[k] + off), speed_mps=0.2,
                    link_ages_s={str(h): 0.02 for h in heard[v]}, height_above_home_m=20.0,
                    hover_estimate=0.5, yaw_enu_rad=0.0,
                    desired_m=reconf.get(v, {}),
                    recent_events=[{**e, "text": e["text"].replace("1", str(v), 1)}
                                   for e in events])))
            statuses += len(ids)
        tick += 1
        time.sleep(max(0.0, t0 + tick / rate - time.monotonic()))
    print(json.dumps({"states": states, "statuses": statuses,
                      "cpu_s": sum(os.times()[:2]), "wall_s": time.monotonic() - t0}), flush=True)
    sess.close()


def bare(port: int, swarm: str) -> None:
    """The floor: one Zenoh session subscribed to the same keys, draining its rings and
    doing nothing else (what any Python observer of this traffic costs at least)."""
    import asyncio
    import zenoh
    from swarmctl.bus.session import SessionSpec, all_states_key, all_status_key, open_session

    async def run():
        sess = open_session(SessionSpec(connect=(f"tcp/127.0.0.1:{port}",)))
        rings = [sess.declare_subscriber(k(swarm), zenoh.handlers.RingChannel(16384))
                 for k in (all_states_key, all_status_key)]
        print("subscribed", flush=True)
        n = 0
        while True:
            await asyncio.sleep(0.1)
            for r in rings:
                while (smp := r.try_recv()) is not None:
                    n += len(smp.payload.to_bytes())
    asyncio.run(run())


def cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / CLK      # utime + stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=100)
    ap.add_argument("--window", type=float, default=20.0, help="measured seconds")
    ap.add_argument("--warmup", type=float, default=5.0)
    ap.add_argument("--reconfiguring", action="store_true",
                    help="every status carries a changed d_ij to every other vehicle (the "
                         "worst case: a `formation set` blending)")
    ap.add_argument("--publisher", nargs=4, help=argparse.SUPPRESS)
    ap.add_argument("--bare", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.bare:
        bare(int(args.bare[0]), args.bare[1])
        return 0
    if args.publisher:
        publisher(args.publisher[0], int(args.publisher[1]), float(args.publisher[2]),
                  args.publisher[3] == "1")
        return 0
    from swarmctl.ports import free_tcp_port
    tmp = Path(tempfile.mkdtemp(prefix="monitor_cpu_"))
    cfg_path = tmp / "bench.yaml"
    tree = config_for(args.vehicles, cfg_path)
    port = free_tcp_port()
    pub = subprocess.Popen([sys.executable, __file__, "--publisher", str(cfg_path), str(port),
                            "3600", "1" if args.reconfiguring else "0"], stdout=subprocess.PIPE, text=True, cwd=HERE)
    assert pub.stdout.readline().strip() == "publishing"
    out = tmp / "out"
    floor = subprocess.Popen([sys.executable, __file__, "--bare", str(port), tree["swarm"]["name"]],
                             stdout=subprocess.PIPE, text=True, cwd=HERE)
    assert floor.stdout.readline().strip() == "subscribed"
    mon = subprocess.Popen([sys.executable, "-m", "swarmctl.cli.main", "monitor", "--config",
                            str(cfg_path), "--zenoh", f"tcp/127.0.0.1:{port}", "--out", str(out)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=HERE)

    def lines() -> list[dict]:
        path = out / "health.jsonl"
        text = path.read_text() if path.exists() else ""
        return [json.loads(x) for x in text.splitlines() if x.endswith("}")]
    t_end = time.monotonic() + 120
    while not any(ln["vehicles_ok"] == args.vehicles for ln in lines()):   # it hears them all
        assert time.monotonic() < t_end and mon.poll() is None, "the monitor heard not all"
        time.sleep(0.2)
    time.sleep(args.warmup)
    c0, p0, f0, w0, n0 = (cpu_s(mon.pid), cpu_s(pub.pid), cpu_s(floor.pid), time.monotonic(),
                          len(lines()))
    time.sleep(args.window)
    c1, p1, f1, w1 = cpu_s(mon.pid), cpu_s(pub.pid), cpu_s(floor.pid), time.monotonic()
    floor.terminate()
    floor.wait(timeout=30)
    window = lines()[n0:]
    mon.send_signal(signal.SIGINT)
    _, err = mon.communicate(timeout=300)
    pub.terminate()
    pub.wait(timeout=30)
    summary = json.loads((out / "summary.json").read_text())
    res = {"vehicles": args.vehicles, "reconfiguring": args.reconfiguring, "state_rate_hz": tree["controller"].get("rate_hz", 50.0),
           "status_rate_hz": tree["mission"].get("status_hz", 2.0) if "mission" in tree else 2.0,
           "window_s": round(w1 - w0, 2), "monitor_cpu_cores": round((c1 - c0) / (w1 - w0), 3),
           "bare_subscriber_cpu_cores": round((f1 - f0) / (w1 - w0), 3),
           "publisher_cpu_cores": round((p1 - p0) / (w1 - w0), 3),
           "health_lines_in_window": len(window),
           "lines_with_all_vehicles_ok": sum(ln["vehicles_ok"] == args.vehicles for ln in window),
           "heard_edges": window[-1]["heard_edges"] if window else None,
           "received_total": summary["monitor"]["counters"]["received"],
           "dropped": summary["monitor"]["counters"]["dropped"], "monitor_end": err.strip()[-160:]}
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
