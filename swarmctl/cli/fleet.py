"""Fleet commands: `swarmctl run` (everything embedded) and `swarmctl agent` (one vehicle)."""
from __future__ import annotations

import asyncio
import logging
import signal
import sys

from . import inputs
from .outdir import claim_out_dir
from .configs import load_config
from ..aio import signal_of, signal_stop_request
from .errors import UsageError
from .preflight import law_warnings, refuse_unflyable, unreachable_endpoints


def register(sub, add_scenario_args) -> None:
    run = sub.add_parser("run", help="fly a scenario: embedded SITL bridge + local Zenoh + agents")
    add_scenario_args(run)
    pace = run.add_mutually_exclusive_group()
    pace.add_argument("--speedup", type=inputs.Number(0.0, inputs.MAX_SPEEDUP, lo_open=True),
                      help=f"real time x SPEEDUP, > 0 and <= {inputs.MAX_SPEEDUP:g}")
    pace.add_argument("--lockstep", action="store_true", help="deterministic lockstep (default)")
    run.add_argument("--max-speedup", type=inputs.Number(0.0, inputs.MAX_SPEEDUP, lo_open=True),
                     metavar="X", help="lockstep no faster than X times real time (an operator's "
                     "commands and the live page keep up; default: as fast as the agents answer)")
    run.add_argument("--ports", choices=["auto", "default"], default="auto",
                     help="auto: free ports; default: 14540+i (UDP) / 5760+10i (TCP)")
    run.add_argument("--max-wall", type=inputs.seconds(inputs.MAX_WALL_S), default=1800.0,
                     help=f"hard wall-time bound, s (<= {inputs.MAX_WALL_S:g}; default 1800)")
    run.add_argument("--keys", metavar="DIR", help="the swarm's key directory (`swarmctl keys init`): "
                     "mutual TLS between the sessions, signed commands (docs/security.md)")
    run.add_argument("--http", metavar="HOST:PORT",
                     help="serve the live page here while the run flies, e.g. 127.0.0.1:8080")
    run.add_argument("--check", action="store_true",
                     help="exit 1 when an invariant broke: an initial link, delta, delta_o, the "
                          "floor or the ceiling (one line each; what was flown written anyway)")
    run.set_defaults(func=cmd_run)

    agent = sub.add_parser("agent", help="run the agent of one vehicle (one per companion computer)")
    agent.add_argument("--config", required=True)
    agent.add_argument("--vehicle", type=inputs.VEHICLE_ID, required=True,
                       help="vehicle id (the config's vehicles[].id)")
    agent.add_argument("--mavlink", help="pymavlink connection string, e.g. udpin:0.0.0.0:14540, "
                                         "tcp:127.0.0.1:5760, /dev/ttyUSB0 (default: the config's)")
    agent.add_argument("--baud", type=inputs.Number(50, inputs.MAX_BAUD, integer=True),
                       default=57600, help="serial links: bits per second (default 57600)")
    agent.add_argument("--zenoh", action="append", default=[], metavar="ENDPOINT",
                       help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    agent.add_argument("--listen", help="Zenoh endpoint to listen on (default: none)")
    agent.add_argument("--keys", metavar="DIR", help="key directory with ca.pem, swarm.json and "
                       "vehicle-ID.pem/.key (default: the config's bus.security; docs/security.md)")
    agent.add_argument("--allow-param-set", action="store_true",
                       help="let the agent set autopilot params it needs (e.g. GUID_OPTIONS)")
    agent.add_argument("--auto-arm", action="store_true",
                       help="arm and take off after preflight (mission.auto_arm); default: wait "
                            "on the ground for the operator's `swarmctl takeoff`")
    agent.add_argument("--duration", type=inputs.seconds(inputs.MAX_OPERATION_S),
                       help="stop after this many seconds of formation")
    agent.add_argument("--tlog", help="write a MAVLink .tlog here")
    agent.add_argument("--link-timeout", type=inputs.seconds(inputs.MAX_LINK_TIMEOUT_S),
                       default=3.0, metavar="S",
                       help="wall seconds without the autopilot's HEARTBEAT before its link "
                            "counts as lost (default 3; a slowed lockstep simulator needs more)")
    agent.add_argument("--provision-signing", action="store_true",
                       help="first give the autopilot the vehicle's signing_key_file with "
                            "SETUP_SIGNING (the key travels in clear: trusted link only)")
    agent.add_argument("--case")
    agent.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    agent.set_defaults(func=cmd_agent)
    from . import fleet_cmd; fleet_cmd.register(sub)  # noqa: E702  (many vehicles, one process)
    from . import operator; operator.register(sub)  # noqa: E702  (formation, obstacle, status, watch, ...)


def cmd_run(args) -> int:
    """Exit 0 when the run flew its duration; 1 when it ended early (wall-time
    bound) or failed, 128 + N on signal N. Whatever ended it, what was flown is
    written and one line says why."""
    from ..run.swarm import RunFailed, RunOptions, run_swarm
    from ..aio import signal_stop_request

    if args.max_speedup is not None and args.speedup is not None:
        raise UsageError("swarmctl run: --max-speedup bounds a lockstep run; with --speedup "
                         "the run is paced at that speed already (give one of the two)")
    cfg = load_config(args)
    duration = args.duration if args.duration is not None else cfg.sim.duration_s
    http = None
    if args.http is not None:
        http = inputs.http_address(args.http, listen=True)    # before the swarm is announced
    keys_dir = _run_keys(args, cfg)
    claim_out_dir(args.out, "swarmctl run")      # held until this process ends
    progress = _ProgressLine() if sys.stderr.isatty() else None
    opts = RunOptions(duration_s=duration, lockstep=args.speedup is None,
                      speedup=args.speedup or 1.0, lockstep_max_speedup=args.max_speedup,
                      ports=args.ports, out_dir=args.out,
                      max_wall_s=args.max_wall, zenoh_router=cfg.bus.router, progress=progress,
                      http=http, warnings=law_warnings(args.config, cfg))
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if keys_dir is not None:
        import dataclasses
        opts = dataclasses.replace(opts, keys_dir=keys_dir)

    stop = {}

    async def main():
        stop["request"] = signal_stop_request(asyncio.get_running_loop())
        return await run_swarm(cfg, opts, stop_request=stop["request"])
    try:
        try:
            res = asyncio.run(main())
        finally:
            if progress is not None:
                progress.done()
    except RunFailed as exc:
        print(f"swarmctl: error: {exc}{_written(exc.result, args.out)}", file=sys.stderr)
        if args.check:
            _check(exc.result.summary)
        return 1
    s = res.summary
    broken = _check(s) if args.check else []
    if s is not None and res.end_reason == "duration":
        conn = s["connectivity"]
        rtf = res.formation_real_time_factor
        print(f"{s['case']} / mavlink: {s['sim_time_s']:.1f} s of formation"
              + (f" at {rtf:.1f}x real time" if rtf else "")
              + f" ({res.wall_s:.1f} s wall for the whole run, take-off included); "
              f"lost edges: {len(conn['lost_edges'])}; connected "
              f"throughout: {conn['connected_throughout']}; final pair distances: "
              + ", ".join(f"{k} {v['final_m']:.2f} m" for k, v in s["pairs"].items())
              + _pacing_text(s.get("pacing")) + f"; report: {args.out}/report.md")
        return 1 if broken else 0
    print(f"swarmctl run: ended: {res.end_text}{_written(res, args.out)}", file=sys.stderr)
    if res.end_reason == "stopped":
        return 128 + int(signal.Signals[stop["request"].reason])
    return 1


def _check(summary) -> list[str]:
    """`run --check`: one line per broken invariant on stderr (report/checks.py)."""
    if summary is None:
        print("swarmctl run: check failed: nothing was flown to check", file=sys.stderr)
        return ["nothing flown"]
    from ..report.checks import broken_invariants
    broken = broken_invariants(summary)
    for line in broken:
        print(f"swarmctl run: check failed: {line}", file=sys.stderr)
    return broken


class _ProgressLine:
    """One line on a terminal's stderr, rewritten in place (`swarmctl run`'s progress)."""

    def __init__(self):
        import shutil
        self.width = max(shutil.get_terminal_size((80, 24)).columns - 1, 20)
        self.shown = False

    def __call__(self, text: str) -> None:
        print("\r" + text[:self.width].ljust(self.width), end="", file=sys.stderr, flush=True)
        self.shown = True

    def done(self) -> None:
        if self.shown:
            print(file=sys.stderr, flush=True)


def _run_keys(args, cfg) -> str | None:
    """`run --keys DIR`, else the config's bus.security.keys (relative to the config);
    a router beyond loopback without keys gets the one warning."""
    from pathlib import Path

    from ..security.setup import RunKeys, warn_unsecured
    sec = cfg.bus.security
    if args.keys is None and sec is not None and sec.keys is None:
        raise UsageError(f"{args.config}: bus.security: `swarmctl run` needs a key directory "
                         f"(bus.security.keys or --keys DIR): it runs every vehicle's identity")
    d = args.keys or (str(Path(args.config).parent / sec.keys) if sec is not None else None)
    if d is not None:
        RunKeys(d, cfg.swarm.name)            # checked before anything flies
    warn_unsecured("run", [cfg.bus.router], d)
    return d


def _pacing_text(p) -> str:
    """The end line's account of a run that could not keep time (agent/pacing.py)."""
    if not p:
        return ""
    out = ""
    if p.get("kept") is False:
        out += (f"; PACING LOST: down to {p['worst_speedup']:.1f}x real time of "
                f"{p['speedup_asked']:g}x asked")
    if p.get("control_rate_holds"):
        out += (f"; control rate too low: vehicle {', '.join(p['control_rate_holds'])} handed "
                f"to the autopilot's hold")
    return out


def _written(res, out) -> str:
    if res is None or res.summary is None:
        return ""
    return f"; what was flown: {out}/report.md"


def cmd_agent(args) -> int:
    from ..agent.agent import Agent, AgentOptions
    from ..bus.session import SessionSpec, open_session
    cfg = load_config(args)
    if args.vehicle not in cfg.vehicle_ids:
        raise UsageError(f"vehicle {args.vehicle} is not in {args.config} (ids {cfg.vehicle_ids})")
    vcfg = cfg.vehicles[cfg.vehicle_ids.index(args.vehicle)]
    url = args.mavlink or vcfg.mavlink
    if not url:
        raise UsageError(f"no --mavlink given and vehicle {args.vehicle} has no `mavlink` "
                         f"in {args.config}")
    inputs.mavlink_url(url, "--mavlink" if args.mavlink else f"vehicle {args.vehicle}'s mavlink")
    refuse_unflyable(args.config, cfg, "agent")
    if args.provision_signing and not vcfg.signing_key_file:
        raise UsageError(f"--provision-signing: vehicle {args.vehicle} has no signing_key_file "
                         f"in {args.config}")
    for ep in args.zenoh:
        inputs.zenoh_endpoint(ep)
    if args.listen:
        inputs.zenoh_endpoint(args.listen, "--listen")
    from ..security.setup import resolve, warn_unsecured
    secured = resolve(args.keys, f"vehicle-{args.vehicle}", ("vehicle",),
                      bus_security=cfg.bus.security, config_path=args.config, swarm=cfg.swarm.name)
    # without a listener the agent is a client of what it connects to: a router (or
    # peer) routes everything for its clients, while two peers that cannot connect to
    # each other are not routed for reliably (docs/deploy.md, "Topology")
    client = not args.listen and bool(args.zenoh or cfg.bus.router)
    spec = SessionSpec(mode="client" if client else "peer",
                       listen=(args.listen,) if args.listen else (), connect=tuple(args.zenoh),
                       router=cfg.bus.router, security=secured.spec if secured else None)
    warn_unsecured("agent", [args.listen, *args.zenoh, cfg.bus.router], secured)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    from ..link.wire import exposure_warning
    if (why := exposure_warning(url, bool(vcfg.signing_key_file), vcfg.autopilot_addr)):
        logging.warning("vehicle %d: %s", args.vehicle, why)
    stopped = {}

    async def main() -> None:
        for ep, why in (await unreachable_endpoints(args.zenoh)).items():
            logging.warning("vehicle %d preflight: Zenoh endpoint %s unreachable (%s): the "
                            "neighbours behind it are not heard until it answers", args.vehicle,
                            ep, why)
        try:
            session = await asyncio.to_thread(open_session, spec)
        except Exception as exc:   # Zenoh's text without its Rust wrapper and source paths
            raise UsageError(f"cannot open the Zenoh session (listen {args.listen or '-'}, "
                             f"connect {', '.join(args.zenoh) or '-'}): "
                             f"{inputs.zenoh_error_text(exc)}") from None
        try:
            # the first signal ends the run safely (agent/ground.py safe_exit); a second
            # one has its default effect
            stopped["request"] = signal_stop_request(asyncio.get_running_loop())
            stop = stopped["request"].event
            # inside the try: a refused configuration (e.g. the take-off plan) still
            # closes the session
            agent = Agent(cfg, args.vehicle, session, AgentOptions(
                url, allow_param_set=args.allow_param_set or None, tlog_path=args.tlog,
                baud=args.baud, safe_exit=True, auto_arm=True if args.auto_arm else None,
                link_timeout_s=args.link_timeout,
                command_verifier=secured.verifier if secured else None,
                provision_signing=args.provision_signing))
            stopped["agent"] = agent
            async with asyncio.TaskGroup() as tg:
                helpers = [tg.create_task(_say_while_connecting(agent, url))]
                if args.duration is not None:
                    helpers.append(tg.create_task(_stop_after_formation(agent, stop,
                                                                        args.duration)))
                try:
                    await agent.run(stop)
                finally:
                    for h in helpers:
                        h.cancel()
        finally:
            await asyncio.to_thread(session.close)

    try:
        asyncio.run(main())
    except* UsageError as group:   # our own one-liners as they are
        raise group.exceptions[0] from None
    except* Exception as group:  # one line per cause, no traceback
        from ..agent.failures import describe_error
        raise UsageError(describe_error(group)) from None
    sig = signal_of(stopped.get("request"))
    if sig is not None:
        agent = stopped["agent"]
        last = next((e["text"] for e in reversed(agent.events) if e["kind"] == "exit"),
                    f"vehicle {agent.vehicle_id}: {agent.phase.value}")
        print(f"swarmctl agent: stopped by {sig.name}; {last}",
              file=sys.stderr)
        return 128 + int(sig)
    return 0


async def _say_while_connecting(agent, url: str, every_s: float = 5.0) -> None:
    """While the agent waits for its autopilot, say what it waits for."""
    from ..agent.lifecycle import Phase
    waited = 0.0
    while True:
        await asyncio.sleep(every_s)
        waited += every_s
        if agent.phase is not Phase.CONNECT:
            return
        logging.info("vehicle %d: waiting for the autopilot's HEARTBEAT (sysid %d, component 1) "
                     "on %s (%.0f s)", agent.vehicle_id, agent.vehicle_id, url, waited)


async def _stop_after_formation(agent, stop: asyncio.Event, duration_s: float) -> None:
    while not stop.is_set():
        if agent.t_formation_s is not None and agent.engaged:
            t = agent.link.vehicle_time_s() if agent.link is not None else None
            if t is not None and t - agent.t_formation_s >= duration_s:
                stop.set()
                return
        await asyncio.sleep(0.05)
