"""The virtual leader's commands as one agent plans them (swarmctl/agent/missions.py),
pure, on a stand-in controller (mission clock, reference in force, installed routes).

Facts: a route installed to start at t takes over at t for good and replaces any
installed to start at or after it; a new reference starts where the one in force is at
the command's start, at its velocity then (below 1e-6 m/s: at rest), or at the request's
from_m at rest when there is none; its waypoints drop a first point where r(t) comes to
rest (0.01 m), a loop's last point repeating its first, and refuse two consecutive
points that coincide; the default speed is min(5 m/s, the safety layer's limit); a goto
to where r(t) rests is "already at the goal"; a stop brakes r(t) to rest, nothing to stop
when it rests with nothing installed later. configs/paper-6dof.yaml: speed limit
18.42 m/s, acceleration 1.63 m/s^2.
"""
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent import missions as ms
from swarmctl.agent.reconfigure import FormationError
from swarmctl.control.reference import Route
from swarmctl.domain.mission import limits_of

CFG = config.load("configs/paper-6dof.yaml")
LIM = limits_of(CFG)


class Ctl:
    """mission time, a fixed reference state (or none), the schedule of routes."""

    def __init__(self, state=None, t=10.0, level=False, route=None):
        self.mission_time_s = t
        self._state = state
        self.references = ms.ReferenceSchedule()
        self.mission = None if route is None and not level else NS(
            params=NS(level=level), route=route)
        self.asked = []

    def reference_state(self, t0):
        self.asked.append(t0)
        active = self.references.at(t0)
        if active is not None:
            return active.state(t0)
        return self._state


def at_rest(p):
    return (np.array(p, float), np.zeros(3), np.zeros(3))


# --- ReferenceSchedule ------------------------------------------------------------
def test_a_route_takes_over_at_its_start_for_good():
    s = ms.ReferenceSchedule()
    assert s.now(0.0) is None and s.at(0.0) is None
    s.install("A", 5.0)
    assert s.at(4.99) is None and s.at(5.0) == "A" and s.now(4.99) is None
    assert s.installed_after(4.99) and not s.installed_after(5.0)
    assert s.now(5.0) == "A" and s.pending == []
    assert s.now(1.0) == "A"                       # the clock only moves on


def test_a_new_route_replaces_those_installed_to_start_at_or_after_it():
    s = ms.ReferenceSchedule()
    s.install("A", 5.0)
    s.install("B", 8.0)
    s.install("C", 10.0)
    assert s.at(9.0) == "B" and s.at(20.0) == "C"
    s.install("D", 8.0)
    assert [r for _, r in s.pending] == ["A", "D"]
    assert s.pending[1][0] == 8.0 and type(s.pending[1][0]) is float
    s.set("E")
    assert s.active == "E" and s.pending == [] and s.at(100.0) == "E"


# --- reference_at_start --------------------------------------------------------------
def test_the_start_is_the_reference_in_force_then():
    ctl = Ctl(state=(np.array([1.0, 2, 3]), np.array([0.5, 0, 0]), np.zeros(3)))
    t0, p, v = ms.reference_at_start(CFG, ctl, {}, 2.0)
    assert t0 == 12.0 and ctl.asked == [12.0]
    assert p.tolist() == [1, 2, 3] and v.tolist() == [0.5, 0, 0]


def test_a_reference_slower_than_1e_6_mps_is_at_rest():
    ctl = Ctl(state=(np.zeros(3), np.array([1e-6, 0, 0]), np.zeros(3)))
    assert not ms.reference_at_start(CFG, ctl, {}, 0.0)[2].any()
    ctl = Ctl(state=(np.zeros(3), np.array([2e-6, 0, 0]), np.zeros(3)))
    assert ms.reference_at_start(CFG, ctl, {}, 0.0)[2].tolist() == [2e-6, 0, 0]


def test_without_a_reference_the_start_is_from_m_at_rest():
    t0, p, v = ms.reference_at_start(CFG, Ctl(), {"from_m": [4, 5, 6]}, 1.0)
    assert (t0, p.tolist(), v.tolist()) == (11.0, [4, 5, 6], [0, 0, 0])
    with pytest.raises(FormationError, match="no reference in force: give from_m "
                                             r"\(the formation's centroid\)"):
        ms.reference_at_start(CFG, Ctl(), {}, 1.0)


