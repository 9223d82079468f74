"""Benchmark (not a test): what mutual TLS + access control cost on the Zenoh bus.

- session open time: a client session connecting to a listening peer on
  127.0.0.1 (``zenoh.open`` returns once the transport is established, so
  this is the TCP + (mutual TLS handshake) + Zenoh handshake time),
  plain ``tcp/`` vs ``tls/`` with the swarm's certificates and its access
  control on both ends;
- round trip of a 64-byte state-sized put: ping on one session, pong back
  from the other (the per-message cost of encryption and the ACL check);
- the put call itself on the publishing thread (what an agent's step pays to
  publish its state to a subscribed peer: routing, the egress ACL check; the
  encryption runs on Zenoh's own threads).

    python bench/security_handshake.py [--opens 30] [--pings 2000]
"""
from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def _sessions(secure: bool, keydir: Path | None):
    from swarmctl.bus.session import SessionSpec, free_tcp_port, local_endpoint, open_session
    from swarmctl.security.bus import from_dir
    ep = local_endpoint(free_tcp_port())
    sec_l = from_dir(keydir, "vehicle-1") if secure else None
    sec_c = from_dir(keydir, "operator-bench") if secure else None
    listener = open_session(SessionSpec(listen=(ep,), security=sec_l))
    return listener, lambda: open_session(SessionSpec(mode="client", connect=(ep,), security=sec_c))


def bench_open(secure: bool, keydir: Path | None, n: int) -> np.ndarray:
    listener, connect = _sessions(secure, keydir)
    out = []
    try:
        connect().close()                       # warm-up (crypto provider, first link)
        for _ in range(n):
            t0 = time.perf_counter()
            s = connect()
            out.append(time.perf_counter() - t0)
            s.close()
    finally:
        listener.close()
    return np.asarray(out) * 1e3


def bench_ping(secure: bool, keydir: Path | None, n: int) -> np.ndarray:
    """Round trips on swarmctl/bench/vehicles/1/state (vehicle 1 pings; the operator,
    allowed to publish obstacles, pongs on swarmctl/bench/obstacles/pong)."""
    listener, connect = _sessions(secure, keydir)
    client = connect()
    ping, pong = "swarmctl/bench/vehicles/1/state", "swarmctl/bench/obstacles/pong"
    back = threading.Event()
    sub_c = client.declare_subscriber(ping, lambda s: client.put(pong, s.payload.to_bytes()))
    sub_l = listener.declare_subscriber(pong, lambda s: back.set())
    payload = bytes(64)
    out = []
    try:
        deadline = time.monotonic() + 10
        while not back.is_set():                # until both subscriptions are known
            assert time.monotonic() < deadline, "no pong"
            listener.put(ping, payload)
            back.wait(0.05)
        for _ in range(n):
            back.clear()
            t0 = time.perf_counter()
            listener.put(ping, payload)
            assert back.wait(2.0), "pong lost"
            out.append(time.perf_counter() - t0)
    finally:
        sub_c.undeclare()
        sub_l.undeclare()
        client.close()
        listener.close()
    return np.asarray(out) * 1e3


def bench_put(secure: bool, keydir: Path | None, n: int) -> np.ndarray:
    """Wall time of ``put`` on the publishing session (vehicle 1's state key) while a
    connected peer is subscribed to it."""
    listener, connect = _sessions(secure, keydir)
    client = connect()
    key = "swarmctl/bench/vehicles/1/state"
    got = threading.Event()
    sub = client.declare_subscriber(key, lambda s: got.set())
    pub = listener.declare_publisher(key)
    payload = bytes(64)
    out = []
    try:
        deadline = time.monotonic() + 10
        while not got.is_set():
            assert time.monotonic() < deadline, "subscription never arrived"
            pub.put(payload)
            got.wait(0.05)
        for _ in range(n):
            t0 = time.perf_counter()
            pub.put(payload)
            out.append(time.perf_counter() - t0)
            time.sleep(0.0002)                  # a stream, not a burst into the batcher
    finally:
        sub.undeclare()
        pub.undeclare()
        client.close()
        listener.close()
    return np.asarray(out) * 1e6


def main() -> None:
    from swarmctl.security import keys as K
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--opens", type=int, default=30)
    ap.add_argument("--pings", type=int, default=2000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        keydir = Path(tmp)
        K.init_dir(keydir, "bench", [1], ["bench"])
        print("| bus | session open median ms | p90 ms | round trip median ms | p99 ms "
              "| put call median us | p99 us |")
        print("|---|---|---|---|---|---|---|")
        for secure in (False, True):
            o = bench_open(secure, keydir, args.opens)
            p = bench_ping(secure, keydir, args.pings)
            u = bench_put(secure, keydir, args.pings)
            label = "tls/ mutual TLS + access control" if secure else "tcp/ plain"
            print(f"| {label} | {np.median(o):.1f} | {np.percentile(o, 90):.1f} "
                  f"| {np.median(p):.3f} | {np.percentile(p, 99):.3f} "
                  f"| {np.median(u):.1f} | {np.percentile(u, 99):.1f} |", flush=True)


if __name__ == "__main__":
    main()
