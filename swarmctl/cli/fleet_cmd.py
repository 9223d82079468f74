"""`swarmctl fleet`: the agents of many vehicles in one process, one batched control step.

The way a ground station serves a fleet: one process, one Zenoh session, one
agent per vehicle (its own MAVLink link, bus end, lifecycle and commands) and
one formation step for all of them per frame (``swarmctl.agent.fleet``). It
speaks the same bus as `swarmctl agent`, so a deployment can mix both.
"""
from __future__ import annotations

import asyncio
import logging
import re
import sys

from . import inputs
from ..aio import signal_of, signal_stop_request
from .configs import load_config
from .errors import UsageError

_PLACEHOLDER = re.compile(r"\{id(?:\s*([+-])\s*(\d+))?\}")


def register(sub) -> None:
    p = sub.add_parser("fleet", help="run the agents of many vehicles in one process "
                                     "(one batched control step; a ground station's fleet)")
    p.add_argument("--config", required=True)
    p.add_argument("--vehicles", required=True, metavar="IDS",
                   help="vehicle ids: ranges and lists, e.g. 1-10,12")
    p.add_argument("--mavlink-base", metavar="PATTERN",
                   help="connection string with {id} (or {id+K} / {id-K}) for the vehicle id, "
                        "e.g. udpin:127.0.0.1:{id+14539} (default: each vehicle's `mavlink`)")
    p.add_argument("--zenoh", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--listen", help="Zenoh endpoint to listen on (default: none)")
    p.add_argument("--keys", metavar="DIR", help="key directory (mutual TLS, signed commands): "
                   "then each vehicle gets its own session with its vehicle-ID certificate")
    p.add_argument("--allow-param-set", action="store_true",
                   help="let the agents set autopilot params they need (e.g. GUID_OPTIONS)")
    p.add_argument("--auto-arm", action="store_true",
                   help="arm and take off after preflight (default: wait for `swarmctl takeoff`)")
    p.add_argument("--duration", type=inputs.seconds(inputs.MAX_OPERATION_S),
                   help="stop once every vehicle has flown this many seconds of formation")
    p.add_argument("--tlog-dir", metavar="DIR", help="write vehicleID.tlog files here")
    p.add_argument("--link-timeout", type=inputs.seconds(inputs.MAX_LINK_TIMEOUT_S), default=3.0,
                   metavar="S",
                   help="wall seconds without an autopilot's HEARTBEAT before its link counts "
                        "as lost (default 3; a slowed lockstep simulator needs more)")
    p.add_argument("--case")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.set_defaults(func=cmd_fleet)


def parse_ids(text: str) -> list[int]:
    """'1-10,12' -> [1, ..., 10, 12] (ascending, no repeats); ValueError names the part."""
    ids: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if not m:
            raise ValueError(f"--vehicles: {part!r} is not an id or a range like 1-10")
        lo, hi = int(m[1]), int(m[2] or m[1])
        if hi < lo:
            raise ValueError(f"--vehicles: range {part!r} runs backwards")
        ids.update(range(lo, hi + 1))
    return sorted(ids)


def mavlink_url(pattern: str, vid: int) -> str:
    """The pattern with its {id} / {id+K} / {id-K} placeholders replaced."""
    def sub(m):
        k = int(m[2] or 0)
        return str(vid + k if m[1] != "-" else vid - k)
    url = _PLACEHOLDER.sub(sub, pattern)
    if "{" in url or "}" in url:
        raise ValueError(f"--mavlink-base: {pattern!r}: only {{id}}, {{id+K}}, {{id-K}} are "
                         f"replaced")
    return url


def cmd_fleet(args) -> int:
    from ..agent.agent import Agent, AgentOptions
    from ..agent.fleet import FleetStepper
    from ..bus.feed import StateFeed
    from ..bus.session import SessionSpec, open_session
    from ..security.setup import resolve, warn_unsecured
    from .preflight import refuse_unflyable, unreachable_endpoints

    cfg = load_config(args)
    try:
        ids = parse_ids(args.vehicles)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    missing = [i for i in ids if i not in cfg.vehicle_ids]
    if missing:
        raise UsageError(f"--vehicles: {missing} not in {args.config} (ids {cfg.vehicle_ids})")
    refuse_unflyable(args.config, cfg, "fleet")
    urls = {}
    for vid in ids:
        vcfg = cfg.vehicles[cfg.vehicle_ids.index(vid)]
        try:
            url = mavlink_url(args.mavlink_base, vid) if args.mavlink_base else vcfg.mavlink
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        if not url:
            raise UsageError(f"no --mavlink-base given and vehicle {vid} has no `mavlink` "
                             f"in {args.config}")
        inputs.mavlink_url(url, "--mavlink-base" if args.mavlink_base
                           else f"vehicle {vid}'s mavlink")
        urls[vid] = url
    for ep in args.zenoh:
        inputs.zenoh_endpoint(ep)
    if args.listen:
        inputs.zenoh_endpoint(args.listen, "--listen")
    secured = {vid: resolve(args.keys, f"vehicle-{vid}", ("vehicle",),
                            bus_security=cfg.bus.security, config_path=args.config,
                            swarm=cfg.swarm.name) for vid in ids}

    def spec_for(sec, listen, also=()):
        # as `swarmctl agent`: without a listener, a client of what it connects to
        connect = (*args.zenoh, *also)
        client = not listen and bool(connect or cfg.bus.router)
        return SessionSpec(mode="client" if client else "peer",
                           listen=(listen,) if listen else (), connect=connect,
                           router=cfg.bus.router, security=sec.spec if sec else None)
    warn_unsecured("fleet", [args.listen, *args.zenoh, cfg.bus.router], secured[ids[0]])
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    stopped: dict = {}

    async def main() -> None:
        for ep, why in (await unreachable_endpoints(args.zenoh)).items():
            logging.warning("fleet preflight: Zenoh endpoint %s unreachable (%s)", ep, why)
        sessions = {}
        try:
            if secured[ids[0]] is None:     # one session for the whole fleet
                shared = await asyncio.to_thread(open_session, spec_for(None, args.listen))
                sessions = {vid: shared for vid in ids}
            else:     # a certificate per vehicle is its ACL identity: one session each
                for k, vid in enumerate(ids):
                    sessions[vid] = await asyncio.to_thread(
                        open_session, spec_for(secured[vid], args.listen if k == 0 else None,
                                               (args.listen,) if k and args.listen else ()))
        except Exception as exc:   # Zenoh's text without its Rust wrapper and source paths
            for s in set(sessions.values()):
                s.close()
            raise UsageError(f"cannot open the Zenoh session (listen {args.listen or '-'}, "
                             f"connect {', '.join(args.zenoh) or '-'}): "
                             f"{inputs.zenoh_error_text(exc)}") from None
        # the first signal ends the run safely (agent/ground.py safe_exit); a second
        # one has its default effect
        stopped["request"] = signal_stop_request(asyncio.get_running_loop())
        stop = stopped["request"].event
        fleet = FleetStepper()
        # one set of bus rings for the agents of the shared session (each state decoded once)
        feed = StateFeed(sessions[ids[0]]) if secured[ids[0]] is None else None
        agents = [Agent(cfg, vid, sessions[vid], AgentOptions(
            urls[vid], allow_param_set=args.allow_param_set or None,
            tlog_path=f"{args.tlog_dir}/vehicle{vid}.tlog" if args.tlog_dir else None,
            safe_exit=True, auto_arm=True if args.auto_arm else None,
            link_timeout_s=args.link_timeout, command_verifier=secured[vid].verifier if secured[vid] else None, fleet=fleet,
            bus_feed=feed))
            for vid in ids]
        stopped["agents"] = agents
        logging.info("fleet: %d vehicles (%s) in one process", len(ids), args.vehicles)
        try:
            async with asyncio.TaskGroup() as tg:
                helper = (tg.create_task(_stop_after_formation(agents, stop, args.duration,
                                                               stopped))
                          if args.duration is not None else None)
                try:
                    # one vehicle's failure is its own: the others fly on
                    await asyncio.gather(*(_fly_one(a, stop, stopped) for a in agents))
                finally:
                    if helper is not None:
                        helper.cancel()
        finally:
            for s in set(sessions.values()):
                await asyncio.to_thread(s.close)

    try:
        asyncio.run(main())
    except* UsageError as group:
        raise group.exceptions[0] from None
    except* Exception as group:  # one line per cause, no traceback
        from ..agent.failures import describe_error
        raise UsageError(describe_error(group)) from None
    failed = stopped.get("failed", [])
    for text in failed:
        print(f"swarmctl fleet: {text}", file=sys.stderr)
    sig = signal_of(stopped.get("request"))
    if sig is not None:
        print(f"swarmctl fleet: stopped by {sig.name}; "
              + ", ".join(f"{a.vehicle_id}={a.phase.value}" for a in stopped["agents"]),
              file=sys.stderr)
        return 128 + int(sig)
    return 1 if failed else 0


async def _fly_one(agent, stop: asyncio.Event, stopped: dict) -> None:
    """One vehicle's agent; an error ends that agent (one line kept), not the fleet."""
    from ..agent.failures import describe_error
    try:
        await agent.run(stop)
    except Exception as exc:   # noqa: BLE001 (reported per vehicle at the end)
        text = f"vehicle {agent.vehicle_id}: {describe_error(exc)}"
        logging.error("fleet: %s (the other vehicles fly on)", text)
        stopped.setdefault("failed", []).append(text)
        stopped.setdefault("failed_ids", set()).add(agent.vehicle_id)


async def _stop_after_formation(agents, stop: asyncio.Event, duration_s: float,
                                stopped: dict) -> None:
    """Stop once every agent still flying has flown ``duration_s`` of formation (vehicle
    time)."""
    while not stop.is_set():
        done = True
        for a in agents:
            if a.vehicle_id in stopped.get("failed_ids", ()):
                continue
            t = a.link.vehicle_time_s() if a.link is not None and a.link.flavour else None
            if a.t_formation_s is None or t is None or t - a.t_formation_s < duration_s:
                done = False
                break
        if done:
            stop.set()
            return
        await asyncio.sleep(0.05)
