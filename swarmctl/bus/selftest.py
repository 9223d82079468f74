"""``python -m swarmctl.bus.selftest``: a stand-alone state publisher.

Opens a peer session (no listen port unless given), connects to
``--connect``, and publishes ``--count`` VehicleStates of vehicle ``--id``
at ``--position`` every ``--period-s`` seconds, then exits 0.  Used by the
cross-process test and handy for poking a live swarm by hand.
"""
from __future__ import annotations

import argparse
import sys
import time

from . import codec
from .session import SessionSpec, open_session, state_key


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", action="append", required=True, help="locator, repeatable")
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--swarm", default="selftest")
    ap.add_argument("--id", type=int, default=1)
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--period-s", type=float, default=0.02)
    ap.add_argument("--position", default="0,0,10", help="E,N,U metres")
    args = ap.parse_args(argv)
    p = tuple(float(x) for x in args.position.split(","))
    sess = open_session(SessionSpec(listen=tuple(args.listen), connect=tuple(args.connect)))
    try:
        pub = sess.declare_publisher(state_key(args.swarm, args.id))
        t0 = time.monotonic()
        for seq in range(args.count):
            st = codec.VehicleState(args.id, seq, time.monotonic() - t0, p, (0.0, 0.0, 0.0))
            pub.put(codec.encode_vehicle_state(st))
            time.sleep(args.period_s)
        print(f"published {args.count}", flush=True)
    finally:
        sess.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
