"""The health math of the invariant monitor (pure: no I/O, no clock).

``health_line(...)`` computes, from vehicle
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

Who feeds it: ``swarmctl run`` with in-process samples (``monitor.run``),
``swarmctl monitor`` with what the vehicles publish (``monitor.observer``); both
step through ``monitor.state.MonitorCore``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..bus.records import CEILING_SOURCES, SwarmHealth
from ..control import graph
from ..domain.model import FLOOR_MARGIN_MIN_M, initial_edge_ids


@dataclass(frozen=True)
class VehicleSample:
    vehicle_id: int
    p_enu_m: tuple
    v_enu_mps: tuple = (0.0, 0.0, 0.0)
    heard: frozenset | None = None      # ids this vehicle hears; None: unknown (use geometry)
    ok: bool = True                     # lifecycle not failed / link lost / on hold
    on_hold: bool = False               # in the autopilot's position hold (phase hold)
    height_above_home_m: float | None = None   # the autopilot's; None: not known
    # the head-on obstacle speed its agent guarantees delta_o against with the actuation it
    # identified (status guaranteed_obstacle_mps); None: unknown (the config's envelope)
    guaranteed_obstacle_mps: float | None = None
    # the ceiling its agent flies under, above home, and what set it (status max_height_m,
    # ceiling_source: the config's or the autopilot's fence, the lower); None: Limits'
    max_height_m: float | None = None
    ceiling_source: str | None = None


@dataclass(frozen=True)
class ObstacleSample:
    obstacle_id: str
    p_enu_m: tuple
    v_enu_mps: tuple = (0.0, 0.0, 0.0)
    radius_m: float = 0.0


# phases whose height above home is checked against the floor (mission.min_height_m): at the
# formation start point, flying the law, in position hold; not while taking off or landing,
# which pass through the floor by design. The same for `swarmctl run` and `swarmctl monitor`.
FLOOR_PHASES = ("ready", "formation", "hold")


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
    max_height_m: float | None = None   # its ceiling above home (None: none)
    # a mixed fleet: ((vehicle id, Delta_i), ...); a pair's limit is min(Delta_i, Delta_j)
    # (empty: comm_radius_m for every pair)
    vehicle_comm_m: tuple = ()
    obstacle_active_m: float | None = None   # d_o: where an obstacle's repulsion starts
    floor_barrier_m: float = 0.0   # the safety layer's floor barrier sits this far above
                                   # min_height_m (a vehicle held by it rests there)

    def pair_comm_m(self, ids_i, ids_j) -> np.ndarray:
        """Delta_ij = min(Delta_i, Delta_j) of the pairs (vehicle ids)."""
        by = dict(self.vehicle_comm_m)
        big = self.comm_radius_m
        return np.array([min(by.get(a, big), by.get(b, big)) for a, b in zip(ids_i, ids_j)],
                        float).reshape(-1)


def initial_links(cfg) -> frozenset:
    """The initial graph's edges of (6) as (small id, large id): the links the law keeps."""
    return frozenset(initial_edge_ids(cfg))


def limits_from_config(cfg, alert_fraction: float = 0.1,
                       envelope_mps: float | None = None) -> Limits:
    geo = cfg.geometry
    env = envelope_mps if envelope_mps is not None else obstacle_envelope_mps(cfg)
    return Limits(geo.min_separation_m, geo.comm_radius_m, geo.obstacle_min_separation_m,
                  geo.eps_m, geo.obstacle_detection_m or geo.comm_radius_m,
                  initial_links(cfg), float(alert_fraction), float(env),
                  cfg.mission.min_height_m, cfg.mission.max_height_m,
                  tuple(cfg.comm_radius_by_id().items()) if cfg.mixed_comm else (),
                  geo.obstacle_active_m, floor_barrier_m(cfg))


def floor_barrier_m(cfg) -> float:
    """How far above min_height_m the safety layer stops a descent (domain.model's floor
    margin; 0 with the paper's law alone, which has no floor barrier)."""
    sc = cfg.controller.safety
    return 0.0 if sc.mode == "paper" else max(sc.margin_m, FLOOR_MARGIN_MIN_M)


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
    # the virtual leader followed (monitor.mission.MissionSample.as_dict(): r(t), route
    # progress, the centroid's tracking error, level flight's altitude error); None: none
    mission: dict | None = None
    max_link_comm_m: float | None = None   # that link's Delta_ij (None: Limits.comm_radius_m)
    # the obstacle closing on a vehicle by most beyond what that vehicle guarantees (its
    # agent's guaranteed_obstacle_mps, else the envelope): (vehicle, obstacle, closing
    # m/s, guaranteed m/s); None: none closes faster than guaranteed
    closing_over: tuple | None = None
    highest_height_m: float | None = None  # highest height above home, and whose
    highest_height: int | None = None
    # the vehicle closest to its own ceiling (a fence-derived one where its autopilot's fence
    # is lower than the config's): (vehicle id, height above home, ceiling, its source);
    # None: no vehicle has a height under a ceiling
    nearest_ceiling: tuple | None = None


