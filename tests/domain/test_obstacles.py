"""The moving obstacles' paths (swarmctl/domain/obstacles.py): each a pure function of time,
checked against its closed form at hand-worked times, the vectorised and scalar forms alike."""
import math

import numpy as np
import pytest

from swarmctl.config import ObstacleCfg
from swarmctl.domain.obstacles import (ConstantVelocity, Obstacle, RotatingVelocity, Waypoints,
                                       build_obstacle, build_obstacles, obstacle_states,
                                       obstacle_states_at)


def test_constant_velocity_is_start_plus_v_t():
    """p(t) = p0 + v t, p'(t) = v: at t = 2.5 s from (1, 2, 3) at (2, -1, 0.5) m/s the
    obstacle is at (6, -0.5, 4.25) m."""
    path = ConstantVelocity((1.0, 2.0, 3.0), (2.0, -1.0, 0.5))
    p, v = path.state(2.5)
    assert np.allclose(p, [6.0, -0.5, 4.25]) and np.allclose(v, [2.0, -1.0, 0.5])
    ps, vs = path.states_at([0.0, 1.0, 2.5])
    assert ps.shape == (3, 3) and vs.shape == (3, 3)
    assert np.allclose(ps, [[1, 2, 3], [3, 1, 3.5], [6, -0.5, 4.25]])
    assert np.allclose(vs, [[2, -1, 0.5]] * 3)


def test_rotating_velocity_is_the_papers_obstacle_1():
    """p' = [a cos(w t), -a sin(w t), 0]: integrated from p0, p = p0 + a/w [sin(w t),
    cos(w t) - 1, 0]. a = 2 m/s, w = 0.5 rad/s: a quarter turn (t = pi) is p0 + (4, -4, 0)
    moving at (0, -2, 0); half a turn (t = 2 pi) p0 + (0, -8, 0) moving at (-2, 0, 0)."""
    path = RotatingVelocity((10.0, 20.0, 5.0), speed_mps=2.0, rate_rps=0.5)
    p, v = path.state(math.pi)
    assert np.allclose(p, [14.0, 16.0, 5.0]) and np.allclose(v, [0.0, -2.0, 0.0])
    ps, vs = path.states_at([0.0, 2 * math.pi])
    assert np.allclose(ps, [[10, 20, 5], [10, 12, 5]])
    assert np.allclose(vs, [[2, 0, 0], [-2, 0, 0]], atol=1e-12)
    # its speed is a at every time, and it never moves vertically
    _, vs = path.states_at(np.linspace(0.0, 20.0, 41))
    assert np.allclose(np.linalg.norm(vs, axis=1), 2.0) and np.all(vs[:, 2] == 0.0)


def test_rotating_velocity_defaults_are_the_papers():
    """Section 4: a = 2 m/s, w = 0.01 rad/s."""
    path = RotatingVelocity((0.0, 0.0, 0.0))
    assert path.speed_mps == 2.0 and path.rate_rps == 0.01
    p, v = path.state(100.0)                       # w t = 1 rad
    assert np.allclose(p, [200 * math.sin(1.0), 200 * (math.cos(1.0) - 1.0), 0.0])
    assert np.allclose(v, [2 * math.cos(1.0), -2 * math.sin(1.0), 0.0])


def test_waypoints_run_the_polyline_at_the_speed_and_hold_the_last_point():
    """(0,0,0) -> (10,0,0) -> (10,5,0) at 2 m/s: 15 m, 7.5 s. t = 3 s: 6 m along the first leg;
    t = 5.0 s (10 m) exactly at the corner, moving along the second leg; t = 6 s: 2 m up the
    second; from 7.5 s on at the last point, at rest."""
    path = Waypoints(((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 5.0, 0.0)), 2.0)
    ps, vs = path.states_at([0.0, 3.0, 5.0, 6.0, 7.4, 7.5, 100.0])
    assert np.allclose(ps, [[0, 0, 0], [6, 0, 0], [10, 0, 0], [10, 2, 0], [10, 4.8, 0],
                            [10, 5, 0], [10, 5, 0]])
    assert np.allclose(vs, [[2, 0, 0], [2, 0, 0], [0, 2, 0], [0, 2, 0], [0, 2, 0],
                            [0, 0, 0], [0, 0, 0]])
    p, v = path.state(3.0)
    assert np.allclose(p, [6, 0, 0]) and np.allclose(v, [2, 0, 0])


