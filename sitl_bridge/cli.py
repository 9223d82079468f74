"""``sitl-bridge CONFIG [--speedup X | --lockstep] [--vehicles 251-500]``: a thin adapter.

The project's config (``swarmctl.config``, owned elsewhere) is turned into
the bridge's plain dataclasses here and nowhere else. Each vehicle starts
landed below its configured start point (home = (x, y, ground)); the agent
flies it to the start. Ports follow the ecosystems, keyed on the swarm id
(``swarmctl.ports``): UDP 14540+(id-1) (PX4 SITL offboard), TCP 5760+10*(id-1)
(ArduPilot SITL), on 127.0.0.1. ``--vehicles`` serves a part of the swarm, so
several bridge processes share one (each autopilot speaks its own MAVLink
sysid, ``vehicles[].sysid``, unique within one bridge).
"""
from __future__ import annotations

import argparse
import asyncio
import dataclasses
import logging
import math
import sys

from sitl_bridge.spec import BridgeOptions, LOCALHOST, PortSpec, VehicleSpec
from swarmctl import __version__
from swarmctl import ports as port_layout


def specs_from_config(cfg, host=LOCALHOST, udp_base=14540, udp_local_base=14580, tcp_base=5760,
                      udp=True, tcp=True, ids=None) -> tuple[list[VehicleSpec], BridgeOptions]:
    """Bridge dataclasses from a validated ``swarmctl.config.ScenarioCfg``: the
    vehicles of ``from_config.bridge_vehicle_specs`` (only ``ids`` if given) on the
    ecosystem ports of ``swarmctl.ports``, keyed on the swarm id."""
    from sitl_bridge.from_config import bridge_vehicle_specs
    from swarmctl.scenario import ground_z_of

    o = cfg.swarm.origin
    ground = ground_z_of(cfg)
    specs = []
    for s in bridge_vehicle_specs(cfg, ground, ids=ids):
        ports = PortSpec(
            udp_remote=(host, port_layout.vehicle_udp_port(s.id, udp_base)) if udp else None,
            udp_local=(host, port_layout.vehicle_udp_local_port(s.id, udp_local_base)) if udp
            else None,
            tcp_listen=(host, port_layout.vehicle_tcp_port(s.id, tcp_base)) if tcp else None)
        specs.append(dataclasses.replace(s, ports=ports))
    from swarmctl.domain.wind import wind_params_of
    by_id = {v.id: cfg.airframe_of(v) for v in cfg.vehicles}
    air = None
    if any(by_id[s.id].terminal_velocity_mps is not None for s in specs):
        air = tuple(tuple(s.airframe.drag_nspm) if by_id[s.id].terminal_velocity_mps is None
                    else (by_id[s.id].mass_kg * 9.81 / by_id[s.id].terminal_velocity_mps,) * 3
                    for s in specs)
    return specs, BridgeOptions(origin_lla=(o.lat_deg, o.lon_deg, o.alt_m), ground_z_m=ground,
                                wind=wind_params_of(cfg.sim.wind), air_drag_nspm=air)


