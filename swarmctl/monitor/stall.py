"""Missions that do not arrive: the ``mission_stalled`` rule (pure: no I/O, no clock).

A route (an operator ``formation goto | route | velocity``, or the config's own non-loop
route) has an expected end: the mission time at which r(t) comes to rest on the goal
(``Route.end_s``). Once ``settle_s`` has passed beyond it, the centroid is expected within
``arrival_tolerance_m`` of r(t) = the goal: max(``tolerance_min_m``, ``tolerance_fraction``
of the route's length). A line past that instant with the centroid farther is a stalled
mission; the alert clears on the first line with the centroid within the tolerance (the
alert state is edge-triggered: ``monitor.state.AlertState``), or when a new route starts
(its own end is ahead).

What holds the formation back, when the samples show it (``stall_constraints``):

* floor: a vehicle whose height above home is within ``floor_band_m`` of where the safety
  layer's floor barrier stops it (``mission.min_height_m`` + ``Limits.floor_barrier_m``),
  or lower, while r(t) is below the centroid;
* hold: a vehicle on hold (it keeps its place; the law keeps the others linked to it);
* not flying: a vehicle failed or without its autopilot link;
* obstacle: an obstacle (heard or operator) whose surface is within d_o
  (``geometry.obstacle_active_m``, where its repulsion starts) of a vehicle.

Loops have no end and the config's hold has no route: neither is judged.
"""
from __future__ import annotations

import math

import numpy as np

from ..domain.mission import RULE, StallRule, arrival_tolerance_m
from .health import Alert, Limits, ObstacleSample, VehicleSample

STALL_KEY = "mission_stalled"


def judged(end_s: float | None) -> bool:
    """A route with a finite expected end (not a loop, not the config's hold)."""
    return end_s is not None and math.isfinite(end_s)


def is_stalled(t_mission_s: float, end_s: float | None, length_m: float,
               tracking_error_m: float | None, rule: StallRule = RULE) -> bool:
    """Past the route's end plus the settle time with the centroid beyond the tolerance."""
    if not judged(end_s) or tracking_error_m is None:
        return False
    return (t_mission_s >= end_s + rule.settle_s
            and tracking_error_m > arrival_tolerance_m(length_m, rule))


def stall_constraints(vehicles: list[VehicleSample], obstacles: list[ObstacleSample],
                      lim: Limits, reference_below_centroid: bool = True,
                      rule: StallRule = RULE) -> tuple[str, ...]:
    """The constraints the samples show holding the formation, one text each (vehicle
    id order; empty: none seen)."""
    out = []
    vs = sorted(vehicles, key=lambda s: s.vehicle_id)
    floor = lim.min_height_m
    for s in vs:
        if s.on_hold:
            out.append(f"vehicle {s.vehicle_id} on hold")
        elif not s.ok:
            out.append(f"vehicle {s.vehicle_id} not flying its part (failed or link lost)")
        elif (floor and reference_below_centroid and s.height_above_home_m is not None
              and s.height_above_home_m - floor <= lim.floor_barrier_m + rule.floor_band_m):
            out.append(f"vehicle {s.vehicle_id} at its floor ({s.height_above_home_m:.1f} m "
                       f"above home, min_height_m = {floor:g} m)")
    d_o = lim.obstacle_active_m
    if d_o and vs:
        p = np.array([s.p_enu_m for s in vs], float).reshape(-1, 3)
        for o in sorted(obstacles, key=lambda o: o.obstacle_id):
            surface = np.linalg.norm(p - np.asarray(o.p_enu_m, float), axis=1) - o.radius_m
            k = int(np.argmin(surface))
            if surface[k] < d_o:
                out.append(f"obstacle {o.obstacle_id} {surface[k]:.1f} m from vehicle "
                           f"{vs[k].vehicle_id} (within d_o = {d_o:g} m)")
    return tuple(out)


def stall_alert(mission: dict | None, vehicles: list[VehicleSample],
                obstacles: list[ObstacleSample], lim: Limits,
                rule: StallRule = RULE) -> Alert | None:
    """The ``mission_stalled`` alert of one health line (``mission``: its
    ``MissionSample.as_dict()``; None: no mission followed)."""
    if mission is None:
        return None
    t, end = mission.get("t_mission_s"), mission.get("end_s")
    err, length = mission.get("tracking_error_m"), mission.get("length_m") or 0.0
    if t is None or not is_stalled(t, end, length, err, rule):
        return None
    ref, c = mission.get("reference_enu_m"), mission.get("centroid_enu_m")
    below = ref is None or c is None or ref[2] < c[2]
    why = stall_constraints(vehicles, obstacles, lim, below, rule)
    held = ("held by " + "; ".join(why)) if why else \
        "no constraint seen (no vehicle at its floor or on hold, no obstacle within d_o)"
    return Alert(STALL_KEY, f"mission stalled: centroid {err:.1f} m from the goal "
                            f"(tolerance {arrival_tolerance_m(length, rule):.1f} m) "
                            f"{t - end:.0f} s after the route's expected end; {held}")


def mission_outcomes(rows: list[dict], rule: StallRule = RULE) -> list[dict]:
    """Each mission of the health lines' mission rows (``MissionSample.as_dict()`` + t_s),
    in order: a new one where the route changes (source, length or end). Per mission:
    ``arrived`` (True: at its last line the route had ended and the centroid was within
    the tolerance; False: it had not; None: a loop or the config's hold, never judged),
    its final tracking error, and whether it was ever seen stalled."""
    out: list[dict] = []
    key = None
    for r in rows:
        k = (r.get("source"), r.get("length_m"), r.get("end_s"))
        if k != key:
            key = k
            out.append({"source": k[0], "length_m": k[1], "end_s": k[2], "stalled": False,
                        "_last": r})
        m = out[-1]
        m["_last"] = r
        m["stalled"] = m["stalled"] or is_stalled(r["t_mission_s"], r.get("end_s"),
                                                  r.get("length_m") or 0.0,
                                                  r.get("tracking_error_m"), rule)
    for m in out:
        last = m.pop("_last")
        err, end = last.get("tracking_error_m"), m["end_s"]
        tol = arrival_tolerance_m(m["length_m"] or 0.0, rule)
        m["tolerance_m"] = round(tol, 2)
        m["tracking_error_final_m"] = err
        m["arrived"] = (None if not judged(end) else
                        bool(err is not None and last["t_mission_s"] >= end and err <= tol))
    return out


__all__ = ["RULE", "STALL_KEY", "StallRule", "arrival_tolerance_m", "is_stalled",
           "mission_outcomes", "stall_alert", "stall_constraints"]
