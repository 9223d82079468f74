"""Benchmark (not a test): where a lockstep frame of the full loop spends its wall time.

One ``swarmctl run --lockstep`` (bridge + N agents + Zenoh + MAVLink in one process,
the grid of ``bench/scale.py``) with a wall clock around each stage of the loop, over
the formation phase:

- ``bridge frame``: the bridge's frame (autopilot controllers, rigid-body physics,
  every vehicle's telemetry framed and sent);
- ``bridge receive``: the setpoint datagrams the bridge takes in and checks;
- ``agent link receive``: the agents' telemetry datagrams decoded and applied to each
  vehicle's state;
- ``bus drain``: the process's feed drained (states decoded once, handed to each
  receiver), of which ``bus receivers`` is the receivers' own pipelines (range
  dropout, replay guard, plausibility, delivery) and ``bus in range`` the part for
  states from within range;
- ``fleet batched step``: the control law for all agents of a frame (``batched_step``);
- ``setpoint send``: (27)'s setpoint framed and sent, per agent;
- ``state publish``: the agent's own state built, checked and put on the bus;
- ``agent checks``: per agent and step, the rejoin tracker, the hover-throttle
  estimate and the invariant checks;
- ``bus expiry``: each receiver's table releasing due deliveries and expiring silent
  neighbours (every time its agent processes the bus);
- ``run monitor``: ``swarmctl run``'s health monitor and event log, at every wake-up
  of the run's supervisor (every 2 ms of wall time).

What no stage covers is the rest of each agent's step (heard lists, statistics, the
lockstep wait's checks), the status lines, the bus pumps, and the asyncio loop's
scheduling (task wake-ups, futures, timers). The clocks cost some time themselves (the instrumented run is a
little slower than ``bench/scale.py``'s); the stages' shares are what this is for. The
stages are wrapped in this process only (private methods included: a measurement, not a
use of them).

    python bench/loop_stages.py [--vehicles 30] [--duration 8]
"""
from __future__ import annotations

import argparse
import asyncio
import functools
import sys
import time
from collections import Counter
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(HERE / "bench"))
sys.path.insert(0, str(HERE))

import scale  # noqa: E402
from sitl_bridge.bridge import Bridge  # noqa: E402
from sitl_bridge.vehicle import Vehicle as SimVehicle  # noqa: E402
from swarmctl.agent.agent import Agent  # noqa: E402
from swarmctl.agent.rejoin import RejoinTracker  # noqa: E402
from swarmctl.monitor.run import RunMonitor  # noqa: E402
from swarmctl.agent import fleet  # noqa: E402
from swarmctl.run.swarm import RunOptions, run_swarm  # noqa: E402
from swarmctl.bus.feed import StateFeed  # noqa: E402
from swarmctl.bus.filters import NeighbourTable  # noqa: E402
from swarmctl.bus.neighbours import NeighbourBus  # noqa: E402
from swarmctl.link.actions import FlightActions  # noqa: E402
from swarmctl.link.channel import Channel  # noqa: E402

SPENT_S: Counter = Counter()


def clocked(owner, name: str, stage: str) -> None:
    """Wrap ``owner.name`` (a function or method) with a wall clock for ``stage``."""
    inner = getattr(owner, name)

    @functools.wraps(inner)
    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            SPENT_S[stage] += time.perf_counter() - t0
    setattr(owner, name, timed)


def instrument() -> None:
    clocked(Bridge, "_frame", "bridge frame")
    clocked(SimVehicle, "ingest", "bridge receive")
    clocked(Channel, "_on_bytes", "agent link receive")
    clocked(StateFeed, "drain", "bus drain")
    clocked(NeighbourTable, "ingest_decoded_many", "bus receivers")
    clocked(NeighbourTable, "_filter_in_range", "bus in range")
    clocked(fleet, "batched_step", "fleet batched step")
    clocked(FlightActions, "send_attitude_target", "setpoint send")
    clocked(NeighbourBus, "publish_own", "state publish")
    for owner, name in ((RejoinTracker, "update"), (Agent, "_hover_sample"),
                        (Agent, "_hover_sent"), (Agent, "_check_invariants")):
        clocked(owner, name, "agent checks")
    clocked(NeighbourTable, "advance", "bus expiry")
    clocked(RunMonitor, "hook", "run monitor")


def measure(n: int, duration_s: float) -> dict:
    base = yaml.safe_load((HERE / "configs" / "paper-6dof.yaml").read_text())
    cfg = scale.grid_config(n, base, duration_s)
    marks: dict = {}

    def hook(t_s, _bridge, _agents):
        snap = (t_s, time.perf_counter(), time.process_time(), dict(SPENT_S))
        marks.setdefault("start", snap)
        marks["end"] = snap

    asyncio.run(run_swarm(cfg, RunOptions(duration_s=duration_s, max_wall_s=3600), hooks=hook))
    (t0, w0, c0, s0), (t1, w1, c1, s1) = marks["start"], marks["end"]
    frames = (t1 - t0) * cfg.controller.rate_hz
    spent = {k: s1[k] - s0.get(k, 0.0) for k in s1}
    return {"vehicles": n, "vehicle_s": t1 - t0, "wall_s": w1 - w0, "cpu_s": c1 - c0,
            "frames": frames, "spent_s": spent}


def report(r: dict) -> str:
    n, frames, wall = r["vehicles"], r["frames"], r["wall_s"]
    spent = r["spent_s"]
    lines = [f"{n} vehicles, {r['vehicle_s']:.1f} vehicle s in {wall:.1f} s of wall "
             f"(real-time factor {r['vehicle_s'] / wall:.2f}x under the clocks, "
             f"{r['cpu_s'] / r['vehicle_s']:.2f} CPU s per vehicle s)", "",
             "| stage | share of wall | ms per frame | us per vehicle-frame |",
             "|---|---|---|---|"]
    order = ["bridge frame", "bridge receive", "agent link receive", "bus drain",
             "bus receivers", "bus in range", "fleet batched step", "setpoint send",
             "state publish", "agent checks", "bus expiry", "run monitor"]
    for k in order:
        s = spent.get(k, 0.0)
        lines.append(f"| {k} | {100 * s / wall:.1f} % | {1e3 * s / frames:.2f} | "
                     f"{1e6 * s / frames / n:.0f} |")
    covered = sum(spent.get(k, 0.0) for k in order if k not in ("bus receivers", "bus in range"))
    lines.append(f"| none of these | {100 * (wall - covered) / wall:.1f} % | "
                 f"{1e3 * (wall - covered) / frames:.2f} | {1e6 * (wall - covered) / frames / n:.0f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, nargs="+", default=[30])
    ap.add_argument("--duration", type=float, default=8.0, help="formation seconds per run")
    args = ap.parse_args()
    instrument()
    for n in args.vehicles:
        SPENT_S.clear()
        print(report(measure(n, args.duration)), flush=True)
        print()


if __name__ == "__main__":
    main()
