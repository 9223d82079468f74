"""Formation shapes for any N: slot offsets c_i and the d_ij they define.

A shape is a layout of N slots in the horizontal E-N plane (``custom``: any
3-D points), centred on its centroid (sum_i c_i = 0), turned by ``heading``
(counter-clockwise from east). d_ij = |c_i - c_j| is the desired distance of
Assumption 2 for every pair whose slots lie within Delta of each other (the
shape's own proximity graph, the edges (6) of the formed shape). Pairs
farther apart than Delta in the shape get d_ij = Delta: with the C1 potentials
such a pair only repels, and only while it is closer than Delta (it never
attracts, whatever its branch), so a folded shape unfolds and a formed one
feels nothing from it.

Pure numpy, no I/O. Used by the config (``formation.shape``), the operator's
``formation set --preset`` and the virtual leader's slot offsets
(:mod:`swarmctl.control.reference`).
"""
from __future__ import annotations

import math

import numpy as np

SHAPE_TYPES = ("line", "ring", "grid", "wedge", "custom")
WEDGE_HALF_ANGLE_RAD = math.radians(45.0)


class ShapeError(ValueError):
    """A shape that cannot be built (unknown type, wrong point count)."""


def slot_offsets(kind: str, n: int, spacing_m: float | None = None, heading_rad: float = 0.0,
                 points_enu_m=None) -> np.ndarray:
    """(n, 3) slot offsets of a shape, centroid at the origin.

    line: n slots spacing_m apart along the heading. ring: a regular n-gon with
    side spacing_m (radius spacing/(2 sin(pi/n))). grid: ceil(sqrt(n)) columns,
    rows spacing_m apart, filled row by row. wedge: an apex and two arms at
    +-45 deg behind it, slots spacing_m apart along each arm, alternately left and
    right. custom: ``points_enu_m`` (n points) as given.
    """
    if n < 1:
        raise ShapeError("a shape needs at least one vehicle")
    if kind == "custom":
        pts = np.asarray(points_enu_m, float) if points_enu_m is not None else np.zeros((0, 3))
        if pts.ndim != 2 or pts.shape != (n, 3):
            raise ShapeError(f"custom shape: expected {n} points [x, y, z] (one per vehicle), "
                             f"got {pts.shape[0] if pts.ndim == 2 else 0}")
        off = pts.copy()
    else:
        if kind not in SHAPE_TYPES:
            raise ShapeError(f"shape type {kind!r}: expected one of {', '.join(SHAPE_TYPES)}")
        if spacing_m is None or not (spacing_m > 0 and math.isfinite(spacing_m)):
            raise ShapeError(f"shape {kind}: spacing_m must be a positive number")
        s = float(spacing_m)
        off = np.zeros((n, 3))
        k = np.arange(n)
        if kind == "line":
            off[:, 0] = k * s
        elif kind == "ring":
            if n == 1:
                pass
            elif n == 2:
                off[:, 0] = k * s
            else:
                radius = s / (2.0 * math.sin(math.pi / n))
                ang = 2.0 * math.pi * k / n
                off[:, 0], off[:, 1] = radius * np.cos(ang), radius * np.sin(ang)
        elif kind == "grid":
            cols = int(math.ceil(math.sqrt(n)))
            off[:, 0], off[:, 1] = (k % cols) * s, -(k // cols) * s
        else:   # wedge: apex ahead (+x), arms behind it
            rank = (k + 1) // 2
            side = np.where(k % 2 == 1, 1.0, -1.0)
            off[:, 0] = -rank * s * math.cos(WEDGE_HALF_ANGLE_RAD)
            off[:, 1] = side * rank * s * math.sin(WEDGE_HALF_ANGLE_RAD)
    off -= off.mean(axis=0)
    c, sn = math.cos(heading_rad), math.sin(heading_rad)
    x, y = off[:, 0].copy(), off[:, 1].copy()
    off[:, 0], off[:, 1] = c * x - sn * y, sn * x + c * y
    return off


def pair_distances(offsets_m, pairs_i, pairs_j) -> np.ndarray:
    """|c_i - c_j| for the listed pairs."""
    c = np.asarray(offsets_m, float)
    return np.linalg.norm(c[np.asarray(pairs_i)] - c[np.asarray(pairs_j)], axis=1)


def desired_from_offsets(offsets_m, pairs_i, pairs_j, comm_radius_m) -> np.ndarray:
    """d_ij of the listed pairs: the slot distance, capped at Delta (see the module doc);
    ``comm_radius_m`` may be per pair (Delta_ij of a mixed fleet)."""
    return np.minimum(pair_distances(offsets_m, pairs_i, pairs_j),
                      np.asarray(comm_radius_m, float))


def shape_edges(offsets_m, comm_radius_m, eps_m: float = 0.0):
    """(i, j) of the pairs whose slots lie within Delta - eps: the formed shape's graph (6);
    ``comm_radius_m`` may be (N,) Delta_i of a mixed fleet (a pair: min(Delta_i, Delta_j))."""
    c = np.asarray(offsets_m, float)
    n = c.shape[0]
    i, j = np.triu_indices(n, 1)
    d = np.linalg.norm(c[i] - c[j], axis=1)
    r = np.broadcast_to(np.asarray(comm_radius_m, float), (n,))
    keep = d < np.minimum(r[i], r[j]) - eps_m
    return i[keep], j[keep]


__all__ = ["SHAPE_TYPES", "ShapeError", "desired_from_offsets", "pair_distances",
           "shape_edges", "slot_offsets"]
