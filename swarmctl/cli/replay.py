"""`swarmctl replay OUT --http HOST:PORT`: a finished run on the live page, with a time slider."""
from __future__ import annotations

import asyncio
import signal
import sys

from . import inputs
from .errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("replay", help="show a finished run (swarmctl run / sim OUT) on the "
                                      "live page, with a time slider")
    p.add_argument("out", metavar="OUT", help="the run's output directory (timeseries.npz)")
    p.add_argument("--http", default="127.0.0.1:8080", metavar="HOST:PORT",
                   help="serve the page here (default 127.0.0.1:8080; port 0: a free one)")
    p.add_argument("--speed", type=inputs.Number(0.0, inputs.MAX_SPEEDUP, lo_open=True),
                   default=1.0, help=f"playback speed (x run time, <= {inputs.MAX_SPEEDUP:g})")
    p.add_argument("--paused", action="store_true", help="start paused at the first sample")
    p.add_argument("--hz", type=inputs.Number(0.0, 60.0, lo_open=True), default=10.0,
                   help="snapshots pushed per second (<= 60)")
    p.set_defaults(func=cmd_replay)


def cmd_replay(args) -> int:
    from ..web.replay import Replay, ReplayError
    from ..web.server import serve_live

    host, port = inputs.http_address(args.http)
    try:
        replay = Replay(args.out, speed=args.speed, playing=not args.paused)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:   # --speed
        raise UsageError(f"--speed: {exc}") from None
    stopped = {}

    def ready(server):
        print(f"swarmctl replay: {args.out} ({replay.t_end_s - replay.t_start_s:.1f} s, "
              f"{replay.rec.n_vehicles} vehicles) at {server.url}", flush=True)

    async def main():
        task = asyncio.current_task()
        loop = asyncio.get_running_loop()

        def on_signal(sig):
            stopped["signal"] = sig
            task.cancel()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, on_signal, sig)
        try:
            await serve_live(replay.snapshot, host, port, args.hz, get_history=replay.history,
                             control=replay.control, ready=ready)
        except asyncio.CancelledError:
            if "signal" not in stopped:
                raise
    try:
        asyncio.run(main())
    except OSError as exc:   # the port is taken, the address is not ours
        raise UsageError(f"--http {args.http}: cannot listen: {exc.strerror or exc}") from None
    if "signal" in stopped:
        print(f"swarmctl replay: stopped by {signal.Signals(stopped['signal']).name}",
              file=sys.stderr)
    return 0
