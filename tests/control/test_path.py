"""The route geometry of swarmctl/control/path.py: lines and corner fillets by arc length.

A corner of turn angle theta rounded with radius R has tangent length R tan(theta/2), at
most half of each adjacent leg (the radius shrinks to fit); its arc is R theta long.
"""
import math

import numpy as np
import pytest

from swarmctl.control.path import (MAX_TURN_DEG, MIN_LEG_M, Arc, Line, ReferenceError,
                                   piece_state, pieces)


def _ends(pc):
    p0, t0, _ = piece_state(pc, 0.0)
    p1, t1, _ = piece_state(pc, pc.length)
    return p0, t0, p1, t1


def _assert_continuous(out):
    for a, b in zip(out, out[1:]):
        _, _, pa, ta = _ends(a)
        pb, tb, _, _ = _ends(b)
        assert pa == pytest.approx(pb, abs=1e-9)
        assert ta == pytest.approx(tb, abs=1e-9)


def test_constants():
    assert MAX_TURN_DEG == 170.0 and MIN_LEG_M == 1e-6
    assert issubclass(ReferenceError, ValueError)


def test_a_line_moves_along_its_direction_without_curvature():
    ln = Line(np.array([1.0, 2.0, 3.0]), np.array([0.6, 0.8, 0.0]), 10.0)
    p, t, k = piece_state(ln, 5.0)
    assert p == pytest.approx([4.0, 6.0, 3.0]) and t == pytest.approx([0.6, 0.8, 0.0])
    assert np.array_equal(k, np.zeros(3))