def health_line(t_s: float, vehicles: list[VehicleSample], obstacles: list[ObstacleSample],
                lim: Limits, absent: int = 0) -> HealthLine:
    """The line at ``t_s``; ``absent``: vehicles known but without a usable sample (silent):
    counted in ``vehicles_total``, not in ``vehicles_ok`` nor in the geometry."""
    vs = sorted(vehicles, key=lambda s: s.vehicle_id)
    ids = [s.vehicle_id for s in vs]
    n = len(vs)
    p = np.array([s.p_enu_m for s in vs], float).reshape(n, 3)
    v = np.array([s.v_enu_mps for s in vs], float).reshape(n, 3)
    i, j = graph.all_pairs(n)
    d = np.linalg.norm(p[i] - p[j], axis=1)
    mixed = bool(lim.vehicle_comm_m)
    comm = (lim.pair_comm_m([ids[a] for a in i], [ids[b] for b in j]) if mixed
            else np.full(len(d), lim.comm_radius_m))     # Delta_ij
    band = graph.in_band(d, lim.delta_m, comm, lim.eps_m)
    heard = _heard_pairs(vs, i, j)
    edges = band & heard
    if n < 2:
        lam = None
    elif not edges.any():
        lam = 0.0   # no edge: disconnected (graph.algebraic_connectivity raises on 0 edges at 588ceb7)
    else:
        lam = graph.algebraic_connectivity(n, i[edges], j[edges])
    min_pair = max_link = None
    min_pair_m = max_link_m = max_link_comm = None
    lost = []
    if len(d):
        k = int(np.argmin(d))
        min_pair_m, min_pair = float(d[k]), (ids[i[k]], ids[j[k]])
        pos = {vid: k for k, vid in enumerate(ids)}
        linked = np.zeros((n, n), bool)       # ids ascending and i < j: pair m is (ids[i], ids[j])
        for a, b in lim.linked:
            if a in pos and b in pos:
                linked[pos[a], pos[b]] = linked[pos[b], pos[a]] = True
        lk = np.flatnonzero(linked[i, j])
        if lk.size:
            # the link closest to its own Delta_ij (relative margin; one Delta: the longest)
            m = int(lk[np.argmin((comm[lk] - d[lk]) / comm[lk])])
            max_link_m, max_link = float(d[m]), (ids[i[m]], ids[j[m]])
            max_link_comm = float(comm[m]) if mixed else None
            lost = [(ids[i[m]], ids[j[m]]) for m in lk if d[m] >= comm[m]]
    min_obs_m = min_obs = closing_max = closing = over = None
    guaranteed = np.array([lim.envelope_mps if s.guaranteed_obstacle_mps is None
                           else s.guaranteed_obstacle_mps for s in vs], float)
    for o in obstacles:
        if n == 0:
            break
        off = p - np.asarray(o.p_enu_m, float)
        dist = np.linalg.norm(off, axis=1)
        surface = dist - float(o.radius_m)
        a = int(np.argmin(surface))      # first of equal minima, in id order
        if min_obs_m is None or surface[a] < min_obs_m:
            min_obs_m, min_obs = float(surface[a]), (ids[a], o.obstacle_id)
        near = (surface < lim.detection_m) & (dist > 1e-9)
        if near.any():
            rate = np.full(n, -np.inf)
            rel = v[near] - np.asarray(o.v_enu_mps, float)
            rate[near] = -np.einsum("ij,ij->i", off[near], rel) / dist[near]
            a = int(np.argmax(rate))
            if closing_max is None or rate[a] > closing_max:
                closing_max, closing = float(rate[a]), (ids[a], o.obstacle_id)
            excess = rate - guaranteed
            a = int(np.argmax(excess))
            if excess[a] > 0.0 and (over is None or excess[a] > over[2] - over[3]):
                over = (ids[a], o.obstacle_id, float(rate[a]), float(guaranteed[a]))
    heights = [(s.height_above_home_m, s.vehicle_id) for s in vs
               if s.height_above_home_m is not None]
    low_m, low = min(heights) if heights else (None, None)
    high_m, high = max(heights, key=lambda x: (x[0], -x[1])) if heights else (None, None)
    return HealthLine(float(t_s), n + int(absent), sum(1 for s in vs if s.ok), lam,
                      min_pair_m, min_pair,
                      min_obs_m, min_obs, max_link_m, max_link, tuple(lost), closing_max, closing,
                      int(edges.sum()), tuple(s.vehicle_id for s in vs if s.on_hold), low_m, low,
                      max_link_comm_m=max_link_comm, closing_over=over,
                      highest_height_m=high_m, highest_height=high,
                      nearest_ceiling=nearest_ceiling(vs, lim))


