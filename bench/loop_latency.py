"""Benchmark (not a test): the full loop, bridge + agents + Zenoh + MAVLink.

- agent latency from telemetry received to SET_ATTITUDE_TARGET sent
  (median, p99) over every control step of every agent;
- real-time factor of the formation phase in lockstep for N = 3 (the paper
  scenario) and N = 30 (a random connected start), all in one process.

    python bench/loop_latency.py [--duration 30] [--sizes 3 30]
"""
from __future__ import annotations

import argparse
import asyncio
import copy
import time

import numpy as np
import yaml

from swarmctl import config
from swarmctl.agent.run import RunOptions, run_swarm


def grid_config(n: int, base: dict) -> config.ScenarioCfg:
    """n vehicles on a jittered grid with spacing 0.6 Delta (connected start), no obstacles."""
    tree = copy.deepcopy(base)
    rng = np.random.default_rng(n)
    side = int(np.ceil(np.sqrt(n)))
    spacing = 0.6 * tree["geometry"]["comm_radius_m"]
    tree["vehicles"] = []
    for k in range(n):
        x, y = (k % side) * spacing, (k // side) * spacing
        jitter = rng.uniform(-2, 2, 3)
        tree["vehicles"].append({"id": k + 1, "start_enu_m": [x + jitter[0], y + jitter[1],
                                                              5.0 + jitter[2]],
                                 "flavour": "px4" if k % 2 == 0 else "ardupilot"})
    tree["formation"]["desired_m"] = spacing
    tree["obstacles"] = []
    tree.pop("cases", None)
    tree.pop("default_case", None)
    return config.from_tree(tree, f"grid{n}")


def measure(cfg, duration_s: float) -> dict:
    t0 = time.perf_counter()
    res = asyncio.run(run_swarm(cfg, RunOptions(duration_s=duration_s, record_latency=True,
                                                max_wall_s=1800)))
    lat = np.concatenate([np.asarray(a.stats.latency_s) for a in res.agents]) * 1e3
    busy = np.concatenate([np.asarray(a.stats.compute_s) for a in res.agents]) * 1e3
    return {"n": len(cfg.vehicles), "formation_s": res.summary["sim_time_s"],
            "formation_wall_s": res.summary["wall_time_s"], "total_wall_s": time.perf_counter() - t0,
            "rtf": res.summary["real_time_factor"], "lat_median_ms": float(np.median(lat)),
            "lat_p99_ms": float(np.percentile(lat, 99)), "steps": int(lat.size),
            "busy_median_ms": float(np.median(busy)), "busy_p99_ms": float(np.percentile(busy, 99)),
            "lockstep_timeouts": res.bridge_stats["lockstep_timeouts"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="formation seconds per run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 30])
    args = ap.parse_args()
    base = yaml.safe_load(open("configs/paper-6dof.yaml"))
    print("| vehicles | formation s | wall s (formation) | real-time factor | steps "
          "| received->sent median ms | p99 ms | agent compute median ms | p99 ms "
          "| lockstep timeouts |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        cfg = config.load("configs/paper-6dof.yaml") if n == 3 else grid_config(n, base)
        r = measure(cfg, args.duration)
        print(f"| {r['n']} | {r['formation_s']:.0f} | {r['formation_wall_s']:.1f} | {r['rtf']:.2f}x "
              f"| {r['steps']} | {r['lat_median_ms']:.2f} | {r['lat_p99_ms']:.2f} "
              f"| {r['busy_median_ms']:.2f} | {r['busy_p99_ms']:.2f} "
              f"| {r['lockstep_timeouts']} |", flush=True)


if __name__ == "__main__":
    main()
