"""``sitl-bridge CONFIG [--speedup X | --lockstep]``: a thin adapter.

The project's config (``swarmctl.config``, owned elsewhere) is turned into
the bridge's plain dataclasses here and nowhere else. Each vehicle starts
landed below its configured start point (home = (x, y, ground)); the agent
flies it to the start. Ports follow the ecosystems: UDP 14540+(id-1) (PX4
SITL offboard), TCP 5760+10*(id-1) (ArduPilot SITL), on 127.0.0.1.
"""
from __future__ import annotations

import argparse
import asyncio
import dataclasses
import logging
import sys

from sitl_bridge.spec import BridgeOptions, LOCALHOST, PortSpec, VehicleSpec


def specs_from_config(cfg, host=LOCALHOST, udp_base=14540, udp_local_base=14580, tcp_base=5760,
                      udp=True, tcp=True) -> tuple[list[VehicleSpec], BridgeOptions]:
    """Bridge dataclasses from a validated ``swarmctl.config.ScenarioCfg``: the
    vehicles of ``swarmctl.scenario.bridge_vehicle_specs`` on the ecosystem ports."""
    from swarmctl.scenario import bridge_vehicle_specs, ground_z_of

    o = cfg.swarm.origin
    ground = ground_z_of(cfg)
    specs = []
    for s in bridge_vehicle_specs(cfg, ground):
        i = s.id - 1
        ports = PortSpec(udp_remote=(host, udp_base + i) if udp else None,
                         udp_local=(host, udp_local_base + i) if udp else None,
                         tcp_listen=(host, tcp_base + 10 * i) if tcp else None)
        specs.append(dataclasses.replace(s, ports=ports))
    return specs, BridgeOptions(origin_lla=(o.lat_deg, o.lon_deg, o.alt_m), ground_z_m=ground)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sitl-bridge", description=__doc__.splitlines()[0])
    p.add_argument("config", help="scenario YAML (swarmctl.config/1)")
    p.add_argument("--case", default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--speedup", type=float, default=1.0, help="vehicle time / wall time")
    mode.add_argument("--lockstep", action="store_true",
                      help="advance a frame when every streaming vehicle has a new setpoint")
    p.add_argument("--duration", type=float, default=None, help="stop after this vehicle time (s)")
    p.add_argument("--host", default=LOCALHOST, help="bind/send address (default 127.0.0.1)")
    p.add_argument("--udp-base", type=int, default=14540)
    p.add_argument("--udp-local-base", type=int, default=14580)
    p.add_argument("--tcp-base", type=int, default=5760)
    p.add_argument("--no-udp", action="store_true")
    p.add_argument("--no-tcp", action="store_true")
    p.add_argument("--frame-s", type=float, default=0.02)
    p.add_argument("--status-every", type=float, default=5.0, help="log a status line (wall s)")
    p.add_argument("-v", "--verbose", action="count", default=0)
    return p


async def _serve(bridge, duration_s, status_every_s):
    log = logging.getLogger("sitl_bridge")

    async def status():
        while True:
            await asyncio.sleep(status_every_s)
            s = bridge.stats()
            log.info("t=%.1fs frames=%d overruns=%d dropped=%d", s["t_s"], s["frames"],
                     s["overruns"], s["dropped_total"])

    async with asyncio.TaskGroup() as tg:
        st = tg.create_task(status())
        await bridge.run(duration_s)
        st.cancel()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    from swarmctl.config import ConfigError, load
    from swarmctl.scenario import build_obstacles
    from sitl_bridge.bridge import Bridge
    try:
        cfg = load(args.config, args.case, args.overrides)
    except ConfigError as exc:
        print(f"sitl-bridge: {exc}", file=sys.stderr)
        return 2
    specs, options = specs_from_config(cfg, args.host, args.udp_base, args.udp_local_base,
                                       args.tcp_base, not args.no_udp, not args.no_tcp)
    bridge = Bridge(specs, build_obstacles(cfg), options, speedup=args.speedup,
                    lockstep=args.lockstep, frame_s=args.frame_s)
    logging.getLogger("sitl_bridge").info(
        "serving %d vehicles (%s)", len(specs),
        ", ".join(f"{s.id}:{s.flavour} udp->{s.ports.udp_remote} tcp {s.ports.tcp_listen}"
                  for s in specs))
    try:
        asyncio.run(_serve(bridge, args.duration, args.status_every))
    except KeyboardInterrupt:
        pass
    except OSError as exc:
        print(f"sitl-bridge: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
