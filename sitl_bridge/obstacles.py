"""Moving obstacles: constant velocity, the paper's rotating velocity, waypoints.

Each path is a pure function of time returning position and velocity (ENU).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ConstantVelocity:
    start_enu_m: tuple
    velocity_enu_mps: tuple

    def state(self, t_s: float):
        p0 = np.asarray(self.start_enu_m, float)
        v = np.asarray(self.velocity_enu_mps, float)
        return p0 + v * t_s, v.copy()


@dataclass(frozen=True)
class RotatingVelocity:
    """Section 4, obstacle 1: p_dot = [a cos(w t), -a sin(w t), 0] (a = 2 m/s, w = 0.01 rad/s)."""

    start_enu_m: tuple
    speed_mps: float = 2.0
    rate_rps: float = 0.01

    def state(self, t_s: float):
        a, w = self.speed_mps, self.rate_rps
        p0 = np.asarray(self.start_enu_m, float)
        p = p0 + np.array([a / w * np.sin(w * t_s), a / w * (np.cos(w * t_s) - 1.0), 0.0])
        v = np.array([a * np.cos(w * t_s), -a * np.sin(w * t_s), 0.0])
        return p, v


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

    def state(self, t_s: float):
        pts = np.asarray(self.points_enu_m, float)
        total = self._cum[-1]
        if len(pts) < 2 or total <= 0.0:
            return pts[0].copy(), np.zeros(3)
        s = self.speed_mps * t_s
        if self.loop:
            s = np.mod(s, total)
        if s >= total:
            return pts[-1].copy(), np.zeros(3)
        k = int(np.searchsorted(self._cum, s, side="right") - 1)
        seg = pts[k + 1] - pts[k]
        length = self._cum[k + 1] - self._cum[k]
        direction = seg / length
        return pts[k] + direction * (s - self._cum[k]), direction * self.speed_mps


@dataclass(frozen=True)
class Obstacle:
    obstacle_id: str
    path: object  # ConstantVelocity | RotatingVelocity | Waypoints
    radius_m: float = 0.0
    t_start_s: float = 0.0   # appears at this time (operator-added obstacles)

    def state(self, t_s: float):
        return self.path.state(max(t_s - self.t_start_s, 0.0))


def obstacle_states(obstacles, t_s: float):
    """Positions (M,3) and velocities (M,3) of all obstacles at ``t_s``."""
    if not obstacles:
        return np.zeros((0, 3)), np.zeros((0, 3))
    ps, vs = zip(*(o.state(t_s) for o in obstacles))
    return np.array(ps), np.array(vs)
