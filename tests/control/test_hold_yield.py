"""(H3), the hold point stepping aside for obstacles, and (H1)'s input, by hand.

Per obstacle: r = p_hold - p_o, a = r . v^ (> 0: still approaching), m = r - a v^; the
step is s n^ with n = m + b e^ (b = 1 m, e: up across v, or left of v in level flight),
s >= 0 the least with |m + s n^| = R, R = c while approaching, sqrt(c^2 - a^2) once
receding; nothing once |m| >= R.
"""
import math

import numpy as np
import pytest

from swarmctl.control.hold import (
    HOLD_GAINS,
    YIELD_BIAS_M,
    YIELD_MARGIN_M,
    HoldGains,
    hold_accel_mps2,
    hold_input_n,
    yield_offset_m,
)

C = 5.0


def test_constants_and_defaults():
    assert YIELD_BIAS_M == 1.0 and YIELD_MARGIN_M == 1.0
    assert HOLD_GAINS == HoldGains(4.0, 4.0, 2.0)


def test_an_approaching_obstacle_on_the_point_steps_it_up_by_c():
    """Obstacle 20 m west flying east at 2 m/s straight through the point: m = 0, n = up:
    the point steps (0, 0, 5); level flight: to the left of the path, (0, 5, 0)."""
    args = ([0, 0, 0], [[-20.0, 0, 0]], [[2.0, 0, 0]], C)
    assert yield_offset_m(*args) == pytest.approx([0, 0, 5.0])
    assert yield_offset_m(*args, horizontal=True) == pytest.approx([0, 5.0, 0])


def test_an_approaching_obstacle_with_a_miss_steps_to_the_clearance():
    """Miss vector m = (0, -2, 0): n = (0, -2, 1)/sqrt 5; s = -m.n + sqrt((m.n)^2 - 4 + 25)
    = -1.78885 + 4.91935 = 3.13050: |m + s n^| = 5."""
    off = yield_offset_m([0, 0, 0], [[-20.0, 2.0, 0]], [[2.0, 0, 0]], C)
    n = np.array([0, -2.0, 1.0]) / math.sqrt(5)
    s = -4 / math.sqrt(5) + math.sqrt(16 / 5 - 4 + 25)
    assert off == pytest.approx(s * n)
    assert np.linalg.norm(np.array([0, -2.0, 0]) + off) == pytest.approx(C)


def test_a_path_that_misses_by_the_clearance_moves_nothing():
    assert np.array_equal(yield_offset_m([0, 0, 0], [[-20.0, 5.0, 0]], [[2.0, 0, 0]], C),
                          np.zeros(3))
    assert np.array_equal(yield_offset_m([0, 0, 0], [[-20.0, 6.0, 0]], [[2.0, 0, 0]], C),
                          np.zeros(3))


def test_a_receding_obstacle_releases_the_point_as_its_position_clears():
    """3 m past the point (a = -3): R = sqrt(25 - 9) = 4: step (0, 0, 4); 5 m or more past:
    R = 0, no step."""
    assert yield_offset_m([0, 0, 0], [[3.0, 0, 0]], [[2.0, 0, 0]], C) == pytest.approx([0, 0, 4.0])
    assert np.array_equal(yield_offset_m([0, 0, 0], [[5.0, 0, 0]], [[2.0, 0, 0]], C), np.zeros(3))
    assert np.array_equal(yield_offset_m([0, 0, 0], [[6.0, 0, 0]], [[2.0, 0, 0]], C), np.zeros(3))


