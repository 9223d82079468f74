"""The neighbour bus as an agent uses it: publish own state, hear neighbours.

Threading: states and obstacles are subscribed with Zenoh's bounded
``RingChannel`` handler, not a Python callback: samples wait inside Zenoh
(no GIL taken on Zenoh's threads, no wake-up of the loop per sample) and the
loop drains them with ``try_recv`` into the pure ``NeighbourTable`` (decode,
validation, range dropout, simulated loss and delay, expiry).  The agent
drains right before each control step (``process()``), so it uses every
state that has arrived; a pump task owned by the ``NeighbourBus`` context
drains and expires every ``tick_s`` of wall time when nobody else does (an
agent that drains by itself, within the last ``OWNER_ACTIVE_S``, is left
``PUMP_BACKOFF_MAX_S`` between drains).  The ring
keeps the newest ``queue_max`` samples: when a drain finds it full, older
samples may have been overwritten (Zenoh does not say how many) and one
``queue_overflow`` is counted.  Nothing is computed on Zenoh's threads.  (A
callback per sample, handed over with ``call_soon_threadsafe``, cost the
in-process lockstep loop a third of its speed in GIL hand-offs.)

Congestion control: states are published with ``CongestionControl.DROP``
and ``express=True``.  A state is superseded by the next one one control
period later, so a stale state delayed behind a full queue is worth less
than nothing, and ``BLOCK`` would let one slow link stall the publishing
agent's control loop (a safety problem, not a throughput one).  Loss is
already part of the model (range dropout, timeouts).  Anything that must
arrive (operator commands) goes through queryables (``commands.py``),
whose replies are explicit and bounded by timeouts.

Spatial layout (``cells=CellGrid(...)``, ``bus.spatial``): the state is
published under the key of the cell holding the vehicle's position and the
bus subscribes one ring per cell of its ``CellSet`` (``cells.py``), re-subscribing
as the vehicle moves (on every ``set_own_position``/``publish_state``), so
samples of vehicles far beyond Delta never reach it.  Without cells, states
are published in the flat layout and every state of the swarm (either layout)
is heard.

Many agents on one session (a fleet): ``feed=StateFeed(session)`` shared by their
buses holds one ring per swarm-wide key for all of them, routes each sample to the
buses listening to its cell and decodes it once (``feed.py``); each bus still
filters what it is handed on its own.
"""
from __future__ import annotations

import asyncio
import math
import logging
import time
from collections import Counter
from typing import Callable

import zenoh

from ..aio import cancel_and_wait
from . import codec, records
from .cells import Cell, CellGrid, CellSet
from .codec import ObstacleState, VehicleState
from .feed import StateFeed
from .records import VehicleStatus
from .filters import (BusCounters, Clock, HeardObstacle, HeardState, MonotonicClock,
                      NeighbourParams, NeighbourTable)
from .session import (all_cell_states_key, all_obstacles_key, all_states_key, cell_state_key,
                      cell_states_key, obstacle_key, state_key, status_key)

log = logging.getLogger(__name__)
STATE_CONGESTION = zenoh.CongestionControl.DROP
STATE_PRIORITY = zenoh.Priority.DATA_HIGH
# how long the pump lets an owner that drains by itself go without a drain (wall s), and
# how long after the owner's last drain it counts as draining by itself
PUMP_BACKOFF_MAX_S = 0.1
OWNER_ACTIVE_S = 1.0
STATE_PUBLISHERS_KEPT = 4   # cells whose publisher stays declared (a vehicle on a cell face)


def threadsafe_sink(loop: asyncio.AbstractEventLoop,
                    deliver: Callable[[str, bytes], None]) -> Callable[[zenoh.Sample], None]:
    """A Zenoh sample callback that copies key and payload bytes and hands
    them to ``deliver`` on ``loop``.  Safe once the loop has closed (the
    sample is then discarded)."""

    def on_sample(sample: zenoh.Sample) -> None:
        try:
            key = str(sample.key_expr)
            data = sample.payload.to_bytes()
            loop.call_soon_threadsafe(deliver, key, data)
        except RuntimeError:  # loop closed while Zenoh still delivers
            pass

    return on_sample


