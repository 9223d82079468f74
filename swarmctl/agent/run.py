"""`swarmctl run`: the embedded default, everything in one ground process.

Starts the SITL bridge (one MAVLink autopilot per vehicle on real UDP/TCP
sockets), one Zenoh peer session per agent (loopback, multicast scouting
off, explicit endpoints) plus a hub session that publishes the obstacles,
and one agent per vehicle. Records the bridge's truth and the agents'
setpoints, and writes the same outputs as `swarmctl sim` plus a `.tlog` per
vehicle.
"""
from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..bus.neighbours import ObstaclePublisher
from ..bus.session import SessionSpec, local_endpoint, open_session
from ..ports import free_tcp_port, free_udp_port
from ..config import ScenarioCfg
from ..control import graph
from ..frames import rot_to_euler_zyx
from ..scenario import bridge_vehicle_specs, build_obstacles, ground_z_of
from .agent import Agent, AgentOptions
from .lifecycle import Phase

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunOptions:
    duration_s: float                  # formation time after every agent engaged
    lockstep: bool = True
    speedup: float = 1.0
    ports: str = "auto"                # "auto" (free ports) | "default" (14540+i / 5760+10i)
    out_dir: Path | None = None
    record_hz: float = 25.0
    max_wall_s: float = 900.0          # hard bound on the whole run
    engage_timeout_s: float = 120.0    # vehicle time for every agent to reach formation
    zenoh_router: str | None = None
    record_latency: bool = False       # agents keep telemetry->setpoint latencies (bench)
    # seconds of vehicle time without HEARTBEAT before an agent calls the autopilot link
    # lost (the agents' links run on the bridge's clock: the whole world is simulated)
    link_timeout_s: float = 3.0


@dataclass
class RunResult:
    recording: object
    summary: dict | None
    agents: list
    bridge_stats: dict
    events: list = field(default_factory=list)
    formation_wall_s: float | None = None   # wall time of the formation phase only

    @property
    def formation_real_time_factor(self) -> float | None:
        """Vehicle time / wall time of the formation phase (take-off excluded)."""
        if not self.formation_wall_s or self.summary is None:
            return None
        return self.summary["sim_time_s"] / self.formation_wall_s


