"""Cells of the swarm frame for the spatial neighbour bus (pure: no Zenoh, no clock).

A vehicle publishes its state under the key of the cell that holds its
position (cubes of side ``cell_m`` >= Delta in the swarm ENU frame, cell
``(floor(x/c), floor(y/c), floor(z/c))``), and listens to the cells near it.
Range dropout still decides who is heard (``filters.py``); the cells only keep
the samples of vehicles far beyond Delta off the receiver's link.

Which cells a receiver at p_i listens to (``CellSet``): every cell meeting the
cube of half-side ``Delta + margin`` around p_i is added, and a cell is
removed only once it leaves the cube of half-side ``Delta + 2 margin``.

Why no neighbour within Delta is missed: a sender j at p_j publishes in the
cell C(p_j) that contains p_j, so dist_inf(p_i, C(p_j)) <= ||p_i - p_j||. While
||p_i - p_j|| < Delta the cell is within the added cube (and, until it has
been farther than Delta + 2 margin, it is never removed), even if the
receiver's set was computed from a position up to ``margin`` old. A cell is
added while every vehicle in it is still more than Delta + margin away from
where the receiver was, i.e. at relative speed v_rel it is heard in range no
earlier than ``margin / v_rel`` later: the time a new subscription has to reach
the publishers (Zenoh declares it to the peers) and the receiver's update
period. So ``margin >= v_rel_max * (update period + declaration latency)``.
The band between the two cubes is the hysteresis: a receiver hovering at a
cube face does not subscribe and unsubscribe every step.

With ``cell_m >= Delta + 2 margin`` (the default cell) a receiver listens to
at most 3 cells per axis (27 in space, 9 for a planar swarm; cells of at
least Delta and ``margin < cell_m / 4``: at most 4): the traffic into one
vehicle grows with the number of vehicles within about 2 cells of it, not
with the swarm.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

Cell = tuple[int, int, int]


@dataclass(frozen=True)
class CellGrid:
    """The swarm-wide grid (every agent must use the same one) and a receiver's margin."""

    cell_m: float           # side of a cell, >= comm_radius_m (default_cell_m: + 2 margins)
    comm_radius_m: float    # Delta
    margin_m: float         # see the module docstring

    @staticmethod
    def default_cell_m(comm_radius_m: float, margin_m: float) -> float:
        """The smallest cell with at most 3 cells per axis in a receiver's set."""
        return comm_radius_m + 2 * margin_m

    def __post_init__(self) -> None:
        for name in ("cell_m", "comm_radius_m", "margin_m"):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
                raise ValueError(f"CellGrid.{name} must be a finite number > 0, got {x!r}")
        if self.cell_m < self.comm_radius_m:
            raise ValueError(f"CellGrid.cell_m ({self.cell_m}) must be >= comm_radius_m "
                             f"({self.comm_radius_m})")
        if self.margin_m >= self.cell_m / 4:
            raise ValueError(f"CellGrid.margin_m ({self.margin_m}) must be < cell_m / 4 "
                             f"({self.cell_m / 4})")

    def cell_of(self, p_enu_m) -> Cell:
        """The cell holding the point ``p_enu_m`` (ENU m)."""
        c = self.cell_m
        return (math.floor(p_enu_m[0] / c), math.floor(p_enu_m[1] / c),
                math.floor(p_enu_m[2] / c))

    def cube(self, p_enu_m, half_m: float) -> tuple[range, range, range]:
        """Per axis, the cell indices meeting the cube of half-side ``half_m`` around p."""
        c = self.cell_m
        return tuple(range(math.floor((x - half_m) / c), math.floor((x + half_m) / c) + 1)
                     for x in p_enu_m[:3])  # type: ignore[return-value]


def cells_in(ranges: tuple[range, range, range]) -> set[Cell]:
    rx, ry, rz = ranges
    return {(x, y, z) for x in rx for y in ry for z in rz}


def _inside(cell: Cell, ranges: tuple[range, range, range]) -> bool:
    return all(r.start <= k < r.stop for k, r in zip(cell, ranges))


class CellSet:
    """The cells one receiver listens to, updated with hysteresis as it moves."""

    def __init__(self, grid: CellGrid) -> None:
        self.grid = grid
        self.cells: set[Cell] = set()
        self._add_ranges: tuple | None = None
        self._keep_ranges: tuple | None = None
        self._box: tuple | None = None

    def _stable_box(self, p) -> tuple:
        """Per axis, the interval of positions around ``p`` over which floor((x -+ r) / c)
        stays the same for both cube half-sides r: the cells cannot change inside it."""
        g, c = self.grid, self.grid.cell_m
        box = []
        for x in p:
            lo, hi = -math.inf, math.inf
            for r in (g.comm_radius_m + g.margin_m, g.comm_radius_m + 2 * g.margin_m):
                for off in (-r, r):
                    k = math.floor((x + off) / c)
                    lo, hi = max(lo, k * c - off), min(hi, (k + 1) * c - off)
            box += [lo, hi]
        return tuple(box)

    def update(self, p_enu_m) -> tuple[set[Cell], set[Cell]]:
        """Move the receiver to ``p_enu_m``; returns ``(added, removed)`` cells."""
        p = tuple(float(x) for x in p_enu_m)
        if len(p) != 3 or not all(math.isfinite(x) for x in p):
            raise ValueError("own position must be 3 finite numbers")
        box = self._box       # where both cubes meet the same cells as at the last change
        if (box is not None and box[0] <= p[0] < box[1] and box[2] <= p[1] < box[3]
                and box[4] <= p[2] < box[5]):
            return set(), set()
        g = self.grid
        self._box = self._stable_box(p)
        add_ranges = g.cube(p, g.comm_radius_m + g.margin_m)
        keep_ranges = g.cube(p, g.comm_radius_m + 2 * g.margin_m)
        added: set[Cell] = set()
        removed: set[Cell] = set()
        # most steps the cubes meet the same cells as before: nothing to add or drop
        if keep_ranges != self._keep_ranges:
            self._keep_ranges = keep_ranges
            removed = {c for c in self.cells if not _inside(c, keep_ranges)}
        if add_ranges != self._add_ranges:
            self._add_ranges = add_ranges
            added = cells_in(add_ranges) - self.cells
        self.cells = (self.cells - removed) | added
        return added, removed
