"""Receive-side filtering of the neighbour bus: pure, no Zenoh, injectable clock.

The pipeline a received payload goes through (``NeighbourTable.ingest``)::

    key check -> decode + validate (codec) -> own echo? -> own position known?
      -> range dropout -> replay guard -> plausibility (vehicle states)
      -> simulated loss -> delay line (latency + jitter)
      -> table (latest per sender) -> expiry after ``timeout_s`` of silence

Plausibility (``plausibility.py``; what a heard state may claim): a speed
the sender's airframe can fly, a position no farther from its last accepted
one than it can fly in the time between them, and a sample not delivered
much later than that sender's samples usually are (stale). The replay guard
records a sample only once it passed plausibility, so a forged implausible
sample with a high sequence number cannot lock the real sender out.

Range-based dropout models the communication radius Delta of the paper: a
neighbour j's state is accepted by i only while ||p_i - p_j|| < Delta, with
p_i the receiver's own current position and p_j the sender's reported one.
Obstacles are accepted while ||p_i - o_k|| < detection range.  The bus only
decides who is *heard*; which heard vehicles are *edges* of the proximity
graph (6) (distance in (delta + eps, Delta - eps)) and of the obstacle graph
(7) is decided by ``swarmctl.control.graph`` from the table's contents.

Every drop is counted by reason (``BusCounters``); nothing is raised.
"""
from __future__ import annotations

import heapq
import math
import random
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Protocol

from . import codec
from .codec import DecodeError, DropReason, ObstacleState, ReplayGuard, VehicleState
from .keys import parse_key, state_key
from .plausibility import Plausibility, PlausibilityParams

# Drop reasons added by this stage (codec.DropReason holds the decode ones).
OUT_OF_COMM_RANGE = "out_of_comm_range"
OUT_OF_DETECTION_RANGE = "out_of_detection_range"
OWN_POSITION_UNKNOWN = "own_position_unknown"
SIMULATED_LOSS = "simulated_loss"
REORDERED = "reordered"            # delivered after a newer state of that sender
QUEUE_OVERFLOW = "queue_overflow"  # counted by the I/O side (NeighbourBus)
WRONG_SWARM = "wrong_swarm"


class Clock(Protocol):
    """Time source of the receive side (wall, simulated or vehicle time)."""

    def now_s(self) -> float: ...


class MonotonicClock:
    """``time.monotonic`` seconds."""

    def now_s(self) -> float:
        return time.monotonic()


class ManualClock:
    """A clock moved by hand (tests, lock-step simulation)."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = float(t_s)

    def now_s(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> float:
        self.t_s += float(dt_s)
        return self.t_s


_dist_m = math.dist      # ||a - b|| of two 3-tuples (C; called per received sample)


def within_comm_range(own_p_enu_m, other_p_enu_m, comm_radius_m: float) -> bool:
    """True when ||p_i - p_j|| < Delta (strict: at exactly Delta, not heard)."""
    return _dist_m(tuple(own_p_enu_m), tuple(other_p_enu_m)) < comm_radius_m


def within_detection_range(own_p_enu_m, obstacle_p_enu_m, detection_range_m: float) -> bool:
    """True when the obstacle centre is closer than the detection range."""
    return _dist_m(tuple(own_p_enu_m), tuple(obstacle_p_enu_m)) < detection_range_m


@dataclass(frozen=True)
class LinkParams:
    """Simulated link impairments on top of the real transport.

    ``loss_prob`` in [0, 1]; delivery delay is ``latency_s + U(0, jitter_s)``
    on the table's clock; ``seed`` makes the draws reproducible.
    """

    loss_prob: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss_prob <= 1.0:
            raise ValueError("loss_prob must be in [0, 1]")
        if self.latency_s < 0.0 or self.jitter_s < 0.0:
            raise ValueError("latency_s and jitter_s must be >= 0")


class LinkModel:
    """Seeded loss/latency/jitter draws.  Exactly one uniform draw per packet
    for loss (when ``loss_prob > 0``) and, for kept packets, one for jitter
    (when ``jitter_s > 0``): the same seed and packet count give the same
    decisions."""

    def __init__(self, params: LinkParams) -> None:
        self.params = params
        self._rng = random.Random(params.seed)

    def delay_or_drop(self) -> float | None:
        """``None`` if the packet is lost, else its delivery delay in s."""
        p = self.params
        if p.loss_prob > 0.0 and self._rng.random() < p.loss_prob:
            return None
        jitter = self._rng.uniform(0.0, p.jitter_s) if p.jitter_s > 0.0 else 0.0
        return p.latency_s + jitter


@dataclass(frozen=True)
class NeighbourParams:
    """Receive-side parameters: Delta, obstacle detection range, expiry."""

    comm_radius_m: float                 # Delta of the paper (a mixed fleet: own Delta_i)
    detection_range_m: float             # obstacle detection range
    timeout_s: float = 0.5               # a neighbour silent this long expires
    obstacle_timeout_s: float | None = None   # default: timeout_s
    link: LinkParams = field(default_factory=LinkParams)
    replay_forget_s: float = 5.0         # see codec.ReplayGuard
    plausibility: PlausibilityParams | None = None   # None: no plausibility checks
    # a mixed fleet: ((vehicle id, Delta_j), ...); a neighbour is heard only within
    # min(comm_radius_m, its Delta_j) (an id not listed: comm_radius_m). None: one Delta
    neighbour_comm_m: tuple[tuple[int, float], ...] | None = None

    def __post_init__(self) -> None:
        if not (self.comm_radius_m > 0 and self.detection_range_m > 0 and self.timeout_s > 0):
            raise ValueError("comm_radius_m, detection_range_m and timeout_s must be > 0")
        if self.neighbour_comm_m is not None and not all(
                math.isfinite(r) and r > 0 for _, r in self.neighbour_comm_m):
            raise ValueError("neighbour_comm_m: every Delta_j must be a finite number > 0")

    def comm_radius_to(self, vehicle_id: int) -> float:
        """The range a neighbour ``vehicle_id`` is heard within: min(own Delta, its Delta)."""
        if self.neighbour_comm_m is None:
            return self.comm_radius_m
        return min(self.comm_radius_m, dict(self.neighbour_comm_m).get(vehicle_id, self.comm_radius_m))


@dataclass(frozen=True)
class HeardState:
    """A neighbour's latest accepted state; ``age_s`` = now - ``heard_at_s``."""

    state: VehicleState
    heard_at_s: float
    age_s: float