def test_a_static_obstacle_inside_the_clearance_pushes_the_point_out_to_it():
    """At rest 3 m west of the point (speeds up to 1 mm/s count as rest, 1 mm/s itself
    included): a = 0, m = r = (3, 0, 0), n = (3, 0, 1)/sqrt 10: the point ends c from the
    obstacle (a 'moving' one at 1 mm/s would be dead ahead: a step straight up)."""
    for v in ([0.0, 0, 0], [5e-4, 0, 0], [1e-3, 0, 0]):
        off = yield_offset_m([0, 0, 0], [[-3.0, 0, 0]], [v], C)
        assert np.linalg.norm(np.array([3.0, 0, 0]) + off) == pytest.approx(C)
        assert np.cross(off, [3.0, 0, 1.0]) == pytest.approx(np.zeros(3), abs=1e-12)
        assert off[0] > 0 and off[2] > 0
    assert np.array_equal(yield_offset_m([0, 0, 0], [[-6.0, 0, 0]], [[0.0, 0, 0]], C), np.zeros(3))


def test_level_flight_ignores_the_heights():
    """horizontal: an obstacle 4 m above, climbing at 1 m/s, counts as on the point's path;
    in 3-D its path misses the point by |(5.6, 0, -11.2)| = 12.5 m > c: no step."""
    off = yield_offset_m([0, 0, 10.0], [[-20.0, 0, 14.0]], [[2.0, 0, 1.0]], C, horizontal=True)
    assert off == pytest.approx([0, 5.0, 0])
    up = yield_offset_m([0, 0, 10.0], [[-20.0, 0, 14.0]], [[2.0, 0, 1.0]], C)
    assert np.array_equal(up, np.zeros(3))


def test_a_vertical_path_steps_the_point_east():
    """Obstacle coming down from 20 m above: 'up across v' vanishes, east is used."""
    off = yield_offset_m([0, 0, 0], [[0, 0, 20.0]], [[0, 0, -2.0]], C)
    assert off == pytest.approx([5.0, 0, 0])


def test_a_static_obstacle_on_the_point_in_level_flight_steps_east():
    """m = 0 and no direction (at rest, level): the step is along +x, c long."""
    off = yield_offset_m([1.0, 2.0, 3.0], [[1.0, 2.0, 3.0]], [[0, 0, 0]], C, horizontal=True)
    assert off == pytest.approx([5.0, 0, 0])


def test_the_steps_for_several_obstacles_add_up():
    one = yield_offset_m([0, 0, 0], [[-20.0, 0, 0]], [[2.0, 0, 0]], C)
    two = yield_offset_m([0, 0, 0], [[-20.0, 0, 0], [3.0, 0, 0]], [[2.0, 0, 0], [2.0, 0, 0]], C)
    assert two == pytest.approx(one + [0, 0, 4.0])
    assert np.array_equal(yield_offset_m([0, 0, 0], np.zeros((0, 3)), np.zeros((0, 3)), C),
                          np.zeros(3))


def test_hold_accel_and_input_by_hand():
    """1 m east of the point at rest: v_r = -(kp/kd) e = (-1, 0, 0), a = -kd (0 - v_r) =
    (-4, 0, 0); 10 m east: v_r capped at 2 m/s: a = (-8, 0, 0); u = m a + D v with
    m = 0.5, D = 0.1, v = (1, 0, 0): a = -4 (1 - (-1)) = -8 -> u = -4 + 0.1 = -3.9."""
    assert hold_accel_mps2([1.0, 0, 0], [0, 0, 0], [0, 0, 0]) == pytest.approx([-4.0, 0, 0])
    assert hold_accel_mps2([10.0, 0, 0], [0, 0, 0], [0, 0, 0]) == pytest.approx([-8.0, 0, 0])
    g = HoldGains(kp_ps2=2.0, kd_ps=1.0, speed_max_mps=10.0)
    assert hold_accel_mps2([3.0, 0, 0], [0, 0, 0], [0, 0, 0], g) == pytest.approx([-6.0, 0, 0])
    u = hold_input_n([1.0, 0, 0], [1.0, 0, 0], [0, 0, 0], 0.5, [0.1, 0.1, 0.1])
    assert u == pytest.approx([-3.9, 0, 0])
    assert hold_input_n([1.0, 0, 0], [1.0, 0, 0], [0, 0, 0], 0.5, 0.0, g) == pytest.approx(
        [0.5 * -(1.0 - -2.0), 0, 0])