def _wind(text: str):
    """``--wind SPEED,FROM_DEG[,TURB]`` -> swarmctl.domain.wind.WindParams (argparse type)."""
    from swarmctl.domain.wind import parse_wind
    try:
        return parse_wind(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_id_ranges(text: str) -> frozenset[int]:
    """``"1-2,301-302"`` / ``"251-500"`` / ``"7"`` -> the set of swarm ids (argparse type)."""
    out: set[int] = set()
    for part in text.split(","):
        lo_s, sep, hi_s = part.strip().partition("-")
        try:
            lo = int(lo_s)
            hi = int(hi_s) if sep else lo
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a list of ids or ranges (e.g. 251-500 or 1-2,301-302)") from None
        if not 1 <= lo <= hi <= 65535:
            raise argparse.ArgumentTypeError(f"{part.strip()!r} is not a range of ids "
                                             "lo-hi with 1 <= lo <= hi <= 65535")
        out.update(range(lo, hi + 1))
    return frozenset(out)


def _ranges(ids) -> str:
    """Sorted ids as ranges: [1, 2, 3, 7] -> '1-3, 7'."""
    ids = sorted(ids)
    out, start = [], None
    for k, i in enumerate(ids):
        if start is None:
            start = i
        if k + 1 == len(ids) or ids[k + 1] != i + 1:
            out.append(str(start) if start == i else f"{start}-{i}")
            start = None
    return ", ".join(out)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``sitl-bridge: error: ...``, exit 2."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


MAX_LOCKSTEP_TIMEOUT_S = 60.0


def _number(lo: float, hi: float, lo_open: bool = True):
    """argparse type: a finite float in (lo, hi] (or [lo, hi] with ``lo_open=False``)."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if (x <= lo if lo_open else x < lo) or x > hi:
            lo_s = f"> {lo:g}" if lo_open else f">= {lo:g}"
            raise argparse.ArgumentTypeError(f"{text} is out of range (must be {lo_s} and <= {hi:g})")
        return x
    return parse


def _port(allow_zero: bool):
    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
        if not (0 if allow_zero else 1) <= x <= 65535:
            raise argparse.ArgumentTypeError(
                f"{text} is not a port (1..65535{', or 0 for free ports' if allow_zero else ''})")
        return x
    return parse


MAX_SPEEDUP = 1000.0
FRAME_S_RANGE = (0.001, 0.1)    # telemetry runs at most once per frame: 10..1000 Hz


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="sitl-bridge", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    p.add_argument("config", help="scenario YAML (swarmctl.config/1)")
    p.add_argument("--case", default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--speedup", type=_number(0.0, MAX_SPEEDUP), default=1.0,
                      help=f"vehicle time / wall time, > 0 and <= {MAX_SPEEDUP:g} (default 1)")
    mode.add_argument("--lockstep", action="store_true",
                      help="advance a frame when every streaming vehicle has a new setpoint")
    p.add_argument("--duration", type=_number(0.0, 1e7), default=None,
                   help="stop after this vehicle time (s, > 0)")
    p.add_argument("--host", default=LOCALHOST, help="bind/send address (default 127.0.0.1)")
    p.add_argument("--udp-base", type=_port(False), default=14540,
                   help="vehicle i sends to this port + i - 1 (default 14540)")
    p.add_argument("--udp-local-base", type=_port(True), default=None,
                   help="vehicle i sends from this port + i - 1 (0: free ports; default 14580, "
                        "or free ports where 14580 + i - 1 is another vehicle's UDP port)")
    p.add_argument("--tcp-base", type=_port(True), default=5760,
                   help="vehicle i listens on this port + 10 (i - 1) (0: free ports; default 5760)")
    p.add_argument("--vehicles", type=parse_id_ranges, default=None, metavar="IDS",
                   help="serve only these vehicle ids of the config, e.g. 251-500 or 1-2,301-302 "
                        "(one bridge process per part of the swarm; default: all)")
    p.add_argument("--no-udp", action="store_true")
    p.add_argument("--no-tcp", action="store_true")
    p.add_argument("--frame-s", type=_number(FRAME_S_RANGE[0], FRAME_S_RANGE[1], lo_open=False),
                   default=0.02, help="vehicle time per frame, %g..%g s (default 0.02)"
                   % FRAME_S_RANGE)
    p.add_argument("--lockstep-timeout", type=_number(0.0, MAX_LOCKSTEP_TIMEOUT_S),
                   default=BridgeOptions.lockstep_timeout_s, metavar="S",
                   help="with --lockstep: wall seconds a frame waits for the last streaming "
                        "vehicle's setpoint before it runs on the previous one (default "
                        f"{BridgeOptions.lockstep_timeout_s:g}; a slow fleet of agents "
                        "needs more to stay in lockstep)")
    p.add_argument("--max-speedup", type=_number(0.0, MAX_SPEEDUP), default=None, metavar="X",
                   help="with --lockstep: no faster than X times real time (default: as fast "
                        "as the clients answer)")
    p.add_argument("--wind", type=_wind, default=None, metavar="SPEED,FROM_DEG[,TURB]",
                   help="mean wind SPEED m/s from compass FROM_DEG, turbulence TURB m/s std "
                        "(ArduPilot's SIM_WIND_SPD, SIM_WIND_DIR, SIM_WIND_TURB; overrides "
                        "sim.wind of the config)")
    p.add_argument("--status-every", type=_number(0.0, 3600.0), default=5.0,
                   help="log a status line every this many wall seconds (> 0)")
    p.add_argument("-v", "--verbose", action="count", default=0)
    return p


def choose_ports(args, served: list[int], all_ids: list[int], log=None) -> str | None:
    """Fill in the default ``--udp-local-base`` and check the layout (one line, or None).

    The default sends from 14580 + id - 1 (PX4's layout) unless one of those is some
    vehicle's UDP port 14540 + id - 1 (more than 40 vehicles on the defaults): then from
    free ports, said once in the log. An explicit base that collides is an error."""
    if args.udp_local_base is None:
        args.udp_local_base = port_layout.PX4_UDP_LOCAL_BASE
        if not args.no_udp and port_layout.udp_clash(served, all_ids, args.udp_base,
                                                     args.udp_local_base):
            args.udp_local_base = 0
            if log is not None:
                log.info("sending from free UDP ports: %d + id - 1 would hit the vehicles' "
                         "UDP ports %d + id - 1 (--udp-local-base)",
                         port_layout.PX4_UDP_LOCAL_BASE, args.udp_base)
    return port_layout.layout_problem(served, all_ids, args.udp_base, args.udp_local_base,
                                      args.tcp_base, not args.no_udp, not args.no_tcp)


async def _serve(bridge, duration_s, status_every_s):
    log = logging.getLogger("sitl_bridge")

    async def status():
        while True:
            await asyncio.sleep(status_every_s)
            s = bridge.stats()
            log.info("t=%.1fs frames=%d overruns=%d dropped=%d lockstep_timeouts=%d", s["t_s"],
                     s["frames"], s["overruns"], s["dropped_total"], s["lockstep_timeouts"])

    async with bridge:       # binds every port first: a port in use fails here, before serving
        log.info("serving %d vehicles (%s)", len(bridge.vehicles),
                 ", ".join(f"{v.id}:{v.flavour.name}"
                           + (f" sysid {v.sysid}" if v.sysid != v.id else "")
                           + f" {bridge.ports(v.id)}"
                           for v in bridge.vehicles))
        st = asyncio.create_task(status())
        try:
            await bridge.run_until(duration_s)
        finally:
            st.cancel()


def _fail(message: str, code: int) -> int:
    print(f"sitl-bridge: error: {message}", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    from swarmctl.config import ConfigError, load
    from swarmctl.scenario import build_obstacles
    from sitl_bridge.bridge import Bridge
    try:
        cfg = load(args.config, args.case, args.overrides)
    except ConfigError as exc:
        return _fail(str(exc), 2)
    all_ids = [v.id for v in cfg.vehicles]
    served = all_ids
    if args.vehicles is not None:
        missing = sorted(args.vehicles - set(all_ids))
        if missing:
            return _fail(f"argument --vehicles: {_ranges(missing)} not in {args.config} "
                         f"(its vehicle ids: {_ranges(all_ids)})", 2)
        served = [i for i in all_ids if i in args.vehicles]
    problem = choose_ports(args, served, all_ids, logging.getLogger("sitl_bridge"))
    if problem:
        return _fail(problem, 2)
    try:
        specs, options = specs_from_config(cfg, args.host, args.udp_base, args.udp_local_base,
                                           args.tcp_base, not args.no_udp, not args.no_tcp,
                                           ids=set(served))
    except ConfigError as exc:      # e.g. a sysid repeated among the vehicles served
        return _fail(f"{args.config}: {exc}", 2)
    if args.max_speedup is not None and not args.lockstep:
        return _fail("--max-speedup bounds a --lockstep run (a real-time run is paced by "
                     "--speedup)", 2)
    options = dataclasses.replace(options, lockstep_timeout_s=args.lockstep_timeout,
                                  lockstep_max_speedup=args.max_speedup)
    if args.wind is not None:       # the config's correlation time and seed are kept
        base = options.wind
        options = dataclasses.replace(options, wind=args.wind if base is None else
                                      dataclasses.replace(base, speed_mps=args.wind.speed_mps,
                                                          from_deg=args.wind.from_deg,
                                                          turbulence_mps=args.wind.turbulence_mps))
    try:
        bridge = Bridge(specs, build_obstacles(cfg), options, speedup=args.speedup,
                        lockstep=args.lockstep, frame_s=args.frame_s)
    except ValueError as exc:
        return _fail(f"{args.config}: {exc}", 2)
    try:
        asyncio.run(_serve(bridge, args.duration, args.status_every))
    except KeyboardInterrupt:
        pass
    except OSError as exc:          # a port in use, an address that is not ours
        return _fail(str(exc), 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
