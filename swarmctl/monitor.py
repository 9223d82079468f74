"""Invariant monitor: the swarm's health line and alert rules.

Pure part (no I/O, no clock): ``health_line(...)`` computes, from vehicle
samples (position, velocity, who each vehicle hears), obstacle samples and the
limits of the config, the quantities Theorem 1 is about:

* lambda2 of the *heard* graph: edge i-j when i hears j or j hears i and the
  distance is in the band (delta + eps, Delta - eps) of (6);
* the smallest pair distance vs delta, the smallest obstacle distance
  (to the obstacle's surface: centre distance - radius) vs delta_o, the
  largest distance of an initial (linked) pair vs Delta;
* the largest obstacle closing speed;
* how many vehicles are ok (flying their part: not failed, not without
  autopilot link, not on hold) and which are on hold.

``alerts(line, limits)`` turns it into alerts: a margin below
``alert_fraction`` of its bound (pair: (d - delta)/delta, obstacle:
(d - delta_o)/delta_o, link: (Delta - d)/Delta), a disconnected heard graph,
a lost initial link, and an obstacle closing faster than the measured
envelope (``mission.obstacle_envelope_mps``, measured: docs/performance.md
"Obstacle envelope").

I/O part (``RunMonitor``): what ``swarmctl run`` wires into its supervisor:
publishes the line on ``swarmctl/<swarm>/health`` and appends every agent
event (commands as received) and every alert to ``OUT/events.jsonl``.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .bus.codec import SwarmHealth
from .control import graph

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class VehicleSample:
    vehicle_id: int
    p_enu_m: tuple
    v_enu_mps: tuple = (0.0, 0.0, 0.0)
    heard: frozenset | None = None      # ids this vehicle hears; None: unknown (use geometry)
    ok: bool = True                     # lifecycle not failed / link lost / on hold
    on_hold: bool = False               # in the autopilot's position hold (phase hold)
    height_above_home_m: float | None = None   # the autopilot's; None: not known


@dataclass(frozen=True)
class ObstacleSample:
    obstacle_id: str
    p_enu_m: tuple
    v_enu_mps: tuple = (0.0, 0.0, 0.0)
    radius_m: float = 0.0


# measured by bench/obstacle_envelope.py at 2 m g / 35 deg (docs/performance.md "Obstacle
# envelope"): the highest head-on / crossing / two-sided speed at which delta_o held
MEASURED_ENVELOPE_MPS = {"cbf": 30.0, "paper": 8.0}


@dataclass(frozen=True)
class Limits:
    delta_m: float                  # min_separation_m
    comm_radius_m: float            # Delta
    delta_o_m: float                # obstacle_min_separation_m
    eps_m: float
    detection_m: float
    linked: frozenset = frozenset()  # initial edges as (small id, large id)
    alert_fraction: float = 0.1
    envelope_mps: float = MEASURED_ENVELOPE_MPS["cbf"]
    min_height_m: float | None = None   # the safety layer's floor above home


def limits_from_config(cfg, alert_fraction: float = 0.1,
                       envelope_mps: float | None = None) -> Limits:
    from .agent.reconfigure import linked_pairs
    geo = cfg.geometry
    env = envelope_mps if envelope_mps is not None else obstacle_envelope_mps(cfg)
    return Limits(geo.min_separation_m, geo.comm_radius_m, geo.obstacle_min_separation_m,
                  geo.eps_m, geo.obstacle_detection_m or geo.comm_radius_m,
                  frozenset(linked_pairs(cfg)), float(alert_fraction), float(env),
                  cfg.mission.min_height_m)


def obstacle_envelope_mps(cfg) -> float:
    """The closing speed past which an obstacle can break the delta_o barrier under
    saturation: ``mission.obstacle_envelope_mps`` if set, else the measured envelope of the
    law flown (30 m/s with the safety layer, 8 m/s with the paper's law alone)."""
    if cfg.mission.obstacle_envelope_mps is not None:
        return float(cfg.mission.obstacle_envelope_mps)
    return MEASURED_ENVELOPE_MPS[cfg.controller.safety.mode]


@dataclass(frozen=True)
class HealthLine:
    t_s: float
    vehicles_total: int
    vehicles_ok: int
    lambda2: float | None
    min_pair_m: float | None
    min_pair: tuple | None
    min_obstacle_m: float | None
    min_obstacle: tuple | None          # (vehicle id, obstacle id)
    max_link_m: float | None
    max_link: tuple | None
    lost_links: tuple = ()
    max_closing_mps: float | None = None
    max_closing: tuple | None = None
    heard_edges: int = 0
    on_hold: tuple = ()                 # ids of the vehicles on hold (not in vehicles_ok)
    lowest_height_m: float | None = None   # lowest height above home, and whose
    lowest_height: int | None = None


def health_line(t_s: float, vehicles: list[VehicleSample], obstacles: list[ObstacleSample],
                lim: Limits) -> HealthLine:
    vs = sorted(vehicles, key=lambda s: s.vehicle_id)
    ids = [s.vehicle_id for s in vs]
    n = len(vs)
    p = np.array([s.p_enu_m for s in vs], float).reshape(n, 3)
    v = np.array([s.v_enu_mps for s in vs], float).reshape(n, 3)
    i, j = graph.all_pairs(n)
    d = np.linalg.norm(p[i] - p[j], axis=1)
    band = graph.in_band(d, lim.delta_m, lim.comm_radius_m, lim.eps_m)
    heard = np.array([_hears(vs[a], vs[b]) for a, b in zip(i, j)], bool).reshape(-1)
    edges = band & heard
    if n < 2:
        lam = None
    elif not edges.any():
        lam = 0.0   # no edge: disconnected (graph.algebraic_connectivity raises on 0 edges at 588ceb7)
    else:
        lam = graph.algebraic_connectivity(n, i[edges], j[edges])
    min_pair = max_link = None
    min_pair_m = max_link_m = None
    lost = []
    if len(d):
        k = int(np.argmin(d))
        min_pair_m, min_pair = float(d[k]), (ids[i[k]], ids[j[k]])
        keys = [(min(ids[a], ids[b]), max(ids[a], ids[b])) for a, b in zip(i, j)]
        lk = [m for m, key in enumerate(keys) if key in lim.linked]
        if lk:
            m = max(lk, key=lambda m: d[m])
            max_link_m, max_link = float(d[m]), keys[m]
            lost = [keys[m] for m in lk if d[m] >= lim.comm_radius_m]
    min_obs_m = min_obs = closing_max = closing = None
    for o in obstacles:
        c = np.asarray(o.p_enu_m, float)
        off = p - c
        dist = np.linalg.norm(off, axis=1)
        surface = dist - float(o.radius_m)
        for a in range(n):
            if min_obs_m is None or surface[a] < min_obs_m:
                min_obs_m, min_obs = float(surface[a]), (ids[a], o.obstacle_id)
            if surface[a] < lim.detection_m and dist[a] > 1e-9:
                rate = -float(np.dot(off[a], v[a] - np.asarray(o.v_enu_mps, float))) / dist[a]
                if closing_max is None or rate > closing_max:
                    closing_max, closing = rate, (ids[a], o.obstacle_id)
    heights = [(s.height_above_home_m, s.vehicle_id) for s in vs
               if s.height_above_home_m is not None]
    low_m, low = min(heights) if heights else (None, None)
    return HealthLine(float(t_s), n, sum(1 for s in vs if s.ok), lam, min_pair_m, min_pair,
                      min_obs_m, min_obs, max_link_m, max_link, tuple(lost), closing_max, closing,
                      int(edges.sum()), tuple(s.vehicle_id for s in vs if s.on_hold), low_m, low)


def _hears(a: VehicleSample, b: VehicleSample) -> bool:
    if a.heard is None and b.heard is None:
        return True
    return (a.heard is not None and b.vehicle_id in a.heard) or \
        (b.heard is not None and a.vehicle_id in b.heard)


@dataclass(frozen=True)
class Margins:
    pair: float | None       # (min pair - delta) / delta
    obstacle: float | None   # (min obstacle - delta_o) / delta_o
    link: float | None       # (Delta - max link) / Delta
    floor: float | None = None  # (lowest height above home - min_height) / min_height


def margins(line: HealthLine, lim: Limits) -> Margins:
    def rel(x, bound, sign):
        return None if x is None else sign * (x - bound) / bound
    return Margins(rel(line.min_pair_m, lim.delta_m, 1.0),
                   rel(line.min_obstacle_m, lim.delta_o_m, 1.0),
                   rel(line.max_link_m, lim.comm_radius_m, -1.0),
                   None if not lim.min_height_m else rel(line.lowest_height_m, lim.min_height_m, 1.0))


@dataclass(frozen=True)
class Alert:
    key: str          # stable name of the condition (edge-triggered logging)
    text: str


def alerts(line: HealthLine, lim: Limits) -> tuple[Alert, ...]:
    out = []
    mg = margins(line, lim)
    f = lim.alert_fraction
    if mg.pair is not None and mg.pair < f:
        a, b = line.min_pair
        out.append(Alert("pair", f"pair {a}-{b} at {line.min_pair_m:.2f} m: margin {mg.pair:.0%} "
                                 f"of delta = {lim.delta_m:g} m (< {f:.0%})"))
    if mg.obstacle is not None and mg.obstacle < f:
        a, o = line.min_obstacle
        out.append(Alert("obstacle", f"vehicle {a} to obstacle {o} at {line.min_obstacle_m:.2f} m: "
                                     f"margin {mg.obstacle:.0%} of delta_o = {lim.delta_o_m:g} m"))
    if mg.link is not None and mg.link < f:
        a, b = line.max_link
        out.append(Alert("link", f"linked pair {a}-{b} at {line.max_link_m:.2f} m: margin "
                                 f"{mg.link:.0%} of Delta = {lim.comm_radius_m:g} m"))
    if mg.floor is not None and mg.floor < f:
        out.append(Alert("floor", f"vehicle {line.lowest_height} at {line.lowest_height_m:.2f} m "
                                  f"above home: margin {mg.floor:.0%} of min_height_m = "
                                  f"{lim.min_height_m:g} m"))
    for a, b in line.lost_links:
        out.append(Alert(f"lost:{a}-{b}", f"initial link {a}-{b} lost (>= Delta)"))
    if line.lambda2 is not None and line.lambda2 <= 1e-9 and line.vehicles_total > 1:
        out.append(Alert("lambda2", "heard graph disconnected (lambda2 = 0)"))
    if line.max_closing_mps is not None and line.max_closing_mps > lim.envelope_mps:
        a, o = line.max_closing
        out.append(Alert(f"closing:{o}", f"obstacle {o} closes on vehicle {a} at "
                                         f"{line.max_closing_mps:.1f} m/s > envelope "
                                         f"{lim.envelope_mps:g} m/s"))
    return tuple(out)


def to_swarm_health(line: HealthLine, lim: Limits, found: tuple[Alert, ...]) -> SwarmHealth:
    """The bus payload; what SwarmHealth has no field for goes as JSON in ``text``."""
    extra = {"max_link_m": _r(line.max_link_m), "max_link": line.max_link,
             "min_pair": line.min_pair, "min_obstacle": line.min_obstacle,
             "max_closing_mps": _r(line.max_closing_mps), "heard_edges": line.heard_edges,
             "on_hold": list(line.on_hold),
             "lowest_height_m": _r(line.lowest_height_m), "lowest_height": line.lowest_height,
             "min_height_m": lim.min_height_m,
             "delta_m": lim.delta_m, "comm_radius_m": lim.comm_radius_m,
             "delta_o_m": lim.delta_o_m, "envelope_mps": lim.envelope_mps,
             "alerts": [a.text for a in found]}
    text = json.dumps(extra, separators=(",", ":"))
    while len(text) > 1024 and extra["alerts"]:
        extra["alerts"].pop()
        text = json.dumps(extra, separators=(",", ":"))
    lam = line.lambda2
    return SwarmHealth(t_s=line.t_s, vehicles_total=line.vehicles_total,
                       vehicles_ok=line.vehicles_ok, lambda2=_r(lam, 6),
                       min_separation_m=_r(line.min_pair_m),
                       min_obstacle_separation_m=_r(line.min_obstacle_m),
                       connected=lam is None or lam > 1e-9, text=text)


def health_extra(h: SwarmHealth) -> dict:
    """The JSON extras of a health line (``{}`` when ``text`` is not ours)."""
    try:
        d = json.loads(h.text) if h.text else {}
    except ValueError:
        return {}
    return d if isinstance(d, dict) else {}


def _r(x, nd: int = 3):
    return None if x is None else round(float(x), nd)


# ------------------------------------------------------------------ I/O edge
class EventLog:
    """Append-only JSON lines (one event per line, flushed per write)."""

    def __init__(self, path: Path | None):
        self.path = Path(path) if path else None
        self._fh = open(self.path, "a", encoding="utf-8") if self.path else None

    def write(self, event: dict) -> None:
        if self._fh is not None:
            self._fh.write(json.dumps(event, separators=(",", ":"), default=str) + "\n")
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


@dataclass
class RunMonitor:
    """Health publisher + event log of ``swarmctl run`` (called from its supervisor)."""

    cfg: object
    session: object = None
    out_dir: Path | None = None
    events: list = field(default_factory=list)     # the run's events (alerts appended)
    period_s: float = 0.5                           # vehicle time between health lines
    limits: Limits | None = None

    def __post_init__(self):
        from .bus.monitor import HealthPublisher
        self.limits = self.limits or limits_from_config(self.cfg)
        self.publisher = HealthPublisher(self.session, self.cfg.swarm.name) if self.session else None
        self.log = EventLog(Path(self.out_dir) / "events.jsonl" if self.out_dir else None)
        self.active: dict[str, str] = {}
        self.last: HealthLine | None = None
        self._next_t = None
        self._seen: dict[int, int] = {}
        self._t0 = None

    def hook(self, t_formation_s: float, bridge, agents) -> None:
        """Best effort: a monitor fault is logged once and never stops the flight."""
        try:
            self._hook(t_formation_s, bridge, agents)
        except Exception as exc:
            if not getattr(self, "_failed", False):
                self._failed = True
                log.exception("monitor failed (health line stopped): %s", exc)
                self._event(t_formation_s, bridge.t_s, "alert", f"monitor failed: {exc}")

    def _hook(self, t_formation_s: float, bridge, agents) -> None:
        t = bridge.t_s
        if self._t0 is None:
            self._t0 = t - t_formation_s
        self.drain(agents)
        if self._next_t is not None and t + 1e-9 < self._next_t:
            return
        self._next_t = t + self.period_s
        vehicles = [s for s in (_agent_sample(a) for a in agents) if s is not None]
        if not vehicles:
            return
        obs = bridge.obstacle_states(t_formation_s)
        obstacles = [ObstacleSample(oid, tuple(obs.p_enu_m[k]), tuple(obs.v_enu_mps[k]),
                                    float(obs.radius_m[k])) for k, oid in enumerate(obs.ids)]
        obstacles += operator_obstacle_samples(agents, t)
        line = health_line(t_formation_s, vehicles, obstacles, self.limits)
        found = alerts(line, self.limits)
        self._edge_log(t_formation_s, t, found)
        self.last = line
        if self.publisher is not None:
            try:
                self.publisher.publish(to_swarm_health(line, self.limits, found))
            except Exception:   # session closing: the health line is best effort
                pass

    def _edge_log(self, t_form: float, t_vehicle: float, found) -> None:
        now = {a.key: a.text for a in found}
        for key, text in now.items():
            if key not in self.active:
                self._event(t_form, t_vehicle, "alert", text)
        for key in set(self.active) - set(now):
            self._event(t_form, t_vehicle, "alert_cleared", self.active[key])
        self.active = now

    def _event(self, t_form: float, t_vehicle: float, kind: str, text: str) -> None:
        ev = {"t_s": round(t_form, 3), "kind": kind, "text": text}
        self.events.append(ev)
        self.log.write({**ev, "vehicle_t_s": round(t_vehicle, 3)})

    def drain(self, agents) -> None:
        """Append the agents' new events (commands as received, lifecycle) to the log."""
        for a in agents:
            k = self._seen.get(a.vehicle_id, 0)
            for e in a.events[k:]:
                t0 = self._t0 or 0.0
                self.log.write({"t_s": round(e["t_s"] - t0, 3), "kind": e["kind"],
                                "text": e["text"], "vehicle_t_s": round(e["t_s"], 3)})
            self._seen[a.vehicle_id] = len(a.events)

    def close(self, agents=()) -> None:
        self.drain(agents)
        self.log.close()
        if self.publisher is not None:
            self.publisher.close()


def _agent_sample(agent) -> VehicleSample | None:
    link = getattr(agent, "link", None)
    st = link.state if link is not None and link.flavour is not None else None
    if st is None or st.p_enu_m is None:
        return None
    heard = frozenset(agent.bus.neighbours()) if agent.bus is not None else frozenset()
    v = st.v_enu_mps if st.v_enu_mps is not None else (0.0, 0.0, 0.0)
    phase = agent.phase.value
    return VehicleSample(agent.vehicle_id, tuple(st.p_enu_m), tuple(v), heard,
                         phase not in ("failed", "link_lost", "hold"), phase == "hold",
                         None if st.rel_alt_m is None else float(st.rel_alt_m))


def operator_obstacle_samples(agents, t_vehicle_s: float) -> list[ObstacleSample]:
    """Operator obstacles known to any agent (same command to all: same set), by id."""
    from .agent.operator_obstacles import OperatorObstacles
    seen = {}
    for a in agents:
        reg = getattr(a, "extra_obstacles", None)
        if isinstance(reg, OperatorObstacles):
            for oid, c, v, r in reg.states(t_vehicle_s):
                seen.setdefault(oid, ObstacleSample(oid, tuple(c), tuple(v), r))
    return list(seen.values())


__all__ = ["Alert", "EventLog", "HealthLine", "Limits", "Margins", "ObstacleSample", "RunMonitor",
           "VehicleSample", "alerts", "health_extra", "health_line",
           "limits_from_config", "margins", "obstacle_envelope_mps", "operator_obstacle_samples",
           "to_swarm_health"]
