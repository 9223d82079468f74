"""`swarmctl monitor`: the invariant monitor of any deployment, as an observer on its Zenoh.

    swarmctl monitor --config CFG --zenoh tcp/10.0.0.11:7447 --out mon/ [--http 127.0.0.1:8080]

It reads what the vehicles publish, publishes the health line on
``swarmctl/<swarm>/health`` (what `swarmctl watch` shows), appends the alerts and
the vehicles' events to OUT/events.jsonl, and on its end (SIGINT/SIGTERM or
``--duration``) writes OUT/summary.json, report.md and figures of what it observed.
"""
from __future__ import annotations

import asyncio
import logging
import sys

from . import inputs
from .errors import UsageError
from .configs import load_config
from .outdir import claim_out_dir


def register(sub) -> None:
    p = sub.add_parser("monitor", help="invariant monitor of a flying swarm (an observer on its "
                                       "Zenoh): health line, alerts, events, report")
    p.add_argument("--config", required=True, help="the swarm's scenario YAML (limits, vehicles)")
    p.add_argument("--zenoh", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on (repeatable; default tcp/127.0.0.1:0, a "
                        "free loopback port: Zenoh peers relay nothing for others, so an "
                        "operator's `swarmctl watch` on this host reaches the health line "
                        "by connecting to the monitor itself; listen on an interface for "
                        "watches on other hosts)")
    p.add_argument("--out", help="output directory: events.jsonl, health.jsonl, summary.json, "
                                 "report.md, figures/ (default: none written)")
    p.add_argument("--duration", type=inputs.seconds(inputs.MAX_OPERATION_S),
                   help="stop after this many seconds (default: until SIGINT)")
    p.add_argument("--rate", type=inputs.Number(0.0, 50.0, lo_open=True), default="2",
                   help="health lines per second, <= 50 (default 2)")
    p.add_argument("--record-hz", type=inputs.Number(0.0, 100.0, lo_open=True), default="10",
                   help="recorded samples per second for the report, <= 100 (default 10)")
    p.add_argument("--stale", type=inputs.seconds(inputs.MAX_WAIT_S), default="3",
                   help="a vehicle without a state this many seconds is silent (default 3)")
    p.add_argument("--alert-fraction", type=inputs.ALERT_FRACTION, default="0.1",
                   help="alert when a margin is below this fraction of its bound, 0..10 "
                        "(default 0.1)")
    p.add_argument("--http", metavar="HOST:PORT", help="serve the live page here, e.g. "
                                                       "127.0.0.1:8080 (loopback: this host only)")
    p.add_argument("--keys", metavar="DIR", help="key directory of a secured swarm (an observer's "
                                                 "or operator's key; default: bus.security)")
    p.add_argument("--identity", metavar="NAME", help="which identity of --keys, e.g. observer-eve")
    p.add_argument("--case")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.set_defaults(func=cmd_monitor)


def _options(args, cfg):
    from ..monitor.service import MonitorOptions
    for ep in args.zenoh:
        inputs.zenoh_endpoint(ep)
    for ep in args.listen:
        inputs.zenoh_endpoint(ep, "--listen")
    if not args.zenoh and not args.listen and not cfg.bus.router:
        raise UsageError("monitor: give --zenoh ENDPOINT (an agent's or the router's) or --listen "
                         "(the swarm's config has no bus.router)")
    http = None
    if args.http is not None:
        http = inputs.http_address(args.http, listen=True)
    from ..security.setup import resolve, warn_unsecured
    secured = resolve(args.keys, args.identity, ("observer", "operator"), swarm=cfg.swarm.name,
                      bus_security=cfg.bus.security, config_path=args.config)
    warn_unsecured("monitor", [*args.listen, *args.zenoh, cfg.bus.router], secured)
    return MonitorOptions(security=secured.spec if secured else None,
                          connect=tuple(args.zenoh),
                          listen=tuple(args.listen) or (() if cfg.bus.router
                                                        else ("tcp/127.0.0.1:0",)),
                          out_dir=args.out, duration_s=args.duration, rate_hz=args.rate,
                          record_hz=args.record_hz, stale_s=args.stale,
                          alert_fraction=args.alert_fraction, http=http, router=cfg.bus.router)


def cmd_monitor(args) -> int:
    """Exit 0 when it ended by its duration or a signal (what was observed written)."""
    from ..aio import signal_stop_request
    from ..monitor.service import run_monitor
    from .preflight import unreachable_endpoints

    cfg = load_config(args)
    opts = _options(args, cfg)
    if opts.out_dir:
        claim_out_dir(opts.out_dir, "swarmctl monitor")     # held until this process ends
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    async def main():
        for ep, why in (await unreachable_endpoints(list(opts.connect))).items():
            print(f"swarmctl monitor: Zenoh endpoint {ep} unreachable ({why}): the vehicles "
                  "behind it are not heard until it answers", file=sys.stderr, flush=True)
        stop = signal_stop_request(asyncio.get_running_loop())

        def ready(mon):
            print(f"swarmctl monitor: swarm {cfg.swarm.name}: observing on "
                  f"{', '.join(opts.connect) or cfg.bus.router}; health on "
                  f"swarmctl/{cfg.swarm.name}/health", flush=True)
        page = None
        if opts.http is not None:
            from ..web.monitor_page import serve_monitor_page as page
        return await run_monitor(cfg, opts, stop, ready, page)

    try:
        res = asyncio.run(main())
    except* UsageError as group:
        raise group.exceptions[0] from None
    except* Exception as group:   # one line per cause, no traceback
        from .inputs import zenoh_error_text
        raise UsageError("; ".join(zenoh_error_text(e) for e in group.exceptions)) from None
    alerts = sum(1 for e in res.events if e["kind"] == "alert")
    where = f"; report: {opts.out_dir}/report.md" if "report.md" in res.written else ""
    print(f"swarmctl monitor: ended: {res.end_text}; {res.lines} health lines, {alerts} alerts"
          f"{where}", file=sys.stderr)
    return 0
