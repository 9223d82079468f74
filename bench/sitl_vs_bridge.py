"""The built-in bridge against the real autopilots, side by side: the same three
``swarmctl agent`` processes fly the same manoeuvres on the bridge (real time, the
autopilot's airframe preset) and on PX4 SIH / ArduCopter SITL (``../shared/sitl``), with
the truth read from each vehicle's own telemetry (tests/realsitl/harness.py).

Figures, per autopilot and per side:
* tilt lag: the first-order lag from the attitude setpoints sent to the ATTITUDE_QUATERNION
  reported (vehicle 1's tlog over the whole flight, swarmctl.control.lag.first_order_lag_s);
* head-on operator obstacle at each speed: the closest approach to vehicle 1;
* formation change 40 -> 30 m: the time until every pair is within 0.5 m of 30 m.

    python bench/sitl_vs_bridge.py                          # px4 and ardupilot, 8 12 16 20 25 m/s
    python bench/sitl_vs_bridge.py --autopilots px4 --speeds 12 20

The real SITLs bind fixed ports and run on wall time: nothing else on the machine while
it runs (about 20 minutes for both autopilots).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "realsitl"))

from flight import head_on, reference_config, wait_formation  # noqa: E402
from harness import Swarm  # noqa: E402
from reference import BRAKE_FRACTION, HOME_ALT_M, HOMES_EN_M, ORIGIN  # noqa: E402

os.environ.setdefault("MAVLINK20", "1")
PRESET = {"px4": "px4-sih", "ardupilot": "arducopter-sitl"}


def tilt_lag_s(tlog: Path) -> float | None:
    """First-order lag of the reported thrust axis behind the commanded one."""
    from pymavlink import mavutil

    from swarmctl.control.lag import first_order_lag_s
    f = mavutil.mavlink_connection(str(tlog), dialect="common")
    sent, got = [], []
    while True:
        m = f.recv_match(blocking=False)
        if m is None:
            break
        kind = m.get_type()
        if kind == "SET_ATTITUDE_TARGET":
            sent.append((m._timestamp, *m.q))
        elif kind == "ATTITUDE_QUATERNION":
            got.append((m._timestamp, m.q1, m.q2, m.q3, m.q4))
    if len(sent) < 100 or len(got) < 100:
        return None

    def axis(q):
        w, x, y, z = q.T
        return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x)], 1)
    s, g = np.array(sent), np.array(got)
    dt = 0.01
    t = np.arange(max(s[0, 0], g[0, 0]), min(s[-1, 0], g[-1, 0]), dt)
    zs, zg = axis(s[:, 1:5]), axis(g[:, 1:5])
    cmd = np.stack([np.interp(t, s[:, 0], zs[:, k]) for k in range(2)], 1)
    meas = np.stack([np.interp(t, g[:, 0], zg[:, k]) for k in range(2)], 1)
    return first_order_lag_s(dt, cmd, meas)[0]


def formation_change_s(swarm: Swarm, to_m: float, timeout_s: float = 120.0) -> float | None:
    r = swarm.operator("formation", "set", "--distance", f"{to_m:g}")
    if r.returncode != 0:
        return None
    t0 = time.monotonic()
    try:
        swarm.wait("the new formation", lambda: (
            (d := swarm.truth.pair_distances()) and all(abs(x - to_m) <= 0.5 for x in d.values())),
            timeout_s, poll_s=0.2)
    except TimeoutError:
        return None
    return time.monotonic() - t0


def fly(autopilot: str, side: str, speeds, workdir: Path) -> dict:
    workdir.mkdir(parents=True, exist_ok=True)
    agents_cfg = workdir / "swarm.yaml"
    reference_config(REPO / "configs" / "paper-6dof.yaml", agents_cfg, None, BRAKE_FRACTION)
    bridge_cfg = None
    if side == "bridge":
        cfg = yaml.safe_load(open(agents_cfg))
        cfg["airframe"] = PRESET[autopilot]
        for v in cfg["vehicles"]:
            v["flavour"] = autopilot
        bridge_cfg = workdir / "bridge.yaml"
        bridge_cfg.write_text(yaml.safe_dump(cfg))
    swarm = Swarm(autopilot, workdir, agents_cfg, HOMES_EN_M, ORIGIN, HOME_ALT_M,
                  bridge_config=bridge_cfg)
    out = {"closest_m": {}}
    try:
        swarm.start_autopilots()
        swarm.start_agents()
        wait_formation(swarm, 1.0, 300.0)
        for k, w in enumerate(speeds):
            out["closest_m"][w] = head_on(swarm, f"b{k}", 1, w, 70.0, 6.0)[1]
            try:
                wait_formation(swarm, 1.5, 60.0)
            except TimeoutError:
                pass
        out["change_40_30_s"] = formation_change_s(swarm, 30.0)
    except Exception as exc:      # a side that could not be flown is reported, not fatal
        out["error"] = f"{type(exc).__name__}: {exc}"[:300]
    finally:
        swarm.stop()
    out["tilt_lag_s"] = tilt_lag_s(workdir / "vehicle1.tlog")
    return out


def _cell(x, spec):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def table(results: dict, speeds) -> str:
    rows = ["| autopilot | figure | bridge | real | bridge - real |", "|---|---|---|---|---|"]
    for ap, sides in results.items():
        b, r = sides.get("bridge", {}), sides.get("real", {})

        def row(name, bv, rv, spec):
            diff = "-" if bv is None or rv is None else (
                f"{(bv - rv) / rv:+.0%}" if rv else f"{bv - rv:+.2f}")
            rows.append(f"| {ap} | {name} | {_cell(bv, spec)} | {_cell(rv, spec)} | {diff} |")
        row("tilt lag s", b.get("tilt_lag_s"), r.get("tilt_lag_s"), ".3f")
        for w in speeds:
            row(f"head-on {w:g} m/s: closest m", b.get("closest_m", {}).get(w),
                r.get("closest_m", {}).get(w), ".2f")
        row("40 -> 30 m: s to within 0.5 m", b.get("change_40_30_s"), r.get("change_40_30_s"),
            ".1f")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--autopilots", nargs="+", default=["px4", "ardupilot"],
                    choices=["px4", "ardupilot"])
    ap.add_argument("--speeds", nargs="+", type=float, default=[8, 12, 16, 20, 25])
    ap.add_argument("--sides", nargs="+", default=["bridge", "real"], choices=["bridge", "real"])
    ap.add_argument("--out", type=Path, default=None, help="keep the flights' files here")
    args = ap.parse_args(argv)
    base = args.out or Path(tempfile.mkdtemp(prefix="sitl-vs-bridge-"))
    results = {}
    for autopilot in args.autopilots:
        results[autopilot] = {side: fly(autopilot, side, args.speeds, base / f"{autopilot}-{side}")
                              for side in args.sides}
        print(json.dumps({autopilot: results[autopilot]}, default=str), flush=True)
    print(table(results, args.speeds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
