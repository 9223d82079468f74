"""Benchmark (not a test): how the full loop scales with the swarm at fixed density.

For each N (vehicles on a jittered grid with spacing 0.6 Delta, the same density
at every N, no obstacles), one `swarmctl run --lockstep` in this interpreter
(bridge + agents + Zenoh + MAVLink in one process) measures over the formation
phase:

- real-time factor (vehicle seconds of formation / wall seconds);
- received bytes per agent per vehicle second: the state payloads (96 B each)
  that reached each agent's receive pipeline (``bus.counters.received``), i.e.
  what its link carried to it; Zenoh's own framing is not counted;
- decode CPU per agent: thread CPU seconds spent in ``NeighbourBus.process``
  (drain, decode, validate, range dropout) per vehicle second;
- agent step p99: wall time from the agent being woken by telemetry to its
  setpoint sent (``AgentStats.compute_s``), over every step of every agent (with
  the fleet's batched step, the wait for the frame's other agents included);
- process CPU seconds (every thread: bridge, agents, Zenoh) per vehicle second of
  the formation: what the loop costs, less sensitive than the real-time factor to
  other load on a shared machine (1 / this is the real-time factor on one free core).

``SCALE_FLEET=1`` / ``SCALE_FLEET=0``: the fleet's batched step (``RunOptions.batched_step``)
on / off, whatever the measured tree's default (the A/B of agent/fleet.py).

    python bench/scale.py [--sizes 10 30 100] [--duration 10] [--baseline-tree DIR]
    python bench/scale.py --bus-rounds 20 --sizes 30 100 300 [--baseline-tree DIR]

``--bus-rounds R``: the bus alone (no bridge, no agents, so N past the 250
MAVLink system ids of one bridge): N ``NeighbourBus`` on 4 peer sessions at the
grid's positions, R states each; received bytes and decode CPU per agent.

``--baseline-tree DIR``: the same measurement on another checkout (e.g.
``git worktree add ../swarmctl-base <rev>``), run interleaved with this one.
"""
from __future__ import annotations

import argparse
import asyncio
import copy
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent.parent
STATE_BYTES = 96          # VehicleState payload (docs/bus.md)


