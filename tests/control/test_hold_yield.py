"""(H3), the hold point stepping aside for obstacles, and (H1)'s input, by hand.

Per obstacle: r = p_hold - p_o, a = r . v^ (> 0: still approaching), m = r - a v^; the
step is s n^ with n = m + b e^ (b = 1 m, e: up across v, or left of v in level flight),
s >= 0 the least with |m + s n^| = R, R = c while approaching, sqrt(c^2 - a^2) once
receding; nothing once |m| >= R.
"""
import math

import numpy as np
import pytest

from swarmctl.control.hold import (HOLD_GAINS, YIELD_BIAS_M, YIELD_MARGIN_M, HoldGains,
                                   hold_accel_mps2, hold_input_n, yield_offset_m)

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
    """At rest 3 m west of the point (speeds below 1 mm/s count as rest): a = 0, m = r =
    (3, 0, 0), n = (3, 0, 1)/sqrt 10: the point ends c from the obstacle."""
    for v in ([0.0, 0, 0], [5e-4, 0, 0]):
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
