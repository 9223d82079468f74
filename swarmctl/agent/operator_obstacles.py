"""Operator-defined obstacles an agent treats like detected ones.

An operator obstacle is a sphere (centre path + radius) whose path is
evaluated in the agent's vehicle time from the moment it was added (or last
moved). Paths reuse ``swarmctl.domain.obstacles`` (constant velocity, waypoints).
The control law of the paper treats obstacles as points, so the agent is
given the point of the sphere's surface nearest to it (distance to it =
centre distance - radius) with the obstacle's velocity; a radius-0 obstacle
is exactly the paper's point obstacle. Only obstacles within the detection
range (``geometry.obstacle_detection_m`` or ``comm_radius_m``, measured to the
surface) are returned, as the bus would deliver a detected one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..domain.obstacles import ConstantVelocity, Waypoints
from .controller import HeardObstacle

MAX_OBSTACLES = 64
MAX_WAYPOINTS = 100
POS_LIMIT_M = 1.0e5
SPEED_LIMIT_MPS = 100.0
RADIUS_LIMIT_M = 1.0e3


class ObstacleCommandError(ValueError):
    """An obstacle command refused; the message says why."""


def _num(x, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ObstacleCommandError(f"{what} must be a finite number, got {x!r}")
    return float(x)


def _vec(x, what: str, limit: float) -> tuple:
    if not isinstance(x, (list, tuple)) or len(x) != 3:
        raise ObstacleCommandError(f"{what} must be [x, y, z]")
    v = tuple(_num(c, what) for c in x)
    if any(abs(c) > limit for c in v):
        raise ObstacleCommandError(f"{what}: |component| must be <= {limit:g}")
    return v


@dataclass(frozen=True)
class OperatorObstacle:
    obstacle_id: str
    path: object            # ConstantVelocity | Waypoints
    radius_m: float
    t0_s: float             # vehicle time the path starts at

    def state(self, t_s: float):
        """Centre position and velocity (ENU) at vehicle time ``t_s``."""
        return self.path.state(max(t_s - self.t0_s, 0.0))


def parse_path(args: dict):
    """A path from command args: ``position_m`` (+ ``velocity_mps``) or
    ``waypoints_m`` + ``speed_mps`` (+ ``loop``)."""
    if args.get("waypoints_m") is not None:
        pts = args["waypoints_m"]
        if not isinstance(pts, list) or not 1 <= len(pts) <= MAX_WAYPOINTS:
            raise ObstacleCommandError(f"waypoints_m must be a list of 1..{MAX_WAYPOINTS} points")
        points = tuple(_vec(p, f"waypoints_m[{k}]", POS_LIMIT_M) for k, p in enumerate(pts))
        speed = _num(args.get("speed_mps", 1.0), "speed_mps")
        if not 0.0 < speed <= SPEED_LIMIT_MPS:
            raise ObstacleCommandError(f"speed_mps must be in (0, {SPEED_LIMIT_MPS:g}]")
        return Waypoints(points, speed, bool(args.get("loop", False)))
    if args.get("position_m") is None:
        raise ObstacleCommandError("give position_m (with velocity_mps) or waypoints_m")
    p = _vec(args["position_m"], "position_m", POS_LIMIT_M)
    v = _vec(args.get("velocity_mps", [0.0, 0.0, 0.0]), "velocity_mps", SPEED_LIMIT_MPS)
    return ConstantVelocity(p, v)


class OperatorObstacles:
    """The operator obstacles one agent knows (``agent.extra_obstacles`` callable)."""

    def __init__(self, detection_range_m: float):
        self.detection_range_m = float(detection_range_m)
        self.obstacles: dict[str, OperatorObstacle] = {}

    def add(self, oid: str, args: dict, now_s: float) -> OperatorObstacle:
        if oid in self.obstacles:
            raise ObstacleCommandError(f"obstacle {oid} exists (use obstacle_move)")
        if len(self.obstacles) >= MAX_OBSTACLES:
            raise ObstacleCommandError(f"at most {MAX_OBSTACLES} operator obstacles")
        return self._put(oid, args, now_s, _num(args.get("radius_m", 0.0), "radius_m"))

    def move(self, oid: str, args: dict, now_s: float) -> OperatorObstacle:
        old = self._get(oid)
        radius = old.radius_m if args.get("radius_m") is None else _num(args["radius_m"], "radius_m")
        if all(args.get(k) is None for k in ("position_m", "waypoints_m", "velocity_mps")):
            return self._put_obstacle(OperatorObstacle(oid, old.path, radius, old.t0_s))
        if args.get("position_m") is None and args.get("waypoints_m") is None:
            p, _ = old.state(now_s)     # new velocity from where it is now
            args = {**args, "position_m": [float(x) for x in p]}
        return self._put(oid, args, now_s, radius)

    def remove(self, oid: str) -> OperatorObstacle:
        return self.obstacles.pop(self._get(oid).obstacle_id)

    def _get(self, oid: str) -> OperatorObstacle:
        if oid not in self.obstacles:
            known = ", ".join(sorted(self.obstacles)) or "none"
            raise ObstacleCommandError(f"no operator obstacle {oid} (known: {known})")
        return self.obstacles[oid]

    def _put(self, oid: str, args: dict, now_s: float, radius_m: float) -> OperatorObstacle:
        return self._put_obstacle(OperatorObstacle(oid, parse_path(args), radius_m, float(now_s)))

    def _put_obstacle(self, ob: OperatorObstacle) -> OperatorObstacle:
        if not 0.0 <= ob.radius_m <= RADIUS_LIMIT_M:
            raise ObstacleCommandError(f"radius_m must be in [0, {RADIUS_LIMIT_M:g}]")
        self.obstacles[ob.obstacle_id] = ob
        return ob

    def states(self, t_s: float) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
        """(id, centre, velocity, radius) of every operator obstacle at ``t_s``."""
        out = []
        for oid, ob in sorted(self.obstacles.items()):
            p, v = ob.state(t_s)
            out.append((oid, np.asarray(p, float), np.asarray(v, float), ob.radius_m))
        return out

    def heard(self, t_s: float, p_enu_m) -> list[HeardObstacle]:
        """What the agent at ``p_enu_m`` detects: nearest surface points within range."""
        me = np.asarray(p_enu_m, float)
        out = []
        for oid, c, v, r in self.states(t_s):
            off = me - c
            dist = float(np.linalg.norm(off))
            if dist - r >= self.detection_range_m:
                continue
            point = c if r <= 0.0 or dist <= 1e-9 else c + off * (min(r, dist) / dist)
            out.append(HeardObstacle(oid, point, v))
        return out

    def __call__(self, agent, t_s: float, p_enu_m) -> list[HeardObstacle]:
        return self.heard(t_s, p_enu_m)


def registry(agent) -> OperatorObstacles:
    """The agent's operator obstacles, installed as ``agent.extra_obstacles`` on first use."""
    reg = agent.extra_obstacles
    if not isinstance(reg, OperatorObstacles):
        geo = agent.cfg.geometry
        reg = OperatorObstacles(geo.obstacle_detection_m or geo.comm_radius_m)
        agent.extra_obstacles = reg
    return reg


__all__ = ["ObstacleCommandError", "OperatorObstacle", "OperatorObstacles", "parse_path",
           "registry"]
