"""One process's bus subscriptions, shared by the receivers of all its agents.

A fleet (``swarmctl fleet``, ``swarmctl run``) puts many agents on one Zenoh
session. Each ``NeighbourBus`` declaring its own ring per cell would make every
state land in the rings of every agent listening to its cell (about 9 for an
interior cell), every drain poll one ring per cell per agent (most of them
empty), and every receiver decode the same bytes again. With a ``StateFeed`` the
session holds one ring per swarm-wide key expression (the states of every cell,
the flat states, the obstacles), whoever listens: a drain is one ``try_recv`` per
ring when nothing came, takes every sample out once, routes it by its key to the
receivers whose own key expression (a cell, or everything) matches, decodes it
once (``filters.decode_sample``) if any does, and hands the decoded sample to
each of them (``NeighbourTable.ingest_decoded_many``, all of a drain's samples
for that receiver together, in order), which then applies its own
filters (own echo, range dropout, replay guard, plausibility, simulated link)
exactly as it would a sample of its own ring. A sample nobody listens to is
counted (``unrouted``) and not decoded.

The price: the process's session takes in the states of every cell of the swarm,
not only the cells its agents listen to (what each agent is handed, and counts as
received, is unchanged). For the agents of one process that is what their peers
send anyway; a companion computer's single agent keeps its own per-cell rings
(no feed), so what its link carries still grows with its neighbours only.

A receiver hears a key from the drain after it subscribed on: what was already
waiting in a ring is handed to it too (states of vehicles in its cells, a few
milliseconds older). Leaving a key drains first, so what arrived before is still
heard, as with a ring of its own. Single-threaded: used from the asyncio loop
only, like the bus.
"""
from __future__ import annotations

import zenoh

from .filters import decode_sample


ROUTES_KEPT = 65536      # sample keys whose receivers are remembered (cleared on overflow)


def covering_key(key: str) -> str:
    """The swarm-wide expression the feed subscribes for a receiver's ``key``: a
    cell's states -> the states of every cell; any other key -> itself."""
    parts = key.split("/")
    if len(parts) > 3 and parts[2] == "cells":
        parts[3] = "*"
    return "/".join(parts)


class StateFeed:
    """Ring subscribers of ``session`` per swarm-wide key, with their receivers.

    ``subscribe(key, table)`` / ``unsubscribe(key, table)`` with the receiver's
    ``NeighbourTable`` and its own key expression; ``drain()`` delivers everything
    that has arrived. Counters: ``decoded`` samples decoded (once each), ``handed``
    decoded samples handed to receivers, ``unrouted`` samples no receiver listens to.
    """

    def __init__(self, session: zenoh.Session, queue_max: int = 4096) -> None:
        self.session = session
        self.queue_max = int(queue_max)
        self._rings: dict[str, object] = {}           # covering key -> its ring
        self._listeners: dict[str, list] = {}         # receiver key -> its tables
        self._exprs: dict[str, zenoh.KeyExpr] = {}     # receiver key -> parsed
        self._routes: dict[str, list] = {}            # sample key -> tables it goes to
        self.decoded = 0
        self.handed = 0
        self.unrouted = 0

    @property
    def keys(self) -> frozenset:
        """The receivers' key expressions listened to now."""
        return frozenset(self._listeners)

    @property
    def ring_keys(self) -> frozenset:
        """The key expressions the session subscribes (one ring each)."""
        return frozenset(self._rings)

    def subscribe(self, key: str, table) -> None:
        """``table`` hears ``key`` from the next drain on."""
        wide = covering_key(key)
        if wide not in self._rings:
            self._rings[wide] = self.session.declare_subscriber(
                wide, zenoh.handlers.RingChannel(self.queue_max))
        listeners = self._listeners.setdefault(key, [])
        if table not in listeners:
            listeners.append(table)
            self._exprs.setdefault(key, zenoh.KeyExpr(key))
            self._routes.clear()

    def unsubscribe(self, key: str, table) -> None:
        """``table`` stops hearing ``key`` after what has arrived so far; the ring is
        undeclared when no receiver key under it is left."""
        listeners = self._listeners.get(key)
        if listeners is None or table not in listeners:
            return
        wide = covering_key(key)
        self._drain_one(wide, self._rings[wide])
        listeners.remove(table)
        self._routes.clear()
        if listeners:
            return
        del self._listeners[key]
        del self._exprs[key]
        if any(covering_key(k) == wide for k in self._listeners):
            return
        ring = self._rings.pop(wide)
        try:
            ring.undeclare()
        except zenoh.ZError:       # the session already closed
            pass

    def drain(self) -> None:
        """Take every waiting sample out of every ring, decode it once and hand it to
        the receivers listening on its key. Raises ``zenoh.ZError`` when the session
        is gone."""
        for wide, ring in list(self._rings.items()):
            self._drain_one(wide, ring)

    def _route(self, key: str) -> list:
        tables = self._routes.get(key)
        if tables is None:
            expr = zenoh.KeyExpr(key)
            tables = []
            for k, listeners in self._listeners.items():
                if self._exprs[k].intersects(expr):
                    tables += [t for t in listeners if t not in tables]
            if len(self._routes) >= ROUTES_KEPT:
                self._routes.clear()
            self._routes[key] = tables
        return tables

    def _drain_one(self, wide: str, ring) -> None:
        n = 0
        handed: dict[int, tuple] = {}      # id(table) -> (table, its samples in order)
        while (sample := ring.try_recv()) is not None:
            n += 1
            key = str(sample.key_expr)
            tables = self._route(key)
            if not tables:
                self.unrouted += 1
                continue
            decoded = decode_sample(key, sample.payload.to_bytes())
            self.decoded += 1
            for table in tables:
                got = handed.get(id(table))
                if got is None:
                    handed[id(table)] = (table, [decoded])
                else:
                    got[1].append(decoded)
            self.handed += len(tables)
        # each receiver's samples together, in the order they came (receivers are
        # independent: none sees another's table)
        for table, samples in handed.values():
            table.ingest_decoded_many(samples)
        if n >= self.queue_max:      # full ring: its oldest samples were overwritten
            for k, listeners in self._listeners.items():
                if covering_key(k) == wide:
                    for table in listeners:
                        table.note_overflow()

    def close(self) -> None:
        """Undeclare every ring (receivers hear nothing more)."""
        for ring in self._rings.values():
            try:
                ring.undeclare()
            except zenoh.ZError:
                pass
        self._rings.clear()
        self._listeners.clear()
        self._exprs.clear()
        self._routes.clear()