@dataclass(frozen=True)
class HeardObstacle:
    """An obstacle's latest accepted state; ``age_s`` = now - ``heard_at_s``."""

    obstacle: ObstacleState
    heard_at_s: float
    age_s: float


@dataclass
class BusCounters:
    """``received``: payloads handed in (including dropped ones);
    ``delivered``: accepted into the table; ``dropped``: by reason;
    ``expired``: entries removed after ``timeout_s`` of silence;
    ``ignored_self``: own echoes (not counted as received)."""

    received: int = 0
    delivered: int = 0
    expired: int = 0
    ignored_self: int = 0
    dropped: Counter = field(default_factory=Counter)

    def drop(self, reason: str) -> None:
        self.dropped[reason] += 1

    @property
    def dropped_by_reason(self) -> dict:
        """Copy of ``dropped`` (reason -> count)."""
        return dict(self.dropped)

    def snapshot(self) -> dict:
        return {"received": self.received, "delivered": self.delivered,
                "expired": self.expired, "ignored_self": self.ignored_self,
                "dropped": dict(self.dropped)}


@dataclass(frozen=True)
class DecodedSample:
    """A raw bus sample decoded once: its key (``parsed``: None when not one of ours)
    and either the state (``item``) or the decoder's drop reason (``error``)."""
    key: str
    parsed: object
    item: object = None
    error: str | None = None


def decode_sample(key: str, payload: bytes) -> DecodedSample:
    """Parse ``key`` and decode ``payload`` as the state or obstacle it names; what does
    not decode carries its reason. Pure: the same for every receiver of the sample."""
    pk = parse_key(key)
    if pk is None or pk.kind not in ("state", "obstacle"):
        return DecodedSample(key, pk, error=DropReason.BAD_KEY)
    try:
        if pk.kind == "state":
            item: object = codec.decode_vehicle_state(payload, expected_id=int(pk.ident))
        else:
            item = codec.decode_obstacle_state(payload, expected_id=pk.ident)
    except DecodeError as e:
        return DecodedSample(key, pk, error=e.reason)
    return DecodedSample(key, pk, item)