class _Recorder:
    """Samples the bridge truth and the agents' last setpoints once per record period.

    Per sample only copies (positions, velocities, attitude matrices, thrust,
    setpoints); derived series (Euler angles, lambda_2) are computed in one
    batch at the end, so recording costs the lockstep loop little."""

    def __init__(self, cfg: ScenarioCfg, bridge, agents, period_s: float):
        self.cfg, self.bridge, self.agents, self.period_s = cfg, bridge, agents, period_s
        self.rows = {k: [] for k in ("t", "p", "v", "o", "r", "euld", "thr", "u", "st", "sa")}
        self.t0 = None
        self._next = None
        index = {v.id: k for k, v in enumerate(bridge.vehicles)}
        self._order = np.array([index[i] for i in cfg.vehicle_ids])   # config order

    def maybe_sample(self) -> None:
        t = self.bridge.t_s
        if self.t0 is None:
            return
        if self._next is not None and t + 1e-9 < self._next:
            return
        self._next = t + self.period_s
        st, k = self.bridge.state, self._order
        sps = [a.last_setpoint for a in self.agents]
        nan3 = np.full(3, np.nan)
        rows = self.rows
        rows["t"].append(t - self.t0)
        rows["p"].append(st.p_enu_m[k])
        rows["v"].append(st.v_enu_mps[k])
        rows["o"].append(self.bridge.obstacle_states(t - self.t0).p_enu_m.reshape(-1, 3))
        rows["r"].append(st.r_enu_flu[k])
        rows["euld"].append(np.array([s.euler_des_rad if s else nan3 for s in sps]))
        rows["thr"].append(st.thrust_n[k])
        rows["u"].append(np.array([s.u_n if s else nan3 for s in sps]))
        rows["st"].append(np.array([bool(s and s.thrust_saturated) for s in sps]))
        rows["sa"].append(np.array([bool(s and s.tilt_saturated) for s in sps]))

    def _lambda2(self, p: np.ndarray) -> np.ndarray:
        """lambda_2 of the proximity graph (6) at every sample, (T,)."""
        n = p.shape[1]
        i, j = graph.all_pairs(n)
        d = np.linalg.norm(p[:, i] - p[:, j], axis=-1)
        geo = self.cfg.geometry
        act = graph.in_band(d, geo.min_separation_m, geo.comm_radius_m, geo.eps_m)
        return graph.algebraic_connectivity_series(n, i, j, act.astype(float))

    def recording(self, wall_s: float, events: list, case: str):
        from ..report import Recording
        from ..sim import build_model

        r = self.rows
        cfg = self.cfg
        ids = cfg.vehicle_ids
        n = len(ids)
        model = build_model(cfg)
        ai, aj = graph.all_pairs(n)
        # d_ij at the end of the run, as the agents had it (operator `formation set`
        # changes it in flight)
        desired = np.full((n, n), cfg.formation.desired_m)
        for a, b in zip(ai, aj):
            desired[a, b] = desired[b, a] = self.agents[a].controller.desired_m(ids[b])
        # the initial edges are those of the graph when the formation was engaged
        p0 = r["p"][0]
        d0 = np.linalg.norm(p0[ai] - p0[aj], axis=1)
        geo = cfg.geometry
        keep = graph.in_band(d0, geo.min_separation_m, geo.comm_radius_m, geo.eps_m)
        t_n = len(r["t"])
        p_all = np.array(r["p"])
        return Recording(
            case=case, model="mavlink", vehicle_ids=ids, obstacle_ids=[o.id for o in cfg.obstacles],
            t_s=np.array(r["t"]), p_enu_m=p_all, v_enu_mps=np.array(r["v"]),
            obstacle_p_enu_m=np.array(r["o"]).reshape(t_n, len(cfg.obstacles), 3),
            euler_rad=rot_to_euler_zyx(np.array(r["r"]).reshape(t_n, n, 3, 3)),
            euler_des_rad=np.array(r["euld"]),
            thrust_n=np.array(r["thr"]), torque_nm=np.full((t_n, n, 3), np.nan),
            u_n=np.array(r["u"]), sat_thrust=np.array(r["st"]), sat_tilt=np.array(r["sa"]),
            lambda2=self._lambda2(p_all.reshape(t_n, n, 3)), comm_radius_m=geo.comm_radius_m,
            min_separation_m=geo.min_separation_m,
            obstacle_min_separation_m=geo.obstacle_min_separation_m, eps_m=model.gains.eps_m,
            desired_m=desired, initial_edges=[(ids[a], ids[b]) for a, b in zip(ai[keep], aj[keep])],
            wall_time_s=wall_s, events=sorted(events, key=lambda e: e["t_s"]),
            home_z_m=[ground_z_of(cfg)] * n, min_height_m=cfg.mission.min_height_m)


def announce_hub(swarm: str, endpoint: str, out: Path | None) -> list[Path]:
    """Tell operators where to connect: print it, write OUT/zenoh.json and a
    per-run pointer (`swarmctl.cli.operator` reads either); returns the files
    to remove at the end."""
    from ..cli.operator import write_endpoint_files
    run_file, out_file = write_endpoint_files(swarm, endpoint, out)
    print(f"swarmctl run: swarm {swarm}: zenoh {endpoint}"
          + (f" (written to {out_file})" if out_file else ""), flush=True)
    return [run_file] if run_file else []


