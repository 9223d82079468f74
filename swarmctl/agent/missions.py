"""The virtual leader's commands as one agent plans them: a ``formation_goto`` /
``formation_route`` / ``formation_velocity`` / ``formation_stop_mission`` request -> the
Route of r(t) (swarmctl/control/reference.py) that every agent builds alike from the same
request, the same commands before it and the same clock; and ``ReferenceSchedule``, which
Route is in force when on the mission clock.

Replacing a reference that still moves (a loop, a route under way): the new Route starts
where the one in force is at the command's start time, at its velocity then, and brakes in
a straight line at the reference's acceleration bound to rest before it flies its own
waypoints (a stop: none), so r and r' never step (docs/paper-mapping.md item 24). Until
that start the reference in force flies on; every agent switches at the same mission time.
"""
from __future__ import annotations

import math

import numpy as np

from ..config import ScenarioCfg
from .reconfigure import FormationError

DEFAULT_SPEED_MPS = 5.0


class ReferenceSchedule:
    """The operator's Route in force on the mission clock (None: the config's reference),
    and those installed to take over later, each at its start."""

    def __init__(self):
        self.active = None
        self.pending: list = []          # [(mission time, Route)], by start

    def now(self, t_s: float):
        """The Route in force at mission time ``t_s`` (the clock only moves on: one whose
        start has come takes over for good)."""
        while self.pending and self.pending[0][0] <= t_s:
            self.active = self.pending.pop(0)[1]
        return self.active

    def at(self, t_s: float):
        """The Route in force at mission time ``t_s`` (now or later), nothing changed."""
        ref = self.active
        for t, r in self.pending:
            if t <= t_s:
                ref = r
        return ref

    def set(self, route) -> None:
        """``route`` in force at once (nothing pending)."""
        self.active, self.pending = route, []

    def install(self, route, t_start_s: float) -> None:
        """``route`` in force from ``t_start_s`` on; it replaces any installed to start at or
        after it."""
        self.pending = [(t, r) for t, r in self.pending if t < t_start_s]
        self.pending.append((float(t_start_s), route))

    def installed_after(self, t_s: float) -> bool:
        return any(t > t_s for t, _ in self.pending)


class AlreadyThere(FormationError):
    """A move that would not move: the reference already rests on the goal (the message
    starts "already ...": the operator's repeat of a command, exit 0)."""


ALREADY_THERE_M = 0.01     # a goal this close to where r(t) rests is where it is
REST_MPS = 1e-6            # r'(t) below this: at rest


def reference_at_start(cfg: ScenarioCfg, controller, args: dict, delay_s: float):
    """(mission time t0 the command starts at, r(t0), r'(t0)) of the reference in force
    then (every agent: the same commands, the same clock, the same state), or, without
    one, the request's ``from_m`` (the centroid the operator saw) at rest."""
    t0 = controller.mission_time_s + delay_s
    state = controller.reference_state(t0)
    if state is None:
        if args.get("from_m") is None:
            raise FormationError("no reference in force: give from_m (the formation's centroid)")
        return t0, np.asarray(args["from_m"], float), np.zeros(3)
    start, vel, _ = state
    vel = np.asarray(vel, float)
    if np.linalg.norm(vel) <= REST_MPS:
        vel = np.zeros(3)
    return t0, np.asarray(start, float), vel


def route_points(start_enu_m, points, loop: bool, what: str) -> list[tuple]:
    """The waypoints a route flies from ``start_enu_m`` (where r(t) comes to rest): a first
    point there already is dropped (the formation is there), and for a loop a last point
    repeating the first (the loop closes by itself); two consecutive points that coincide
    are refused, naming them (1-based, as given)."""
    pts = [tuple(float(x) for x in pt) for pt in points]
    if loop and len(pts) > 2 and math.dist(pts[0], pts[-1]) < ALREADY_THERE_M:
        pts = pts[:-1]
    for k in range(1, len(pts)):
        if math.dist(pts[k - 1], pts[k]) < ALREADY_THERE_M:
            raise FormationError(f"{what}: waypoints {k} and {k + 1} coincide at "
                                 f"({', '.join(f'{x:g}' for x in pts[k])}): drop one")
    while pts and math.dist(pts[0], start_enu_m) < ALREADY_THERE_M and not loop:
        pts = pts[1:]
    return pts


