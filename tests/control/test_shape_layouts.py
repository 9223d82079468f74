"""Each slot layout of swarmctl/control/shapes.py by hand, and the shape's graph."""
import math

import numpy as np
import pytest

from swarmctl.control.shapes import (SHAPE_TYPES, WEDGE_HALF_ANGLE_RAD, ShapeError,
                                     desired_from_offsets, pair_distances, shape_edges,
                                     slot_offsets)


def test_the_shape_table():
    assert SHAPE_TYPES == ("line", "ring", "grid", "wedge", "custom")
    assert WEDGE_HALF_ANGLE_RAD == pytest.approx(math.pi / 4)
    assert issubclass(ShapeError, ValueError)


def test_a_line_is_centred_on_its_middle_and_turns_with_the_heading():
    """3 slots 10 m apart: x = -10, 0, 10; heading 90 deg (toward +y): y = -10, 0, 10."""
    assert slot_offsets("line", 3, 10.0) == pytest.approx(
        np.array([[-10.0, 0, 0], [0, 0, 0], [10.0, 0, 0]]))
    assert slot_offsets("line", 3, 10.0, math.pi / 2) == pytest.approx(
        np.array([[0, -10.0, 0], [0, 0, 0], [0, 10.0, 0]]), abs=1e-12)
    turned = slot_offsets("line", 2, 10.0, math.pi / 6)
    assert turned[1] == pytest.approx([5 * math.cos(math.pi / 6), 5 * math.sin(math.pi / 6), 0])


def test_small_rings_and_a_triangle():
    """n = 1: the origin; n = 2: two slots spacing apart; n = 3: radius s / (2 sin 60 deg)
    = s/sqrt(3), the first slot on +x."""
    assert np.array_equal(slot_offsets("ring", 1, 10.0), np.zeros((1, 3)))
    assert slot_offsets("ring", 2, 10.0) == pytest.approx(np.array([[-5.0, 0, 0], [5.0, 0, 0]]))
    tri = slot_offsets("ring", 3, 10.0)
    assert tri[0] == pytest.approx([10 / math.sqrt(3), 0, 0], abs=1e-12)
    assert tri[1] == pytest.approx([-5 / math.sqrt(3), 5.0, 0], abs=1e-12)


def test_a_grid_fills_rows_of_ceil_sqrt_n_columns_southward():
    """5 slots, 3 columns: (0,0) (10,0) (20,0) / (0,-10) (10,-10), minus the mean (8, -4)."""
    raw = np.array([[0, 0], [10, 0], [20, 0], [0, -10], [10, -10]], float) - [8.0, -4.0]
    assert slot_offsets("grid", 5, 10.0)[:, :2] == pytest.approx(raw)


def test_a_wedge_has_its_apex_ahead_and_alternates_right_and_left():
    """Slot 1 at (-s cos 45, +s sin 45), slot 2 at (-s cos 45, -s sin 45), slot 3 at
    rank 2 on the left: (-2 s cos 45, 2 s sin 45); centred."""
    h = 10 * math.sqrt(0.5)
    raw = np.array([[0, 0], [-h, h], [-h, -h], [-2 * h, 2 * h]]) - [-h, 0.5 * h]
    assert slot_offsets("wedge", 4, 10.0)[:, :2] == pytest.approx(raw)


def test_custom_points_are_centred_in_all_three_axes():
    pts = [[0, 0, 0], [10, 0, 4], [0, 20, 2]]
    off = slot_offsets("custom", 3, points_enu_m=pts)
    assert off == pytest.approx(np.array(pts, float) - [10 / 3, 20 / 3, 2.0])
    assert slot_offsets("custom", 1, None, points_enu_m=[[5, 5, 5]]) == pytest.approx(
        np.zeros((1, 3)))


@pytest.mark.parametrize("pts, got", [(None, 0), ([1.0, 2.0, 3.0], 0), ([[1, 2, 3]], 1),
                                      ([[1, 2], [3, 4]], 2)])
def test_custom_points_must_be_one_xyz_per_vehicle(pts, got):
    with pytest.raises(ShapeError, match=rf"custom shape: expected 2 points \[x, y, z\] "
                                         rf"\(one per vehicle\), got {got}$"):
        slot_offsets("custom", 2, points_enu_m=pts)


@pytest.mark.parametrize("spacing", [None, 0.0, -1.0, float("inf"), float("nan")])
def test_a_built_shape_needs_a_positive_spacing(spacing):
    with pytest.raises(ShapeError, match="shape ring: spacing_m must be a positive number"):
        slot_offsets("ring", 3, spacing)


def test_no_vehicles_or_an_unknown_type_is_refused():
    with pytest.raises(ShapeError, match="at least one vehicle"):
        slot_offsets("line", 0, 10.0)
    with pytest.raises(ShapeError, match=r"shape type 'star': expected one of line, ring, grid, "
                                         r"wedge, custom"):
        slot_offsets("star", 3, 10.0)


def test_pair_distances_and_the_delta_cap_per_pair():
    c = np.array([[0.0, 0, 0], [3.0, 4.0, 0], [0.0, 0, 12.0]])
    assert pair_distances(c, [0, 0, 1], [1, 2, 2]) == pytest.approx([5.0, 12.0, 13.0])
    assert desired_from_offsets(c, [0, 0, 1], [1, 2, 2], [50.0, 10.0, 13.0]) == pytest.approx(
        [5.0, 10.0, 13.0])


def test_shape_edges_are_the_pairs_strictly_within_delta_minus_eps():
    """Slots at 0, 10, 20 m: Delta 20 keeps (0,1), (1,2) (20 is not < 20); Delta 20.5: all;
    eps 0.6 with Delta 20.5: 20 is not < 19.9; per-vehicle Delta (15, 50, 50) or
    (50, 50, 15): pair (0,2) uses the smaller, 15."""
    c = np.array([[0.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0]])
    pairs = lambda ij: list(zip(ij[0].tolist(), ij[1].tolist()))  # noqa: E731
    assert pairs(shape_edges(c, 20.0)) == [(0, 1), (1, 2)]
    assert pairs(shape_edges(c, 20.5)) == [(0, 1), (0, 2), (1, 2)]
    assert pairs(shape_edges(c, 20.5, 0.6)) == [(0, 1), (1, 2)]
    assert pairs(shape_edges(c, np.array([15.0, 50.0, 50.0]))) == [(0, 1), (1, 2)]
    assert pairs(shape_edges(c, np.array([50.0, 50.0, 15.0]))) == [(0, 1), (1, 2)]


def test_sub_metre_spacing_edges_of_four_slots_and_the_exact_refusal():
    """Spacing 0.5 m is a shape; four slots 10 m apart on a line with Delta 15: three
    edges; no vehicles: the one-sentence refusal."""
    assert slot_offsets("line", 2, 0.5) == pytest.approx(np.array([[-0.25, 0, 0], [0.25, 0, 0]]))
    c = slot_offsets("line", 4, 10.0)
    i, j = shape_edges(c, 15.0)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1), (1, 2), (2, 3)]
    with pytest.raises(ShapeError, match=r"^a shape needs at least one vehicle$"):
        slot_offsets("line", 0, 10.0)
