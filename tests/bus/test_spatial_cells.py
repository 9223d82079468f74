"""The cell logic of the spatial bus (pure): which cells a receiver listens to as it moves."""
from __future__ import annotations

import math

import numpy as np
import pytest

from swarmctl.bus.cells import CellGrid, CellSet
from swarmctl.bus.keys import cell_state_key, cell_states_key, every_state_key, parse_key

DELTA = 10.0
GRID = CellGrid(cell_m=CellGrid.default_cell_m(DELTA, 1.0), comm_radius_m=DELTA, margin_m=1.0)


def test_cell_keys_round_trip_with_negative_indices():
    """A state key of the spatial layout names the cell of the position (floor per axis,
    negative cells included) and parses back to the vehicle and cell; a cell's
    subscription key and the swarm-wide wildcard cover it."""
    cell = GRID.cell_of((-0.5, 23.99, -24.0))      # cells of 12 m
    assert cell == (-1, 1, -2)
    key = cell_state_key("s1", cell, 7)
    assert key == "swarmctl/s1/cells/-1_1_-2/vehicles/7/state"
    pk = parse_key(key)
    assert (pk.swarm, pk.kind, pk.ident, pk.cell) == ("s1", "state", "7", (-1, 1, -2))
    assert cell_states_key("s1", cell) == "swarmctl/s1/cells/-1_1_-2/vehicles/*/state"
    assert every_state_key("s1") == "swarmctl/s1/**/vehicles/*/state"
    for bad in ("swarmctl/s1/cells/1_2/vehicles/7/state", "swarmctl/s1/cells/a_b_c/vehicles/7/state",
                "swarmctl/s1/cells/1_2_3/vehicles/x/state", "swarmctl/s1/cells/1_2_3/vehicles/7/status"):
        assert parse_key(bad) is None


def test_grid_rejects_cells_smaller_than_delta_and_wide_margins():
    """Cells no smaller than Delta (at most 3 per axis in range); margin below a quarter cell."""
    with pytest.raises(ValueError, match="cell_m"):
        CellGrid(cell_m=9.0, comm_radius_m=10.0, margin_m=1.0)
    with pytest.raises(ValueError, match="margin_m"):
        CellGrid(cell_m=10.0, comm_radius_m=10.0, margin_m=2.5)
    assert CellGrid(cell_m=10.0, comm_radius_m=10.0, margin_m=1.0).cell_m == 10.0  # = Delta
    with pytest.raises(ValueError, match="finite"):
        CellGrid(cell_m=math.nan, comm_radius_m=10.0, margin_m=1.0)
    with pytest.raises(ValueError, match="finite"):
        CellSet(GRID).update((0.0, math.inf, 0.0))


def _walk(rng, n_steps, step_m, start):
    """A random walk of ``n_steps`` steps of exactly ``step_m``."""
    d = rng.normal(size=(n_steps, 3))
    d *= step_m / np.linalg.norm(d, axis=1, keepdims=True)
    return np.asarray(start) + np.concatenate([[np.zeros(3)], np.cumsum(d, axis=0)])


def test_no_neighbour_within_delta_is_missed_while_both_move():
    """The receiver moves up to the margin between its updates: a sender anywhere within
    Delta of where it is now (worst cases included: just under Delta along an axis) publishes
    from a cell the receiver listens to, computed from where it last was."""
    rng = np.random.default_rng(1)
    axes = np.vstack([np.eye(3), -np.eye(3)]) * (DELTA - 1e-6)
    checked = 0
    for trial in range(10):
        rx = _walk(rng, 200, GRID.margin_m, rng.uniform(-30, 30, 3))
        cs = CellSet(GRID)
        cs.update(rx[0])
        for k in range(1, len(rx)):
            d = rng.normal(size=(20, 3))
            d *= rng.uniform(0, DELTA, (20, 1)) / np.linalg.norm(d, axis=1, keepdims=True)
            for tx in rx[k] + np.vstack([axes, d]):
                checked += 1
                assert GRID.cell_of(tx) in cs.cells, (trial, k, tx)
            cs.update(rx[k])
    assert checked == 10 * 200 * 26


def test_a_cell_is_added_while_its_vehicles_are_still_beyond_delta_plus_the_margin():
    """Subscribing ahead: a cell added as the receiver moves (not at the first update) holds
    no point closer to the receiver than Delta + margin - one step, so a new subscription has
    margin / v_rel seconds to reach the publishers before anyone in that cell is in range."""
    rng = np.random.default_rng(2)
    step = 0.25
    for _ in range(20):
        path = _walk(rng, 400, step, rng.uniform(-50, 50, 3))
        cs = CellSet(GRID)
        cs.update(path[0])
        for p in path[1:]:
            added, _ = cs.update(p)
            for cell in added:
                lo = np.array(cell) * GRID.cell_m
                nearest = np.clip(p, lo, lo + GRID.cell_m)     # the cell's point nearest p
                assert np.linalg.norm(p - nearest) >= DELTA + GRID.margin_m - step - 1e-9


def test_hysteresis_a_receiver_hovering_on_a_face_does_not_resubscribe():
    """A receiver oscillating +-margin/2 around the position where a cell enters its range
    changes its cells once (on the way in), not every step; flying back, that cell is
    dropped only once it is beyond Delta + 2 margin; with the default cell never more than
    3 cells per axis (27)."""
    c, m = GRID.cell_m, GRID.margin_m
    face = c - DELTA - m                  # x where the cells of x index 1 enter the cube
    cs = CellSet(GRID)
    cs.update((face - 0.6, c / 2, c / 2))
    changes = []
    for k in range(200):
        x = face + (0.5 if k % 2 else -0.5) * m
        added, removed = cs.update((x, c / 2, c / 2))
        changes.append(len(added) + len(removed))
    assert sum(changes) == 9 and changes[1] == 9          # the 3x3 cells of x index 1, once
    assert {cell[0] for cell in cs.cells} == {-1, 0, 1} and len(cs.cells) == 27
    for x in np.arange(face, face - 3 * m, -0.25):       # fly back west
        cs.update((x, c / 2, c / 2))
        assert any(cell[0] == 1 for cell in cs.cells) == (x >= face - m), x
        assert len(cs.cells) <= 27
