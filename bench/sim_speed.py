"""Simulation speed benchmark (not a test): real-time factor of `swarmctl.sim.run`.

Real-time factor (RTF) = simulated seconds / wall seconds of the simulation
loop (``Recording.wall_time_s``: control, dynamics and recording; config
parsing and compilation excluded, a short warm-up run per case comes first).

Cases
-----
- ``paper``: configs/paper.yaml (3 vehicles, 2 obstacles); point-mass as
  configured (position controller at 1 kHz), 6dof with
  ``controller.rate_hz=50 controller.saturate=true airframe.att_kp=400
  airframe.att_kd=40`` (position loop 50 Hz, attitude/physics 1 kHz).
- ``grid N``: N vehicles on a jittered square grid with spacing 0.6*Delta
  (initial graph connected), no obstacles, same two models and overrides.

``--baseline PATH`` also runs every case in a subprocess with PATH first on
sys.path (e.g. an exported older tree: ``git archive <rev> sitl_bridge swarmctl
configs | tar -x -C /tmp/before``) and prints both columns side by side.

    /tmp/venv/bin/python bench/sim_speed.py [--baseline /tmp/before] [--repeat 3] [--quick]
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

ROOT = Path(__file__).resolve().parents[1]
MAX_ID = 250
SIXDOF_SET = ["controller.rate_hz=50", "controller.saturate=true",
              "airframe.att_kp=400", "airframe.att_kd=40"]


def _grid_tree(n: int, seed: int = 0) -> dict:
    import yaml
    tree = yaml.safe_load((ROOT / "configs" / "paper.yaml").read_text())
    delta = tree["geometry"]["comm_radius_m"]
    spacing = 0.6 * delta
    side = int(np.ceil(np.sqrt(n)))
    rng = np.random.default_rng(seed)
    ij = np.array([(a, b) for a in range(side) for b in range(side)][:n], float)
    p = np.zeros((n, 3))
    p[:, :2] = ij * spacing + rng.uniform(-0.1, 0.1, (n, 2)) * spacing
    p[:, 2] = 20.0 + rng.uniform(-2.0, 2.0, n)
    tree["vehicles"] = [{"id": k + 1, "start_enu_m": [float(x) for x in p[k]],
                         "velocity_enu_mps": [0.0, 0.0, 0.0]} for k in range(n)]
    tree["obstacles"] = []
    tree["formation"]["desired_m"] = 0.6 * delta
    tree["swarm"]["name"] = f"grid{n}"
    return tree


def _cfg(case: str, model: str):
    from swarmctl import config
    overrides = SIXDOF_SET if model == "6dof" else []
    if case == "paper":
        return config.load(ROOT / "configs" / "paper.yaml", overrides=overrides)
    n = int(case.removeprefix("grid"))
    tree = _grid_tree(n)
    if n <= MAX_ID:
        return config.from_tree(tree, source=case, overrides=overrides)
    # vehicle ids are MAVLink system ids (<= 250): validate the first 250 through
    # from_tree, copy the rest from vehicle 1 with ids beyond 250 (the simulator
    # only uses ids as labels), then re-check Assumptions 1/2 on all N
    full = tree["vehicles"]
    tree["vehicles"] = full[:MAX_ID]
    cfg = config.from_tree(tree, source=case, overrides=overrides)
    extra = [cfg.vehicles[0].model_copy(update={"id": v["id"], "start_enu_m": tuple(v["start_enu_m"])})
             for v in full[MAX_ID:]]
    cfg = cfg.model_copy(update={"vehicles": list(cfg.vehicles) + extra})
    config.check_assumptions(cfg, case)
    return cfg


def measure(case: str, model: str, duration_s: float, repeat: int = 1) -> dict:
    from swarmctl import sim
    cfg = _cfg(case, model)
    t0 = time.perf_counter()
    sim.run(cfg, model_name=model, duration_s=min(0.1, duration_s))  # warm-up / JIT cache load
    warm = time.perf_counter() - t0
    # best of ``repeat``: the machine is shared, the minimum is the least disturbed run
    wall = min(sim.run(cfg, model_name=model, duration_s=duration_s).wall_time_s
               for _ in range(repeat))
    return {"case": case, "model": model, "n": len(cfg.vehicles), "sim_s": duration_s,
            "wall_s": wall, "rtf": duration_s / wall, "warmup_s": warm, "repeat": repeat}


def cases(quick: bool):
    # (case, model, simulated seconds); short durations, long enough to dominate overheads
    s = 0.25 if quick else 1.0
    return [("paper", "point-mass", 20 * s), ("paper", "6dof", 20 * s),
            ("grid10", "point-mass", 10 * s), ("grid10", "6dof", 10 * s),
            ("grid100", "point-mass", 2 * s), ("grid100", "6dof", 10 * s),
            ("grid1000", "point-mass", 0.5 * s), ("grid1000", "6dof", 5 * s)]


def run_all(quick: bool, only: list[str] | None, repeat: int = 1) -> list[dict]:
    out = []
    for case, model, dur in cases(quick):
        if only and case not in only:
            continue
        out.append(measure(case, model, dur, repeat))
        print(json.dumps(out[-1]), file=sys.stderr, flush=True)
    return out


def run_baseline(path: str, quick: bool, only, duration_scale: float, repeat: int) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([path, env_pp])
               if (env_pp := os.environ.get("PYTHONPATH")) else path)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--json",
           "--scale", str(duration_scale), "--repeat", str(repeat)] + (["--quick"] if quick else [])
    if only:
        cmd += ["--only", *only]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="tree to run first on sys.path for a 'before' column")
    ap.add_argument("--baseline-scale", type=float, default=1.0,
                    help="simulated-duration factor for the (slower) baseline runs")
    ap.add_argument("--scale", type=float, default=1.0, help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="quarter durations")
    ap.add_argument("--repeat", type=int, default=1, help="best of R timed runs per case")
    ap.add_argument("--only", nargs="*", help="case names (paper, grid10, grid100, grid1000)")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.scale != 1.0:
        global cases
        base = cases
        cases = lambda q: [(c, m, d * args.scale) for c, m, d in base(q)]  # noqa: E731
    if args.json:
        import swarmctl
        print(f"swarmctl from {Path(swarmctl.__file__).parent}", file=sys.stderr)
        print(json.dumps(run_all(args.quick, args.only, args.repeat)))
        return
    before = (run_baseline(args.baseline, args.quick, args.only, args.baseline_scale, args.repeat)
              if args.baseline else None)
    after = run_all(args.quick, args.only, args.repeat)
    print(f"\n{os.cpu_count()} CPUs, python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"best of {args.repeat}, load average {os.getloadavg()[0]:.1f}")
    head = "| case | N | model | simulated s | wall s | real-time factor |"
    if before:
        head = ("| case | N | model | before: sim s | before: wall s | before: RTF "
                "| after: sim s | after: wall s | after: RTF | speed-up |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for k, a in enumerate(after):
        row = f"| {a['case']} | {a['n']} | {a['model']} | "
        if before:
            b = before[k]
            row += f"{b['sim_s']:.3g} | {b['wall_s']:.2f} | {b['rtf']:.3g} | "
        row += f"{a['sim_s']:.3g} | {a['wall_s']:.2f} | {a['rtf']:.3g} |"
        if before:
            row += f" {a['rtf'] / before[k]['rtf']:.1f}x |"
        print(row)


if __name__ == "__main__":
    main()
