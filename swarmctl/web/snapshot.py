"""What the live page shows at one instant: ``live_snapshot(...) -> dict`` (pure, no I/O).

Schema ``swarmctl.live/1`` (JSON-ready: plain dicts, lists, floats, ints, str, bool,
``None`` where a number is not known or not finite)::

    {"schema": "swarmctl.live/1", "t_s": float, "source": str, "swarm": str,
     "limits": {"delta_m", "delta_o_m", "Delta_m", "eps_m", "alert_fraction"},
     "vehicles": [{"id", "p_enu_m": [e, n, u], "v_enu_mps": [e, n, u], "yaw_enu_rad",
                   "phase", "mode", "armed", "ok", "on_hold", "heard": [ids],
                   "link_ages_s": {"<id>": s}, "hover_estimate", "height_above_home_m"}],
     "links": [{"a", "b", "d_m", "margin_m", "margin", "initial"}],    # heard edges
     "lost_links": [[a, b]],                 # initial links at or beyond Delta
     "obstacles": [{"id", "p_enu_m", "v_enu_mps", "radius_m", "surface_m"}],
     "targets": {"desired_m": [{"a", "b", "d_m"}] | float | None,
                 "routes": [{"id", "points_enu_m": [[e, n, u]], "loop"}]},
     "mission": {"t_mission_s", "source", "reference_enu_m", "progress_m", "length_m",
                 "loop", "centroid_enu_m", "tracking_error_m", "altitude_error_max_m",
                 "altitude_error_vehicle"} | None,
     "health": {"lambda2", "vehicles_total", "vehicles_ok", "heard_edges",
                "min_pair": {"m", "pair", "margin"}, "min_obstacle": {...},
                "max_link": {...}, "max_closing_mps"},
     "alerts": [{"key", "text"}]}

Links are the edges of the *heard* graph of (6): i-j when i hears j or j hears i
(``heard`` of the vehicle samples; ``None`` on both sides: by geometry only) and
delta + eps < ||p_i - p_j|| < Delta_ij - eps. ``margin_m = Delta_ij - d`` and ``margin =
(Delta_ij - d) / Delta_ij``, the link margin of the health line (``swarmctl.monitor.margins``).
The health values are the monitor's ``health_line`` (one implementation): pass the
``line`` you computed, or let this function compute it from the same samples.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from ..monitor import (Alert, HealthLine, Limits, ObstacleSample, VehicleSample, alerts as
                       _alerts_of, health_line, margins)

SCHEMA = "swarmctl.live/1"


def live_snapshot(*, t_s: float, vehicles: Iterable[VehicleSample | Mapping],
                  limits: Limits, obstacles: Iterable[ObstacleSample | Mapping] = (),
                  details: Mapping[int, Mapping] | None = None,
                  line: HealthLine | None = None,
                  alerts: Iterable[Alert | str | Mapping] | None = None,
                  desired_m: float | Mapping | None = None,
                  routes: Iterable = (), mission: Mapping | None = None, swarm: str = "",
                  source: str = "live") -> dict:
    """The page's view of the swarm at time ``t_s`` (seconds, the monitor's clock).

    Keyword arguments (plain types; samples are ``swarmctl.monitor`` dataclasses or
    mappings with the same field names):

    * ``vehicles``: ``VehicleSample`` (vehicle_id, p_enu_m, v_enu_mps, heard, ok,
      on_hold, height_above_home_m). A mapping may also carry the ``details`` keys.
    * ``limits``: the config's ``Limits`` (delta, Delta, delta_o, eps, initial links).
    * ``obstacles``: ``ObstacleSample`` (obstacle_id, p_enu_m, v_enu_mps, radius_m).
    * ``details``: per vehicle id, what the status line knows beyond the sample:
      ``yaw_enu_rad`` (heading, from east counter-clockwise), ``phase``, ``mode``,
      ``armed``, ``link_ages_s`` ({heard id: s}), ``hover_estimate`` (throttle 0-1).
    * ``line`` / ``alerts``: the monitor's health line and active alerts; computed here
      from the samples when ``None`` (``swarmctl.monitor.health_line`` / ``alerts``).
    * ``desired_m``: the d_ij in force: one float for all pairs, a mapping
      {(a, b): d} (or {"a-b": d}), or an (N, N) array in the order of ``vehicles``.
    * ``routes``: the route of the virtual leader r(t) as polylines
      (``{"id", "points_enu_m", "loop"}``); passed through as given.
    * ``mission``: ``monitor.mission.MissionSample.as_dict()`` (r(t) now, route progress,
      the centroid and its tracking error); None: no mission followed.
    """
    extras: dict[int, dict] = {}
    vs = []
    for v in vehicles:
        s, extra = _vehicle(v)
        vs.append(s)
        extras[s.vehicle_id] = {**extra, **dict((details or {}).get(s.vehicle_id, {}))}
    vs.sort(key=lambda s: s.vehicle_id)
    obs = [_obstacle(o) for o in obstacles]
    if line is None:
        line = health_line(t_s, vs, obs, limits)
    found = _alerts_of(line, limits) if alerts is None else alerts
    ids = [s.vehicle_id for s in vs]
    n = len(vs)
    p = np.array([s.p_enu_m for s in vs], float).reshape(n, 3)
    v = np.array([s.v_enu_mps for s in vs], float).reshape(n, 3)
    links = _links(vs, p, limits)
    mg = margins(line, limits)
    p_out, v_out = _rows(p, 3), _rows(v, 3)
    out_v = []
    for k, s in enumerate(vs):
        extra = extras[s.vehicle_id]
        ages = extra.get("link_ages_s") or {}
        out_v.append({
            "id": s.vehicle_id, "p_enu_m": p_out[k], "v_enu_mps": v_out[k],
            "yaw_enu_rad": _num(extra.get("yaw_enu_rad")),
            "phase": str(extra.get("phase", "")), "mode": str(extra.get("mode", "")),
            "armed": None if extra.get("armed") is None else bool(extra["armed"]),
            "ok": bool(s.ok), "on_hold": bool(s.on_hold),
            "heard": sorted(int(h) for h in s.heard) if s.heard is not None else None,
            "link_ages_s": {str(a): _num(b, 3) for a, b in sorted(ages.items(), key=_idkey)},
            "hover_estimate": _num(extra.get("hover_estimate"), 4),
            "height_above_home_m": _num(s.height_above_home_m, 3),
        })
    return {
        "schema": SCHEMA, "t_s": _num(t_s, 3), "source": str(source), "swarm": str(swarm),
        "limits": {"delta_m": limits.delta_m, "delta_o_m": limits.delta_o_m,
                   "Delta_m": limits.comm_radius_m, "eps_m": limits.eps_m,
                   "alert_fraction": limits.alert_fraction},
        "vehicles": out_v,
        "links": links,
        "lost_links": [list(e) for e in line.lost_links],
        "obstacles": [_obstacle_out(o, p) for o in obs],
        "targets": {"desired_m": _desired(desired_m, ids), "routes": list(routes)},
        "mission": None if mission is None else _mission(mission),
        "health": {
            "lambda2": _num(line.lambda2, 6), "vehicles_total": line.vehicles_total,
            "vehicles_ok": line.vehicles_ok, "heard_edges": line.heard_edges,
            "on_hold": list(line.on_hold),
            "min_pair": _extreme(line.min_pair_m, line.min_pair, mg.pair),
            "min_obstacle": _extreme(line.min_obstacle_m, line.min_obstacle, mg.obstacle),
            "max_link": _extreme(line.max_link_m, line.max_link, mg.link),
            # heights above home against the floor and against each vehicle's own ceiling
            "floor": {**_extreme(line.lowest_height_m, None if line.lowest_height is None
                                 else (line.lowest_height,), mg.floor),
                      "limit_m": limits.min_height_m},
            "ceiling": _ceiling_out(line, mg),
            "max_closing_mps": _num(line.max_closing_mps, 3),
        },
        "alerts": [_alert(a) for a in found],
    }


def _links(vs, p: np.ndarray, lim: Limits) -> list[dict]:
    """Edges of the heard graph of (6), vectorised over all pairs."""
    n = len(vs)
    if n < 2:
        return []
    pos = {s.vehicle_id: k for k, s in enumerate(vs)}
    rows, cols = [], []
    for k, s in enumerate(vs):
        for h in s.heard or ():
            c = pos.get(h)
            if c is not None:
                rows.append(k)
                cols.append(c)
    hears = np.zeros((n, n), bool)
    hears[rows, cols] = True
    unknown = np.array([s.heard is None for s in vs])
    i, j = np.triu_indices(n, k=1)
    heard = hears[i, j] | hears[j, i] | (unknown[i] & unknown[j])
    d = np.linalg.norm(p[i] - p[j], axis=1)
    ids = np.array([s.vehicle_id for s in vs])
    comm = lim.pair_comm_m(ids[i], ids[j])        # Delta_ij (a mixed fleet's per pair)
    band = (d > lim.delta_m + lim.eps_m) & (d < comm - lim.eps_m)
    m = np.flatnonzero(heard & band)
    ia, ib = ids[i[m]], ids[j[m]]
    a, b = np.minimum(ia, ib).tolist(), np.maximum(ia, ib).tolist()
    big = comm[m]
    dm = d[m]
    return [{"a": x, "b": y, "d_m": e, "margin_m": f, "margin": g, "initial": (x, y) in lim.linked}
            for x, y, e, f, g in zip(a, b, np.round(dm, 3).tolist(),
                                     np.round(big - dm, 3).tolist(),
                                     np.round((big - dm) / big, 4).tolist())]


_V_FIELDS = ("vehicle_id", "p_enu_m", "v_enu_mps", "heard", "ok", "on_hold",
             "height_above_home_m", "guaranteed_obstacle_mps", "max_height_m", "ceiling_source")


def _vehicle(v) -> tuple[VehicleSample, dict]:
    if isinstance(v, VehicleSample):
        return v, {}
    kw = {k: v[k] for k in _V_FIELDS if k in v}
    if "vehicle_id" not in kw and "id" in v:
        kw["vehicle_id"] = v["id"]
    kw["vehicle_id"] = int(kw["vehicle_id"])
    if kw.get("heard") is not None:
        kw["heard"] = frozenset(int(h) for h in kw["heard"])
    return VehicleSample(**kw), {k: x for k, x in v.items() if k not in _V_FIELDS + ("id",)}


def _obstacle(o) -> ObstacleSample:
    if isinstance(o, ObstacleSample):
        return o
    oid = o.get("obstacle_id", o.get("id"))
    return ObstacleSample(str(oid), tuple(o["p_enu_m"]), tuple(o.get("v_enu_mps", (0, 0, 0))),
                          float(o.get("radius_m", 0.0)))


def _obstacle_out(o: ObstacleSample, p: np.ndarray) -> dict:
    c = np.asarray(o.p_enu_m, float)
    surf = (np.linalg.norm(p - c, axis=1) - o.radius_m) if len(p) else np.array([])
    return {"id": str(o.obstacle_id), "p_enu_m": _vec(o.p_enu_m), "v_enu_mps": _vec(o.v_enu_mps),
            "radius_m": _num(o.radius_m, 3),
            "surface_m": _num(float(surf.min()) if surf.size else None, 3)}


def _desired(desired, ids) -> list | float | None:
    if desired is None:
        return None
    if isinstance(desired, (int, float)):
        return _num(desired, 3)
    out = []
    if isinstance(desired, Mapping):
        for key, d in desired.items():
            a, b = (int(x) for x in (key.split("-") if isinstance(key, str) else key))
            out.append({"a": min(a, b), "b": max(a, b), "d_m": _num(d, 3)})
    else:
        arr = np.asarray(desired, float)
        i, j = np.triu_indices(len(ids), k=1)
        for a, b in zip(i, j):
            out.append({"a": ids[a], "b": ids[b], "d_m": _num(arr[a, b], 3)})
    return sorted(out, key=lambda e: (e["a"], e["b"]))


def _mission(m: Mapping) -> dict:
    vec = lambda v: None if v is None else _vec(v)     # noqa: E731
    return {"t_mission_s": _num(m.get("t_mission_s")), "source": str(m.get("source", "")),
            "reference_enu_m": vec(m.get("reference_enu_m")),
            "progress_m": _num(m.get("progress_m"), 2), "length_m": _num(m.get("length_m"), 2),
            "loop": bool(m.get("loop", False)), "centroid_enu_m": vec(m.get("centroid_enu_m")),
            "tracking_error_m": _num(m.get("tracking_error_m")),
            "altitude_error_max_m": _num(m.get("altitude_error_max_m")),
            "altitude_error_vehicle": m.get("altitude_error_vehicle")}


def _extreme(x, pair, margin) -> dict:
    return {"m": _num(x, 3), "pair": None if pair is None else [_id(e) for e in pair],
            "margin": _num(margin, 4)}


def _ceiling_out(line, mg) -> dict:
    near = line.nearest_ceiling
    if near is None:
        return {**_extreme(None, None, None), "limit_m": None, "source": None}
    vid, h, top, source = near
    return {**_extreme(h, (vid,), mg.ceiling), "limit_m": _num(top, 3), "source": source}


def _alert(a) -> dict:
    if isinstance(a, Alert):
        return {"key": a.key, "text": a.text}
    if isinstance(a, Mapping):
        return {"key": str(a.get("key", "")), "text": str(a.get("text", ""))}
    return {"key": "", "text": str(a)}


def _id(x):
    return int(x) if isinstance(x, (int, np.integer)) else str(x)


def _idkey(kv):
    try:
        return (0, int(kv[0]))
    except (TypeError, ValueError):
        return (1, str(kv[0]))


def _num(x, nd: int = 3):
    if x is None:
        return None
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return round(f, nd) if f - f == 0 else None     # f - f: NaN for NaN and +-inf


def _rows(a: np.ndarray, nd: int) -> list:
    """(N, 3) array -> rows of rounded floats, None where not finite (JSON has no NaN)."""
    r = np.round(a, nd)
    if np.isfinite(r).all():
        return r.tolist()
    return [[x if math.isfinite(x) else None for x in row] for row in r.tolist()]


def _vec(v) -> list:
    return [_num(x, 3) for x in v]


__all__ = ["SCHEMA", "live_snapshot"]