def grid_positions(n: int, spacing_m: float) -> np.ndarray:
    """(n, 3) points of a jittered square grid, 10 m up."""
    rng = np.random.default_rng(n)
    side = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    p = np.stack([(k % side) * spacing_m, (k // side) * spacing_m, np.full(n, 10.0)], axis=1)
    return p + rng.uniform(-2, 2, (n, 3))


def grid_config(n: int, base: dict, duration_s: float):
    """n vehicles on a jittered square grid, spacing 0.6 Delta (fixed density), 10 m up,
    ground at 0 (a short take-off), no obstacles."""
    from swarmctl import config
    return config.from_tree(grid_tree(n, base, duration_s), f"grid{n}")


def grid_tree(n: int, base: dict, duration_s: float) -> dict:
    """The config tree of :func:`grid_config` (for a YAML file other processes load)."""
    tree = copy.deepcopy(base)
    spacing = 0.6 * tree["geometry"]["comm_radius_m"]
    tree["vehicles"] = [{"id": k + 1, "start_enu_m": [float(x) for x in p],
                         "flavour": "px4" if k % 2 == 0 else "ardupilot"}
                        for k, p in enumerate(grid_positions(n, spacing))]
    tree["formation"] = {"desired_m": spacing}
    tree["obstacles"] = []
    tree["sim"]["ground_z_m"] = 0.0
    if os.environ.get("SCALE_BUS_FLAT"):      # this tree with the flat bus (A/B of the cells)
        tree.setdefault("bus", {})["spatial"] = False
    tree["sim"]["duration_s"] = duration_s
    for key in ("cases", "default_case"):
        tree.pop(key, None)
    return tree


def fleet_stats(agents) -> dict:
    """The fleet's batches (agent/fleet.py) if the measured tree has one."""
    fleet = getattr(agents[0].options, "fleet", None) if agents else None
    if fleet is None:
        return {}
    return {"fleet_batches": fleet.batches, "fleet_steps": fleet.stepped,
            "fleet_timeouts": fleet.timeouts}


def measure(n: int, duration_s: float) -> dict:
    """One run in this interpreter (whatever `swarmctl` it imports)."""
    from swarmctl.run.swarm import RunOptions, run_swarm
    from swarmctl.bus import neighbours

    cpu: dict[int, float] = {}
    process = neighbours.NeighbourBus.process

    def timed_process(self):
        t0 = time.thread_time()
        process(self)
        cpu[self.own_id] = cpu.get(self.own_id, 0.0) + time.thread_time() - t0

    neighbours.NeighbourBus.process = timed_process
    base = yaml.safe_load(open(Path.cwd() / "configs/paper-6dof.yaml"))  # the measured tree's
    cfg = grid_config(n, base, duration_s)
    marks = []

    def snapshot(t_formation_s, agents):
        return {"t": t_formation_s, "wall": time.perf_counter(), "cpu_s": time.process_time(),
                "rx": {a.vehicle_id: a.bus.counters.received for a in agents},
                "cpu": dict(cpu)}

    t0 = time.perf_counter()
    done: list[dict] = []

    def hook(t_formation_s, _bridge, agents):   # about every formation frame
        snap = snapshot(t_formation_s, agents)
        if marks:
            marks[1:] = [snap]
        else:
            marks.append(snap)
        if t_formation_s >= duration_s - 0.05 and not done:
            # the result as the formation ends: a failure while tearing down loses nothing
            done.append(result(agents, _bridge.stats() if hasattr(_bridge, "stats") else {}))
            print(json.dumps(done[0]), flush=True)

    def result(agents, bridge_stats) -> dict:
        a, b = marks[0], marks[-1]
        vehicle_s = b["t"] - a["t"]
        ids = sorted(b["rx"])
        rx = np.array([b["rx"][i] - a["rx"][i] for i in ids]) * STATE_BYTES / vehicle_s
        dec = np.array([b["cpu"].get(i, 0.0) - a["cpu"].get(i, 0.0) for i in ids]) / vehicle_s
        busy = np.concatenate([np.asarray(x.stats.compute_s) for x in agents]) * 1e3
        lat = np.concatenate([np.asarray(x.stats.latency_s) for x in agents]) * 1e3
        return {"n": n, "formation_s": vehicle_s, "formation_wall_s": b["wall"] - a["wall"],
                "rtf": vehicle_s / (b["wall"] - a["wall"]),
                "cpu_per_vehicle_s": (b["cpu_s"] - a["cpu_s"]) / vehicle_s,
                "total_wall_s": time.perf_counter() - t0,
                "rx_bytes_per_s_mean": float(rx.mean()), "rx_bytes_per_s_max": float(rx.max()),
                "decode_cpu_ms_per_s_mean": float(dec.mean() * 1e3),
                "step_p99_ms": float(np.percentile(busy, 99)),
                "step_median_ms": float(np.median(busy)),
                "latency_p99_ms": float(np.percentile(lat, 99)),
                "lockstep_timeouts": bridge_stats.get("lockstep_timeouts", -1),
                **fleet_stats(agents),
                "load_avg_1min": os.getloadavg()[0]}

    fleet_env = os.environ.get("SCALE_FLEET")       # the A/B of the fleet's batched step
    kw = {} if fleet_env is None else {"batched_step": fleet_env != "0"}
    res = asyncio.run(run_swarm(cfg, RunOptions(duration_s=duration_s, record_latency=True,
                                                max_wall_s=3600, **kw), hooks=hook))
    total = time.perf_counter() - t0
    a, b = marks[0], marks[-1]
    vehicle_s = b["t"] - a["t"]
    ids = sorted(b["rx"])
    rx = np.array([b["rx"][i] - a["rx"][i] for i in ids]) * STATE_BYTES / vehicle_s
    dec = np.array([b["cpu"].get(i, 0.0) - a["cpu"].get(i, 0.0) for i in ids]) / vehicle_s
    busy = np.concatenate([np.asarray(x.stats.compute_s) for x in res.agents]) * 1e3
    lat = np.concatenate([np.asarray(x.stats.latency_s) for x in res.agents]) * 1e3
    return {"n": n, "formation_s": vehicle_s, "formation_wall_s": b["wall"] - a["wall"],
            "rtf": vehicle_s / (b["wall"] - a["wall"]), "total_wall_s": total,
            "cpu_per_vehicle_s": (b["cpu_s"] - a["cpu_s"]) / vehicle_s,
            "rx_bytes_per_s_mean": float(rx.mean()), "rx_bytes_per_s_max": float(rx.max()),
            "decode_cpu_ms_per_s_mean": float(dec.mean() * 1e3),
            "step_p99_ms": float(np.percentile(busy, 99)),
            "step_median_ms": float(np.median(busy)),
            "latency_p99_ms": float(np.percentile(lat, 99)),
            "lockstep_timeouts": res.bridge_stats["lockstep_timeouts"], **fleet_stats(res.agents),
            "load_avg_1min": os.getloadavg()[0]}


def measure_bus(n: int, rounds: int) -> dict:
    """The bus alone: n NeighbourBus on 4 meshed peer sessions at the grid's positions
    (held), each publishing ``rounds`` states; what reaches each receiver and the CPU of
    draining it. The bus of the measured tree as an agent builds it from the config
    (cells when it has them and ``bus.spatial`` is on)."""
    import inspect

    from swarmctl.bus.filters import ManualClock, NeighbourParams
    from swarmctl.bus.neighbours import NeighbourBus
    from swarmctl.bus.session import free_tcp_port, local_peer_spec, open_session

    base = yaml.safe_load(open(Path.cwd() / "configs/paper-6dof.yaml"))
    cfg = grid_config(min(n, 10), base, 10.0)      # geometry and bus settings only
    geo, bus_cfg = cfg.geometry, cfg.bus
    kw = {}
    if "cells" in inspect.signature(NeighbourBus).parameters and bus_cfg.spatial:
        from swarmctl.bus.cells import CellGrid
        kw["cells"] = CellGrid(bus_cfg.cell_side_m(geo.comm_radius_m), geo.comm_radius_m,
                               bus_cfg.cell_margin_m)
    ports = [free_tcp_port() for _ in range(4)]
    sessions = [open_session(local_peer_spec(ports[i], ports[:i])) for i in range(4)]
    clock = ManualClock(0.0)
    params = NeighbourParams(geo.comm_radius_m, geo.comm_radius_m, 10.0)
    p0 = grid_positions(n, 0.6 * geo.comm_radius_m)   # ids 1..n: past 250 on the bus alone

    async def run() -> dict:
        buses = [NeighbourBus(sessions[k % 4], "scalebus", v, params, clock, queue_max=4096,
                              tick_s=3600.0,   # no pump: every drain below is timed
                              **kw) for k, v in enumerate(range(1, n + 1))]
        for b in buses:
            await b.__aenter__()
        try:
            for b, p in zip(buses, p0):
                b.set_own_position(tuple(p))
            await asyncio.sleep(1.0)                  # subscriptions reach the peers
            for b in buses:
                b.process()
            rx0 = [b.counters.received for b in buses]
            cpu = np.zeros(n)
            for _ in range(rounds):
                clock.advance(0.02)
                for k, (b, p) in enumerate(zip(buses, p0)):
                    b.publish_own(clock.now_s(), tuple(p), (0.0, 0.0, 0.0))
                    if k % 10 == 9:
                        await asyncio.sleep(0.001)   # paced as 50 Hz vehicles would be
                await asyncio.sleep(0.05 + n * 2e-4)      # let the round arrive
                for k, b in enumerate(buses):
                    t0 = time.thread_time()
                    b.process()
                    cpu[k] += time.thread_time() - t0
            rx = np.array([b.counters.received for b in buses]) - rx0
            heard = np.array([len(b.neighbours()) for b in buses])
        finally:
            for b in buses:
                await b.__aexit__(None, None, None)
        per_s = 1.0 / (rounds * 0.02)   # at the 50 Hz state rate
        return {"n": n, "spatial": bool(kw), "rx_bytes_per_s_mean": float(rx.mean()) * STATE_BYTES
                * per_s, "rx_bytes_per_s_max": float(rx.max()) * STATE_BYTES * per_s,
                "decode_cpu_ms_per_s_mean": float(cpu.mean()) * 1e3 * per_s,
                "heard_mean": float(heard.mean())}

    try:
        return asyncio.run(run())
    finally:
        for s in sessions:
            s.close()


def measure_in(tree: Path, n: int, duration_s: float, bus_rounds: int = 0) -> dict:
    """The same measurement in a fresh interpreter importing the code of ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    extra = ["--bus-rounds", str(bus_rounds)] if bus_rounds else []
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", str(n),
                          "--duration", str(duration_s), *extra], cwd=tree, env=env,
                         capture_output=True, text=True, timeout=7200)
    rows = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if out.returncode != 0 and rows:      # measured, then failed while tearing down
        return {**json.loads(rows[-1]), "teardown_error": True}
    if out.returncode != 0:
        tail = (out.stderr.strip().splitlines() or ["?"])[-1]
        return {"n": n, "error": tail.replace("|", "/")[:300]}   # one table cell
    return json.loads(out.stdout.strip().splitlines()[-1])


def row(label: str, r: dict) -> str:
    if "error" in r:
        return f"| {label} | {r['n']} | failed: {r['error']} |"
    return (f"| {label} | {r['n']} | {r['formation_s']:.1f} | {r['rtf']:.2f}x "
            f"| {r['total_wall_s']:.0f} | {r['rx_bytes_per_s_mean']:.0f} "
            f"| {r['rx_bytes_per_s_max']:.0f} | {r['decode_cpu_ms_per_s_mean']:.2f} "
            f"| {r['step_median_ms']:.2f} | {r['step_p99_ms']:.2f} | {r['latency_p99_ms']:.2f} "
            f"| {r['lockstep_timeouts']} | {r.get('cpu_per_vehicle_s', float('nan')):.2f} "
            f"| {r.get('load_avg_1min', float('nan')):.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="formation seconds per run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 100])
    ap.add_argument("--baseline-tree", type=Path, help="another checkout to compare against")
    ap.add_argument("--bus-rounds", type=int, default=0,
                    help="measure the bus alone (no bridge, no agents): states per vehicle")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)   # internal: one run, JSON out
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure_bus(args.one, args.bus_rounds) if args.bus_rounds
                         else measure(args.one, args.duration)))
        return
    if args.bus_rounds:
        print("| code | vehicles | spatial | heard (mean) | received B/s per agent (mean) "
              "| (max) | decode CPU ms/s per agent |")
        print("|---|---|---|---|---|---|---|")
        for n in args.sizes:
            for label, tree in (("baseline", args.baseline_tree), ("this", HERE)):
                if tree is None:
                    continue
                r = measure_in(Path(tree).resolve(), n, args.duration, args.bus_rounds)
                print(f"| {label} | {n} | failed: {r['error']} |" if "error" in r else
                      f"| {label} | {n} | {r['spatial']} | {r['heard_mean']:.1f} "
                      f"| {r['rx_bytes_per_s_mean']:.0f} | {r['rx_bytes_per_s_max']:.0f} "
                      f"| {r['decode_cpu_ms_per_s_mean']:.2f} |", flush=True)
        return
    print("| code | vehicles | formation s | real-time factor | wall s (whole run) "
          "| received B/s per agent (mean) | (max) | decode CPU ms/s per agent "
          "| agent step median ms | p99 ms | received->sent p99 ms | lockstep timeouts "
          "| process CPU s per vehicle s | load average |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        if args.baseline_tree:
            print(row("baseline", measure_in(args.baseline_tree.resolve(), n, args.duration)),
                  flush=True)
        print(row("this", measure_in(HERE, n, args.duration)), flush=True)


if __name__ == "__main__":
    main()