def test_an_arc_turns_from_d1_toward_n_with_curvature_one_over_r():
    """Quarter circle of radius 10 from (90, 0, 0) heading east, centre (90, 10, 0): at
    s = 5 pi it is at (100, 10, 0) heading north; curvature vector n/R at the start and
    (-d1)/R at the end (toward the centre)."""
    arc = Arc(np.array([90.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 10.0,
              5 * math.pi)
    p, t, k = piece_state(arc, 0.0)
    assert p == pytest.approx([90, 0, 0]) and t == pytest.approx([1, 0, 0])
    assert k == pytest.approx([0, 0.1, 0])
    p, t, k = piece_state(arc, 5 * math.pi)
    assert p == pytest.approx([100, 10, 0]) and t == pytest.approx([0, 1, 0], abs=1e-12)
    assert k == pytest.approx([-0.1, 0, 0], abs=1e-12)
    p, _, _ = piece_state(arc, 2.5 * math.pi)     # halfway: 45 deg round the centre
    assert p == pytest.approx([90 + 10 * math.sqrt(0.5), 10 - 10 * math.sqrt(0.5), 0])


def test_a_right_angle_corner_is_a_quarter_circle_of_the_radius():
    """(0,0)->(100,0)->(100,100), R = 10: tangent length 10: Line 90, Arc 5 pi, Line 90."""
    out, radii = pieces([[0, 0, 0], [100, 0, 0], [100, 100, 0]], 10.0, closed=False)
    assert [type(pc) for pc in out] == [Line, Arc, Line]
    assert [pc.length for pc in out] == pytest.approx([90.0, 5 * math.pi, 90.0])
    assert radii == pytest.approx([10.0])
    arc = out[1]
    assert arc.a == pytest.approx([90, 0, 0]) and arc.n == pytest.approx([0, 1, 0])
    assert arc.d1 == pytest.approx([1, 0, 0]) and arc.radius == pytest.approx(10.0)
    assert out[2].a == pytest.approx([100, 10, 0]) and out[2].u == pytest.approx([0, 1, 0])
    assert out[0].a == pytest.approx([0, 0, 0])
    _assert_continuous(out)


def test_a_120_degree_corner_has_tangent_r_tan_60():
    """Heading east then turning 120 deg (to (-0.5, 0.866)): tangent 10 tan 60 deg =
    17.3205 m, arc 10 * 2 pi/3."""
    b = np.array([100.0, 0, 0])
    c = b + 100 * np.array([-0.5, math.sqrt(3) / 2, 0])
    out, radii = pieces([[0, 0, 0], b, c], 10.0, closed=False)
    t = 10 * math.tan(math.radians(60))
    assert [pc.length for pc in out] == pytest.approx([100 - t, 10 * 2 * math.pi / 3, 100 - t])
    _assert_continuous(out)


def test_short_legs_shrink_the_radius_to_half_a_leg():
    """Legs of 10 m, R = 20 asked: the tangent is at most 5 m, so R = 5/tan 45 deg = 5."""
    out, radii = pieces([[0, 0, 0], [10, 0, 0], [10, 10, 0]], 20.0, closed=False)
    assert radii == pytest.approx([5.0])
    assert [pc.length for pc in out] == pytest.approx([5.0, 2.5 * math.pi, 5.0])
    _, r2 = pieces([[0, 0, 0], [6, 0, 0], [6, 30, 0]], 20.0, closed=False)
    assert r2 == pytest.approx([3.0])       # the shorter leg (6 m) sets the room


def test_legs_used_up_by_two_arcs_leave_no_line_between_them():
    """(0,0)->(10,0)->(10,10)->(20,10), R = 100: each corner takes 5 m of the middle
    leg: Line 5, Arc, Arc, Line 5."""
    out, radii = pieces([[0, 0, 0], [10, 0, 0], [10, 10, 0], [20, 10, 0]], 100.0, closed=False)
    assert [type(pc) for pc in out] == [Line, Arc, Arc, Line]
    assert radii == pytest.approx([5.0, 5.0])
    assert out[2].n == pytest.approx([1, 0, 0])      # the second turn is to the right (east)
    _assert_continuous(out)


def test_collinear_points_are_straight_lines_without_an_arc():
    out, radii = pieces([[0, 0, 0], [100, 0, 0], [200, 0, 0]], 10.0, closed=False)
    assert [type(pc) for pc in out] == [Line, Line] and radii == []
    assert [pc.length for pc in out] == pytest.approx([100.0, 100.0])


def test_a_two_point_route_is_one_line():
    out, radii = pieces([[0, 0, 0], [3, 4, 0]], 10.0, closed=False)
    assert len(out) == 1 and out[0].length == pytest.approx(5.0) and radii == []
    assert out[0].u == pytest.approx([0.6, 0.8, 0])


def test_turns_sharper_than_170_degrees_are_refused():
    """175 deg: refused naming the turn and the waypoint; 165 deg: flown."""
    def turn(deg):
        a = math.radians(180 - deg)
        return [[0, 0, 0], [100, 0, 0], [100 - 100 * math.cos(a), 100 * math.sin(a), 0]]
    with pytest.raises(ReferenceError, match=r"turn of 175 deg at waypoint \(100.0, 0.0, 0.0\): "
                                             r"sharper than 170 deg \(add a waypoint\)"):
        pieces(turn(175), 10.0, closed=False)
    out, _ = pieces(turn(165), 10.0, closed=False)
    assert [type(pc) for pc in out] == [Line, Arc, Line]
    pieces(turn(169.9), 10.0, closed=False)


def test_coincident_points_are_refused():
    with pytest.raises(ReferenceError, match="coincide"):
        pieces([[0, 0, 0], [0, 0, 0], [5, 0, 0]], 10.0, closed=False)
    with pytest.raises(ReferenceError, match="coincide"):
        pieces([[0, 0, 0], [5, 0, 0], [0, 0, 0]], 10.0, closed=True)
    pieces([[0, 0, 0], [2e-6, 0, 0]], 10.0, closed=False)     # above MIN_LEG_M: a leg


def test_a_closed_square_starts_and_ends_in_the_middle_of_the_first_leg():
    """Square of side 100, R = 10: four quarter arcs and lines of 80 (the first leg split
    in two halves of 40): length 320 + 20 pi, from and back to (50, 0, 0)."""
    sq = [[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0]]
    out, radii = pieces(sq, 10.0, closed=True)
    assert radii == pytest.approx([10.0] * 4)
    assert sum(pc.length for pc in out) == pytest.approx(320 + 20 * math.pi)
    assert [type(pc) for pc in out] == [Line, Arc, Line, Arc, Line, Arc, Line, Arc, Line]
    assert out[0].a == pytest.approx([50, 0, 0]) and out[0].length == pytest.approx(40.0)
    assert out[-1].a == pytest.approx([10, 0, 0]) and out[-1].length == pytest.approx(40.0)
    _assert_continuous(out + out[:1])


def test_a_closed_route_whose_corner_uses_the_half_leg_has_no_head_line():
    """Square of side 20, R = 100: each tangent is 10 m, half a leg: no line pieces."""
    out, radii = pieces([[0, 0, 0], [20, 0, 0], [20, 20, 0], [0, 20, 0]], 100.0, closed=True)
    assert all(isinstance(pc, Arc) for pc in out) and len(out) == 4
    assert radii == pytest.approx([10.0] * 4)
    _assert_continuous(out + out[:1])


def test_a_climbing_corner_turns_in_its_own_plane():
    """(0,0,0)->(10,0,0)->(10,0,10): the arc's normal is +z (up), radius 5 with R = 5."""
    out, _ = pieces([[0, 0, 0], [10, 0, 0], [10, 0, 10]], 5.0, closed=False)
    assert out[1].n == pytest.approx([0, 0, 1])
    _assert_continuous(out)


def test_rounding_of_unit_vectors_does_not_break_the_turn_angle():
    """d1 . d2 of two equal unit vectors can round to just above 1 (and of opposite ones
    to just below -1): the clip keeps acos defined: a straight continuation is straight, a
    reversal is refused as a 180 deg turn (not a math domain error)."""
    a = np.array([37.7, -22.2, -73.0])
    d = a / np.linalg.norm(a)
    assert d @ d > 1.0                                   # the rounding this guards against
    out, radii = pieces([np.zeros(3), a, 2 * a], 10.0, closed=False)
    assert [type(pc) for pc in out] == [Line, Line] and radii == []
    b = np.array([78.1, -54.6, 24.6])
    assert (b / np.linalg.norm(b)) @ (-b / np.linalg.norm(-b)) < -1.0
    with pytest.raises(ReferenceError, match="turn of 180 deg"):
        pieces([np.zeros(3), b, np.zeros(3)], 10.0, closed=False)


def test_a_30_degree_corner_is_rounded_too():
    """Only turns below 1e-6 rad count as straight: 30 deg gets an arc of R = 10, tangent
    10 tan 15 deg = 2.6795 m."""
    c = [100 + 100 * math.cos(math.radians(30)), 100 * math.sin(math.radians(30)), 0]
    out, radii = pieces([[0, 0, 0], [100, 0, 0], c], 10.0, closed=False)
    assert [type(pc) for pc in out] == [Line, Arc, Line]
    assert out[0].length == pytest.approx(100 - 10 * math.tan(math.radians(15)))
    assert out[1].length == pytest.approx(10 * math.radians(30))


def test_the_refusal_names_the_waypoint_to_a_tenth_of_a_metre():
    with pytest.raises(ReferenceError, match=r"at waypoint \(100.0, 0.0, 0.0\)"):
        pieces([[0, 0, 0], [100.04, 0, 0], [0, 1, 0]], 10.0, closed=False)


def test_a_leg_of_exactly_min_leg_is_a_leg_and_the_refusal_is_one_sentence():
    pieces([[0, 0, 0], [MIN_LEG_M, 0, 0]], 10.0, closed=False)
    with pytest.raises(ReferenceError, match=r"^two consecutive route points coincide$"):
        pieces([[0, 0, 0], [0, 0, 0]], 10.0, closed=False)


def test_each_corner_has_the_room_of_its_own_two_legs():
    """(0,0) -> (100,0) -> (100,100) -> (105,100), R = 10: the first corner has legs of 100 m
    (tangent 10, R = 10), the second one a 5 m leg (tangent 2.5, R = 2.5)."""
    _, radii = pieces([[0, 0, 0], [100, 0, 0], [100, 100, 0], [105, 100, 0]], 10.0,
                      closed=False)
    assert radii == pytest.approx([10.0, 2.5])
    _, r2 = pieces([[0, 0, 0], [5, 0, 0], [5, 100, 0], [105, 100, 0]], 10.0, closed=False)
    assert r2 == pytest.approx([2.5, 10.0])


def _assert_closed_loop(out, mid):
    """Pieces of a closed route: continuous, from and back to ``mid``."""
    _assert_continuous(out + out[:1])
    assert piece_state(out[0], 0.0)[0] == pytest.approx(mid, abs=1e-9)
    assert piece_state(out[-1], out[-1].length)[0] == pytest.approx(mid, abs=1e-9)


def test_a_closed_quadrilateral_off_the_origin_with_unequal_legs_and_corners():
    """(10,10) -> (110,10) -> (110,60) -> (10,80): corners of different angles, legs of
    different lengths: from the middle of the first leg (60, 10) round and back to it."""
    pts = [[10, 10, 0], [110, 10, 0], [110, 60, 0], [10, 80, 0]]
    out, radii = pieces(pts, 10.0, closed=True)
    assert len(radii) == 4
    assert out[0].u == pytest.approx([1, 0, 0])
    _assert_closed_loop(out, [60, 10, 0])


def test_short_lines_and_small_arcs_are_kept():
    """R = 0.6 m at two right-angle corners 2 m apart: arcs with tangent 0.6 m and a 0.8 m
    line between them; a closed 2.4 m x 50 m rectangle: a 0.6 m head line back to the
    middle of its first leg."""
    out, radii = pieces([[0, 0, 0], [100, 0, 0], [100, 2, 0], [200, 2, 0]], 0.6, closed=False)
    assert [type(pc) for pc in out] == [Line, Arc, Line, Arc, Line]
    assert out[2].length == pytest.approx(0.8) and radii == pytest.approx([0.6, 0.6])
    _assert_continuous(out)
    rect, r2 = pieces([[0, 0, 0], [2.4, 0, 0], [2.4, 50, 0], [0, 50, 0]], 0.6, closed=True)
    assert r2 == pytest.approx([0.6] * 4)
    assert rect[-1].length == pytest.approx(0.6) and isinstance(rect[-1], Line)
    _assert_closed_loop(rect, [1.2, 0, 0])


def test_a_closed_route_whose_first_corner_is_not_square():
    """(0,0) -> (100,0) -> (100,50) -> (-30,80): the corner at the start is not 90 deg, so
    its tangent (R tan(theta/2)) differs from R and from the next corner's: the head line
    still joins the middle of the first leg."""
    out, _ = pieces([[0, 0, 0], [100, 0, 0], [100, 50, 0], [-30, 80, 0]], 10.0, closed=True)
    _assert_closed_loop(out, [50, 0, 0])
