import asyncio

import pytest

from swarmctl import config, ports
from swarmctl.run.swarm import LOCKSTEP_GATE_S, RunOptions, run_swarm


@pytest.fixture
def fly():
    """Fly a config through bridge + agents + Zenoh + MAVLink in lockstep (bounded)."""
    def _fly(path, duration_s, overrides=(), case=None, out_dir=None, max_wall_s=400.0, hooks=None,
             **options):
        cfg = config.load(path, case=case, overrides=list(overrides))
        opts = RunOptions(duration_s=duration_s, out_dir=out_dir, max_wall_s=max_wall_s, **options)
        return asyncio.run(run_swarm(cfg, opts, hooks=hooks))
    return _fly


@pytest.fixture(scope="session")
def udp_block():
    """``udp_block(n)``: the first of n consecutive free UDP ports on 127.0.0.1
    (the bridge numbers its vehicles' ports from a base)."""
    return ports.free_udp_block


@pytest.fixture
def fly_agents():
    """Bridge + agents with sessions and agent options the test chooses (what
    `swarmctl run` fixes: its sessions mesh on loopback, its agents' links run
    on the simulator's clock). ``fly_agents(cfg, open_session_for, until,
    hook=None, lockstep=True, max_wall_s=60, **agent_options)``:
    ``open_session_for(vehicle_id)`` opens that agent's Zenoh session;
    ``hook(bridge, agents)`` runs about every 2 ms of wall time until
    ``until(bridge, agents)`` is true (else ``TimeoutError`` after ``max_wall_s``
    naming the phases). Agents arm by themselves; no obstacles are published.
    Returns ``(bridge, agents)`` after the agents stopped."""
    import time

    from sitl_bridge.bridge import Bridge
    from sitl_bridge.spec import BridgeOptions
    from swarmctl.agent.agent import Agent, AgentOptions
    from swarmctl.run.swarm import free_px4_ports
    from sitl_bridge.from_config import bridge_vehicle_specs
    from swarmctl.scenario import build_obstacles, ground_z_of

    async def _main(cfg, open_session_for, until, hook, lockstep, max_wall_s, agent_options):
        ground = ground_z_of(cfg)
        specs, urls = free_px4_ports(bridge_vehicle_specs(cfg, ground, ports="auto"))
        o = cfg.swarm.origin
        # a lockstep frame waits for the slowest agent as long as `swarmctl run`'s does: with
        # the bridge's 0.1 s a loaded host's agents skipped frames, and an agent whose control
        # rate falls below half hands its vehicle to the autopilot (agent/pacing.py)
        bridge = Bridge(specs, build_obstacles(cfg),
                        BridgeOptions(origin_lla=(o.lat_deg, o.lon_deg, o.alt_m), ground_z_m=ground,
                                      lockstep=lockstep, lockstep_idle_s=0.001,
                                      lockstep_timeout_s=LOCKSTEP_GATE_S))
        sessions, agents = [], []
        stop = asyncio.Event()
        try:
            async with bridge:
                for s in specs:
                    if s.id not in urls:
                        host, port = bridge.ports(s.id)["tcp"]
                        urls[s.id] = f"tcp:{host}:{port}"
                    sessions.append(await asyncio.to_thread(open_session_for, s.id))
                    agents.append(Agent(cfg, s.id, sessions[-1], AgentOptions(
                        urls[s.id], allow_param_set=True, auto_arm=True, **agent_options)))
                async with asyncio.TaskGroup() as tg:
                    tasks = [tg.create_task(a.run(stop)) for a in agents]
                    wall_end = time.monotonic() + max_wall_s
                    try:
                        while not until(bridge, agents):
                            if time.monotonic() > wall_end:
                                raise TimeoutError(
                                    f"not done in {max_wall_s:g} s of wall time (vehicle time "
                                    f"{bridge.t_s:.1f} s): " + ", ".join(
                                        f"{a.vehicle_id}={a.phase.value}" for a in agents))
                            if hook is not None:
                                hook(bridge, agents)
                            await asyncio.sleep(0.002)
                    finally:
                        stop.set()
                    _done, stuck = await asyncio.wait(tasks, timeout=20.0)
                    for task in stuck:
                        task.cancel()
        finally:
            for s in sessions:
                await asyncio.to_thread(s.close)
        return bridge, agents

    def _fly(cfg, open_session_for, until, hook=None, lockstep=True, max_wall_s=60.0,
             **agent_options):
        return asyncio.run(_main(cfg, open_session_for, until, hook, lockstep, max_wall_s,
                                 agent_options))
    return _fly