# --- route_points --------------------------------------------------------------------
def test_a_first_point_where_the_reference_rests_is_dropped():
    pts = ms.route_points((0, 0, 0), [[0.005, 0, 0], [10, 0, 0]], False, "route")
    assert pts == [(10.0, 0.0, 0.0)]
    pts = ms.route_points((0, 0, 0), [[0.01, 0, 0], [10, 0, 0]], False, "route")
    assert pts == [(0.01, 0.0, 0.0), (10.0, 0.0, 0.0)]
    assert ms.route_points((0, 0, 0), [[0, 0, 0]], False, "goto") == []


def test_a_loop_keeps_its_first_point_and_drops_a_closing_repeat():
    loop = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0.001, 0, 0]]
    assert ms.route_points((0, 0, 0), loop, True, "route") == [(0, 0, 0), (10, 0, 0), (10, 10, 0)]
    assert ms.route_points((5, 5, 5), [[0, 0, 0], [10, 0, 0], [0, 0, 0]], True, "route") == [
        (0, 0, 0), (10, 0, 0)]
    assert ms.route_points((5, 5, 5), [[0, 0, 0], [1, 0, 0], [0.02, 0, 0]], True, "route") \
        == [(0, 0, 0), (1, 0, 0), (0.02, 0, 0)]
    with pytest.raises(FormationError, match="waypoints 1 and 2 coincide"):   # 2 points: no loop
        ms.route_points((5, 5, 5), [[0, 0, 0], [0.001, 0, 0]], True, "route")
    # a loop does not drop a first point where the reference rests (it comes back there)
    assert ms.route_points((0, 0, 0), [[0, 0, 0], [10, 0, 0], [10, 10, 0]], True, "route")[0] \
        == (0, 0, 0)


def test_two_consecutive_points_that_coincide_are_refused_by_number():
    with pytest.raises(FormationError) as e:
        ms.route_points((0, 0, 0), [[1, 0, 0], [5, 0, 0], [5.005, 0, 0]], False, "route")
    assert str(e.value) == "route: waypoints 2 and 3 coincide at (5.005, 0, 0): drop one"
    assert len(ms.route_points((0, 0, 0), [[1, 0, 0], [1.01, 0, 0]], False, "route")) == 2


# --- plan_reference ----------------------------------------------------------------
def test_a_goto_from_rest_flies_at_the_default_speed():
    ctl = Ctl(state=at_rest([0, 0, 10]))
    r = ms.plan_reference(CFG, ctl, "formation_goto", {"goal_m": [30, 40, 10]}, 1.0)
    assert isinstance(r, Route)
    assert r.start_enu_m == (0.0, 0.0, 10.0) and r.waypoints_enu_m == ((30.0, 40.0, 10.0),)
    assert r.speed_mps == 5.0 and r.t_start_s == 11.0 and not r.loop
    assert r.accel_max_mps2 == LIM.accel_max_mps2


def test_the_default_speed_is_capped_at_the_safety_layers_limit():
    cfg = config.load("configs/paper-6dof.yaml")
    slow = NS(**{**limits_of(cfg).__dict__, "speed_max_mps": 3.0})
    ctl = Ctl(state=at_rest([0, 0, 10]))
    from unittest import mock
    with mock.patch("swarmctl.domain.mission.limits_of", return_value=slow):
        r = ms.plan_reference(cfg, ctl, "formation_goto", {"goal_m": [30, 40, 10]}, 1.0)
    assert r.speed_mps == 3.0


def test_a_route_with_its_speed_and_loop():
    ctl = Ctl(state=at_rest([0, 0, 10]))
    r = ms.plan_reference(CFG, ctl, "formation_route",
                          {"waypoints_m": [[10, 0, 10], [10, 10, 10], [0, 10, 10]], "speed_mps": 7,
                           "loop": 1}, 0.0)
    assert r.speed_mps == 7.0 and r.loop is True and len(r.waypoints_enu_m) == 3


@pytest.mark.parametrize("speed, ok", [(LIM.speed_max_mps, True), (LIM.speed_max_mps + 0.01,
                                                                   False)])
def test_a_speed_above_the_limit_is_refused(speed, ok):
    ctl = Ctl(state=at_rest([0, 0, 10]))
    args = {"goal_m": [100, 0, 10], "speed_mps": speed}
    if ok:
        assert ms.plan_reference(CFG, ctl, "formation_goto", args, 0.0).speed_mps == speed
    else:
        with pytest.raises(FormationError, match="exceeds 18.42 m/s"):
            ms.plan_reference(CFG, ctl, "formation_goto", args, 0.0)


