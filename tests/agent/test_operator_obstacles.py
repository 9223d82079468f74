"""Operator obstacles (swarmctl/agent/operator_obstacles.py), pure.

Facts: an operator obstacle is a sphere whose centre flies a path in the agent's vehicle
time from the moment it was added or moved; the agent is given the point of the surface
nearest to it (centre distance - radius) with the obstacle's velocity, and only while
that distance is below the detection range (geometry.obstacle_detection_m, else Delta).
Inputs: positions |x| <= 1e5 m, speeds |v| <= 100 m/s, radius in [0, 1000] m, 1..100
waypoints at a speed in (0, 100] m/s, at most 64 obstacles.
"""
from types import SimpleNamespace as NS

import pytest

from swarmctl.agent import operator_obstacles as oo
from swarmctl.domain.obstacles import ConstantVelocity, Waypoints


def err(fn, *a, match):
    with pytest.raises(oo.ObstacleCommandError) as e:
        fn(*a)
    assert match in str(e.value), str(e.value)
    return str(e.value)


# --- inputs ---------------------------------------------------------------------
@pytest.mark.parametrize("x", [True, "1", None, float("nan"), float("inf")])
def test_numbers_must_be_finite(x):
    assert err(oo._num, x, "radius_m", match="radius_m must be a finite number") == \
        f"radius_m must be a finite number, got {x!r}"


def test_numbers_come_back_as_floats():
    assert oo._num(2, "x") == 2.0 and type(oo._num(2, "x")) is float


@pytest.mark.parametrize("x, why", [
    ([1, 2], "position_m must be [x, y, z]"), ("abc", "position_m must be [x, y, z]"),
    ([1, 2, 3, 4], "position_m must be [x, y, z]"),
    ([1, 2, "z"], "position_m must be a finite number"),
    ([1e5 + 1, 0, 0], "position_m: |component| must be <= 100000"),
    ([0, 0, -1e5 - 1], "position_m: |component| must be <= 100000")])
def test_vectors_are_three_finite_components_within_the_limit(x, why):
    err(oo._vec, x, "position_m", 1e5, match=why)


def test_a_vector_at_the_limit_passes():
    assert oo._vec((1e5, -1e5, 0), "p", 1e5) == (1e5, -1e5, 0.0)


# --- paths ----------------------------------------------------------------------
def test_a_position_path_is_constant_velocity_at_rest_by_default():
    path = oo.parse_path({"position_m": [1, 2, 3]})
    assert isinstance(path, ConstantVelocity)
    p, v = path.state(10.0)
    assert list(p) == [1, 2, 3] and list(v) == [0, 0, 0]
    p, v = oo.parse_path({"position_m": [1, 2, 3], "velocity_mps": [1, 0, -0.5]}).state(2.0)
    assert list(p) == [3, 2, 2] and list(v) == [1, 0, -0.5]


def test_a_speed_over_100_mps_is_refused():
    err(oo.parse_path, {"position_m": [0, 0, 0], "velocity_mps": [100.5, 0, 0]},
        match="velocity_mps: |component| must be <= 100")


def test_a_waypoint_path_flies_its_points_at_its_speed():
    path = oo.parse_path({"waypoints_m": [[0, 0, 0], [10, 0, 0]], "speed_mps": 2.0})
    assert isinstance(path, Waypoints) and path.speed_mps == 2.0 and not path.loop
    p, v = path.state(2.5)
    assert list(p) == pytest.approx([5, 0, 0]) and list(v) == pytest.approx([2, 0, 0])
    path = oo.parse_path({"waypoints_m": [[0, 0, 0], [10, 0, 0]], "loop": 1})
    assert path.speed_mps == 1.0 and path.loop is True


@pytest.mark.parametrize("args, why", [
    ({"waypoints_m": []}, "waypoints_m must be a list of 1..100 points"),
    ({"waypoints_m": [[0, 0, 0]] * 101}, "waypoints_m must be a list of 1..100 points"),
    ({"waypoints_m": ((0, 0, 0),)}, "waypoints_m must be a list"),
    ({"waypoints_m": [[0, 0, 0], [1, 2]]}, "waypoints_m[1] must be [x, y, z]"),
    ({"waypoints_m": [[0, 0, 0]], "speed_mps": 0}, "speed_mps must be in (0, 100]"),
    ({"waypoints_m": [[0, 0, 0]], "speed_mps": 100.01}, "speed_mps must be in (0, 100]"),
    ({"waypoints_m": [[0, 0, 0]], "speed_mps": "fast"}, "speed_mps must be a finite"),
    ({}, "give position_m (with velocity_mps) or waypoints_m"),
    ({"waypoints_m": None, "position_m": None}, "give position_m")])
def test_bad_paths_are_refused(args, why):
    err(oo.parse_path, args, match=why)


