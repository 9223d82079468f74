"""An independent reference for the safety layer's answer, for tests only.

The barrier rows are written here from their physics (the module doc of
``swarmctl.control.safety``: h of each barrier, dh/dt >= -gamma h, the pair's
share in proportion to braking capacity, a = (u - D v)/m), not from the
kernel's code; the QP min |u - u_nom|^2 s.t. G u <= c is solved by brute force:
the optimum is the projection of u_nom onto the affine set of its active rows,
so among the projections onto every subset of at most 3 rows (3 unknowns) the
closest one that satisfies every row is the answer.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

G = 9.81


def pair_row(p_a, v_a, p_o, v_o, limit_m, alpha_a, alpha_o, gamma, mass, drag, connect):
    """Vehicle a's share of the pair barrier as (g, c) with g . u <= c.

    d = |p_a - p_o|, n its direction, d' = n . w (w = v_a - v_o) and
    d'' = n . (a_a - a_o) + (|w|^2 - d'^2)/d. Connectivity: h = sqrt(2 A (R_c - d)) - d',
    dh/dt = -A d'/sqrt(...) - d''; separation: h = sqrt(2 A (d - D_s)) + d',
    dh/dt = A d'/sqrt(...) + d''. A = alpha_a + alpha_o; vehicle a takes alpha_a/A of the
    needed n . (a_a - a_o), never asked to brake beyond alpha_a."""
    r = np.asarray(p_a, float) - np.asarray(p_o, float)
    w = np.asarray(v_a, float) - np.asarray(v_o, float)
    d = float(np.linalg.norm(r))
    n = r / d
    dd = float(n @ w)
    curv = (float(w @ w) - dd * dd) / d
    big_a = alpha_a + alpha_o
    share = alpha_a / big_a
    drag_v = float(n @ (np.asarray(drag, float) * np.asarray(v_a, float)))
    if connect:
        root = math.sqrt(2.0 * big_a * (limit_m - d))
        h = root - dd
        need = max(share * (gamma * h - big_a * dd / root - curv), -alpha_a)   # n . a_a <= need
        return n, mass * need + drag_v
    root = math.sqrt(2.0 * big_a * (d - limit_m))
    h = root + dd
    need = min(share * (-gamma * h - big_a * dd / root - curv), alpha_a)      # n . a_a >= need
    return -n, -(mass * need + drag_v)


def floor_row(z, v_z, floor_z, alpha_up, gamma, mass, drag_z):
    """h = sqrt(2 alpha_up (z - z_floor)) + v_z, dh/dt = alpha_up v_z / sqrt(...) + a_z."""
    root = math.sqrt(2.0 * alpha_up * (z - floor_z))
    need = min(-gamma * (root + v_z) - alpha_up * v_z / root, alpha_up)          # a_z >= need
    return np.array([0.0, 0.0, -1.0]), -(mass * need + drag_z * v_z)


def ceiling_row(z, v_z, ceiling_z, alpha, gamma, mass, drag_z):
    """The floor's row mirrored: h = sqrt(2 alpha (z_ceil - z)) - v_z,
    dh/dt = -alpha v_z / sqrt(...) - a_z >= -gamma h, never asking to brake beyond alpha."""
    root = math.sqrt(2.0 * alpha * (ceiling_z - z))
    need = max(gamma * (root - v_z) - alpha * v_z / root, -alpha)                # a_z <= need
    return np.array([0.0, 0.0, 1.0]), mass * need + drag_z * v_z


def fence_row(p, v, centre, radius_m, alpha, gamma, mass, drag):
    """The connectivity barrier to the fence's axis, a fixed point that cannot brake, on
    horizontal distance: the pair row with the other end at (centre, z), moving with v_z."""
    p = np.asarray(p, float)
    v = np.asarray(v, float)
    axis = np.array([centre[0], centre[1], p[2]])
    return pair_row(p, v, axis, [0.0, 0.0, v[2]], radius_m, alpha, 0.0, gamma, mass, drag,
                    True)


def closest_feasible_or_none(u_nom, rows, tol=1e-9):
    """:func:`closest_feasible`, or None when no point satisfies every row."""
    try:
        return closest_feasible(u_nom, rows, tol)
    except AssertionError:
        return None


def envelope_rows(mass, thrust_min_n, thrust_max_n, tilt_rad, sides=12):
    """F = u + m g e3 with F_z in [T_min, T_max cos(tilt)] and F_xy inside the polygon of
    ``sides`` sides inscribed in the circle of radius F_z tan(tilt)."""
    w = mass * G
    rows = [(np.array([0.0, 0.0, -1.0]), w - thrust_min_n),
            (np.array([0.0, 0.0, 1.0]), thrust_max_n * math.cos(tilt_rad) - w)]
    tt = math.tan(tilt_rad) * math.cos(math.pi / sides)
    for s in range(sides):
        th = 2.0 * math.pi * s / sides
        rows.append((np.array([math.cos(th), math.sin(th), -tt]), tt * w))
    return rows


def closest_feasible(u_nom, rows, tol=1e-9):
    """(u*, active row indices): min |u - u_nom| over {u : g . u <= c for every row}."""
    u_nom = np.asarray(u_nom, float)
    g = np.array([r[0] for r in rows], float)
    c = np.array([r[1] for r in rows], float)
    best = None
    for k in range(0, 4):
        for s in itertools.combinations(range(len(rows)), k):
            s = list(s)
            if k:
                gs = g[s]
                gram = gs @ gs.T
                if abs(np.linalg.det(gram)) < 1e-12:
                    continue
                lam = np.linalg.solve(gram, gs @ u_nom - c[s])
                u = u_nom - gs.T @ lam
            else:
                u = u_nom.copy()
            if np.all(g @ u <= c + tol):
                dist = float(np.linalg.norm(u - u_nom))
                if best is None or dist < best[0] - 1e-12:
                    best = (dist, u, tuple(s))
    assert best is not None, "no feasible point"
    return best[1], best[2]