def test_waypoints_with_unequal_legs_move_along_each_legs_direction():
    """(1,1,1) -> (4,5,1) (5 m) -> (4,5,-1) (2 m) at 1 m/s: t = 2.5 s is half of the first
    leg, (2.5, 3, 1), velocity (0.6, 0.8, 0); t = 6 s is 1 m down the second, (4, 5, 0)."""
    path = Waypoints(((1.0, 1.0, 1.0), (4.0, 5.0, 1.0), (4.0, 5.0, -1.0)), 1.0)
    ps, vs = path.states_at([2.5, 6.0])
    assert np.allclose(ps, [[2.5, 3.0, 1.0], [4.0, 5.0, 0.0]])
    assert np.allclose(vs, [[0.6, 0.8, 0.0], [0.0, 0.0, -1.0]])


def test_looping_waypoints_start_over_after_the_last_point():
    """Looped, the 15 m path at 2 m/s restarts every 7.5 s (it jumps back to the first point):
    t = 10.5 s is 6 m along the first leg again."""
    path = Waypoints(((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 5.0, 0.0)), 2.0, loop=True)
    ps, vs = path.states_at([7.5, 10.5, 13.0])
    assert np.allclose(ps, [[0, 0, 0], [6, 0, 0], [10, 1, 0]])
    assert np.allclose(vs, [[2, 0, 0], [2, 0, 0], [0, 2, 0]])


@pytest.mark.parametrize("points", [((3.0, 4.0, 5.0),), ((3.0, 4.0, 5.0), (3.0, 4.0, 5.0))])
def test_a_single_point_or_zero_length_path_stands_still(points):
    """One point, or points that coincide (length 0): the obstacle stands there, at rest."""
    for loop in (False, True):
        ps, vs = Waypoints(points, 2.0, loop).states_at([0.0, 1.0, 50.0])
        assert np.allclose(ps, [[3, 4, 5]] * 3) and np.all(vs == 0.0)


