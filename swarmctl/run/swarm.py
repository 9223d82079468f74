"""`swarmctl run`: the embedded default, everything in one ground process.

Starts the SITL bridge (one MAVLink autopilot per vehicle on real UDP/TCP
sockets), a hub Zenoh peer session (loopback, multicast scouting off,
explicit endpoints) that publishes the obstacles and that operators connect
to, and one agent per vehicle: all on the hub's session, or with ``keys``
each on its own session with its vehicle's certificate. Records the bridge's truth and the agents'
setpoints, and writes the same outputs as `swarmctl sim` plus a `.tlog` per
vehicle.

However the run ends (its duration, ``max_wall_s``, an operator's stop
request such as SIGINT/SIGTERM, an agent or the bridge failing), it writes
what was flown and says why it ended in one line (``RunResult.end_text``);
on an error it raises :class:`RunFailed` *after* writing, carrying the result.
Before the formation engaged, the recording is the take-off (time from the
first sample); after, it starts at the engagement as in `swarmctl sim`.
"""
from __future__ import annotations

import asyncio
import dataclasses
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..aio import StopRequest
from ..bus.feed import StateFeed
from ..bus.neighbours import ObstaclePublisher
from ..bus.session import SessionSpec, local_endpoint, open_session
from ..security.setup import RunKeys
from ..ports import free_tcp_port, free_udp_block
from ..config import ScenarioCfg
from ..domain.takeoff import plan_from_config
from ..scenario import build_obstacles, ground_z_of
from ..agent.agent import Agent, AgentOptions
from ..agent.failures import AgentFailed, describe_error, leaf_exceptions
from ..agent.fleet import FleetStepper
from ..agent.lifecycle import Phase
from ..agent.pacing import PacingWatch, pacing_section, pacing_summary
from .recorder import RunRecorder

log = logging.getLogger(__name__)
# the bound of an agent's wait for its neighbours' previous-frame states in a lockstep run
# (wall time; the delivery takes ~0.1-1 ms, so only a loaded host ever waits this long)
LOCKSTEP_BUS_SYNC_S = 0.2
# the bound of the bridge's wait for the frame's last setpoint when every agent answers every
# frame (wall; the bridge's own default, 0.1 s, let a 100-vehicle process's world step a third
# of its frames on the previous setpoints of agents still computing)
LOCKSTEP_GATE_S = 1.0
# the bound of the fleet's wait for the frame's last agent before it steps the others (wall)
FLEET_WAIT_S = 0.005


@dataclass(frozen=True)
class RunOptions:
    duration_s: float                  # formation time after every agent engaged
    lockstep: bool = True
    speedup: float = 1.0
    # lockstep no faster than this x real time (an operator's commands take wall seconds;
    # None: as fast as the agents answer)
    lockstep_max_speedup: float | None = None
    ports: str = "auto"                # "auto" (free ports) | "default" (14540+i / 5760+10i)
    out_dir: Path | None = None
    record_hz: float | None = None      # None: the config's sim.record_hz
    max_wall_s: float = 900.0          # hard bound on the whole run
    engage_timeout_s: float = 120.0    # vehicle time for every agent to reach formation
    zenoh_router: str | None = None
    record_latency: bool = False       # agents keep telemetry->setpoint latencies (bench)
    keys_dir: str | None = None        # the swarm's key directory: mutual TLS + signed commands
    # seconds of vehicle time without HEARTBEAT before an agent calls the autopilot link
    # lost (the agents' links run on the bridge's clock: the whole world is simulated)
    link_timeout_s: float = 3.0
    # called about twice a second of wall time with one line on where the run is (a terminal
    # shows it; None: quiet)
    progress: Callable[[str], None] | None = None
    http: tuple | None = None          # (host, port): serve the live page there (swarmctl.web)
    # the agents' formation steps batched into one kernel call per frame (agent/fleet.py);
    # False: each agent's own step (the A/B of bench/scale.py, SCALE_FLEET=0)
    batched_step: bool = True
    # lines said on stderr once the run's own checks passed, and kept in its events (e.g.
    # the CLI's: a law that cannot fly a real vehicle, domain/flight_law.py)
    warnings: tuple[str, ...] = ()


