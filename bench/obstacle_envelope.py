"""Benchmark (not a test): the speed envelope of Theorem 1 under saturation.

A formation at rest on its desired triangle (configs/paper-6dof.yaml, 6-DOF,
T_max = 2 m g, tilt <= 35 deg) meets one obstacle head-on at vehicle 1 at a
constant speed. For each speed we report the smallest obstacle distance
(barrier delta_o), the smallest pair distance (barrier delta), the largest
initial-edge distance (barrier Delta) and whether an initial edge was lost.
Run with both inner-band forms: the printed (7) and hold-max.

    python bench/obstacle_envelope.py [--speeds 2 4 6 ...] [--model 6dof]
"""
from __future__ import annotations

import argparse
import copy
import time

import numpy as np
import yaml

from swarmctl import config, sim
from swarmctl.report import summarize

TRIANGLE = [[0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [20.0, 20.0 * np.sqrt(3), 0.0]]


def scenario(speed_mps: float, inner_band: str, base: dict) -> config.ScenarioCfg:
    tree = copy.deepcopy(base)
    for v, p in zip(tree["vehicles"], TRIANGLE):
        v["start_enu_m"] = p
        v["velocity_enu_mps"] = [0.0, 0.0, 0.0]
    tree["obstacles"] = [{"id": "head-on", "path": {
        "type": "constant", "start_enu_m": [-60.0, 0.0, 0.0],
        "velocity_enu_mps": [speed_mps, 0.0, 0.0]}}]
    tree["controller"]["inner_band"] = inner_band
    tree["sim"]["duration_s"] = min(60.0 / speed_mps + 15.0, 60.0)
    tree.pop("default_case", None)
    tree.pop("cases", None)
    return config.from_tree(tree, "bench")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/paper-6dof.yaml")
    ap.add_argument("--speeds", type=float, nargs="+", default=[2, 4, 6, 8, 10, 12, 14, 16, 20])
    ap.add_argument("--model", default="6dof", choices=["6dof", "point-mass"])
    args = ap.parse_args()
    base = yaml.safe_load(open(args.config))
    print(f"| inner band | obstacle speed m/s | min obstacle dist m (delta_o 5) | min pair m (delta 5) "
          f"| max initial edge m (Delta 50) | lost edges | barrier kept |")
    print("|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    for band in ("hold_max", "printed"):
        for v in args.speeds:
            cfg = scenario(v, band, base)
            rec = sim.run(cfg, model_name=args.model)
            s = summarize(rec)
            o = min(x["min_m"] for x in s["obstacles"]["head-on"].values())
            pmin = min(p["min_m"] for p in s["pairs"].values())
            pmax = max(p["max_m"] for p in s["pairs"].values())
            lost = len(s["connectivity"]["lost_edges"])
            ok = o > 5.0 and pmin > 5.0 and lost == 0
            print(f"| {band} | {v:g} | {o:.2f} | {pmin:.2f} | {pmax:.2f} | {lost} | {'yes' if ok else 'NO'} |",
                  flush=True)
    print(f"\n(model {args.model}, {time.perf_counter() - t0:.0f} s wall)")


if __name__ == "__main__":
    main()
