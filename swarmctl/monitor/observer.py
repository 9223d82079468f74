"""The bus observer of ``swarmctl monitor``: the swarm as its vehicles publish it.

It only reads: every vehicle state (binary ``VehicleState``: position and velocity
at the vehicle's time; flat ``vehicles/<id>/state`` or, with ``bus.spatial``, from
the cell of the swarm frame the vehicle is in: ``cells/<c>/vehicles/<id>/state``), ``vehicles/*/status`` (JSON ``VehicleStatus``:
phase, mode, armed, the ids it hears and their link ages, height above home,
hover estimate, d_ij in force, its operator obstacles, its latest events) and
``obstacles/*`` (binary ``ObstacleState``). Threading as on the neighbour bus
(``bus/neighbours.py``): Zenoh's bounded ``RingChannel`` holds the raw samples
and the loop drains them (``drain()``); only the newest sample per key is
decoded, per sender (the health line wants the latest state, and 100 vehicles at
50 Hz are 5000 states a second; a vehicle crossing a cell border publishes on two keys). Malformed or spoofed payloads (id not matching the key)
are dropped and counted by reason, as everywhere on the bus.

From what it holds, ``vehicle_samples(now)`` / ``obstacle_samples(now)`` are the
inputs of the health math. A vehicle without a state for ``stale_s`` is *silent*:
counted in the line's total, not in its geometry. Operator obstacles are what the
agents report in their statuses, moved on by their velocity since the status
was heard (a status comes every 0.5 s; a waypoint path's corner is smoothed
over that much).
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import zenoh

from ..bus import codec, records
from ..bus.codec import DecodeError, DropReason, ObstacleState, VehicleState
from ..bus.records import VehicleStatus
from ..bus.session import all_obstacles_key, all_status_key, every_state_key, parse_key
from .health import FLOOR_PHASES, ObstacleSample, VehicleSample

NOT_OK_PHASES = ("failed", "link_lost", "hold")


@dataclass
class Seen:
    """What the observer holds of one vehicle (``*_at``: the observer's clock, s)."""

    vehicle_id: int
    state: VehicleState | None = None
    state_at: float | None = None
    status: VehicleStatus | None = None
    status_at: float | None = None
    last_event_n: int = -1
    silent: bool = False


@dataclass
class BusObserver:
    """Use as ``async with BusObserver(session, swarm) as obs``; call ``obs.drain()``
    on the loop, then read ``vehicle_samples(now)`` etc. ``clock``: the observer's
    clock (monotonic s); ``known``: vehicle ids expected (the config's)."""

    session: zenoh.Session
    swarm: str
    known: tuple = ()
    stale_s: float = 3.0
    clock: Callable[[], float] = time.monotonic
    queue_max: int = 16384
    vehicles: dict[int, Seen] = field(default_factory=dict)
    obstacles: dict[str, tuple[ObstacleState, float]] = field(default_factory=dict)
    received: Counter = field(default_factory=Counter)     # kind -> raw samples
    dropped: Counter = field(default_factory=Counter)      # reason -> count

    def __post_init__(self):
        self._rings: list = []
        self._ids: dict[str, tuple[str, str]] = {}          # key -> (kind, ident) cache

    async def __aenter__(self) -> "BusObserver":
        ring = zenoh.handlers.RingChannel
        self._rings = [(kind, self.session.declare_subscriber(key, ring(self.queue_max)))
                       for kind, key in (("state", every_state_key(self.swarm)),
                                         ("status", all_status_key(self.swarm)),
                                         ("obstacle", all_obstacles_key(self.swarm)))]
        return self

    async def __aexit__(self, *exc) -> None:
        for _, sub in self._rings:
            try:
                sub.undeclare()
            except Exception:   # session closing
                pass
        self._rings = []

    # ----------------------------------------------------------- receive
    def drain(self) -> list[dict]:
        """Take what has arrived; returns the observation events it implies (each
        ``{"kind", "text"}`` + optional ``vehicle_t_s``): vehicles first heard, their
        agents' new events (lifecycle, commands), a gap of missed events."""
        now = self.clock()
        events: list[dict] = []
        for kind, ring in self._rings:
            latest: dict[str, tuple[str, object]] = {}    # sender -> its newest (key, payload)
            statuses: list[tuple[str, bytes]] = []
            n = 0
            while (sample := ring.try_recv()) is not None:
                n += 1
                key = str(sample.key_expr)
                if kind == "status":   # every status: each may carry events
                    statuses.append((key, sample.payload.to_bytes()))
                    continue
                try:
                    latest[self._parse(key)[1]] = (key, sample.payload)
                except DecodeError as e:
                    self.dropped[e.reason] += 1
            self.received[kind] += n
            if n >= self.queue_max:
                self.dropped["queue_overflow"] += 1
            for key, data in statuses:
                self._take(kind, key, data, now, events)
            for key, payload in latest.values():
                self._take(kind, key, payload.to_bytes(), now, events)
        return events

    def _parse(self, key: str) -> tuple[str, str]:
        got = self._ids.get(key)
        if got is None:
            pk = parse_key(key)
            if pk is None or pk.swarm != self.swarm:
                raise DecodeError(DropReason.BAD_KEY)
            got = (pk.kind, pk.ident)
            if len(self._ids) < 100_000:
                self._ids[key] = got
        return got

    def _take(self, kind: str, key: str, data: bytes, now: float, events: list) -> None:
        try:
            got_kind, ident = self._parse(key)
            if got_kind != kind:
                raise DecodeError(DropReason.BAD_KEY)
            if kind == "state":
                st = codec.decode_vehicle_state(data, expected_id=int(ident))
                seen = self._seen(st.vehicle_id, events, now)
                # a state older than the last (reordered) is dropped; after stale_s without an
                # accepted one it is taken again (an autopilot that rebooted restarts its clock)
                if (seen.state is not None and now - seen.state_at <= self.stale_s
                        and st.t_s < seen.state.t_s):
                    raise DecodeError(DropReason.TIME_BACKWARDS)
                seen.state, seen.state_at = st, now
            elif kind == "status":
                st = records.decode_status(data, expected_id=int(ident))
                seen = self._seen(st.vehicle_id, events, now)
                self._status_events(seen, st, events)
                seen.status, seen.status_at = st, now
            else:
                ob = codec.decode_obstacle_state(data, expected_id=ident)
                self.obstacles[ob.obstacle_id] = (ob, now)
        except DecodeError as e:
            self.dropped[e.reason] += 1

    def _seen(self, vid: int, events: list, now: float) -> Seen:
        seen = self.vehicles.get(vid)
        if seen is None:
            seen = self.vehicles[vid] = Seen(vid)
            extra = "" if not self.known or vid in self.known else " (not in the config)"
            events.append({"kind": "vehicle", "text": f"vehicle {vid}: first heard{extra}",
                           "vehicle": vid})
        return seen

    @staticmethod
    def _status_events(seen: Seen, st: VehicleStatus, events: list) -> None:
        vid = st.vehicle_id
        if st.recent_events is None:     # an older agent: its phase changes are what we see
            old = seen.status.state if seen.status is not None else None
            if old is not None and old != st.state:
                events.append({"kind": "lifecycle", "text": f"vehicle {vid}: {old} -> {st.state} "
                               "(seen in its status)", "vehicle_t_s": st.t_s, "vehicle": vid})
            return
        if st.recent_events and st.recent_events[-1]["n"] < seen.last_event_n:
            seen.last_event_n = -1       # the agent restarted: its count starts again
        new = [e for e in st.recent_events if e["n"] > seen.last_event_n]
        if new and seen.last_event_n >= 0 and new[0]["n"] > seen.last_event_n + 1:
            missed = new[0]["n"] - seen.last_event_n - 1
            events.append({"kind": "vehicle", "text": f"vehicle {vid}: {missed} events not seen "
                           "(its status carries its latest only)", "vehicle": vid})
        for e in new:
            events.append({"kind": e["kind"], "text": e["text"], "vehicle_t_s": e["t_s"],
                           "vehicle": vid})
            seen.last_event_n = e["n"]

    def check_silence(self) -> list[dict]:
        """Vehicles that went silent (no state for ``stale_s``) or were heard again."""
        now = self.clock()
        events = []
        for vid, seen in sorted(self.vehicles.items()):
            fresh = seen.state_at is not None and now - seen.state_at <= self.stale_s
            if seen.silent and fresh:
                seen.silent = False
                events.append({"kind": "vehicle", "text": f"vehicle {vid}: heard again",
                               "vehicle": vid})
            elif not seen.silent and seen.state_at is not None and not fresh:
                seen.silent = True
                events.append({"kind": "vehicle", "text": f"vehicle {vid}: silent (no state for "
                               f"{self.stale_s:g} s)", "vehicle": vid})
        return events

    # ------------------------------------------------------------ samples
    def _fresh_status(self, seen: Seen, now: float) -> VehicleStatus | None:
        if seen.status is None or now - seen.status_at > self.stale_s:
            return None
        return seen.status

    def fresh_statuses(self, now: float | None = None) -> dict[int, VehicleStatus]:
        """The statuses heard within ``stale_s``, by vehicle id."""
        now = self.clock() if now is None else now
        out = {}
        for vid, seen in sorted(self.vehicles.items()):
            st = self._fresh_status(seen, now)
            if st is not None:
                out[vid] = st
        return out

    def vehicle_samples(self, now: float | None = None) -> tuple[list[VehicleSample], list[int]]:
        """(samples of the vehicles heard within ``stale_s``, ids of the silent ones:
        seen before or in ``known`` but without a fresh state)."""
        now = self.clock() if now is None else now
        out, absent = [], []
        for vid in sorted(set(self.vehicles) | set(self.known)):
            seen = self.vehicles.get(vid)
            if seen is None or seen.state is None or now - seen.state_at > self.stale_s:
                absent.append(vid)
                continue
            st = self._fresh_status(seen, now)
            phase = st.state if st is not None else None
            heard = None if st is None else frozenset(int(k) for k in st.link_ages_s)
            out.append(VehicleSample(
                vid, seen.state.position_enu_m, seen.state.velocity_enu_mps, heard,
                phase not in NOT_OK_PHASES, phase == "hold",
                st.height_above_home_m if st is not None and phase in FLOOR_PHASES else None,
                None if st is None else st.guaranteed_obstacle_mps,
                None if st is None else st.max_height_m,
                None if st is None else st.ceiling_source))
        return out, absent

    def obstacle_samples(self, now: float | None = None) -> list[ObstacleSample]:
        """The bus' obstacles heard within ``stale_s`` and the agents' operator obstacles
        (the freshest status that has each, moved on by its velocity since)."""
        now = self.clock() if now is None else now
        out = {oid: ObstacleSample(oid, ob.position_enu_m, ob.velocity_enu_mps, ob.radius_m)
               for oid, (ob, at) in sorted(self.obstacles.items()) if now - at <= self.stale_s}
        best: dict[str, tuple[float, dict]] = {}
        for seen in self.vehicles.values():
            st = self._fresh_status(seen, now)
            for o in st.operator_obstacles if st is not None else ():
                newer = o["id"] not in best or seen.status_at > best[o["id"]][0]
                if o["id"] not in out and newer:
                    best[o["id"]] = (seen.status_at, o)
        for oid, (at, o) in sorted(best.items()):
            v = np.asarray(o.get("v_enu_mps") or (0.0, 0.0, 0.0), float)
            p = np.asarray(o["p_enu_m"], float) + v * (now - at)
            out[oid] = ObstacleSample(oid, tuple(p), tuple(v), float(o["radius_m"]))
        return list(out.values())

    def details(self, now: float | None = None) -> dict[int, dict]:
        """Per vehicle what its status says beyond the sample (for the live page)."""
        now = self.clock() if now is None else now
        out = {}
        for vid, seen in self.vehicles.items():
            st = self._fresh_status(seen, now)
            if st is None:
                continue
            out[vid] = {"phase": st.state, "mode": st.mode, "armed": st.armed,
                        "yaw_enu_rad": st.yaw_enu_rad, "link_ages_s": dict(st.link_ages_s),
                        "hover_estimate": st.hover_estimate, "flavour": st.flavour}
        return out

    def desired_m(self) -> dict[tuple[int, int], float]:
        """d_ij in force where the vehicles report them differing from the config (a
        `formation set`), (small, large) id -> m; where both report a pair, the lower id's."""
        out = {}
        for vid, seen in sorted(self.vehicles.items(), reverse=True):
            for k, d in (seen.status.desired_m if seen.status is not None else {}).items():
                out[(min(vid, int(k)), max(vid, int(k)))] = float(d)
        return out

    def state_times(self) -> dict[int, float]:
        """Vehicle time of the state each vehicle sample is at (its autopilot's clock)."""
        return {vid: s.state.t_s for vid, s in self.vehicles.items() if s.state is not None}
