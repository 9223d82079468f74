"""Operator-side view of the swarm: latest status per vehicle and health.

``StatusBoard`` subscribes to ``vehicles/*/status`` and ``health`` (JSON,
low rate) and keeps the latest valid line of each; malformed or spoofed
lines (id not matching the key) are dropped and counted by reason.  Same
threading rule as the neighbour bus: the Zenoh callback only hands
``(key, bytes)`` to the loop.  ``HealthPublisher`` publishes the swarm
health line. ``vehicle_times`` listens to the vehicles' states for the vehicle
time each one has now.
"""
from __future__ import annotations

import asyncio
from collections import Counter

import zenoh

from . import records
from .codec import DecodeError, DropReason
from .records import SwarmHealth, VehicleStatus
from .filters import Clock, MonotonicClock
from .neighbours import threadsafe_sink
from .session import all_status_key, every_state_key, health_key, parse_key


class StatusBoard:
    """Latest ``VehicleStatus`` per vehicle id and latest ``SwarmHealth``.

    Use as ``async with StatusBoard(session, swarm) as board``; read
    ``board.statuses`` (id -> (status, heard_at_s)), ``board.health``
    ((health, heard_at_s) or None) and ``board.dropped`` (reason -> count).
    """

    def __init__(self, session: zenoh.Session, swarm: str, clock: Clock | None = None) -> None:
        self.session = session
        self.swarm = swarm
        self.clock: Clock = clock or MonotonicClock()
        self.statuses: dict[int, tuple[VehicleStatus, float]] = {}
        self.health: tuple[SwarmHealth, float] | None = None
        self.dropped: Counter = Counter()
        self.received = 0
        self._subs: list = []

    async def __aenter__(self) -> "StatusBoard":
        sink = threadsafe_sink(asyncio.get_running_loop(), self.ingest)
        self._subs = [self.session.declare_subscriber(all_status_key(self.swarm), sink),
                      self.session.declare_subscriber(health_key(self.swarm), sink)]
        return self

    async def __aexit__(self, *exc: object) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:
                pass
        self._subs = []

    def ingest(self, key: str, data: bytes) -> str | None:
        """Take one raw line (on the loop); returns the drop reason or None."""
        self.received += 1
        pk = parse_key(key)
        try:
            if pk is None or pk.swarm != self.swarm or pk.kind not in ("status", "health"):
                raise DecodeError(DropReason.BAD_KEY)
            if pk.kind == "status":
                st = records.decode_status(data, expected_id=int(pk.ident))
                self.statuses[st.vehicle_id] = (st, self.clock.now_s())
            else:
                self.health = (records.decode_health(data), self.clock.now_s())
        except DecodeError as e:
            self.dropped[e.reason] += 1
            return e.reason
        return None


class HealthPublisher:
    """Publishes the swarm-level ``SwarmHealth`` line (DROP: low rate, latest wins)."""

    def __init__(self, session: zenoh.Session, swarm: str) -> None:
        self._pub = session.declare_publisher(health_key(swarm),
                                              congestion_control=zenoh.CongestionControl.DROP)

    def publish(self, health: SwarmHealth) -> None:
        self._pub.put(records.encode_health(health))

    def close(self) -> None:
        try:
            self._pub.undeclare()
        except Exception:
            pass


async def vehicle_times(session: zenoh.Session, swarm: str, ids, wall_s: float = 0.5) -> dict:
    """Vehicle id -> the vehicle time (s) of the latest state it published, listened to until
    every one of ``ids`` was heard twice (the second state is at most a control step old) or
    ``wall_s`` of wall time passed; malformed states are left out."""
    from . import codec
    want = {int(i) for i in ids}
    seen: dict[int, list] = {}

    def take(key: str, data: bytes) -> None:
        pk = parse_key(key)
        if pk is None or pk.kind != "state" or not str(pk.ident).isdigit():
            return
        try:
            st = codec.decode_vehicle_state(data, expected_id=int(pk.ident))
        except DecodeError:
            return
        seen.setdefault(st.vehicle_id, []).append(float(st.t_s))

    sub = session.declare_subscriber(every_state_key(swarm),
                                     threadsafe_sink(asyncio.get_running_loop(), take))
    try:
        loop = asyncio.get_running_loop()
        t_end = loop.time() + wall_s
        while loop.time() < t_end and not all(len(seen.get(i, ())) >= 2 for i in want):
            await asyncio.sleep(0.005)
    finally:
        try:
            sub.undeclare()
        except Exception:
            pass
    return {vid: max(ts) for vid, ts in seen.items() if ts}

