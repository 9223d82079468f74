"""The grid and the cell set of the spatial bus, one rule per test (pure), with cells
of 12 or 14 m so that the edges fall on numbers exact in binary."""
from __future__ import annotations

import math
import random

import pytest

from swarmctl.bus.cells import CellGrid, CellSet, cells_in

GRID = CellGrid(cell_m=12.0, comm_radius_m=10.0, margin_m=1.0)
WIDE = CellGrid(cell_m=14.0, comm_radius_m=10.0, margin_m=2.0)   # margin 2: 2 m != 2 / m


def test_the_default_cell_is_delta_plus_two_margins():
    assert CellGrid.default_cell_m(10.0, 2.0) == 14.0
    assert CellGrid.default_cell_m(10.0, 0.5) == 11.0


def test_the_cube_is_the_cell_indices_met_per_axis():
    """Around x = 6 with half-side 11: floor(-5 / 12) = -1 .. floor(17 / 12) = 1."""
    assert GRID.cube((6.0, 6.0, 6.0), 11.0) == (range(-1, 2),) * 3
    assert GRID.cube((13.0, -0.5, 30.0), 11.0) == (range(0, 3), range(-1, 1), range(1, 4))
    assert GRID.cube((6.0, 6.0, 6.0, 99.0), 1.0) == (range(0, 1),) * 3   # the first three axes
    assert cells_in((range(0, 2), range(3, 4), range(-1, 0))) == {(0, 3, -1), (1, 3, -1)}


def _err(**kw) -> str:
    with pytest.raises(ValueError) as e:
        CellGrid(**{"cell_m": 12.0, "comm_radius_m": 10.0, "margin_m": 1.0, **kw})
    return str(e.value)


def test_the_grid_takes_finite_positive_sizes_only():
    for name in ("cell_m", "comm_radius_m", "margin_m"):
        for bad in (0.0, -1.0, math.inf, math.nan, "1"):
            assert _err(**{name: bad}) == (f"CellGrid.{name} must be a finite number > 0, "
                                           f"got {bad!r}")


def test_the_margin_is_below_a_quarter_cell_and_the_cell_no_smaller_than_delta():
    assert CellGrid(cell_m=12.0, comm_radius_m=10.0, margin_m=2.5).margin_m == 2.5   # < 3
    assert CellGrid(cell_m=12.0, comm_radius_m=12.0, margin_m=1.0).cell_m == 12.0
    assert _err(margin_m=3.0) == "CellGrid.margin_m (3.0) must be < cell_m / 4 (3.0)"
    assert _err(cell_m=16.0, margin_m=4.5) == "CellGrid.margin_m (4.5) must be < cell_m / 4 (4.0)"
    assert _err(cell_m=9.0) == "CellGrid.cell_m (9.0) must be >= comm_radius_m (10.0)"


def test_a_position_is_three_finite_numbers():
    for bad in ((0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (0.0, math.nan, 0.0)):
        with pytest.raises(ValueError) as e:
            CellSet(GRID).update(bad)
        assert str(e.value) == "own position must be 3 finite numbers"


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_cells_change_exactly_where_the_cube_reaches_a_new_cell(axis):
    """Cells of 12 m, Delta + margin = 11 m: from 12.5 the add cube reaches x index 2 at
    13.0 (13 + 11 = 24 = 2 cells): the 9 cells of index 2 are added there, not before."""
    def at(x):
        p = [6.0, 6.0, 6.0]
        p[axis] = x
        return tuple(p)
    cs = CellSet(GRID)
    cs.update(at(12.5))
    assert cs.update(at(12.75)) == (set(), set())
    added, removed = cs.update(at(13.0))
    assert removed == set() and len(added) == 9 and {c[axis] for c in added} == {2}


def _reference(grid, path):
    """The rule of the module docstring, step by step with no shortcut: add every cell
    meeting the cube of Delta + margin, remove those outside the cube of Delta + 2 margin."""
    cells = set()
    for p in path:
        keep = grid.cube(p, grid.comm_radius_m + 2 * grid.margin_m)
        cells = {c for c in cells if all(r.start <= k < r.stop for k, r in zip(c, keep))}
        cells |= cells_in(grid.cube(p, grid.comm_radius_m + grid.margin_m))
        yield set(cells)


@pytest.mark.parametrize("grid", [GRID, WIDE], ids=["12m", "14m-margin2"])
@pytest.mark.parametrize("centre", [0.0, 60.0, -60.0])
def test_the_cell_set_follows_the_rule_at_every_step_of_a_walk(grid, centre):
    """Steps of 0.25 m (every cell edge is hit exactly) along random axes, back and
    forth, within 30 m of (c, c, c) (around the origin, and where every coordinate is
    far positive or far negative): after each update the cells are those of the rule,
    and (added, removed) are the difference to the step before."""
    rng = random.Random(3)
    p = [centre + 0.25 * rng.randrange(-40, 40) for _ in range(3)]
    path = []
    for _ in range(2000):
        k = rng.randrange(3)
        p[k] += rng.choice([-0.25, 0.25]) * rng.choice([1, 1, 1, 2, 8])
        p[k] = min(max(p[k], centre - 30.0), centre + 30.0)
        path.append(tuple(p))
    cs = CellSet(grid)
    before: set = set()
    for p, want in zip(path, _reference(grid, path)):
        added, removed = cs.update(p)
        assert cs.cells == want, p
        assert added == want - before and removed == before - want, p
        before = want