@dataclass
class RunResult:
    recording: object
    summary: dict | None
    agents: list
    bridge_stats: dict
    events: list = field(default_factory=list)
    formation_wall_s: float | None = None   # wall time of the formation phase only
    end_reason: str = "duration"            # duration | max_wall | stopped | engage | error
    end_text: str = ""                      # one line: why the run ended
    error: BaseException | None = None      # the underlying exception (groups unwrapped)
    written: tuple = ()                     # output files written
    wall_s: float | None = None             # wall time of the whole run, take-off included
    # the closest two vehicles from the take-off to the engagement (distance_m, id_a, id_b,
    # vehicle time), the take-off join included
    takeoff_closest: tuple | None = None

    @property
    def formation_real_time_factor(self) -> float | None:
        """Vehicle time / wall time of the formation phase (take-off excluded)."""
        if not self.formation_wall_s or self.summary is None:
            return None
        return self.summary["sim_time_s"] / self.formation_wall_s


class RunFailed(RuntimeError):
    """The run ended on an error; what was flown was written first (``result``)."""

    def __init__(self, text: str, result: RunResult):
        super().__init__(text)
        self.result = result


def announce_hub(swarm: str, endpoint: str, out: Path | None,
                 vehicles: tuple[int, ...] = (), security: dict | None = None) -> list[Path]:
    """Tell operators where to connect: print it, write OUT/zenoh.json and a
    per-run pointer (`swarmctl.cli.operator` reads either); returns the files
    to remove at the end (both: after the run they would point at nothing).
    ``security``: a secured run's CA and revocations (operators check theirs against it)."""
    from ..bus.run_files import write_endpoint_files
    run_file, out_file = write_endpoint_files(swarm, endpoint, out, vehicles, security)
    print(f"swarmctl run: swarm {swarm}: zenoh {endpoint}"
          + (f" (written to {out_file})" if out_file else ""), flush=True)
    return [f for f in (run_file, out_file) if f]


def free_px4_ports(specs):
    """(specs, agent urls): every PX4-flavour vehicle on free loopback UDP ports, the agent's
    `udpin` port and the bridge's sending port from one free block below the ephemeral range
    (a port taken from bind(0) and closed can be handed out again to the bridge's own bind(0)
    before the agent binds it: "address already in use")."""
    from sitl_bridge.spec import PortSpec
    n = len(specs)
    base = free_udp_block(2 * n)
    out, urls = [], {}
    for k, s in enumerate(specs):
        if s.flavour == "px4":
            urls[s.id] = f"udpin:127.0.0.1:{base + k}"
            s = type(s)(**{**s.__dict__, "ports": PortSpec(("127.0.0.1", base + k),
                                                            ("127.0.0.1", base + n + k), None)})
        out.append(s)
    return out, urls


AGENT_EXIT_WALL_S = 20.0     # after the end, agents get this long to close their links


def bridge_options(cfg: ScenarioCfg, opts: RunOptions, ground_z_m: float):
    """The in-process bridge's options. When every agent answers every frame (control
    rate >= frame rate) the lockstep world waits up to LOCKSTEP_GATE_S for the slowest
    agent of a loaded process; a silent agent costs one such wait (sitl_bridge/clock.py).
    A lockstep run with a slower control rate whose period is whole physics steps frames
    at the control period, so that its agents, too, answer every frame; any other rate
    keeps the bridge's frame and short bound (the agents skip frames by design)."""
    from sitl_bridge.spec import BridgeOptions

    o = cfg.swarm.origin
    bopts = BridgeOptions(origin_lla=(o.lat_deg, o.lon_deg, o.alt_m), ground_z_m=ground_z_m,
                          lockstep=opts.lockstep, speedup=opts.speedup,
                          lockstep_idle_s=0.001, lockstep_max_speedup=opts.lockstep_max_speedup)
    period_s = 1.0 / cfg.controller.rate_hz
    if opts.lockstep and period_s > bopts.frame_s:
        steps = round(period_s / bopts.physics_dt_s)
        if abs(steps * bopts.physics_dt_s - period_s) < 1e-9:
            bopts = dataclasses.replace(bopts, frame_s=steps * bopts.physics_dt_s)
    if period_s <= bopts.frame_s + 1e-9:
        bopts = dataclasses.replace(bopts, lockstep_timeout_s=LOCKSTEP_GATE_S)
    return bopts