class NeighbourBus:
    """One vehicle's end of the bus.  Use as ``async with``::

        async with NeighbourBus(session, "s1", own_id=3, params=p, clock=c) as bus:
            bus.publish_own(t_s, p_enu_m, v_enu_mps, s)   # also sets own position
            heard = bus.neighbours()                       # id -> HeardState

    ``clock`` times delays and expiry (inject simulated/vehicle time);
    ``queue_max`` bounds each subscriber's ring of raw samples; ``tick_s``
    is the wall period at which the pump drains the rings, releases delayed
    samples and expires entries.  ``first_seq``: seq of the first ``publish_own``
    (a restarted agent can continue above its old seq; otherwise receivers
    re-accept it after their replay guard's ``replay_forget_s`` of silence).
    ``cells``: the spatial layout's grid (None: the flat layout, hears everyone).
    ``feed``: the process's ``StateFeed`` on the same session (``feed.py``): its shared
    swarm-wide rings instead of this bus's own, each sample decoded once for all.
    """

    def __init__(self, session: zenoh.Session, swarm: str, own_id: int,
                 params: NeighbourParams, clock: Clock | None = None, *,
                 queue_max: int = 1024, tick_s: float = 0.01,
                 congestion_control: zenoh.CongestionControl = STATE_CONGESTION,
                 subscribe_obstacles: bool = True, first_seq: int = 0,
                 cells: CellGrid | None = None, feed: StateFeed | None = None) -> None:
        if feed is not None and feed.session is not session:
            raise ValueError("a NeighbourBus's feed must be on its own session")
        self.session = session
        self._feed = feed
        self.swarm = swarm
        self.own_id = int(own_id)
        self.clock: Clock = clock or MonotonicClock()
        self.table = NeighbourTable(swarm, own_id, params, self.clock)
        self.queue_max = int(queue_max)
        self.tick_s = float(tick_s)
        self._cc = congestion_control
        self._subscribe_obstacles = subscribe_obstacles
        self._rings: list = []
        self._last_process_s = -float("inf")   # monotonic s of the last process()
        self._seq = int(first_seq)
        self._entities: list = []
        self._state_pub: zenoh.Publisher | None = None
        self._status_pub: zenoh.Publisher | None = None
        self._task: asyncio.Task | None = None
        self._closing = False
        self._entered = False
        self._cellset = CellSet(cells) if cells is not None else None
        self._fixed_rings: list = []
        self._fixed_keys: list[str] = []               # with a feed: what the rings would be
        self._cell_rings: dict[Cell, object] = {}       # cell -> its ring (its key: feed)
        self._cell_pubs: dict[Cell, zenoh.Publisher] = {}
        self.resubscriptions = 0                       # cells added or removed so far
        self.pump_drains = 0                           # drains made by the pump
        self._last_owner_process_s = -float("inf")     # monotonic s of the owner's last
        self.session_lost = False      # our session died: see _session_gone
        self.unsent = 0                # states not sent since
        # own states out of the codec's range, by field (codec.sendable_vehicle_state):
        # velocity / sliding clamped and sent; t_s / position not sent
        self.own_out_of_range: Counter = Counter()

    # -------------------------------------------------------- lifecycle
    async def __aenter__(self) -> "NeighbourBus":
        if self._cellset is None:
            self._state_pub = self._declare_state_pub(state_key(self.swarm, self.own_id))
        self._status_pub = self.session.declare_publisher(
            status_key(self.swarm, self.own_id), congestion_control=zenoh.CongestionControl.DROP)
        # flat: both layouts, as two '*' keys (a '**' subscription missed the first states
        # of a publisher declared right after it)
        keys = [] if self._cellset is not None else [all_states_key(self.swarm),
                                                     all_cell_states_key(self.swarm)]
        if self._subscribe_obstacles:
            keys.append(all_obstacles_key(self.swarm))
        self._fixed_rings = [self._declare_ring(k) for k in keys] if self._feed is None else []
        self._fixed_keys = keys if self._feed is not None else []
        for k in self._fixed_keys:
            self._feed.subscribe(k, self.table)
        self._rings = list(self._fixed_rings)
        self._entities = [e for e in (self._state_pub, self._status_pub) if e is not None]
        self._entities += self._fixed_rings
        self._entered = True
        self._task = asyncio.create_task(self._pump(), name=f"bus-pump-{self.own_id}")
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._closing = True          # ends the pump even if a cancel got lost
            await cancel_and_wait(self._task)
            self._task = None
        self._entered = False
        if self._feed is not None:
            for key in [*self._fixed_keys, *self._cell_rings.values()]:
                try:
                    self._feed.unsubscribe(key, self.table)
                except zenoh.ZError:   # session may already be closed
                    pass
            self._fixed_keys = []
            self._cell_rings.clear()
        for ent in [*reversed(self._entities), *self._cell_rings.values(),
                    *self._cell_pubs.values()]:
            try:
                ent.undeclare()
            except Exception:  # session may already be closed
                pass
        self._entities = []
        self._rings = []
        self._cell_rings.clear()
        self._cell_pubs.clear()
        if self._cellset is not None:
            self._cellset = CellSet(self._cellset.grid)

    def _declare_ring(self, key: str):
        return self.session.declare_subscriber(key, zenoh.handlers.RingChannel(self.queue_max))

    def _declare_state_pub(self, key: str) -> zenoh.Publisher:
        return self.session.declare_publisher(key, congestion_control=self._cc,
                                              priority=STATE_PRIORITY, express=True)

    # ------------------------------------------------------ spatial layout
    @property
    def cells(self) -> frozenset:
        """The cells listened to (empty in the flat layout)."""
        return frozenset(self._cell_rings)

    def _move_cells(self, p_enu_m) -> None:
        """Re-subscribe to the cells of our new position (``CellSet``, with hysteresis)."""
        if not self._entered or self.session_lost:
            return
        added, removed = self._cellset.update(p_enu_m)
        if not (added or removed):
            return
        try:
            for cell in removed:
                ring = self._cell_rings.pop(cell, None)
                if ring is not None and self._feed is not None:
                    self._feed.unsubscribe(ring, self.table)   # drains it first
                elif ring is not None:
                    self._drain(ring)     # what arrived before it goes is still heard
                    ring.undeclare()
            for cell in sorted(added):
                key = cell_states_key(self.swarm, cell)
                if self._feed is not None:
                    self._feed.subscribe(key, self.table)
                    self._cell_rings[cell] = key
                else:
                    self._cell_rings[cell] = self._declare_ring(key)
        except zenoh.ZError as exc:
            self._session_gone(exc)
            return
        self.resubscriptions += len(added) + len(removed)
        if self._feed is None:
            self._rings = [*self._fixed_rings, *self._cell_rings.values()]

    def _cell_publisher(self, p_enu_m) -> zenoh.Publisher:
        """The publisher of the cell holding ``p_enu_m`` (the last few stay declared)."""
        cell = self._cellset.grid.cell_of(p_enu_m)
        pub = self._cell_pubs.pop(cell, None)
        if pub is None:
            pub = self._declare_state_pub(cell_state_key(self.swarm, cell, self.own_id))
            if len(self._cell_pubs) >= STATE_PUBLISHERS_KEPT:
                oldest = next(iter(self._cell_pubs))
                self._cell_pubs.pop(oldest).undeclare()
        self._cell_pubs[cell] = pub      # most recently used last
        return pub

    # ------------------------------------------------------- receive side
    def process(self) -> None:
        """Drain the subscribers' rings into the table, release due deliveries
        and expire entries, all at ``clock.now_s()``.  The agent calls this
        before each control step (the pump, when nobody has for ``tick_s``);
        call it yourself after moving a manual clock for an immediate effect."""
        self._last_owner_process_s = time.monotonic()
        self._process()

    def _process(self) -> None:
        self._last_process_s = time.monotonic()
        try:
            if self._feed is not None and not self.session_lost:
                self._feed.drain()      # every listener of the process, each sample decoded once
            for ring in self._rings:
                self._drain(ring)
        except zenoh.ZError as exc:
            self._session_gone(exc)
        self.table.advance()         # a dead session hears nothing: its neighbours expire

    def _drain(self, ring) -> None:
        ingest = self.table.ingest
        n = 0
        while (sample := ring.try_recv()) is not None:
            n += 1
            ingest(str(sample.key_expr), sample.payload.to_bytes())
        if n >= self.queue_max:
            self.table.note_overflow()   # full ring: its oldest samples were overwritten

    def _session_gone(self, exc: Exception) -> None:
        """Our own session died (closed under us): nothing more is heard or sent.
        Not raised: the neighbours expire after ``timeout_s`` and the agent's fault
        policy (``mission.on_all_neighbours_lost``) decides, as for silent radios."""
        if not self.session_lost:
            log.warning("vehicle %d: Zenoh session lost (%s): nothing heard or sent any more",
                        self.own_id, exc)
        self.session_lost = True
        self._rings = []

    async def _pump(self) -> None:
        while not self._closing:
            # While the owner drains by itself (a control loop, every frame) the pump
            # steps in only after PUMP_BACKOFF_MAX_S without a drain; once the owner has
            # not drained for OWNER_ACTIVE_S, every tick_s again. A slowed fleet's agents
            # frame tens of ms apart, and their pumps woke and drained in between.
            now = time.monotonic()
            owner_active = now - self._last_owner_process_s < OWNER_ACTIVE_S
            gap = max(self.tick_s, PUMP_BACKOFF_MAX_S) if owner_active else self.tick_s
            await asyncio.sleep(max(self.tick_s, gap - (now - self._last_process_s)))
            if time.monotonic() - self._last_process_s >= gap:
                self.pump_drains += 1
                self._process()

    async def wait_for_frame(self, t_s: float, period_s: float, max_wall_s: float,
                             lag_frames: int = 5) -> bool:
        """Lockstep runs: wait (at most ``max_wall_s`` of wall time) until no neighbour
        heard now that sent in the last ``2 lag_frames`` periods is more than
        ``lag_frames`` periods behind ``t_s`` (counting what arrived, whatever the
        filters then do with it), then ``process()``.

        Zenoh delivers on wall time while a lockstep world's time runs as fast as the
        agents step, so a delivery delayed by load would be seconds of vehicle time
        old, and neighbours expired for no physical reason. A sender one or two frames
        behind (a step it skipped, a delivery in flight) is not waited for; one that
        stopped sending is waited for at most once. Cannot deadlock: each agent
        publishes its state right after its setpoint, before the frame can end.
        Returns False when the bound ran out."""
        deadline = time.monotonic() + max_wall_s
        newest = self.table.sent_t_s
        oldest_ok = t_s - (lag_frames + 0.5) * period_s
        expected = t_s - (2 * lag_frames + 0.5) * period_s
        while True:
            self.process()
            # only neighbours heard now: a vehicle beyond Delta, or in a cell no longer
            # listened to, is not waited for
            if self.session_lost or not any(expected <= newest.get(v, -math.inf) < oldest_ok
                                            for v in self.table.heard_ids()):
                return True
            if time.monotonic() >= deadline:
                return False
            await asyncio.sleep(0.0002)

    # ---------------------------------------------------------- send side
    def set_own_position(self, p_enu_m) -> None:
        """Where this vehicle is now (gates range dropout of what it hears; in the spatial
        layout, also which cells it listens to)."""
        self.table.set_own_position(p_enu_m)
        if self._cellset is not None:
            self._move_cells(p_enu_m)

    def publish_state(self, st: VehicleState) -> None:
        """Publish ``st`` (must be ours) and take its position as our own; a field out of
        the codec's range is mended or the state not sent, and counted
        (``own_out_of_range``), never raised."""
        if st.vehicle_id != self.own_id or not self._entered:
            raise ValueError("publish_state needs an entered bus and our own vehicle id")
        st, fixed = codec.sendable_vehicle_state(st)   # a sender never dies of its own state
        self.own_out_of_range.update(fixed)
        if st is None:
            return
        self.set_own_position(st.position_enu_m)
        self._seq = max(self._seq, st.seq + 1)
        if self.session_lost:
            self.unsent += 1
            return
        try:
            pub = self._state_pub if self._cellset is None else \
                self._cell_publisher(st.position_enu_m)
            pub.put(codec.encode_vehicle_state(st))
        except zenoh.ZError as exc:
            self.unsent += 1
            self._session_gone(exc)

    def publish_own(self, t_s: float, position_enu_m, velocity_enu_mps,
                    sliding_s=(0.0, 0.0, 0.0), flags: int = 0) -> VehicleState:
        """Build our next ``VehicleState`` (seq assigned here) and publish it."""
        st = VehicleState(self.own_id, self._seq, float(t_s), position_enu_m,
                          velocity_enu_mps, sliding_s, flags)
        self.publish_state(st)
        return st

    def publish_status(self, status: VehicleStatus) -> None:
        """Publish our JSON status line (low rate)."""
        if status.vehicle_id != self.own_id or self._status_pub is None:
            raise ValueError("publish_status needs an entered bus and our own vehicle id")
        if self.session_lost:
            return
        try:
            self._status_pub.put(records.encode_status(status))
        except zenoh.ZError as exc:
            self._session_gone(exc)

    # ------------------------------------------------------------ queries
    def neighbours(self) -> dict[int, HeardState]:
        """Currently heard neighbours: id -> latest state and age."""
        return self.table.neighbours()

    def latest_states(self) -> list:
        """``(id, state)`` of the neighbours heard now, by id (no ages)."""
        return self.table.latest_states()

    def heard_ids(self):
        """The ids of the neighbours heard now (no snapshot built)."""
        return self.table.heard_ids()

    def obstacles(self) -> dict[str, HeardObstacle]:
        """Currently detected obstacles: id -> latest state and age."""
        return self.table.obstacles()

    @property
    def counters(self) -> BusCounters:
        """received / delivered / dropped by reason / expired."""
        return self.table.counters