def nearest_ceiling(vs: list[VehicleSample], lim: Limits) -> tuple | None:
    """(vehicle id, height above home, ceiling, source) of the vehicle with the least
    relative room under its own ceiling (its status's; else the config's); None: none."""
    best = None
    for s in vs:
        top = s.max_height_m if s.max_height_m is not None else lim.max_height_m
        if s.height_above_home_m is None or not top:
            continue
        source = s.ceiling_source if s.max_height_m is not None else CEILING_SOURCES[0]
        room = (top - s.height_above_home_m) / top
        if best is None or room < best[0]:
            best = (room, (s.vehicle_id, float(s.height_above_home_m), float(top), source))
    return None if best is None else best[1]


def _heard_pairs(vs: list[VehicleSample], i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Per pair (i, j): i hears j or j hears i; two vehicles whose heard sets are both
    unknown (None) count as hearing each other (geometry only)."""
    n = len(vs)
    pos = {s.vehicle_id: k for k, s in enumerate(vs)}
    hears = np.zeros((n, n), bool)
    for k, s in enumerate(vs):
        if s.heard:
            hears[k, [pos[h] for h in s.heard if h in pos]] = True
    unknown = np.array([s.heard is None for s in vs], bool)
    return (hears[i, j] | hears[j, i] | (unknown[i] & unknown[j])).reshape(-1)


@dataclass(frozen=True)
class Margins:
    pair: float | None       # (min pair - delta) / delta
    obstacle: float | None   # (min obstacle - delta_o) / delta_o
    link: float | None       # (Delta - max link) / Delta (a mixed fleet: that link's Delta_ij)
    floor: float | None = None  # (lowest height above home - min_height) / min_height
    ceiling: float | None = None  # (max_height - highest height above home) / max_height


def margins(line: HealthLine, lim: Limits) -> Margins:
    def rel(x, bound, sign):
        return None if x is None else sign * (x - bound) / bound
    return Margins(rel(line.min_pair_m, lim.delta_m, 1.0),
                   rel(line.min_obstacle_m, lim.delta_o_m, 1.0),
                   rel(line.max_link_m, line.max_link_comm_m or lim.comm_radius_m, -1.0),
                   None if not lim.min_height_m else rel(line.lowest_height_m, lim.min_height_m, 1.0),
                   None if line.nearest_ceiling is None
                   else rel(line.nearest_ceiling[1], line.nearest_ceiling[2], -1.0))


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
                                 f"{mg.link:.0%} of Delta = "
                                 f"{line.max_link_comm_m or lim.comm_radius_m:g} m"))
    if mg.floor is not None and mg.floor < f:
        out.append(Alert("floor", f"vehicle {line.lowest_height} at {line.lowest_height_m:.2f} m "
                                  f"above home: margin {mg.floor:.0%} of min_height_m = "
                                  f"{lim.min_height_m:g} m"))
    if mg.ceiling is not None and mg.ceiling < f:
        vid, h, top, source = line.nearest_ceiling
        out.append(Alert("ceiling", f"vehicle {vid} at {h:.2f} m above home: margin "
                                    f"{mg.ceiling:.0%} of its ceiling {source} = {top:g} m"))
    for a, b in line.lost_links:
        out.append(Alert(f"lost:{a}-{b}", f"initial link {a}-{b} lost (>= Delta)"))
    if line.lambda2 is not None and line.lambda2 <= 1e-9 and line.vehicles_total > 1:
        out.append(Alert("lambda2", "heard graph disconnected (lambda2 = 0)"))
    if line.closing_over is not None:
        a, o, rate, limit = line.closing_over
        out.append(Alert(f"closing:{o}", f"obstacle {o} closes on vehicle {a} at "
                                         f"{rate:.1f} m/s > the {limit:.1f} m/s it guarantees "
                                         f"delta_o against"))
    return tuple(out)


def to_swarm_health(line: HealthLine, lim: Limits, found: tuple[Alert, ...]) -> SwarmHealth:
    """The bus payload; what SwarmHealth has no field for goes as JSON in ``text``."""
    extra = {"max_link_m": _r(line.max_link_m), "max_link": line.max_link,
             "max_link_comm_m": line.max_link_comm_m,
             "min_pair": line.min_pair, "min_obstacle": line.min_obstacle,
             "max_closing_mps": _r(line.max_closing_mps), "heard_edges": line.heard_edges,
             "on_hold": list(line.on_hold),
             "lowest_height_m": _r(line.lowest_height_m), "lowest_height": line.lowest_height,
             "min_height_m": lim.min_height_m,
             "highest_height_m": _r(line.highest_height_m), "highest_height": line.highest_height,
             "max_height_m": (lim.max_height_m if line.nearest_ceiling is None
                              else line.nearest_ceiling[2]),
             "nearest_ceiling": line.nearest_ceiling,
             "delta_m": lim.delta_m, "comm_radius_m": lim.comm_radius_m,
             "delta_o_m": lim.delta_o_m, "envelope_mps": lim.envelope_mps,
             "alerts": [a.text for a in found]}
    if line.mission is not None:
        m = line.mission
        extra["mission"] = {k: m.get(k) for k in (
            "source", "progress_m", "length_m", "loop", "reference_enu_m", "tracking_error_m",
            "altitude_error_max_m", "altitude_error_vehicle", "end_s", "t_mission_s")}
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