async def run_swarm(cfg: ScenarioCfg, opts: RunOptions, hooks=None,
                    stop_request: StopRequest | None = None) -> RunResult:
    """Fly the scenario through bridge + agents + Zenoh + MAVLink; bounded in wall time.

    ``hooks``: optional callable ``hook(t_formation_s, bridge, agents)`` called by
    the supervisor about every frame of the formation phase (fault injection,
    operator actions in tests). ``stop_request``: ends the run early, data kept.
    Returns the result of a run that ended by its duration, ``max_wall_s`` or
    the stop request; raises :class:`RunFailed` (after writing) on an error.
    """
    from sitl_bridge.bridge import Bridge
    from sitl_bridge.from_config import bridge_vehicle_specs

    ground = ground_z_of(cfg)
    specs = bridge_vehicle_specs(cfg, ground, ports=opts.ports)
    plan_from_config(cfg, ground)   # the take-off join: refused in one line before anything starts
    agent_urls = {}
    if opts.ports == "auto":
        specs, agent_urls = free_px4_ports(specs)
    bridge = Bridge(specs, build_obstacles(cfg), bridge_options(cfg, opts, ground))
    for line in opts.warnings:     # after the refusals above: a refused run says only why
        print(line, file=sys.stderr, flush=True)
    out = Path(opts.out_dir) if opts.out_dir else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    stop_request = stop_request or StopRequest()
    auto_arm = True if cfg.mission.auto_arm is None else bool(cfg.mission.auto_arm)

    hub_port = free_tcp_port()
    keys = RunKeys(str(opts.keys_dir), cfg.swarm.name) if opts.keys_dir else None
    hub_spec = SessionSpec(listen=(local_endpoint(hub_port),), router=opts.zenoh_router,
                           security=keys.hub.spec if keys else None)
    hub = await asyncio.to_thread(open_session, hub_spec)
    hub_ep = local_endpoint(hub_port)
    announced = announce_hub(cfg.swarm.name, "tls/" + hub_ep[4:] if keys else hub_ep, out,
                             tuple(v.id for v in cfg.vehicles),
                             keys.announced() if keys else None)
    if not auto_arm:
        print("swarmctl run: mission.auto_arm is off: the vehicles wait on the ground for "
              "`swarmctl takeoff` (no engage timeout; --max-wall bounds the run)", flush=True)
    sessions = []
    agents: list[Agent] = []
    # one batched formation step for every agent of the process (agent/fleet.py)
    fleet = FleetStepper(FLEET_WAIT_S) if opts.batched_step else None
    feed = StateFeed(hub)        # the bus rings of every agent on the hub's session
    stop = asyncio.Event()
    wall0 = time.perf_counter()
    events: list[dict] = []
    from ..monitor import RunMonitor
    monitor = RunMonitor(cfg, hub, out, events)
    for line in opts.warnings:
        monitor.core.event(0.0, "warning", line.split(": warning: ", 1)[-1])
    rec = RunRecorder(cfg, bridge, agents, 1.0 / (opts.record_hz or cfg.sim.record_hz), ground,
                      opts.duration_s)
    page = None
    # a real-time run's pacing: vehicle time per wall second against the speedup asked
    pacing = None if opts.lockstep else PacingWatch(opts.speedup)
    phase_wall = {}
    end = {"reason": "error", "text": "run failed before it started"}
    error = None

    def phases() -> str:
        return ", ".join(f"{a.vehicle_id}={a.phase.value}" for a in agents)

    try:
        if opts.http is not None:
            from ..web.inprocess import start_run_page   # listening before the bridge starts
            page = await start_run_page(cfg, opts.http, bridge, agents,
                                        lambda t: t - rec.time_origin(), monitor)
        async with bridge:
            for s in specs:
                if s.id in agent_urls:
                    url = agent_urls[s.id]
                elif s.flavour == "ardupilot":
                    host, port = bridge.ports(s.id)["tcp"]
                    url = f"tcp:{host}:{port}"
                else:
                    url = f"udpin:127.0.0.1:{14540 + s.id - 1}"
                secured = keys.vehicle(s.id) if keys else None
                if secured is None:
                    # unsecured: every agent of this process on the hub's one session (a
                    # session delivers its own publications to its own subscribers, in the
                    # put); N peer sessions meshed into N^2/2 loopback links before
                    session, bus_feed = hub, feed
                else:
                    # secured: each vehicle's certificate is its ACL identity (docs/security.md)
                    spec = SessionSpec(listen=(local_endpoint(free_tcp_port()),),
                                       connect=(local_endpoint(hub_port),),
                                       security=secured.spec)
                    session, bus_feed = await asyncio.to_thread(open_session, spec), None
                    sessions.append(session)
                tlog = str(out / f"vehicle{s.id}.tlog") if out else None
                agents.append(Agent(cfg, s.id, session,
                                    AgentOptions(url, allow_param_set=True, tlog_path=tlog,
                                                 record_latency=opts.record_latency,
                                                 link_timeout_s=opts.link_timeout_s,
                                                 clock=lambda: bridge.t_s, auto_arm=auto_arm,
                                                 command_verifier=secured and secured.verifier,
                                                 bus_sync_s=LOCKSTEP_BUS_SYNC_S if opts.lockstep
                                                 else 0.0, fleet=fleet, bus_feed=bus_feed)))
            obstacle_pub = ObstaclePublisher(hub, cfg.swarm.name)
            # every frame from here on, the take-off included (not before every agent exists:
            # the bridge runs frames while they are created)
            bridge.frame_hooks.append(rec.maybe_sample)

            def obstacle_time(t):
                # obstacles start moving when the formation engages, as at t = 0 of `sim`
                return 0.0 if rec.t0 is None else max(t - rec.t0, 0.0)

            async def supervise() -> dict:
                """Until the run's end; returns why it ended (errors raise)."""
                t_engaged = None
                next_obs = 0.0
                next_progress = 0.0
                while True:
                    await asyncio.sleep(0.002)
                    t = bridge.t_s
                    if pacing is not None:
                        _pace(pacing, time.perf_counter(), t, monitor, rec)
                    if opts.progress is not None and time.perf_counter() >= next_progress:
                        next_progress = time.perf_counter() + 0.5
                        opts.progress(
                            f"take-off, vehicle time {t:.1f} s: {phases()}" if t_engaged is None
                            else f"formation {t - t_engaged:.1f} / {opts.duration_s:g} s: "
                                 f"{phases()}")
                    if t >= next_obs:
                        next_obs = t + 0.05
                        ob = bridge.obstacle_states(obstacle_time(t))
                        for k, oid in enumerate(ob.ids):
                            obstacle_pub.publish(oid, t, ob.p_enu_m[k], ob.v_enu_mps[k],
                                                 float(ob.radius_m[k]))
                    if t_engaged is None:
                        if all(a.engaged for a in agents):
                            # t = 0 is the first agent's first step (vehicle time), not when
                            # this loop saw them all (a wall-time poll: under load that was
                            # up to a second of lockstep vehicle time late, with the first
                            # vehicles already moving); the others hold still until theirs
                            t_engaged = min(a.t_formation_s for a in agents)
                            rec.engage(t_engaged)
                            phase_wall["engaged"] = time.perf_counter()
                            events.append({"t_s": 0.0, "kind": "run",
                                           "text": f"all {len(agents)} agents in formation from "
                                                   f"vehicle time {t_engaged:.2f} s"})
                        elif (auto_arm and t > opts.engage_timeout_s) or any(
                                a.phase in (Phase.FAILED,) for a in agents):
                            raise RuntimeError("agents did not all reach formation: " + phases()
                                               + "; last events: " + " | ".join(
                                                   e["text"] for a in agents if not a.engaged
                                                   for e in a.events[-3:]))
                    else:
                        monitor.hook(t - t_engaged, bridge, agents)
                        if hooks is not None:
                            hooks(t - t_engaged, bridge, agents)
                        if t - t_engaged >= opts.duration_s:
                            phase_wall["done"] = time.perf_counter()
                            return {"reason": "duration",
                                    "text": f"{opts.duration_s:g} s of formation flown"}
                    if stop_request.event.is_set():
                        phase_wall["done"] = time.perf_counter()
                        return {"reason": "stopped", "text": f"stopped by {stop_request.reason} "
                                f"at vehicle time {t:.1f} s ({phases()})"}
                    if time.perf_counter() - wall0 > opts.max_wall_s:
                        phase_wall["done"] = time.perf_counter()
                        return {"reason": "max_wall",
                                "text": f"wall-time bound of {opts.max_wall_s:g} s reached at "
                                        f"vehicle time {t:.1f} s ({phases()})"}

            try:
                async with asyncio.TaskGroup() as tg:
                    tasks = [tg.create_task(_run_agent(a, stop)) for a in agents]
                    page_task = tg.create_task(page.run()) if page is not None else None
                    try:
                        end = await supervise()
                    finally:
                        if pacing is not None:
                            _pace(pacing, time.perf_counter(), bridge.t_s, monitor, rec, end=True)
                        stop.set()
                        # the agents stop answering frames: no lockstep wait for them
                        bridge.release_lockstep()
                        if page_task is not None:
                            page_task.cancel()
                    # bounded: an agent stuck in a command is cancelled (its link still closes)
                    _done, stuck = await asyncio.wait(tasks, timeout=AGENT_EXIT_WALL_S)
                    for task in stuck:
                        task.cancel()
            except Exception as exc:   # an agent, the supervisor: recorded, reported below
                error = exc
            obstacle_pub.close()
    except Exception as exc:       # the bridge (after the agents' errors, if any)
        error = error or exc
    finally:
        if error is not None:
            end = {"reason": "engage" if _is_engage_failure(error) else "error",
                   "text": "run failed: " + describe_error(error)}
        ev = {"t_s": (bridge.t_s - rec.time_origin()), "kind": "run",
              "text": f"run ended: {end['text']}"}
        events.append(ev)
        monitor.log.write({**ev, "t_s": round(ev["t_s"], 3), "vehicle_t_s": round(bridge.t_s, 3)})
        monitor.close(agents)
        if page is not None:
            await page.close()
        for f in announced:
            f.unlink(missing_ok=True)
        feed.close()
        for s in sessions + [hub]:
            await asyncio.to_thread(s.close)
    res = _write_outputs(cfg, out, rec, agents, events, bridge, phase_wall, wall0, end, error,
                         pacing_summary(opts.lockstep, opts.speedup, pacing, agents))
    if error is not None:
        raise RunFailed(res.end_text, res)
    return res