class ObstaclePublisher:
    """Publishes obstacle states (sim / SITL bridge / a detector), seq per id."""

    def __init__(self, session: zenoh.Session, swarm: str) -> None:
        self.session = session
        self.swarm = swarm
        self._seq: dict[str, int] = {}
        self._pubs: dict[str, zenoh.Publisher] = {}

    def publish(self, obstacle_id: str, t_s: float, position_enu_m, velocity_enu_mps,
                radius_m: float) -> ObstacleState:
        """Publish the next state of ``obstacle_id``; returns what was sent."""
        seq = self._seq.get(obstacle_id, 0)
        ob = ObstacleState(obstacle_id, seq, float(t_s), position_enu_m, velocity_enu_mps, radius_m)
        data = codec.encode_obstacle_state(ob)
        pub = self._pubs.get(obstacle_id)
        if pub is None:
            pub = self.session.declare_publisher(obstacle_key(self.swarm, obstacle_id),
                                                 congestion_control=STATE_CONGESTION)
            self._pubs[obstacle_id] = pub
        pub.put(data)
        self._seq[obstacle_id] = seq + 1
        return ob

    def close(self) -> None:
        for pub in self._pubs.values():
            try:
                pub.undeclare()
            except Exception:
                pass
        self._pubs.clear()
