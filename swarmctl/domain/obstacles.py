"""Moving obstacles: constant velocity, the paper's rotating velocity, waypoints.

Each path is a pure function of time returning position and velocity (ENU).
``states_at(t)`` is the one implementation of each path, vectorised over an
array of times ((T,) -> (T,3), (T,3)); ``state(t)`` is its scalar form.
``build_obstacles`` turns a config's obstacles into them: the simulator and
the bridge move the scenario's obstacles along these paths, an agent those an
operator adds.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import ObstacleCfg, ScenarioCfg


def _scalar(states_at, t_s: float):
    p, v = states_at(np.array([float(t_s)]))
    return p[0], v[0]


@dataclass(frozen=True)
class ConstantVelocity:
    start_enu_m: tuple
    velocity_enu_mps: tuple

    def states_at(self, t_s):
        t = np.asarray(t_s, float).reshape(-1, 1)
        p0 = np.asarray(self.start_enu_m, float)
        v = np.asarray(self.velocity_enu_mps, float)
        return p0 + v * t, np.repeat(v[None, :], t.shape[0], axis=0)

    def state(self, t_s: float):
        return _scalar(self.states_at, t_s)


@dataclass(frozen=True)
class RotatingVelocity:
    """Section 4, obstacle 1: p_dot = [a cos(w t), -a sin(w t), 0] (a = 2 m/s, w = 0.01 rad/s)."""

    start_enu_m: tuple
    speed_mps: float = 2.0
    rate_rps: float = 0.01

    def states_at(self, t_s):
        t = np.asarray(t_s, float).reshape(-1)
        a, w = self.speed_mps, self.rate_rps
        p = np.empty((t.shape[0], 3))
        v = np.zeros((t.shape[0], 3))
        p[:] = np.asarray(self.start_enu_m, float)
        sin, cos = np.sin(w * t), np.cos(w * t)
        p[:, 0] += a / w * sin
        p[:, 1] += a / w * (cos - 1.0)
        v[:, 0] = a * cos
        v[:, 1] = -a * sin
        return p, v

    def state(self, t_s: float):
        return _scalar(self.states_at, t_s)


@dataclass(frozen=True)
class Waypoints:
    """Piecewise-linear path through ``points_enu_m`` at ``speed_mps``; holds the last point
    (or loops)."""

    points_enu_m: tuple
    speed_mps: float
    loop: bool = False
    _cum: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        pts = np.asarray(self.points_enu_m, float)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    def states_at(self, t_s):
        t = np.asarray(t_s, float).reshape(-1)
        pts = np.asarray(self.points_enu_m, float)
        total = self._cum[-1]
        p = np.repeat(pts[-1:], t.shape[0], axis=0)
        v = np.zeros((t.shape[0], 3))
        if len(pts) < 2 or total <= 0.0:
            p[:] = pts[0]
            return p, v
        s = self.speed_mps * t
        if self.loop:
            s = np.mod(s, total)
        moving = s < total
        sm = s[moving]
        k = np.clip(np.searchsorted(self._cum, sm, side="right") - 1, 0, len(pts) - 2)
        seg = pts[k + 1] - pts[k]
        length = (self._cum[k + 1] - self._cum[k])[:, None]
        direction = seg / length
        p[moving] = pts[k] + direction * (sm - self._cum[k])[:, None]
        v[moving] = direction * self.speed_mps
        return p, v

    def state(self, t_s: float):
        return _scalar(self.states_at, t_s)


@dataclass(frozen=True)
class Obstacle:
    obstacle_id: str
    path: object  # ConstantVelocity | RotatingVelocity | Waypoints
    radius_m: float = 0.0
    t_start_s: float = 0.0   # appears at this time (operator-added obstacles)

    def states_at(self, t_s):
        return self.path.states_at(np.maximum(np.asarray(t_s, float) - self.t_start_s, 0.0))

    def state(self, t_s: float):
        return _scalar(self.states_at, t_s)


def obstacle_states(obstacles, t_s: float):
    """Positions (M,3) and velocities (M,3) of all obstacles at ``t_s``."""
    p, v = obstacle_states_at(obstacles, np.array([float(t_s)]))
    return p[0], v[0]


def obstacle_states_at(obstacles, t_s):
    """Positions (T,M,3) and velocities (T,M,3) of all obstacles at the times ``t_s`` (T,)."""
    t = np.asarray(t_s, float).reshape(-1)
    if not obstacles:
        return np.zeros((t.shape[0], 0, 3)), np.zeros((t.shape[0], 0, 3))
    ps, vs = zip(*(o.states_at(t) for o in obstacles))
    return np.stack(ps, axis=1), np.stack(vs, axis=1)


def build_obstacle(o: ObstacleCfg) -> Obstacle:
    """One configured obstacle (``obstacles[]`` of the scenario YAML) as a path."""
    path = o.path
    if path.type == "constant":
        shape = ConstantVelocity(tuple(path.start_enu_m), tuple(path.velocity_enu_mps))
    elif path.type == "rotating":
        shape = RotatingVelocity(tuple(path.start_enu_m), path.speed_mps, path.rate_rps)
    else:
        shape = Waypoints(tuple(tuple(p) for p in path.points_enu_m), path.speed_mps, path.loop)
    return Obstacle(o.id, shape, o.radius_m, o.t_start_s)


def build_obstacles(cfg: ScenarioCfg) -> list[Obstacle]:
    return [build_obstacle(o) for o in cfg.obstacles]
