"""The mission as the monitor follows it: the virtual leader r(t) in force, route progress
and the centroid's tracking error (docs/paper-mapping.md item 24).

Every agent computes r(t) from the same time-stamped command; the monitor computes the same
r(t) with the same pure code (``control.reference``: ``Route.state``, ``Hold``) from what the
agents publish in their statuses: the vehicle time at which each agent's mission clock read 0
(``mission_origin_s``) and the operator route in force on that clock (``route``, the route's
``spec``: start, waypoints, speed, start time, loop, acceleration), or, when an agent flies
the config's reference, the config's plan (``domain.mission.plan``). A route the statuses
carry is the one the agents resolved from the command (its start where the previous r(t)
was, its start time on their clock), so the monitor needs neither the agents' state nor the
command's arrival time, and a monitor started after the command still knows it.

``mission_view(reference, t_mission_s, vehicles, level)`` is the pure part: r(t), the arc
length r has flown of the route's length, the centroid of the vehicle samples and
|centroid - r| (the report's tracking error), and in level flight the largest |z_i - r_z|.
"""
from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ..control.reference import ReferenceError, route_from_spec
from ..domain.mission import plan as mission_plan


@dataclass(frozen=True)
class MissionSample:
    """What the health line carries of the mission at one instant."""

    t_mission_s: float
    source: str                      # "route" (operator command), "config" or "hold"
    reference_enu_m: tuple
    progress_m: float                # arc length r(t) has flown
    length_m: float                  # the route's length (a loop: lead-in + one lap)
    loop: bool
    centroid_enu_m: tuple | None     # of the vehicles in the line (None: none)
    tracking_error_m: float | None   # |centroid - r(t)|
    altitude_error_max_m: float | None = None   # level flight: max |z_i - r_z|
    altitude_error_vehicle: int | None = None
    end_s: float | None = None       # mission time r(t) comes to rest on the goal (None: a
                                     # loop or a hold, no end)

    def as_dict(self) -> dict:
        r3 = lambda v: None if v is None else [round(float(x), 3) for x in v]   # noqa: E731
        r = lambda x, nd=3: None if x is None else round(float(x), nd)          # noqa: E731
        return {"t_mission_s": r(self.t_mission_s), "source": self.source,
                "reference_enu_m": r3(self.reference_enu_m), "progress_m": r(self.progress_m, 2),
                "length_m": r(self.length_m, 2), "loop": self.loop,
                "centroid_enu_m": r3(self.centroid_enu_m),
                "tracking_error_m": r(self.tracking_error_m),
                "altitude_error_max_m": r(self.altitude_error_max_m),
                "altitude_error_vehicle": self.altitude_error_vehicle,
                "end_s": r(self.end_s)}


def mission_view(reference, t_mission_s: float, vehicles, level: bool = False,
                 source: str = "config") -> MissionSample:
    """The mission at mission time ``t_mission_s`` for ``reference`` (a ``Route`` or ``Hold``
    of ``control.reference``) and the vehicle samples (``p_enu_m``, ``vehicle_id``)."""
    r = np.asarray(reference.state(t_mission_s)[0], float)
    vs = list(vehicles)
    c = err = alt = alt_v = None
    if vs:
        p = np.array([s.p_enu_m for s in vs], float).reshape(-1, 3)
        c = p.mean(axis=0)
        err = float(np.linalg.norm(c - r))
        if level:
            dz = np.abs(p[:, 2] - r[2])
            k = int(np.argmax(dz))
            alt, alt_v = float(dz[k]), vs[k].vehicle_id
        c = tuple(float(x) for x in c)
    end = float(getattr(reference, "end_s", math.inf))
    return MissionSample(float(t_mission_s), source, tuple(float(x) for x in r),
                         float(reference.progress_m(t_mission_s)), float(reference.length_m),
                         bool(reference.loop), c, err, alt, alt_v,
                         end if math.isfinite(end) else None)


class MissionTracker:
    """The reference in force as the agents report it, for ``swarmctl monitor``.

    ``take(statuses)`` with the fresh statuses (vehicle id -> ``VehicleStatus``);
    ``sample(vehicles, state_t_s)`` the mission at the vehicle time of the states used
    (None: no reference configured nor commanded, or no agent engaged yet)."""

    def __init__(self, cfg):
        self.plan = mission_plan(cfg)
        self.level = self.plan is not None and self.plan.params.level
        self.origin_s: float | None = None
        self.route = None
        self.bad_routes = 0                          # statuses whose route would not build
        self._routes: dict[str, object] = {}         # spec text -> Route (built once)

    @property
    def reference(self):
        """The Route / Hold in force (None: none)."""
        if self.route is not None:
            return self.route
        if self.plan is None:
            return None
        return self.plan.route or self.plan.hold

    def take(self, statuses: dict) -> None:
        origins = sorted(float(st.mission_origin_s) for st in statuses.values()
                         if st.mission_origin_s is not None and st.state == "formation")
        if not origins:
            origins = sorted(float(st.mission_origin_s) for st in statuses.values()
                             if st.mission_origin_s is not None)
        if origins:
            self.origin_s = origins[len(origins) // 2]   # the agents engage frames apart
        flying = [st for st in statuses.values() if st.mission_origin_s is not None]
        if not flying:
            return
        # the route most agents report (all of them, once the command reached every agent)
        votes = Counter(json.dumps(st.route, sort_keys=True) if st.route is not None else ""
                        for st in flying)
        key = max(votes.items(), key=lambda kv: (kv[1], kv[0]))[0]
        if not key:
            self.route = None
            return
        route = self._routes.get(key)
        if route is None:
            try:
                route = route_from_spec(json.loads(key))
            except (ReferenceError, KeyError, TypeError, ValueError):
                self.bad_routes += 1
                return
            if len(self._routes) < 64:
                self._routes[key] = route
        self.route = route

    def sample(self, vehicles, state_t_s: dict) -> MissionSample | None:
        ref = self.reference
        if ref is None or self.origin_s is None:
            return None
        times = [state_t_s[s.vehicle_id] for s in vehicles if s.vehicle_id in state_t_s]
        if not times:
            return None
        t = float(np.mean(times)) - self.origin_s
        if not math.isfinite(t):
            return None
        src = "route" if self.route is not None else (
            "config" if self.plan.route is not None else "hold")
        return mission_view(ref, t, vehicles, self.level, src)

    def points_enu_m(self, step_m: float = 5.0) -> np.ndarray | None:
        """The reference's path as a polyline (None: no reference)."""
        ref = self.reference
        return None if ref is None else ref.points_enu_m(step_m)


__all__ = ["MissionSample", "MissionTracker", "mission_view"]
