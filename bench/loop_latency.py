"""Benchmark (not a test): the full loop, bridge + agents + Zenoh + MAVLink.

- agent latency from telemetry received to SET_ATTITUDE_TARGET sent
  (median, p99) over every control step of every agent;
- real-time factor of the formation phase in lockstep (vehicle seconds of
  formation / wall seconds from the first to the last formation frame;
  take-off excluded, it is shown separately as the whole run's wall time)
  for N = 3 (the paper scenario) and N = 30 (a random connected start), all
  in one process, as `swarmctl run --lockstep` runs it.

    python bench/loop_latency.py [--duration 30] [--sizes 3 30] [--repeat 2]
                                 [--baseline-tree DIR] [--secure] [--signing]

``--signing``: each size also with MAVLink 2 signing on every agent-autopilot
link (a fresh 32-byte key per vehicle, the embedded bridge holding it).

``--baseline-tree DIR``: also run the same measurement on another checkout
(e.g. ``git worktree add /tmp/base <rev>``), interleaved with this one in the
same session, so the two are compared side by side on the same machine load.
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


def grid_config(n: int, base: dict):
    """n vehicles on a jittered grid with spacing 0.6 Delta (connected start), no obstacles."""
    from swarmctl import config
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


def measure(n: int, duration_s: float, secure: bool = False, signing: bool = False) -> dict:
    """One run in this interpreter (whatever `swarmctl` it imports); ``secure``: with a
    fresh key directory (`swarmctl run --keys`: mutual TLS, access control, signed commands)."""
    from swarmctl import config
    try:
        from swarmctl.run.swarm import RunOptions, run_swarm
    except ImportError:       # a baseline tree from before swarmctl/run/
        from swarmctl.agent.run import RunOptions, run_swarm
    path = Path.cwd() / "configs/paper-6dof.yaml"   # the measured tree's own config
    cfg = config.load(path) if n == 3 else grid_config(n, yaml.safe_load(open(path)))
    if signing:   # MAVLink 2 signing on every agent <-> autopilot link, one key per vehicle
        import tempfile
        kdir = Path(tempfile.mkdtemp(prefix="bench-mavkeys-"))
        tree = cfg.model_dump(mode="json", exclude_none=True, by_alias=True)
        for v in tree["vehicles"]:
            (kdir / f"v{v['id']}.key").write_bytes(os.urandom(32))
            v["signing_key_file"] = str(kdir / f"v{v['id']}.key")
        cfg = config.from_tree(tree, f"{path.name} + signing")
    marks = []

    def hook(t_formation_s, _bridge, _agents):   # called about every formation frame
        marks.append((t_formation_s, time.perf_counter()))

    keys = {}
    if secure:
        import tempfile
        from swarmctl.security import keys as K
        keys["keys_dir"] = tempfile.mkdtemp(prefix="bench-keys-")
        K.init_dir(keys["keys_dir"], cfg.swarm.name, cfg.vehicle_ids, ["bench"])
    t0 = time.perf_counter()
    res = asyncio.run(run_swarm(cfg, RunOptions(duration_s=duration_s, record_latency=True,
                                                max_wall_s=1800, **keys), hooks=hook))
    total = time.perf_counter() - t0
    lat = np.concatenate([np.asarray(a.stats.latency_s) for a in res.agents]) * 1e3
    busy = np.concatenate([np.asarray(a.stats.compute_s) for a in res.agents]) * 1e3
    (ta, wa), (tb, wb) = marks[0], marks[-1]
    return {"n": n, "formation_s": tb - ta, "formation_wall_s": wb - wa,
            "rtf": (tb - ta) / (wb - wa), "total_wall_s": total,
            "lat_median_ms": float(np.median(lat)), "lat_p99_ms": float(np.percentile(lat, 99)),
            "steps": int(lat.size), "busy_median_ms": float(np.median(busy)),
            "busy_p99_ms": float(np.percentile(busy, 99)),
            "lockstep_timeouts": res.bridge_stats["lockstep_timeouts"]}


def measure_in(tree: Path, n: int, duration_s: float, secure: bool = False,
               signing: bool = False) -> dict:
    """The same measurement in a fresh interpreter importing the code of ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", str(n),
                          "--duration", str(duration_s)] + (["--secure"] if secure else [])
                         + (["--signing"] if signing else []),
                         cwd=tree, env=env,
                         capture_output=True, text=True, check=True, timeout=3600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def row(label: str, r: dict) -> str:
    return (f"| {label} | {r['n']} | {r['formation_s']:.0f} | {r['formation_wall_s']:.2f} "
            f"| {r['rtf']:.2f}x | {r['total_wall_s']:.1f} | {r['steps']} "
            f"| {r['lat_median_ms']:.2f} | {r['lat_p99_ms']:.2f} | {r['busy_median_ms']:.2f} "
            f"| {r['busy_p99_ms']:.2f} | {r['lockstep_timeouts']} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="formation seconds per run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 30])
    ap.add_argument("--repeat", type=int, default=1, help="runs per size (and per tree)")
    ap.add_argument("--baseline-tree", type=Path, help="another checkout to compare against")
    ap.add_argument("--secure", action="store_true",
                    help="also measure each size with `run --keys` (mutual TLS, access control)")
    ap.add_argument("--signing", action="store_true",
                    help="also measure each size with MAVLink 2 signing on every vehicle link")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)   # internal: one run, JSON out
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure(args.one, args.duration, args.secure, args.signing)))
        return
    print("| code | vehicles | formation s | wall s (formation) | real-time factor "
          "| wall s (whole run) | steps | received->sent median ms | p99 ms "
          "| agent compute median ms | p99 ms | lockstep timeouts |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        for _ in range(args.repeat):
            if args.baseline_tree:
                print(row("baseline", measure_in(args.baseline_tree.resolve(), n, args.duration)),
                      flush=True)
            print(row("this", measure_in(HERE, n, args.duration)), flush=True)
            if args.secure:
                print(row("this, --keys", measure_in(HERE, n, args.duration, secure=True)),
                      flush=True)
            if args.signing:
                print(row("this, MAVLink signing", measure_in(HERE, n, args.duration,
                                                              signing=True)), flush=True)


if __name__ == "__main__":
    main()