async def _run_agent(agent: Agent, stop: asyncio.Event) -> None:
    try:
        await agent.run(stop)
    except Exception as exc:
        raise AgentFailed(f"agent of vehicle {agent.vehicle_id}: {describe_error(exc)}") from exc


def _is_engage_failure(exc: BaseException) -> bool:
    return any(isinstance(e, RuntimeError) and str(e).startswith("agents did not all reach")
               for e in leaf_exceptions(exc))


def _pace(pacing: PacingWatch, wall_s: float, t_s: float, monitor, rec,
          end: bool = False) -> None:
    """One pacing reading (``end``: the run's last); an edge is an alert (events.jsonl)
    and a console line."""
    edge = pacing.finish(wall_s, t_s) if end else pacing.sample(wall_s, t_s)
    if edge is None:
        return
    kind, achieved = edge
    w = pacing.judged_wall_s(wall_s) if end else pacing.window_s
    if kind == "lost":
        text = (f"pacing lost: {achieved:.1f}x real time over the last {w:g} s of wall time, "
                f"{pacing.speedup:g}x asked (the host cannot keep up)")
        print(f"swarmctl run: warning: {text}", file=sys.stderr, flush=True)
    else:
        text = f"pacing back: {achieved:.1f}x real time of {pacing.speedup:g}x asked"
        print(f"swarmctl run: {text}", file=sys.stderr, flush=True)
    monitor.core.event(t_s - rec.time_origin(), "alert" if kind == "lost" else "alert_cleared",
                       text, t_s)


