"""Benchmark (not a test): the CPU of one frame's batched formation step, per vehicle.

What a fleet process (`swarmctl run`, `swarmctl fleet`) computes for its agents every
frame, without the I/O around it: N agents on the grid of bench/scale.py (spacing
0.6 Delta, no obstacles) or the paper's three (with its obstacles), each hearing the
others within Delta, stepped together by ``agent.fleet.batched_step``. Reported: the
median over rounds of the CPU microseconds per vehicle and frame.

    python bench/fleet_step.py [--sizes 3 30 100] [--frames 200] [--rounds 5]
                               [--baseline-tree DIR]

``--baseline-tree DIR``: the same measurement on another checkout, run interleaved with
this one round by round (the machine's speed drifts; only a round's pair compares).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent.parent


def _frames(n: int):
    """(config, controllers, per frame the StepRequest list)."""
    sys.path.insert(0, str(HERE / "bench"))
    import scale
    from swarmctl import config
    from swarmctl.agent.controller import AgentController, HeardNeighbour, HeardObstacle
    from swarmctl.agent.fleet import StepRequest

    if n == 3:
        cfg = config.load(str(HERE / "configs/paper-6dof.yaml"))
    else:
        base = yaml.safe_load(open(HERE / "configs/paper-6dof.yaml"))
        cfg = scale.grid_config(n, base, 10.0)
    ids = cfg.vehicle_ids
    cs = [AgentController(cfg, vid) for vid in ids]
    p = cfg.start_positions() + np.array([0.0, 0.0, 10.0])
    delta = cfg.geometry.comm_radius_m
    obs = [HeardObstacle("o1", p.mean(axis=0) + (30.0, 0.0, 0.0), (-1.0, 0.0, 0.0))] \
        if n == 3 else []
    rng = np.random.default_rng(1)

    def frame(t):
        q = p + rng.normal(0.0, 0.05, p.shape)
        v = rng.normal(0.0, 0.1, p.shape)
        reqs = []
        for k, c in enumerate(cs):
            d = np.linalg.norm(q - q[k], axis=1)
            nbs = [HeardNeighbour(ids[m], tuple(q[m]), tuple(v[m]), (0.0, 0.0, 0.0))
                   for m in np.flatnonzero(d < delta) if m != k]
            reqs.append(StepRequest(c, q[k], v[k], nbs, obs, 0.02, float(q[k][2] - 8.0),
                                    t_s=t))
        return reqs
    return cs, frame


def measure(n: int, frames: int) -> float:
    """CPU microseconds per vehicle and frame of ``batched_step``, in this interpreter."""
    from swarmctl.agent.fleet import batched_step
    _cs, frame = _frames(n)
    for k in range(20):                       # compile and warm the kernels
        batched_step(frame(1.0 + 0.02 * k))
    work = [frame(2.0 + 0.02 * k) for k in range(frames)]
    c0 = time.process_time()
    for reqs in work:
        batched_step(reqs)
    return (time.process_time() - c0) / (frames * n) * 1e6


def _child(tree: str | None, n: int, frames: int) -> float:
    env = dict(os.environ)
    if tree:
        env["PYTHONPATH"] = str(Path(tree).resolve())
    out = subprocess.run([sys.executable, __file__, "--child", str(n), str(frames)],
                         env=env, capture_output=True, text=True, check=True, cwd=tree or HERE)
    return json.loads(out.stdout.strip().splitlines()[-1])["us"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 30, 100])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--baseline-tree")
    ap.add_argument("--child", type=int, nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps({"us": measure(*args.child)}))
        return
    print("| vehicles | " + ("before us/vehicle/frame | " if args.baseline_tree else "")
          + "this tree us/vehicle/frame |" + (" ratio |" if args.baseline_tree else ""))
    for n in args.sizes:
        this, base = [], []
        for _ in range(args.rounds):
            if args.baseline_tree:
                base.append(_child(args.baseline_tree, n, args.frames))
            this.append(_child(None, n, args.frames))
        row = f"| {n} | "
        if base:
            row += f"{np.median(base):.0f} | "
        row += f"{np.median(this):.0f} |"
        if base:
            row += f" {np.median(base) / np.median(this):.2f}x |"
        print(row, flush=True)


if __name__ == "__main__":
    main()
