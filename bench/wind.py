"""Benchmark (not a test): the paper scenario in wind, with and without the disturbance
observer and centroid anchor (docs/paper-mapping.md item 32).

``configs/paper-6dof.yaml`` (6-DOF, T_max = 2 m g, tilt <= 35 deg) in ArduCopter SITL's
SIM_WIND_SPD 8 m/s from the west (SIM_WIND_DIR 270), SIM_WIND_TURB 2 m/s, with
ArduPilot's multicopter drag on the air-relative velocity (V_t = 15 m/s): the cases
``wind`` (observer and anchor on, the 6-DOF default) and ``wind-no-observer``. For each:
the centroid's drift over the last 60 s (the formation at rest: largest distance from
where it was at the start of that window), its largest distance from where it was put
(the take-off centroid) over that window, the final formation error max |p_ij - d_ij|,
the closest pair (delta = 5 m), the closest obstacle (delta_o = 5 m), the longest initial
edge (Delta = 50 m) and the edges lost.

    python bench/wind.py [--duration 150] [--seeds 1 2 3] [--set sim.wind.tau_s=2]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from swarmctl import config, sim
from swarmctl.report import summarize
from swarmctl.report.recording import edge_indices, obstacle_distances_m, pair_distances_m

CASES = ("wind", "wind-no-observer")
WINDOW_S = 60.0


def metrics(rec, desired_m: float) -> dict:
    """The table's numbers of one run."""
    t = rec.t_s
    c = rec.p_enu_m.mean(axis=1)
    w = t >= t[-1] - WINDOW_S
    put = rec.p_enu_m[0].mean(axis=0)
    n = rec.n_vehicles
    ii, jj = np.triu_indices(n, 1)
    d = pair_distances_m(rec.p_enu_m, ii, jj)
    ei, ej = edge_indices(rec)
    de = pair_distances_m(rec.p_enu_m, ei, ej)
    od = obstacle_distances_m(rec)
    s = summarize(rec)
    return {
        "drift_60s_m": float(np.max(np.linalg.norm(c[w] - c[w][0], axis=1))),
        "from_put_m": float(np.max(np.linalg.norm(c[w] - put, axis=1))),
        "formation_err_m": float(np.max(np.abs(d[-1] - desired_m))),
        "min_pair_m": float(d.min()),
        "min_obstacle_m": float(od.min()) if od.size else float("nan"),
        "max_edge_m": float(de.max()) if de.size else float("nan"),
        "lost": len(s["connectivity"]["lost_edges"]),
        "speed_final_mps": float(np.max(np.linalg.norm(rec.v_enu_mps[-1], axis=1))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/paper-6dof.yaml")
    ap.add_argument("--duration", type=float, default=150.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="config override for both cases, e.g. sim.wind.tau_s=2")
    args = ap.parse_args()
    print(f"{'case':<18} {'seed':>4} {'drift 60 s':>10} {'from put':>9} {'form. err':>9} "
          f"{'min pair':>8} {'min obst':>8} {'max edge':>8} {'lost':>4} {'wall':>6}")
    for case in CASES:
        for seed in args.seeds:
            cfg = config.load(args.config, case=case, overrides=[f"sim.wind.seed={seed}",
                                                                     *args.overrides])
            t0 = time.perf_counter()
            rec = sim.run(cfg, duration_s=args.duration)
            m = metrics(rec, cfg.formation.desired_m)
            print(f"{case:<18} {seed:>4} {m['drift_60s_m']:>8.2f} m {m['from_put_m']:>7.2f} m "
                  f"{m['formation_err_m']:>7.3f} m {m['min_pair_m']:>6.2f} m "
                  f"{m['min_obstacle_m']:>6.2f} m {m['max_edge_m']:>6.2f} m {m['lost']:>4} "
                  f"{time.perf_counter() - t0:>5.0f} s", flush=True)


if __name__ == "__main__":
    main()