async def run_swarm(cfg: ScenarioCfg, opts: RunOptions, hooks=None) -> RunResult:
    """Fly the scenario through bridge + agents + Zenoh + MAVLink; bounded in wall time.

    ``hooks``: optional callable ``hook(t_formation_s, bridge, agents)`` called by
    the supervisor about every frame of the formation phase (fault injection,
    operator actions in tests).
    """
    from sitl_bridge.bridge import Bridge
    from sitl_bridge.spec import BridgeOptions, PortSpec

    ground = ground_z_of(cfg)
    specs = bridge_vehicle_specs(cfg, ground, ports=opts.ports)
    agent_urls = {}
    if opts.ports == "auto":
        patched = []
        for s in specs:
            if s.flavour == "px4":
                port = free_udp_port()
                agent_urls[s.id] = f"udpin:127.0.0.1:{port}"
                s = type(s)(**{**s.__dict__, "ports": PortSpec(("127.0.0.1", port),
                                                                ("127.0.0.1", 0), None)})
            patched.append(s)
        specs = patched
    o = cfg.swarm.origin
    bopts = BridgeOptions(origin_lla=(o.lat_deg, o.lon_deg, o.alt_m), ground_z_m=ground,
                          lockstep=opts.lockstep, speedup=opts.speedup,
                          lockstep_idle_s=0.001)
    bridge = Bridge(specs, build_obstacles(cfg), bopts)
    out = Path(opts.out_dir) if opts.out_dir else None
    if out:
        out.mkdir(parents=True, exist_ok=True)

    hub_port = free_tcp_port()
    hub_spec = SessionSpec(listen=(local_endpoint(hub_port),), router=opts.zenoh_router)
    hub = await asyncio.to_thread(open_session, hub_spec)
    announced = announce_hub(cfg.swarm.name, local_endpoint(hub_port), out)
    sessions = []
    agents: list[Agent] = []
    stop = asyncio.Event()
    wall0 = time.perf_counter()
    events: list[dict] = []
    from ..monitor import RunMonitor
    monitor = RunMonitor(cfg, hub, out, events)
    rec = _Recorder(cfg, bridge, agents, 1.0 / opts.record_hz)
    phase_wall = {}
    try:
        async with bridge:
            for s in specs:
                if s.id in agent_urls:
                    url = agent_urls[s.id]
                elif s.flavour == "ardupilot":
                    host, port = bridge.ports(s.id)["tcp"]
                    url = f"tcp:{host}:{port}"
                else:
                    url = f"udpin:127.0.0.1:{14540 + s.id - 1}"
                spec = SessionSpec(listen=(local_endpoint(free_tcp_port()),),
                                   connect=(local_endpoint(hub_port),))
                sessions.append(await asyncio.to_thread(open_session, spec))
                tlog = str(out / f"vehicle{s.id}.tlog") if out else None
                agents.append(Agent(cfg, s.id, sessions[-1],
                                    AgentOptions(url, allow_param_set=True, tlog_path=tlog,
                                                 record_latency=opts.record_latency,
                                                 link_timeout_s=opts.link_timeout_s,
                                                 clock=lambda: bridge.t_s)))
            obstacle_pub = ObstaclePublisher(hub, cfg.swarm.name)

            def obstacle_time(t):
                # obstacles start moving when the formation engages, as at t = 0 of `sim`
                return 0.0 if rec.t0 is None else max(t - rec.t0, 0.0)

            async def supervise():
                t_engaged = None
                next_obs = 0.0
                while True:
                    await asyncio.sleep(0.002)
                    t = bridge.t_s
                    if t >= next_obs:
                        next_obs = t + 0.05
                        ob = bridge.obstacle_states(obstacle_time(t))
                        for k, oid in enumerate(ob.ids):
                            obstacle_pub.publish(oid, t, ob.p_enu_m[k], ob.v_enu_mps[k],
                                                 float(ob.radius_m[k]))
                    if t_engaged is None:
                        if all(a.engaged for a in agents):
                            t_engaged = t
                            rec.t0 = t
                            phase_wall["engaged"] = time.perf_counter()
                            events.append({"t_s": 0.0, "kind": "run",
                                           "text": f"all {len(agents)} agents in formation at "
                                                   f"vehicle time {t:.2f} s"})
                        elif t > opts.engage_timeout_s or any(
                                a.phase in (Phase.FAILED,) for a in agents):
                            raise RuntimeError("agents did not all reach formation: " + ", ".join(
                                f"{a.vehicle_id}={a.phase.value}" for a in agents) + "; last events: "
                                + " | ".join(e["text"] for a in agents if not a.engaged
                                             for e in a.events[-3:]))
                    else:
                        rec.maybe_sample()
                        monitor.hook(t - t_engaged, bridge, agents)
                        if hooks is not None:
                            hooks(t - t_engaged, bridge, agents)
                        if t - t_engaged >= opts.duration_s:
                            phase_wall["done"] = time.perf_counter()
                            return
                    if time.perf_counter() - wall0 > opts.max_wall_s:
                        raise TimeoutError(f"run exceeded {opts.max_wall_s:.0f} s wall time")

            async with asyncio.TaskGroup() as tg:
                for a in agents:
                    tg.create_task(a.run(stop))
                try:
                    await supervise()
                finally:
                    stop.set()
            obstacle_pub.close()
    finally:
        monitor.close(agents)
        for f in announced:
            f.unlink(missing_ok=True)
        for s in sessions + [hub]:
            await asyncio.to_thread(s.close)
    wall = time.perf_counter() - wall0
    t0 = rec.t0 or 0.0
    for a in agents:
        for e in a.events:
            events.append({**e, "t_s": e["t_s"] - t0})
    recording = rec.recording(wall, events, cfg.case or "default")
    from ..report import summarize, write_all
    summary = write_all(recording, out) if out else summarize(recording)
    formation_wall = (phase_wall["done"] - phase_wall["engaged"]
                      if "done" in phase_wall else None)
    return RunResult(recording, summary, agents, bridge.stats(), events, formation_wall)