def test_a_goto_to_where_the_reference_rests_is_already_there():
    ctl = Ctl(state=at_rest([1, 2, 10]))
    with pytest.raises(ms.AlreadyThere) as e:
        ms.plan_reference(CFG, ctl, "formation_goto", {"goal_m": [1.001, 2, 10]}, 0.0)
    assert str(e.value) == "already at the goal: the reference rests at (1.00, 2.00, 10.00) m"


def test_a_goto_to_where_a_moving_reference_is_brakes_it_there():
    """Moving at 2 m/s east: it stops 2^2 / (2 x 1.63) m on; a goto to that point is the
    brake alone (no waypoint, not 'already there')."""
    ctl = Ctl(state=(np.array([0.0, 0, 10]), np.array([2.0, 0, 0]), np.zeros(3)))
    stop_x = 4.0 / (2 * LIM.accel_max_mps2)
    r = ms.plan_reference(CFG, ctl, "formation_goto", {"goal_m": [stop_x, 0, 10]}, 0.0)
    assert r.waypoints_enu_m == () and r.start_velocity_enu_mps == (2.0, 0.0, 0.0)


def test_a_velocity_command_moves_for_its_duration_and_a_level_one_stays_level():
    ctl = Ctl(state=at_rest([0, 0, 10]))
    r = ms.plan_reference(CFG, ctl, "formation_velocity",
                          {"velocity_mps": [1, 0, 0.5], "duration_s": 10}, 0.0)
    assert r.waypoints_enu_m[-1] == pytest.approx((10, 0, 15))
    ctl = Ctl(state=at_rest([0, 0, 10]), level=True)
    r = ms.plan_reference(CFG, ctl, "formation_velocity",
                          {"velocity_mps": [1, 0, 0.5], "duration_s": 10}, 0.0)
    assert r.waypoints_enu_m[-1] == pytest.approx((10, 0, 10))
    with pytest.raises(FormationError, match="exceeds"):
        ms.plan_reference(CFG, ctl, "formation_velocity",
                          {"velocity_mps": [30, 0, 0], "duration_s": 10}, 0.0)
    with pytest.raises(FormationError, match="speed 0.0 must be a positive number"):
        ms.plan_reference(CFG, ctl, "formation_velocity",
                          {"velocity_mps": [0, 0, 0], "duration_s": 10}, 0.0)


# --- plan_stop ------------------------------------------------------------------------
def test_nothing_to_stop_without_a_reference_or_at_rest():
    assert ms.plan_stop(CFG, Ctl(), {}, 1.0) is None
    assert ms.plan_stop(CFG, Ctl(state=at_rest([0, 0, 10])), {}, 1.0) is None


def test_a_moving_reference_is_braked_to_rest_where_it_is_then():
    ctl = Ctl(state=(np.array([0.0, 0, 10]), np.array([2.0, 0, 0]), np.zeros(3)))
    r = ms.plan_stop(CFG, ctl, {}, 1.5)
    assert r.t_start_s == 11.5 and r.waypoints_enu_m == () and not r.loop
    assert r.start_enu_m == (0.0, 0.0, 10.0) and r.start_velocity_enu_mps == (2.0, 0.0, 0.0)
    assert r.speed_mps == 5.0 and r.accel_max_mps2 == LIM.accel_max_mps2


def test_a_reference_at_rest_with_a_route_still_to_fly_is_stopped():
    """At rest now, but the config's route (or one installed) moves later: stop it."""
    later = Route((0.0, 0.0, 10.0), ((50.0, 0.0, 10.0),), 5.0, 100.0, False,
                  LIM.accel_max_mps2)
    ctl = Ctl(state=at_rest([0, 0, 10]), route=later)
    r = ms.plan_stop(CFG, ctl, {}, 1.0)
    assert r is not None and r.waypoints_enu_m == () and r.t_start_s == 11.0
    ctl = Ctl(state=at_rest([0, 0, 10]))
    ctl.references.install(later, 100.0)
    assert ms.plan_stop(CFG, ctl, {}, 1.0) is not None
    done = Route((0.0, 0.0, 10.0), ((0.0, 0.0, 10.5),), 5.0, 0.0, False, LIM.accel_max_mps2)
    ctl = Ctl(state=at_rest([0, 0, 10]), route=done)          # flown before t0: at rest
    assert done.end_s < 11.0 and ms.plan_stop(CFG, ctl, {}, 1.0) is None