def test_waypoint_bounds_pass_at_the_limits():
    assert len(oo.parse_path({"waypoints_m": [[0, 0, 0]] * 100}).points_enu_m) == 100
    assert oo.parse_path({"waypoints_m": [[0, 0, 0]], "speed_mps": 100}).speed_mps == 100.0


# --- the registry ---------------------------------------------------------------
def test_an_obstacle_flies_its_path_from_when_it_was_added():
    reg = oo.OperatorObstacles(30.0)
    ob = reg.add("a", {"position_m": [0, 0, 0], "velocity_mps": [1, 0, 0], "radius_m": 2},
                 50)
    assert ob.t0_s == 50.0 and type(ob.t0_s) is float and ob.radius_m == 2.0
    assert list(ob.state(53.0)[0]) == [3, 0, 0]
    assert list(ob.state(40.0)[0]) == [0, 0, 0]              # before it was added: its start


def test_add_refuses_a_second_one_with_the_same_id_and_the_65th():
    reg = oo.OperatorObstacles(30.0)
    reg.add("a", {"position_m": [0, 0, 0]}, 0.0)
    err(reg.add, "a", {"position_m": [1, 0, 0]}, 0.0, match="obstacle a exists (use "
                                                           "obstacle_move)")
    for k in range(1, 64):
        reg.add(f"o{k}", {"position_m": [0, 0, 0]}, 0.0)
    err(reg.add, "x", {"position_m": [0, 0, 0]}, 0.0, match="at most 64 operator obstacles")


@pytest.mark.parametrize("r, ok", [(0.0, True), (1000.0, True), (-0.01, False), (1000.01, False)])
def test_the_radius_is_within_0_and_1000_m(r, ok):
    reg = oo.OperatorObstacles(30.0)
    if ok:
        assert reg.add("a", {"position_m": [0, 0, 0], "radius_m": r}, 0.0).radius_m == r
    else:
        err(reg.add, "a", {"position_m": [0, 0, 0], "radius_m": r}, 0.0,
            match="radius_m must be in [0, 1000]")
        assert reg.obstacles == {}


def test_move_with_nothing_new_keeps_the_path_and_may_change_the_radius():
    reg = oo.OperatorObstacles(30.0)
    reg.add("a", {"position_m": [0, 0, 0], "velocity_mps": [1, 0, 0], "radius_m": 2}, 10.0)
    ob = reg.move("a", {}, 20.0)
    assert ob.t0_s == 10.0 and ob.radius_m == 2.0 and list(ob.state(12.0)[0]) == [2, 0, 0]
    ob = reg.move("a", {"radius_m": 5}, 20.0)
    assert ob.t0_s == 10.0 and ob.radius_m == 5.0
    err(reg.move, "a", {"radius_m": 2000}, 20.0, match="radius_m must be in")
    assert reg.obstacles["a"].radius_m == 5.0


def test_move_with_a_new_velocity_starts_from_where_it_is_now():
    reg = oo.OperatorObstacles(30.0)
    reg.add("a", {"position_m": [0, 0, 0], "velocity_mps": [1, 0, 0], "radius_m": 2}, 10.0)
    ob = reg.move("a", {"velocity_mps": [0, 2, 0]}, 14.0)
    assert ob.t0_s == 14.0 and ob.radius_m == 2.0
    p, v = ob.state(15.0)
    assert list(p) == [4, 2, 0] and list(v) == [0, 2, 0]


def test_move_to_a_new_position_or_route():
    reg = oo.OperatorObstacles(30.0)
    reg.add("a", {"position_m": [0, 0, 0], "velocity_mps": [1, 0, 0]}, 10.0)
    ob = reg.move("a", {"position_m": [7, 7, 7]}, 14.0)
    assert list(ob.state(20.0)[0]) == [7, 7, 7]
    ob = reg.move("a", {"waypoints_m": [[0, 0, 0], [0, 0, 10]], "speed_mps": 5}, 30.0)
    assert list(ob.state(31.0)[0]) == pytest.approx([0, 0, 5])


def test_move_and_remove_of_an_unknown_id_name_the_known_ones():
    reg = oo.OperatorObstacles(30.0)
    err(reg.move, "zz", {}, 0.0, match="no operator obstacle zz (known: none)")
    reg.add("b", {"position_m": [0, 0, 0]}, 0.0)
    reg.add("a", {"position_m": [0, 0, 0]}, 0.0)
    err(reg.remove, "zz", match="no operator obstacle zz (known: a, b)")
    assert reg.remove("a").obstacle_id == "a" and list(reg.obstacles) == ["b"]