def plan_reference(cfg: ScenarioCfg, controller, command: str, args: dict, delay_s: float):
    """A ``formation_goto`` / ``formation_route`` / ``formation_velocity`` request -> the
    Route of r(t) every agent builds alike (swarmctl/control/reference.py), starting
    ``delay_s`` of mission time from now where the reference in force is then.

    The start is where the current reference will be (the same for every agent: the same
    commands, the same clock), or the request's ``from_m`` (the centroid the operator saw)
    when the config defines no reference. A reference still moving then is replaced there:
    the new route brakes it in a straight line to rest (r and r' continuous) and flies on
    from that point. Speeds above the safety layer's limit are refused. Raises
    ``FormationError`` (``AlreadyThere``: a goto to where r(t) already rests)."""
    from ..control.reference import (ReferenceError, Route, brake_to_rest, check_speed,
                                     velocity_route)
    from ..domain.mission import limits_of
    lim = limits_of(cfg)
    t0, start, vel = reference_at_start(cfg, controller, args, delay_s)
    level = controller.mission is not None and controller.mission.params.level
    try:
        if command == "formation_velocity":
            v_cmd = np.asarray(args["velocity_mps"], float)
            if level:
                v_cmd[2] = 0.0
            check_speed(float(np.linalg.norm(v_cmd)), lim)
            return velocity_route(tuple(start), v_cmd, float(args["duration_s"]), t0,
                                  lim.accel_max_mps2, tuple(vel))
        loop = bool(args.get("loop", False))
        stop, _ = brake_to_rest(start, vel, lim.accel_max_mps2)
        raw = [args["goal_m"]] if command == "formation_goto" else args["waypoints_m"]
        name = command.removeprefix("formation_")
        pts = route_points(stop, raw, loop, name)
        speed = float(args.get("speed_mps") or min(DEFAULT_SPEED_MPS, lim.speed_max_mps))
        check_speed(speed, lim)
        if not pts and not vel.any():
            raise AlreadyThere(f"already at the goal: the reference rests at "
                               f"({', '.join(f'{x:.2f}' for x in stop)}) m")
        return Route(tuple(start), tuple(pts), speed, t0, loop, lim.accel_max_mps2, tuple(vel))
    except ReferenceError as exc:
        raise FormationError(f"{exc}") from None


def plan_stop(cfg: ScenarioCfg, controller, args: dict, delay_s: float):
    """``formation_stop_mission``: the Route that ends the mission in force ``delay_s`` of
    mission time from now: r(t) brakes from its state then, in a straight line, to rest
    and holds there (no jump: r and r' continuous). None: nothing to stop (no reference,
    or one at rest with nothing installed to start later)."""
    from ..control.reference import Route
    from ..domain.mission import limits_of
    lim = limits_of(cfg)
    t0 = controller.mission_time_s + delay_s
    if controller.reference_state(t0) is None:
        return None
    t0, start, vel = reference_at_start(cfg, controller, args, delay_s)
    active = controller.references.at(t0)
    if active is None:
        plan = controller.mission
        active = plan.route if plan is not None and plan.route is not None else None
    moving_later = active is not None and active.end_s > t0 + 1e-9
    if not vel.any() and not moving_later and not controller.references.installed_after(t0):
        return None
    return Route(tuple(start), (), min(DEFAULT_SPEED_MPS, lim.speed_max_mps), t0, False,
                 lim.accel_max_mps2, tuple(vel))


__all__ = ["ALREADY_THERE_M", "AlreadyThere", "DEFAULT_SPEED_MPS", "ReferenceSchedule",
           "plan_reference", "plan_stop", "reference_at_start", "route_points"]