def test_an_approaching_obstacle_just_before_the_point_still_clears_by_c():
    """0.5 m before the point and closing (a = 0.5 > 0): its path must clear, R = c, not
    the receding sqrt(c^2 - a^2) = 4.97 m: the point steps straight up by c."""
    off = yield_offset_m([0, 0, 0], [[-0.5, 0, 0]], [[2.0, 0, 0]], C)
    assert off == pytest.approx([0, 0, C], abs=1e-12)


def test_a_point_exactly_at_the_clearance_does_not_move():
    """c = 0.5 m, a static obstacle 0.5 m right above the point: |m| = R already, nothing
    to step (a step would lift the point through the obstacle to 0.5 m above it)."""
    assert np.array_equal(yield_offset_m([0, 0, 0], [[0, 0, 0.5]], [[0, 0, 0]], 0.5),
                          np.zeros(3))


def test_an_obstacle_far_off_does_not_hide_the_ones_after_it():
    """Each obstacle is judged on its own: one whose path misses by 6 m (> c) listed first
    leaves the step for the dead-ahead one after it, (0, 0, c)."""
    off = yield_offset_m([0, 0, 0], [[-20.0, 6.0, 0], [-20.0, 0, 0]],
                         [[2.0, 0, 0], [2.0, 0, 0]], C)
    assert off == pytest.approx([0, 0, C])


def test_level_flight_steps_to_the_left_of_any_heading():
    """horizontal: an obstacle flying north through the point: its left is west, the point
    steps (-c, 0, 0); one flying east at only 1 m/s: left is north, (0, c, 0)."""
    north = yield_offset_m([0, 0, 0], [[0, -20.0, 0]], [[0, 2.0, 0]], C, horizontal=True)
    assert north == pytest.approx([-C, 0, 0])
    slow = yield_offset_m([0, 0, 0], [[-20.0, 0, 0]], [[1.0, 0, 0]], C, horizontal=True)
    assert slow == pytest.approx([0, C, 0])


def test_a_vertical_path_with_a_miss_leans_east():
    """Coming down 1 m south of the point: m = (0, 1, 0), e = east, n = (1, 1, 0)/sqrt 2,
    s = -1/sqrt 2 + sqrt(1/2 - 1 + 25) = 3 sqrt 2: the step is (3, 3, 0), m + s n^ = (3, 4, 0)
    of length c."""
    off = yield_offset_m([0, 0, 0], [[0, -1.0, 20.0]], [[0, 0, -2.0]], C)
    assert off == pytest.approx([3.0, 3.0, 0])


def test_a_climbing_path_leans_along_the_unit_up_across_it():
    """v = (3, 0, 4) (v^ = (0.6, 0, 0.8)), 10 m before the point, passing 1 m south of it:
    m = (0, 1, 0), e = up - 0.8 v^ = (-0.48, 0, 0.36), e^ = (-0.8, 0, 0.6);
    n = m + e^, |n| = sqrt 2, s = 3 sqrt 2: the step is 3 (-0.8, 1, 0.6) = (-2.4, 3, 1.8)."""
    off = yield_offset_m([0, 0, 0], [[-6.0, -1.0, -8.0]], [[3.0, 0, 4.0]], C)
    assert off == pytest.approx([-2.4, 3.0, 1.8])
    assert np.linalg.norm(np.array([0, 1.0, 0]) + off) == pytest.approx(C)


def test_a_static_obstacle_a_nanometre_off_in_level_flight_pushes_the_point_away():
    """1e-9 m east of the point (the least offset taken as a direction): the point moves
    west, away from the obstacle, c - 1e-9 m; not east through it (what an obstacle with
    no offset at all gets)."""
    off = yield_offset_m([0, 0, 0], [[1e-9, 0, 0]], [[0, 0, 0]], C, horizontal=True)
    assert off == pytest.approx([-C, 0, 0], abs=1e-6)
