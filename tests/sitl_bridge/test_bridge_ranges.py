"""Past 250 vehicles: two `sitl-bridge` processes, each serving a range of the swarm
(`--vehicles 1-2` and `--vehicles 301-302`), their autopilots with repeating MAVLink
sysids (1, 2 in both: each autopilot has its own link, as two PX4 SITL hosts would),
and the four agents on one Zenoh bus.

What must hold: each agent locks onto its own autopilot by the configured sysid on
its own UDP port (the port keyed on the swarm id), flies it (its position is its own
vehicle's, not the other bridge's sysid twin), hears the vehicles of the other bridge
by swarm id on the bus and engages the formation with them. Real time, bounded in
wall time; every process is stopped at the end.
"""
import asyncio
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from swarmctl import config, ports

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
STARTS = {1: (-40.0, -30.0, 0.0), 2: (-15.0, -40.0, 5.0), 301: (0.0, -40.0, 0.0),
          302: (-20.0, -10.0, 0.0)}
SYSIDS = {1: 1, 2: 2, 301: 1, 302: 2}
MAX_WALL_S = 90.0


def _config(tmp_path) -> Path:
    tree = yaml.safe_load((REPO / "configs" / "paper-6dof.yaml").read_text())
    tree["vehicles"] = [{"id": i, "start_enu_m": list(p), **({"sysid": SYSIDS[i]} if i > 250
                                                             else {})}
                        for i, p in STARTS.items()]
    tree["obstacles"] = []
    tree["swarm"]["name"] = f"ranges{os.getpid()}"
    path = tmp_path / "ranges.yaml"
    path.write_text(yaml.safe_dump(tree))
    return path


def _position(agent):
    try:
        return np.array(agent.link.state.p_enu_m, float)
    except Exception:      # not connected: the assertions name the phases
        return np.full(3, np.nan)


async def _fly_agents(cfg, udp_base: int, done) -> tuple[list, dict]:
    from swarmctl.agent.agent import Agent, AgentOptions
    from swarmctl.agent.lifecycle import Phase
    from swarmctl.bus.session import SessionSpec, local_endpoint, open_session

    hub_port = ports.free_tcp_port()
    hub = await asyncio.to_thread(open_session, SessionSpec(listen=(local_endpoint(hub_port),)))
    sessions, agents, heard = [hub], [], {}
    stop = asyncio.Event()
    try:
        for vid in STARTS:
            sessions.append(await asyncio.to_thread(open_session, SessionSpec(
                listen=(local_endpoint(ports.free_tcp_port()),),
                connect=(local_endpoint(hub_port),))))
            url = f"udpin:127.0.0.1:{ports.vehicle_udp_port(vid, udp_base)}"
            agents.append(Agent(cfg, vid, sessions[-1],
                                AgentOptions(url, allow_param_set=True, auto_arm=True)))
        tasks = [asyncio.create_task(a.run(stop)) for a in agents]
        wall_end = time.monotonic() + MAX_WALL_S
        engaged_since = None
        try:
            while True:
                if any(t.done() for t in tasks):
                    break          # an agent ended early: the assertions below say how
                if all(a.phase is Phase.FORMATION and a.engaged for a in agents):
                    engaged_since = engaged_since or time.monotonic()
                    for a in agents:
                        heard[a.vehicle_id] = set(a.bus.neighbours()) if a.bus else set()
                    if time.monotonic() - engaged_since > 3.0:
                        break      # 3 s of formation flight, all four engaged
                if time.monotonic() > wall_end:
                    break
                await asyncio.sleep(0.05)
            done["phases"] = {a.vehicle_id: a.phase.value for a in agents}
            done["engaged"] = {a.vehicle_id: a.engaged for a in agents}
            done["link_sysid"] = {a.vehicle_id: a.link.sysid if a.link else None
                                  for a in agents}
            done["p"] = {a.vehicle_id: _position(a) for a in agents}
        finally:
            stop.set()
            await asyncio.wait(tasks, timeout=20.0)
            for t in tasks:
                t.cancel()
    finally:
        for s in sessions:
            await asyncio.to_thread(s.close)
    return agents, heard


def test_two_bridge_processes_with_repeating_sysids_fly_one_formation(tmp_path):
    cfg_path = _config(tmp_path)
    cfg = config.load(str(cfg_path))
    udp = ports.free_udp_block(302)          # the layout numbers UDP ports by swarm id
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    bridges = []
    try:
        for part in ("1-2", "301-302"):
            bridges.append(subprocess.Popen(
                [sys.executable, "-m", "sitl_bridge.cli", str(cfg_path), "--vehicles", part,
                 "--udp-base", str(udp), "--udp-local-base", "0", "--no-tcp"],
                stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"bridge{part}.log", "w"),
                cwd=REPO, env=env))
        done: dict = {}
        _agents, heard = asyncio.run(_fly_agents(cfg, udp, done))
    finally:
        for b in bridges:
            if b.poll() is None:
                b.send_signal(signal.SIGINT)
        for b in bridges:
            try:
                b.wait(timeout=10)
            except subprocess.TimeoutExpired:
                b.kill()
    logs = {f.name: f.read_text()[-1500:] for f in tmp_path.glob("*.log")}
    assert all(done["engaged"].values()), (done, logs)
    assert set(done["phases"].values()) == {"formation"}, (done, logs)
    # each agent talks to the autopilot of its configured sysid: 1 and 301 both to sysid 1
    assert done["link_sysid"] == SYSIDS, done
    # ... on its own link: the vehicle it flies is its own (the formation has pulled the
    # vehicles toward 40 m spacing, but each is still far nearer its own start than any
    # other's; the sysid twins 1/301 and 2/302 start 40 m and 30 m apart)
    for vid, p in done["p"].items():
        d = {other: float(np.linalg.norm(np.asarray(p)[:2] - np.asarray(s)[:2]))
             for other, s in STARTS.items()}
        assert min(d, key=d.get) == vid, (vid, d)
    # the bus carries swarm ids: vehicle 1 hears 301 and 302 from the other bridge
    assert {301, 302} <= heard[1] and {1, 2} <= heard[301], heard
    assert cfg.vehicles[2].mavlink_sysid == 1
