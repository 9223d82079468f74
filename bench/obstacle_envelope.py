"""Benchmark (not a test): the obstacle speed envelope under actuator limits.

A formation at rest on its desired triangle (configs/paper-6dof.yaml, 6-DOF,
T_max = 2 m g, tilt <= 35 deg) meets obstacles at constant speed, in three
geometries: ``head-on`` (one obstacle along the line of vehicles 1 and 2, at
vehicle 1), ``crossing`` (one obstacle crossing vehicle 1's position at 90 deg
to the formation's edge 1-2) and ``pincer`` (two obstacles at vehicle 1 from
opposite sides at once). Each is flown with the safety layer (``cbf``) and with
the paper's law alone (``paper``). For each speed: the smallest obstacle
distance (barrier delta_o), the smallest pair distance (delta), the largest
initial-edge distance (Delta) and the edges lost. Beside it, the physical
limit: with detection at range R and lateral acceleration a = g tan(tilt_max),
a vehicle at rest clears delta_o + eps in t = sqrt(2 (delta_o + eps) / a), so no
law can do better than v = R / t against a head-on obstacle.

    python bench/obstacle_envelope.py [--speeds 2 4 ...] [--geometry head-on crossing pincer]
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
START_M = 60.0      # obstacles start this far from vehicle 1 (beyond detection)


def obstacles(geometry: str, speed_mps: float) -> list[dict]:
    def one(oid, start, direction):
        return {"id": oid, "path": {"type": "constant", "start_enu_m": start,
                                    "velocity_enu_mps": [speed_mps * c for c in direction]}}
    if geometry == "head-on":
        return [one("west", [-START_M, 0.0, 0.0], [1, 0, 0])]
    if geometry == "crossing":
        return [one("south", [0.0, -START_M, 0.0], [0, 1, 0])]
    return [one("west", [-START_M, 0.0, 0.0], [1, 0, 0]),
            one("north", [0.0, START_M, 0.0], [0, -1, 0])]


def scenario(speed_mps: float, geometry: str, mode: str, base: dict) -> config.ScenarioCfg:
    tree = copy.deepcopy(base)
    for v, p in zip(tree["vehicles"], TRIANGLE):
        v["start_enu_m"] = p
        v["velocity_enu_mps"] = [0.0, 0.0, 0.0]
    tree["obstacles"] = obstacles(geometry, speed_mps)
    tree["controller"].setdefault("safety", {})["mode"] = mode
    tree["sim"]["duration_s"] = min((START_M + 60.0) / speed_mps + 10.0, 60.0)
    tree.pop("default_case", None)
    tree.pop("cases", None)
    return config.from_tree(tree, "bench")


def physical_limit_mps(cfg: config.ScenarioCfg) -> float:
    geo, af = cfg.geometry, cfg.airframe
    lateral = config.G_MPS2 * np.tan(np.radians(af.tilt_max_deg))
    clear_s = np.sqrt(2.0 * (geo.obstacle_min_separation_m + geo.eps_m) / lateral)
    return (geo.obstacle_detection_m or geo.comm_radius_m) / clear_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/paper-6dof.yaml")
    ap.add_argument("--speeds", type=float, nargs="+",
                    default=[2, 4, 6, 8, 10, 12, 15, 20, 25, 30, 35, 40])
    ap.add_argument("--geometry", nargs="+", default=["head-on", "crossing", "pincer"],
                    choices=["head-on", "crossing", "pincer"])
    ap.add_argument("--modes", nargs="+", default=["cbf", "paper"], choices=["cbf", "paper"])
    ap.add_argument("--model", default="6dof", choices=["6dof", "point-mass"])
    args = ap.parse_args()
    base = yaml.safe_load(open(args.config))
    print(f"physical limit (head-on, detection at R, lateral g tan(tilt)): "
          f"{physical_limit_mps(config.from_tree(base, args.config)):.1f} m/s\n")
    print("| geometry | law | obstacle speed m/s | min obstacle dist m (delta_o 5) | min pair m (delta 5) "
          "| max initial edge m (Delta 50) | lost edges | invariants kept |")
    print("|---|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    for geometry in args.geometry:
        for mode in args.modes:
            for v in args.speeds:
                cfg = scenario(v, geometry, mode, base)
                s = summarize(sim.run(cfg, model_name=args.model))
                o = min(x["min_m"] for per in s["obstacles"].values() for x in per.values())
                pmin = min(p["min_m"] for p in s["pairs"].values())
                pmax = max(p["max_m"] for p in s["pairs"].values())
                lost = len(s["connectivity"]["lost_edges"])
                ok = o > 5.0 and pmin > 5.0 and lost == 0
                print(f"| {geometry} | {mode} | {v:g} | {o:.2f} | {pmin:.2f} | {pmax:.2f} | {lost} "
                      f"| {'yes' if ok else 'NO'} |", flush=True)
    print(f"\n(model {args.model}, {time.perf_counter() - t0:.0f} s wall)")


if __name__ == "__main__":
    main()