class NeighbourTable:
    """Heard neighbours and obstacles of one receiving vehicle ``own_id``.

    Feed it raw ``(key, payload)`` pairs with ``ingest`` (or decoded states
    with ``offer_state`` / ``offer_obstacle``), tell it where the receiver is
    with ``set_own_position``, and call ``advance`` to release delayed
    deliveries and expire silent entries.  All times come from ``clock``.
    """

    def __init__(self, swarm: str, own_id: int, params: NeighbourParams,
                 clock: Clock | None = None) -> None:
        self.swarm = swarm
        self.own_id = int(own_id)
        self._own_state_key = state_key(swarm, self.own_id)
        self.params = params
        self.clock: Clock = clock or MonotonicClock()
        self.counters = BusCounters()
        # sender id -> newest vehicle time it sent, before any filter (what arrived, not what
        # is delivered): NeighbourBus.wait_for_frame waits on it in lockstep runs
        self.sent_t_s: dict[int, float] = {}
        self._own_p: tuple[float, float, float] | None = None
        self._link = LinkModel(params.link)
        self._guard = ReplayGuard(params.replay_forget_s)
        self._plaus = (Plausibility(params.plausibility, params.replay_forget_s)
                       if params.plausibility is not None else None)
        # a mixed fleet's per-neighbour range min(Delta_i, Delta_j) by id (None: one Delta)
        self._comm_by_id = (None if params.neighbour_comm_m is None else
                            {int(k): params.comm_radius_to(int(k)) for k, _ in params.neighbour_comm_m})
        self._pending: list[tuple[float, int, object]] = []   # (due_s, n, item)
        self._n = 0
        self._states: dict[int, tuple[VehicleState, float]] = {}
        self._obstacles: dict[str, tuple[ObstacleState, float]] = {}

    # ------------------------------------------------------------ inputs
    def set_own_position(self, p_enu_m) -> None:
        """The receiver's current position p_i (ENU m); gates range dropout."""
        p = tuple(float(x) for x in p_enu_m)
        if len(p) != 3 or not all(math.isfinite(x) for x in p):
            raise ValueError("own position must be 3 finite numbers")
        self._own_p = p  # type: ignore[assignment]

    def ingest(self, key: str, payload: bytes) -> str | None:
        """Process one raw sample.  Returns the drop reason, or ``None`` when
        it was accepted (scheduled for delivery) or was our own echo."""
        if key == self._own_state_key:      # our own publication, echoed by the session
            self.counters.ignored_self += 1
            return None
        return self.ingest_decoded(decode_sample(key, payload))

    def ingest_decoded(self, sample: "DecodedSample") -> str | None:
        """``ingest`` of a sample already decoded by ``decode_sample`` (a process's
        shared feed decodes each sample once for all of its receivers)."""
        pk = sample.parsed
        if sample.key == self._own_state_key or (
                pk is not None and pk.kind == "state" and int(pk.ident) == self.own_id):
            self.counters.ignored_self += 1
            return None
        self.counters.received += 1
        if pk is None or pk.kind not in ("state", "obstacle"):
            return self._drop(DropReason.BAD_KEY)
        if pk.swarm != self.swarm:
            return self._drop(WRONG_SWARM)
        if sample.error is not None:
            return self._drop(sample.error)
        item = sample.item
        if isinstance(item, VehicleState) and \
                item.t_s > self.sent_t_s.get(item.vehicle_id, -math.inf):
            self.sent_t_s[item.vehicle_id] = item.t_s
        return self._offer(item)

    def ingest_decoded_many(self, samples) -> None:
        """``ingest_decoded`` of each sample in turn (a feed's drain hands a receiver its
        samples together). A state from beyond range, most of what a fleet agent is
        handed, is counted and dropped here without the per-sample calls; the result
        is the same as one ``ingest_decoded`` per sample."""
        own_p, own_id, own_key, swarm = self._own_p, self.own_id, self._own_state_key, self.swarm
        comm, by_id = self.params.comm_radius_m, self._comm_by_id
        sent, counters = self.sent_t_s, self.counters
        now = None
        received = beyond = 0            # counted once at the end (sums commute)
        for sample in samples:
            item = sample.item
            if (own_p is not None and type(item) is VehicleState and sample.error is None
                    and item.vehicle_id != own_id and sample.key != own_key
                    and sample.parsed.swarm == swarm):
                # a neighbour's state, its key checked: what ingest_decoded and _offer
                # would check again is known here (the receive time is the drain's)
                vid = item.vehicle_id
                received += 1
                t = item.t_s
                if t > sent.get(vid, -math.inf):
                    sent[vid] = t
                if not _dist_m(own_p, item.position_enu_m) < (
                        comm if by_id is None else by_id.get(vid, comm)):
                    beyond += 1
                    continue
                if now is None:
                    now = self.clock.now_s()
                self._filter_in_range(("v", vid), item, now)
                continue
            self.ingest_decoded(sample)
        counters.received += received
        if beyond:
            counters.dropped[OUT_OF_COMM_RANGE] += beyond

    def offer_state(self, st: VehicleState) -> str | None:
        """Offer an already decoded neighbour state (skips key checks)."""
        self.counters.received += 1
        return self._offer(st)

    def offer_obstacle(self, ob: ObstacleState) -> str | None:
        """Offer an already decoded obstacle state (skips key checks)."""
        self.counters.received += 1
        return self._offer(ob)

    def note_overflow(self) -> None:
        """Count a sample the I/O side had to drop before it got here."""
        self.counters.received += 1
        self._drop(QUEUE_OVERFLOW)

    # ----------------------------------------------------------- pipeline
    def _drop(self, reason: str) -> str:
        self.counters.drop(reason)
        return reason

    def _offer(self, item: object) -> str | None:
        now = self.clock.now_s()
        if isinstance(item, VehicleState):
            sender: object = ("v", item.vehicle_id)
            if item.vehicle_id == self.own_id:
                self.counters.received -= 1
                self.counters.ignored_self += 1
                return None
        else:
            assert isinstance(item, ObstacleState)
            sender = ("o", item.obstacle_id)
        if self._own_p is None:
            return self._drop(OWN_POSITION_UNKNOWN)
        # The radio first: a sample from beyond range never reached this receiver, so
        # it leaves the replay guard's and the plausibility's memory as it was.
        if isinstance(item, VehicleState):
            comm = (self.params.comm_radius_m if self._comm_by_id is None else
                    self._comm_by_id.get(item.vehicle_id, self.params.comm_radius_m))
            if not _dist_m(self._own_p, item.position_enu_m) < comm:     # within_comm_range
                return self._drop(OUT_OF_COMM_RANGE)
        elif not _dist_m(self._own_p, item.position_enu_m) < self.params.detection_range_m:
            return self._drop(OUT_OF_DETECTION_RANGE)
        return self._filter_in_range(sender, item, now)

    def _filter_in_range(self, sender: tuple, item, now: float) -> str | None:
        """The rest of the pipeline for a sample that reached this receiver: the replay
        guard, the plausibility checks, the link model, then delivery."""
        try:
            self._guard.check(sender, item.seq, item.t_s, now, record=False)  # type: ignore[attr-defined]
        except DecodeError as e:
            return self._drop(e.reason)
        if self._plaus is not None and type(item) is VehicleState:
            why = self._plaus.admit(item, now)
            if why is not None:
                return self._drop(why)
        self._guard.record(sender, item.seq, item.t_s, now)  # type: ignore[attr-defined]
        delay = self._link.delay_or_drop()
        if delay is None:
            return self._drop(SIMULATED_LOSS)
        if delay <= 0.0:
            self._deliver(item, now)
        else:
            self._n += 1
            heapq.heappush(self._pending, (now + delay, self._n, item))
        return None

    def _deliver(self, item: object, now: float) -> None:
        if isinstance(item, VehicleState):
            table: dict = self._states
            k: object = item.vehicle_id
        else:
            table = self._obstacles
            k = item.obstacle_id  # type: ignore[attr-defined]
        cur = table.get(k)
        if cur is not None and (cur[0].seq, cur[0].t_s) >= (item.seq, item.t_s):  # type: ignore[attr-defined]
            self._drop(REORDERED)
            return
        table[k] = (item, now)
        self.counters.delivered += 1

    def advance(self) -> None:
        """Deliver what is due and expire silent entries (at ``clock.now_s()``)."""
        now = self.clock.now_s()
        while self._pending and self._pending[0][0] <= now:
            _, _, item = heapq.heappop(self._pending)
            self._deliver(item, now)
        ob_timeout = self.params.obstacle_timeout_s or self.params.timeout_s
        for table, timeout in ((self._states, self.params.timeout_s), (self._obstacles, ob_timeout)):
            for k in [k for k, (_, t) in table.items() if now - t > timeout]:
                del table[k]
                self.counters.expired += 1

    # ------------------------------------------------------------ outputs
    def neighbours(self) -> dict[int, HeardState]:
        """Currently heard neighbours: id -> latest state and its age."""
        now = self.clock.now_s()
        return {k: HeardState(st, t, now - t) for k, (st, t) in sorted(self._states.items())}

    def latest_states(self) -> list[tuple[int, VehicleState]]:
        """``(id, state)`` of the neighbours heard now, by id (``neighbours`` without
        the ages; what a control step reads)."""
        return [(k, st) for k, (st, _) in sorted(self._states.items())]

    def heard_ids(self):
        """The ids of the neighbours heard now (a view: no snapshot is built)."""
        return self._states.keys()

    def obstacles(self) -> dict[str, HeardObstacle]:
        """Currently detected obstacles: id -> latest state and its age."""
        now = self.clock.now_s()
        return {k: HeardObstacle(ob, t, now - t) for k, (ob, t) in sorted(self._obstacles.items())}

    def pending_count(self) -> int:
        """Accepted samples still in the delay line."""
        return len(self._pending)


def neighbour_arrays(heard: dict[int, HeardState]):
    """Stack heard states for the control law: ``(ids, p_enu_m, v_enu_mps,
    sliding_s)`` with arrays of shape (K,), (K,3), (K,3), (K,3), sorted by id."""
    import numpy as np

    ids = sorted(heard)
    if not ids:
        z = np.zeros((0, 3))
        return np.zeros(0, dtype=int), z, z.copy(), z.copy()
    sts = [heard[i].state for i in ids]
    return (np.array(ids, dtype=int), np.array([s.position_enu_m for s in sts]),
            np.array([s.velocity_enu_mps for s in sts]), np.array([s.sliding_s for s in sts]))