def test_a_stop_is_judged_at_the_instant_it_starts():
    """delay_s after now (mission time 10 s, delay 1.5 s): the reference is asked at 11.5 s,
    not before now."""
    ctl = Ctl(state=(np.array([0.0, 0, 10]), np.array([2.0, 0, 0]), np.zeros(3)))
    ms.plan_stop(CFG, ctl, {}, 1.5)
    assert ctl.asked and set(ctl.asked) == {11.5}


def test_a_route_that_starts_from_rest_when_the_stop_does_is_stopped_however_short():
    """A 0.1 m route starting from rest at 11 s (it ends 0.59 s later): at the stop's start
    r' is 0 but r(t) is about to move, so the stop holds it where it is then."""
    short = Route((0.0, 0.0, 10.0), ((0.1, 0.0, 10.0),), 5.0, 11.0, False, LIM.accel_max_mps2)
    assert 11.0 < short.end_s < 12.0
    ctl = Ctl(state=at_rest([0, 0, 10]))
    ctl.references.install(short, 11.0)
    r = ms.plan_stop(CFG, ctl, {}, 1.0)
    assert r is not None and r.start_enu_m == (0.0, 0.0, 10.0) and r.t_start_s == 11.0


# --- the survivors' cases -------------------------------------------------------------
import signal  # noqa: E402
from contextlib import contextmanager  # noqa: E402


@contextmanager
def bounded(seconds=12.0):
    """Fail, not hang, when a loop never ends."""
    def hung(signum, frame):
        raise TimeoutError("the test hung")
    old = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


def test_the_schedule_and_the_route_points_end():
    with bounded():
        s = ms.ReferenceSchedule()
        s.install("A", 1.0)
        assert s.now(2.0) == "A"
        assert ms.route_points((0, 0, 0), [[5, 0, 0]], False, "goto") == [(5.0, 0.0, 0.0)]


def test_the_refusal_without_a_reference_is_exact_and_from_m_is_floats():
    with pytest.raises(FormationError) as e:
        ms.reference_at_start(CFG, Ctl(), {}, 1.0)
    assert str(e.value) == "no reference in force: give from_m (the formation's centroid)"
    _, p, _ = ms.reference_at_start(CFG, Ctl(), {"from_m": [1, 2, 3]}, 0.0)
    assert p.dtype == np.float64


def test_points_exactly_1_cm_apart_are_two_points():
    assert len(ms.route_points((9, 9, 9), [[0, 0, 0], [0.01, 0, 0]], False, "route")) == 2
    loop = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0.01, 0, 0]]
    assert len(ms.route_points((9, 9, 9), loop, True, "route")) == 4


def test_a_route_from_from_m_and_its_errors_name_the_command():
    ctl = Ctl()
    r = ms.plan_reference(CFG, ctl, "formation_goto", {"goal_m": [10, 0, 5], "from_m": [0, 0, 5]},
                          0.0)
    assert r.start_enu_m == (0.0, 0.0, 5.0)
    with pytest.raises(FormationError) as e:
        ms.plan_reference(CFG, Ctl(state=at_rest([0, 0, 10])), "formation_route",
                          {"waypoints_m": [[5, 0, 10], [5, 0, 10]]}, 0.0)
    assert str(e.value).startswith("route: waypoints 1 and 2 coincide")


def test_a_looped_route_drops_its_closing_point():
    ctl = Ctl(state=at_rest([0, 0, 10]))
    r = ms.plan_reference(CFG, ctl, "formation_route",
                          {"waypoints_m": [[10, 0, 10], [10, 10, 10], [0, 10, 10], [10, 0, 10]],
                           "loop": True}, 0.0)
    assert len(r.waypoints_enu_m) == 3


def test_a_velocity_route_starts_at_the_commands_time_from_the_moving_reference():
    ctl = Ctl(state=(np.array([0.0, 0, 10]), np.array([2.0, 0, 0]), np.zeros(3)))
    r = ms.plan_reference(CFG, ctl, "formation_velocity",
                          {"velocity_mps": [0, 1, 0], "duration_s": 5}, 2.0)
    assert r.t_start_s == 12.0 and r.start_velocity_enu_mps == (2.0, 0.0, 0.0)


def test_a_route_installed_to_fly_later_is_stopped():
    """Installed in the schedule before t0 but starting its motion at 100 s: at rest at t0,
    moving later: stop it."""
    later = Route((0.0, 0.0, 10.0), ((50.0, 0.0, 10.0),), 5.0, 100.0, False,
                  LIM.accel_max_mps2)
    ctl = Ctl()
    ctl.references.install(later, 5.0)
    assert ms.plan_stop(CFG, ctl, {}, 1.0) is not None
