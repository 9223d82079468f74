"""The path of a reference route (swarmctl/control/reference.py): a polyline through the
waypoints with each corner rounded by a circular arc, as lines and arcs by arc length.
Pure geometry: numpy, no I/O, no clock."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_TURN_DEG = 170.0     # a sharper corner would need a near-zero radius (a stop)
MIN_LEG_M = 1e-6


class ReferenceError(ValueError):
    """A route or speed that the reference cannot fly within its limits."""


@dataclass(frozen=True)
class Line:
    a: np.ndarray
    u: np.ndarray
    length: float


@dataclass(frozen=True)
class Arc:
    a: np.ndarray        # tangent point where the arc starts
    d1: np.ndarray       # incoming unit direction
    n: np.ndarray        # unit normal toward the centre
    radius: float
    length: float


def piece_state(pc, s):
    """(position, unit tangent, curvature vector per unit speed^2) at arc length s."""
    if isinstance(pc, Line):
        return pc.a + pc.u * s, pc.u, np.zeros(3)
    phi = s / pc.radius
    c, sn = math.cos(phi), math.sin(phi)
    p = pc.a + pc.radius * (pc.n * (1.0 - c) + pc.d1 * sn)
    t = pc.d1 * c + pc.n * sn
    return p, t, (pc.n * c - pc.d1 * sn) / pc.radius


def _corner(prev, corner, nxt, radius, t_room):
    """Tangent length, radius, incoming/outgoing unit vectors and turn angle at ``corner``."""
    d1 = (corner - prev) / np.linalg.norm(corner - prev)
    d2 = (nxt - corner) / np.linalg.norm(nxt - corner)
    cos_t = float(np.clip(d1 @ d2, -1.0, 1.0))
    theta = math.acos(cos_t)
    if theta < 1e-6:
        return 0.0, math.inf, d1, d2, 0.0
    if math.degrees(theta) > MAX_TURN_DEG:
        raise ReferenceError(f"turn of {math.degrees(theta):.0f} deg at waypoint "
                             f"{tuple(round(float(x), 1) for x in corner)}: sharper than "
                             f"{MAX_TURN_DEG:g} deg (add a waypoint)")
    tan_half = math.tan(theta / 2.0)
    t = min(radius * tan_half, t_room)
    return t, t / tan_half, d1, d2, theta


def pieces(points, radius, closed):
    """Lines and fillet arcs through ``points``; closed: the last point joins the first and
    the pieces start and end at the middle of the first leg."""
    pts = [np.asarray(p, float) for p in points]
    legs = len(pts) if closed else len(pts) - 1
    seg = [(pts[k], pts[(k + 1) % len(pts)]) for k in range(legs)]
    lens = [float(np.linalg.norm(b - a)) for a, b in seg]
    if any(x < MIN_LEG_M for x in lens):
        raise ReferenceError("two consecutive route points coincide")
    corners = range(len(pts)) if closed else range(1, len(pts) - 1)
    fil = {}
    for k in corners:
        prev_leg, next_leg = (k - 1) % legs, k % legs
        room = 0.5 * min(lens[prev_leg], lens[next_leg])
        fil[k] = _corner(pts[k - 1] if k > 0 else pts[-1], pts[k], pts[(k + 1) % len(pts)],
                         radius, room)
    out = []
    for leg, (a, b) in enumerate(seg):
        u = (b - a) / lens[leg]
        t_in = fil[leg][0] if leg in fil else 0.0            # corner at the leg's start
        end_k = (leg + 1) % len(pts)
        t_out = fil[end_k][0] if end_k in fil else 0.0       # corner at its end
        start = a + u * t_in
        if closed and leg == 0:
            start = a + u * (0.5 * lens[0])
        line_len = float(np.linalg.norm((b - u * t_out) - start))
        if line_len > 1e-9:
            out.append(Line(start, u, line_len))
        if end_k in fil and fil[end_k][0] > 0:
            t, r, d1, d2, theta = fil[end_k]
            n = d2 - (d1 @ d2) * d1
            n /= np.linalg.norm(n)
            out.append(Arc(b - d1 * t, d1, n, r, r * theta))
    if closed:   # close at the middle of the first leg
        a, b = seg[0]
        u = (b - a) / lens[0]
        t_in = fil[0][0]
        head = float(0.5 * lens[0] - t_in)
        if head > 1e-9:
            out.append(Line(a + u * t_in, u, head))
    radii = [f[1] for f in fil.values() if f[0] > 0]
    return out, radii


__all__ = ["MAX_TURN_DEG", "MIN_LEG_M", "Arc", "Line", "ReferenceError", "piece_state", "pieces"]