def test_an_obstacle_waits_at_its_start_until_it_appears():
    """``t_start_s``: the path's clock starts then; before it the obstacle is at its start."""
    ob = Obstacle("o", ConstantVelocity((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), 2.0, t_start_s=4.0)
    ps, _ = ob.states_at([0.0, 4.0, 6.5])
    assert np.allclose(ps[:, 0], [0.0, 0.0, 2.5])
    p, v = ob.state(6.5)
    assert np.allclose(p, [2.5, 0, 0]) and np.allclose(v, [1, 0, 0])
    assert ob.radius_m == 2.0 and Obstacle("o", ob.path).t_start_s == 0.0
    assert Obstacle("o", ob.path).radius_m == 0.0


def test_obstacle_states_stack_every_obstacle_per_time():
    """(T, M, 3) over the times and the obstacles in order; (M, 3) at one time; none: (T, 0, 3)."""
    a = Obstacle("a", ConstantVelocity((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    b = Obstacle("b", ConstantVelocity((0.0, 5.0, 0.0), (0.0, 0.0, -1.0)))
    ps, vs = obstacle_states_at([a, b], [0.0, 2.0])
    assert ps.shape == (2, 2, 3) and vs.shape == (2, 2, 3)
    assert np.allclose(ps[1], [[2, 0, 0], [0, 5, -2]])
    assert np.allclose(vs[0], [[1, 0, 0], [0, 0, -1]])
    p, v = obstacle_states([a, b], 3.0)
    assert np.allclose(p, [[3, 0, 0], [0, 5, -3]]) and np.allclose(v, [[1, 0, 0], [0, 0, -1]])
    ps, vs = obstacle_states_at([], [0.0, 1.0, 2.0])
    assert ps.shape == (3, 0, 3) and vs.shape == (3, 0, 3)
    p, v = obstacle_states([], 1.0)
    assert p.shape == (0, 3) and v.shape == (0, 3)


def test_configured_obstacles_become_their_paths():
    """Each ``obstacles[]`` entry's path type, parameters, radius and appearance time carry over."""
    cfgs = [
        ObstacleCfg(id="c", path={"type": "constant", "start_enu_m": [1, 2, 3],
                                  "velocity_enu_mps": [0, 1, 0]}, radius_m=1.5, t_start_s=2.0),
        ObstacleCfg(id="r", path={"type": "rotating", "start_enu_m": [0, 0, 0],
                                  "speed_mps": 3.0, "rate_rps": 0.25}),
        ObstacleCfg(id="w", path={"type": "waypoints", "points_enu_m": [[0, 0, 0], [4, 0, 0]],
                                  "speed_mps": 2.0, "loop": True}),
    ]
    c, r, w = (build_obstacle(o) for o in cfgs)
    assert c == Obstacle("c", ConstantVelocity((1.0, 2.0, 3.0), (0.0, 1.0, 0.0)), 1.5, 2.0)
    assert r == Obstacle("r", RotatingVelocity((0.0, 0.0, 0.0), 3.0, 0.25), 0.0, 0.0)
    assert w.obstacle_id == "w" and isinstance(w.path, Waypoints)
    assert w.path.points_enu_m == ((0.0, 0.0, 0.0), (4.0, 0.0, 0.0))
    assert w.path.speed_mps == 2.0 and w.path.loop is True
    assert np.allclose(w.state(3.0)[0], [2.0, 0.0, 0.0])        # looped: 6 m is 2 m in again

    class Cfg:
        obstacles = cfgs
    assert build_obstacles(Cfg()) == [c, r, w]


def test_a_scalar_time_is_one_sample():
    """``states_at`` of one time (not an array) is the (1, 3) of that time, for every path and
    for the obstacle list ((1, M, 3), and (1, 0, 3) with no obstacles)."""
    for path, p_expected in ((ConstantVelocity((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), [2, 0, 0]),
                             (RotatingVelocity((0.0, 0.0, 0.0), 2.0, 0.5), [4 * math.sin(1.0),
                                                                            4 * (math.cos(1.0) - 1), 0]),
                             (Waypoints(((0.0, 0.0, 0.0), (9.0, 0.0, 0.0)), 1.0), [2, 0, 0])):
        ps, vs = path.states_at(2.0)
        assert ps.shape == (1, 3) and vs.shape == (1, 3) and np.allclose(ps[0], p_expected)
    ps, vs = obstacle_states_at([], 2.0)
    assert ps.shape == (1, 0, 3) and vs.shape == (1, 0, 3)
    ob = Obstacle("a", ConstantVelocity((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    ps, _ = obstacle_states_at([ob], 2.0)
    assert ps.shape == (1, 1, 3) and np.allclose(ps[0, 0], [2, 0, 0])


def test_integer_coordinates_give_float_states():
    """The kernels take float arrays: a path written in whole metres (as YAML gives them) still
    moves continuously, 2.5 m along at t = 1.25 s, and reports float velocities."""
    path = Waypoints(((0, 0, 0), (10, 0, 0)), 2)
    ps, vs = path.states_at([1.25])
    assert np.allclose(ps, [[2.5, 0, 0]]) and ps.dtype == float and vs.dtype == float
    ps, vs = ConstantVelocity((0, 0, 0), (1, 2, 3)).states_at([1])
    assert ps.dtype == float and vs.dtype == float and np.allclose(vs, [[1, 2, 3]])


def test_a_path_shorter_than_a_metre_is_still_flown():
    """0.5 m at 0.25 m/s: halfway (0.25 m) at t = 1 s, at its end from 2 s."""
    path = Waypoints(((0.0, 0.0, 0.0), (0.5, 0.0, 0.0)), 0.25)
    ps, vs = path.states_at([1.0, 2.0])
    assert np.allclose(ps, [[0.25, 0, 0], [0.5, 0, 0]]) and np.allclose(vs, [[0.25, 0, 0], [0, 0, 0]])
