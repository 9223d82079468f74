"""Cost of per-pair Delta_ij (mixed fleets) benchmark (not a test).

What a per-vehicle communication radius costs where it runs every step:

- ``agent step``: one ``AgentController.step`` (controller (8)-(13), safety layer,
  saturation) of vehicle 1 of configs/paper-6dof.yaml hearing its 2 neighbours, the
  one-Delta path; with ``--baseline PATH`` also in a subprocess with PATH first on
  sys.path (an exported older tree: ``git archive <rev> sitl_bridge swarmctl configs |
  tar -x -C /tmp/before``), the two interleaved.
- ``agent step, mixed``: vehicle 4 of configs/mixed-fleet.yaml hearing the other 4, with
  its per-pair Delta_ij and with the same config without the per-vehicle radii (one Delta).
- ``sim``: configs/paper.yaml point-mass (the fused loop, one Delta) before and after,
  interleaved like the agent step; `swarmctl sim` of configs/mixed-fleet.yaml (point-mass,
  fused loop) with and without the per-vehicle radii; real-time factors.

The "after" tree is the one ``swarmctl`` imports from (run it with ``PYTHONPATH`` set to
an exported tree to measure exactly one commit).

    python bench/mixed_fleet.py [--baseline /tmp/before] [--repeat 5]
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STEPS = 2000


def _cfg(path: str, drop_radii: bool = False):
    import yaml
    from swarmctl import config
    tree = yaml.safe_load((ROOT / path).read_text())
    if drop_radii:
        tree = copy.deepcopy(tree)
        for v in tree["vehicles"]:
            v.pop("comm_radius_m", None)
    return config.from_tree(tree, path)


def agent_step_us(path: str, vid: int, drop_radii: bool = False, repeat: int = 5) -> float:
    """Best-of-``repeat`` microseconds per AgentController.step, every other vehicle heard."""
    import numpy as np
    from swarmctl.agent.controller import AgentController, HeardNeighbour
    cfg = _cfg(path, drop_radii)
    ids = cfg.vehicle_ids
    p0 = cfg.start_positions()
    k = ids.index(vid)
    nbs = [HeardNeighbour(ids[m], p0[m], np.zeros(3), np.zeros(3)) for m in range(len(ids)) if m != k]
    agent = AgentController(cfg, vid)
    for _ in range(50):                                       # compile and warm up
        agent.step(p0[k], np.zeros(3), nbs, [], 0.02)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(STEPS):
            agent.step(p0[k], np.zeros(3), nbs, [], 0.02)
        best = min(best, (time.perf_counter() - t0) / STEPS * 1e6)
    return best


def sim_rtf(drop_radii: bool, repeat: int, duration_s: float = 60.0) -> float:
    from swarmctl import sim
    cfg = _cfg("configs/mixed-fleet.yaml", drop_radii)
    sim.run(cfg, duration_s=1.0)                              # compile and warm up
    return max(duration_s / sim.run(cfg, duration_s=duration_s).wall_time_s for _ in range(repeat))


def paper_sim_rtf(repeat: int) -> float:
    """configs/paper.yaml point-mass (the one-Delta fused loop), 20 s: real-time factor."""
    from swarmctl import config, sim
    cfg = config.load(str(ROOT / "configs/paper.yaml"))
    sim.run(cfg, duration_s=0.1)
    return max(20.0 / sim.run(cfg, duration_s=20.0).wall_time_s for _ in range(repeat))


def _in_tree(tree: Path, call: str) -> float:
    """``call`` (an expression of this module, ``m``) in a subprocess with ``tree`` first."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = (f"import sys; sys.path.insert(0, {str(tree)!r}); sys.path.insert(1, {str(ROOT / 'bench')!r});"
            f"import mixed_fleet as m; print({call})")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                         text=True, timeout=600, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="tree to run first on sys.path for 'before'")
    ap.add_argument("--repeat", type=int, default=5, help="best of R timed runs")
    ap.add_argument("--rounds", type=int, default=3, help="before/after alternations")
    args = ap.parse_args()
    rows, rtf = [], {}
    here = Path(__import__("swarmctl").__file__).resolve().parents[1]
    step = f"m.agent_step_us('configs/paper-6dof.yaml', 1, repeat={args.repeat})"
    for _ in range(args.rounds):                              # interleaved: before, after, ...
        for tag, tree in (("before", args.baseline), ("after", here)):
            if tree is None:
                continue
            rows.append((f"agent step, one Delta ({tag})", _in_tree(tree, step)))
            rtf[tag] = max(rtf.get(tag, 0.0), _in_tree(tree, f"m.paper_sim_rtf({args.repeat})"))
    rows.append(("agent step, mixed fleet, per-pair Delta_ij",
                 agent_step_us("configs/mixed-fleet.yaml", 4, repeat=args.repeat)))
    rows.append(("agent step, mixed fleet, radii removed",
                 agent_step_us("configs/mixed-fleet.yaml", 4, True, repeat=args.repeat)))
    best: dict[str, float] = {}
    for name, us in rows:
        best[name] = min(best.get(name, float("inf")), us)
    print(f"{os.cpu_count()} CPUs, best of {args.repeat} x {STEPS} steps, load average "
          f"{os.getloadavg()[0]:.1f}")
    print("| case | us per step |\n|---|---|")
    for name, us in best.items():
        print(f"| {name} | {us:.1f} |")
    print("\n| configs/paper.yaml, point-mass, 20 s (one Delta) | RTF |\n|---|---|")
    for tag, x in rtf.items():
        print(f"| {tag} | {x:.0f} |")
    per_pair, scalar = sim_rtf(False, args.repeat), sim_rtf(True, args.repeat)
    print("\n| configs/mixed-fleet.yaml, point-mass, 60 s | RTF |\n|---|---|")
    print(f"| per-pair Delta_ij | {per_pair:.0f} |\n| radii removed (one Delta) | {scalar:.0f} |")
    print(json.dumps({"agent_us": best, "paper_rtf": rtf,
                      "sim_rtf": {"per_pair": per_pair, "scalar": scalar}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
