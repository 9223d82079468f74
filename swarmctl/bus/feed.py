"""One process's bus subscriptions, shared by the receivers of all its agents.

A fleet (``swarmctl fleet``, ``swarmctl run``) puts many agents on one Zenoh
session. Each ``NeighbourBus`` declaring its own ring per cell would make every
state land in the rings of every agent listening to its cell (about 9 for an
interior cell), every drain poll an empty ring per cell per agent, and every
receiver decode the same bytes again. With a ``StateFeed`` the session holds one
ring per key expression, whoever listens to it: a drain takes every sample out
once, decodes it once (``filters.decode_sample``) and hands the decoded sample to
each receiver listening on that key (``NeighbourTable.ingest_decoded``), which
then applies its own filters (own echo, replay guard, plausibility, range
dropout, simulated link) exactly as it would a sample of its own ring.

A receiver hears a key from the drain after it subscribed on: what was already
waiting in a ring shared with earlier listeners is handed to it too (states of
vehicles in its cells, a few milliseconds older). Leaving a key drains first, so
what arrived before is still heard, as with a ring of its own. Single-threaded:
used from the asyncio loop only, like the bus.
"""
from __future__ import annotations

import zenoh

from .filters import decode_sample


class StateFeed:
    """Ring subscribers of ``session`` per key expression, with their listeners.

    ``subscribe(key, table)`` / ``unsubscribe(key, table)`` with the listener's
    ``NeighbourTable``; ``drain()`` delivers everything that has arrived. Counters:
    ``decoded`` samples taken out and decoded (once each), ``handed`` decoded samples
    handed to listeners.
    """

    def __init__(self, session: zenoh.Session, queue_max: int = 4096) -> None:
        self.session = session
        self.queue_max = int(queue_max)
        self._rings: dict[str, object] = {}
        self._listeners: dict[str, list] = {}
        self.decoded = 0
        self.handed = 0

    @property
    def keys(self) -> frozenset:
        """The key expressions subscribed now."""
        return frozenset(self._rings)

    def subscribe(self, key: str, table) -> None:
        """``table`` hears ``key`` from the next drain on (the ring declared if new)."""
        listeners = self._listeners.get(key)
        if listeners is None:
            self._rings[key] = self.session.declare_subscriber(
                key, zenoh.handlers.RingChannel(self.queue_max))
            listeners = self._listeners[key] = []
        if table not in listeners:
            listeners.append(table)

    def unsubscribe(self, key: str, table) -> None:
        """``table`` stops hearing ``key`` after what has arrived so far; the last
        listener's leaving undeclares the ring."""
        listeners = self._listeners.get(key)
        if listeners is None or table not in listeners:
            return
        self._drain_one(key, self._rings[key], listeners)
        listeners.remove(table)
        if not listeners:
            del self._listeners[key]
            ring = self._rings.pop(key)
            try:
                ring.undeclare()
            except zenoh.ZError:       # the session already closed
                pass

    def drain(self) -> None:
        """Take every waiting sample out of every ring, decode it once and hand it to
        the ring's listeners. Raises ``zenoh.ZError`` when the session is gone."""
        for key, ring in list(self._rings.items()):
            self._drain_one(key, ring, self._listeners[key])

    def _drain_one(self, key: str, ring, listeners: list) -> None:
        n = 0
        while (sample := ring.try_recv()) is not None:
            n += 1
            decoded = decode_sample(str(sample.key_expr), sample.payload.to_bytes())
            for table in listeners:
                table.ingest_decoded(decoded)
            self.handed += len(listeners)
        self.decoded += n
        if n >= self.queue_max:      # full ring: its oldest samples were overwritten
            for table in listeners:
                table.note_overflow()

    def close(self) -> None:
        """Undeclare every ring (listeners hear nothing more)."""
        for ring in self._rings.values():
            try:
                ring.undeclare()
            except zenoh.ZError:
                pass
        self._rings.clear()
        self._listeners.clear()
