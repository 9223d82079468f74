"""Benchmark (not a test): the agent step as deployed, one process per vehicle.

`bench/loop_latency.py` runs the bridge and every agent in one asyncio loop (as
`swarmctl run` does), so an agent's received -> sent time there includes the
other agents' and the bridge's turns on the same loop. Here each agent is its
own process, as `swarmctl agent` runs on a companion computer: the bridge in
real time (`sitl-bridge CONFIG`), one agent process per vehicle (the same
`Agent` that `swarmctl agent` builds, peer Zenoh sessions on loopback), and
each agent's own latencies over its formation steps:

- received -> sent: the position sample parsed -> SET_ATTITUDE_TARGET handed
  to the socket (wall);
- compute: the agent woken for the step -> the setpoint handed to the socket.

    python bench/agent_latency.py [--config configs/paper-6dof.yaml] [--duration 30] [--repeat 3]

Two cores hold the bridge and three agents here, so the figures include the
scheduler sharing them.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent


async def one_agent(config: str, vid: int, url: str, listen: str, connect: list[str],
                    formation_s: float) -> dict:
    """Fly vehicle ``vid`` until ``formation_s`` of formation; its step latencies (ms)."""
    from swarmctl import config as C
    from swarmctl.agent.agent import Agent
    from swarmctl.agent.options import AgentOptions
    from swarmctl.bus.session import SessionSpec, open_session
    cfg = C.load(config)
    session = await asyncio.to_thread(open_session, SessionSpec(listen=(listen,),
                                                                connect=tuple(connect)))
    stop = asyncio.Event()
    agent = Agent(cfg, vid, session, AgentOptions(url, allow_param_set=True, auto_arm=True,
                                                  record_latency=True))

    left = {}

    async def until_flown():
        engaged_once = False
        while not stop.is_set():
            t = agent.t_formation_s
            engaged_once |= agent.engaged
            if engaged_once and not agent.engaged:      # e.g. the pacing watch's hold
                left["phase"] = agent.phase.value
                stop.set()
            elif agent.engaged and t is not None and \
                    agent.link.state.time_boot_ms / 1e3 - t >= formation_s:
                stop.set()
            await asyncio.sleep(0.1)

    try:
        async with asyncio.TaskGroup() as tg:
            watch = tg.create_task(until_flown())
            await agent.run(stop)
            watch.cancel()
    finally:
        await asyncio.to_thread(session.close)
    return {"vehicle": vid, "left_formation": left.get("phase"), "latency_ms": [x * 1e3 for x in agent.stats.latency_s],
            "compute_ms": [x * 1e3 for x in agent.stats.compute_s]}


def free_ports(n: int) -> list[int]:
    from swarmctl.ports import free_tcp_port
    ports = set()
    while len(ports) < n:
        ports.add(free_tcp_port())
    return sorted(ports)


def measure(config: str, formation_s: float) -> dict:
    """The bridge and one agent process per vehicle; every agent's steps pooled."""
    from swarmctl import config as C
    from swarmctl.bus.session import local_endpoint
    ids = C.load(config).vehicle_ids
    udp_base = free_ports(1)[0]
    zports = free_ports(len(ids))
    tmp = Path(tempfile.mkdtemp(prefix="bench-agent-latency-"))
    bridge = subprocess.Popen([sys.executable, "-m", "sitl_bridge.cli", config, "--udp-base",
                               str(udp_base), "--udp-local-base", "0", "--tcp-base", "0"],
                              stdout=subprocess.DEVNULL, stderr=open(tmp / "bridge.log", "w"))
    agents = []
    try:
        time.sleep(2.0)
        for k, vid in enumerate(ids):
            args = [sys.executable, __file__, "--agent", str(vid), "--config", config,
                    "--url", f"udpin:127.0.0.1:{udp_base + vid - 1}",
                    "--listen", local_endpoint(zports[k]), "--duration", str(formation_s),
                    "--out", str(tmp / f"v{vid}.json")]
            args += [a for j in range(k) for a in ("--connect", local_endpoint(zports[j]))]
            agents.append(subprocess.Popen(args, stdout=subprocess.DEVNULL,
                                           stderr=open(tmp / f"v{vid}.log", "w")))
        for a in agents:
            a.wait(timeout=600)
    finally:
        for p in agents + [bridge]:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
    runs = [json.loads((tmp / f"v{vid}.json").read_text()) for vid in ids]
    left = {r["vehicle"]: r["left_formation"] for r in runs if r["left_formation"]}
    if left:
        print(f"left the formation early (the run does not count): {left}", flush=True)
    lat = np.concatenate([r["latency_ms"] for r in runs])
    busy = np.concatenate([r["compute_ms"] for r in runs])
    return {"vehicles": len(ids), "steps": int(lat.size),
            "lat_median_ms": float(np.median(lat)), "lat_p99_ms": float(np.percentile(lat, 99)),
            "lat_max_ms": float(lat.max()), "busy_median_ms": float(np.median(busy)),
            "busy_p99_ms": float(np.percentile(busy, 99))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(HERE / "configs/paper-6dof.yaml"))
    ap.add_argument("--duration", type=float, default=30.0, help="formation seconds")
    ap.add_argument("--repeat", type=int, default=1)
    # internal: one agent process
    ap.add_argument("--agent", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--url", help=argparse.SUPPRESS)
    ap.add_argument("--listen", help=argparse.SUPPRESS)
    ap.add_argument("--connect", action="append", default=[], help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.agent:
        r = asyncio.run(one_agent(a.config, a.agent, a.url, a.listen, a.connect, a.duration))
        Path(a.out).write_text(json.dumps(r))
        return
    print(f"machine: {os.cpu_count()} cores; load average before: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("| vehicles | formation s | steps | received->sent median ms | p99 ms | max ms "
          "| agent compute median ms | p99 ms |")
    print("|---|---|---|---|---|---|---|---|")
    for _ in range(a.repeat):
        r = measure(a.config, a.duration)
        print(f"| {r['vehicles']} | {a.duration:.0f} | {r['steps']} | {r['lat_median_ms']:.2f} "
              f"| {r['lat_p99_ms']:.2f} | {r['lat_max_ms']:.2f} | {r['busy_median_ms']:.2f} "
              f"| {r['busy_p99_ms']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