def test_states_are_by_id_at_the_time_asked():
    reg = oo.OperatorObstacles(30.0)
    reg.add("b", {"position_m": [0, 0, 0], "velocity_mps": [1, 0, 0], "radius_m": 1}, 0.0)
    reg.add("a", {"position_m": [5, 0, 0]}, 0.0)
    got = reg.states(2.0)
    assert [s[0] for s in got] == ["a", "b"]
    assert got[1][1].tolist() == [2, 0, 0] and got[1][2].tolist() == [1, 0, 0]
    assert got[1][3] == 1.0


# --- what the agent hears ---------------------------------------------------------
def test_the_agent_is_given_the_nearest_surface_point_with_the_velocity():
    reg = oo.OperatorObstacles(30.0)
    reg.add("s", {"position_m": [0, 0, 0], "velocity_mps": [0, 1, 0], "radius_m": 3}, 0.0)
    (h,) = reg.heard(0.0, [10.0, 0.0, 0.0])
    assert h.obstacle_id == "s" and list(h.p_enu_m) == [3, 0, 0] and list(h.v_enu_mps) == [0, 1, 0]
    (h,) = reg.heard(0.0, [1.0, 0.0, 0.0])              # inside the sphere: where it is
    assert list(h.p_enu_m) == [1, 0, 0]
    (h,) = reg.heard(0.0, [0.0, 0.0, 0.0])              # at the centre: the centre
    assert list(h.p_enu_m) == [0, 0, 0]


def test_a_point_obstacle_is_the_papers():
    reg = oo.OperatorObstacles(30.0)
    reg.add("p", {"position_m": [1, 2, 3]}, 0.0)
    (h,) = reg.heard(0.0, [11.0, 2.0, 3.0])
    assert list(h.p_enu_m) == [1, 2, 3]


@pytest.mark.parametrize("x, heard", [(32.99, True), (33.0, False)])
def test_only_obstacles_whose_surface_is_within_the_detection_range_are_heard(x, heard):
    """Radius 3, range 30: heard while the centre is less than 33 m away."""
    reg = oo.OperatorObstacles(30.0)
    reg.add("s", {"position_m": [0, 0, 0], "radius_m": 3}, 0.0)
    assert len(reg.heard(0.0, [x, 0.0, 0.0])) == int(heard)
    assert len(reg(None, 0.0, [x, 0.0, 0.0])) == int(heard)


def test_the_registry_is_installed_once_with_the_detection_range_else_delta():
    geo = NS(obstacle_detection_m=None, comm_radius_m=50.0)
    agent = NS(cfg=NS(geometry=geo), extra_obstacles=None)
    reg = oo.registry(agent)
    assert agent.extra_obstacles is reg and reg.detection_range_m == 50.0
    assert oo.registry(agent) is reg
    geo2 = NS(obstacle_detection_m=20.0, comm_radius_m=50.0)
    agent2 = NS(cfg=NS(geometry=geo2), extra_obstacles=lambda *a: [])
    assert oo.registry(agent2).detection_range_m == 20.0


def test_refusals_name_the_field_exactly():
    with pytest.raises(oo.ObstacleCommandError) as e:
        oo.parse_path({})
    assert str(e.value) == "give position_m (with velocity_mps) or waypoints_m"
    with pytest.raises(oo.ObstacleCommandError) as e:
        oo.parse_path({"position_m": [0, 0]})
    assert str(e.value) == "position_m must be [x, y, z]"
    reg = oo.OperatorObstacles(30.0)
    with pytest.raises(oo.ObstacleCommandError) as e:
        reg.add("a", {"position_m": [0, 0, 0], "radius_m": "big"}, 0.0)
    assert str(e.value) == "radius_m must be a finite number, got 'big'"
    reg.add("a", {"position_m": [0, 0, 0]}, 0.0)
    with pytest.raises(oo.ObstacleCommandError) as e:
        reg.move("a", {"radius_m": "big"}, 0.0)
    assert str(e.value) == "radius_m must be a finite number, got 'big'"


def test_an_obstacle_out_of_range_does_not_hide_the_next():
    reg = oo.OperatorObstacles(30.0)
    reg.add("a-far", {"position_m": [500, 0, 0]}, 0.0)
    reg.add("b-near", {"position_m": [10, 0, 0]}, 0.0)
    assert [h.obstacle_id for h in reg.heard(0.0, [0, 0, 0])] == ["b-near"]


def test_a_small_sphere_is_still_a_sphere():
    """Radius 0.5 m, 10 m away: the surface point is 0.5 m from the centre toward the agent."""
    reg = oo.OperatorObstacles(30.0)
    reg.add("s", {"position_m": [0, 0, 0], "radius_m": 0.5}, 0.0)
    (h,) = reg.heard(0.0, [10.0, 0.0, 0.0])
    assert list(h.p_enu_m) == [0.5, 0.0, 0.0]