def _write_outputs(cfg, out, rec, agents, events, bridge, phase_wall, wall0, end,
                   error, pacing: dict | None = None) -> RunResult:
    """The report of what was flown, whatever ended the run."""
    wall = time.perf_counter() - wall0
    formation_wall = (phase_wall["done"] - phase_wall["engaged"]
                      if "done" in phase_wall and "engaged" in phase_wall else None)
    t0 = rec.time_origin()
    closest = rec.takeoff_closest()
    if closest is not None:
        events.append({"t_s": closest[3] - t0, "kind": "run",
                       "text": f"take-off: the closest pair {closest[1]}-{closest[2]} at "
                               f"{closest[0]:.2f} m (vehicle time {closest[3]:.2f} s)"})
    for a in agents:
        for e in a.events:
            events.append({**e, "t_s": e["t_s"] - t0})
    recording = summary = None
    written: tuple = ()
    text = end["text"]
    if rec.samples >= 2:
        from ..report import summarize, write_all
        # the recording's wall time is that of what it recorded (the formation), so
        # summary.json's real_time_factor is the formation's; the whole run's is wall_s
        recording = rec.recording(formation_wall or wall, events, cfg.case or "default")
        try:
            extra = [("Pacing", pacing_section(pacing))] if pacing else None
            summary = (write_all(recording, out, extra, {"pacing": pacing}) if out
                       else {**summarize(recording), "pacing": pacing})
            written = tuple(sorted(p.name for p in out.iterdir())) if out else ()
        except Exception as exc:   # noqa: BLE001 (the end line says what could not be written)
            text += f"; report not written: {type(exc).__name__}: {exc}"
            log.exception("report not written")
    else:
        text += "; nothing flown to report"
    if rec.t0 is None and recording is not None:
        text += " (before the formation engaged: the report covers the take-off)"
    return RunResult(recording, summary, agents, bridge.stats(), events, formation_wall,
                     end_reason=end["reason"], end_text=text, error=error, written=written,
                     wall_s=wall, takeoff_closest=closest)
