"""The mission as the monitor follows it (``swarmctl.monitor.mission``): the pure view and
the tracker of the reference the agents report, on hand-made statuses."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from swarmctl import config
from swarmctl.control.reference import Hold, Route
from swarmctl.monitor.health import VehicleSample
from swarmctl.monitor.mission import MissionSample, MissionTracker, mission_view

ROUTE = Route((0.0, 0.0, 30.0), ((44.0, 0.0, 30.0),), 5.0, 2.0, False, 4.0)
LOOP = Route((0.0, 0.0, 30.0), ((40.0, 0.0, 30.0), (40.0, 40.0, 30.0), (0.0, 40.0, 30.0)),
             5.0, 0.0, True, 4.0)


def _vs():
    # centroid (2, 2, 31); heights 30, 30, 33
    return [VehicleSample(1, (0.0, 0.0, 30.0)), VehicleSample(2, (4.0, 0.0, 30.0)),
            VehicleSample(3, (2.0, 6.0, 33.0))]


def test_the_sample_as_the_health_line_carries_it():
    """Vectors and errors to 1 mm, progress and length to 1 cm; unknowns stay None."""
    s = MissionSample(12.34567, "route", (1.00049, 2.0, 3.0), 10.126, 44.126, False,
                      (1.0, 2.0, 3.00051), 0.12345, 0.98765, 3, 20.0004)
    assert s.as_dict() == {"t_mission_s": 12.346, "source": "route",
                           "reference_enu_m": [1.0, 2.0, 3.0], "progress_m": 10.13,
                           "length_m": 44.13, "loop": False, "centroid_enu_m": [1.0, 2.0, 3.001],
                           "tracking_error_m": 0.123, "altitude_error_max_m": 0.988,
                           "altitude_error_vehicle": 3, "end_s": 20.0}
    empty = MissionSample(1.0, "hold", (0.0, 0.0, 0.0), 0.0, 0.0, False, None, None).as_dict()
    assert empty["centroid_enu_m"] is None and empty["tracking_error_m"] is None
    assert empty["altitude_error_max_m"] is None and empty["end_s"] is None


def test_the_view_of_a_hold_centroid_error_and_level_altitude_error():
    """r = (1, 2, 30) held: the centroid (2, 2, 31) is sqrt(2) from it; in level flight the
    largest |z_i - r_z| is vehicle 3's 3 m. A hold has no end, no length, no progress."""
    hold = Hold((1.0, 2.0, 30.0))
    m = mission_view(hold, 5.0, _vs(), level=True, source="hold")
    assert m.t_mission_s == 5.0 and m.source == "hold"
    assert m.reference_enu_m == (1.0, 2.0, 30.0) and m.centroid_enu_m == (2.0, 2.0, 31.0)
    assert m.tracking_error_m == pytest.approx(math.sqrt(2.0))
    assert (m.altitude_error_max_m, m.altitude_error_vehicle) == (pytest.approx(3.0), 3)
    assert (m.progress_m, m.length_m, m.loop, m.end_s) == (0.0, 0.0, False, None)
    free = mission_view(hold, 5.0, _vs())
    assert free.source == "config"
    assert free.altitude_error_max_m is None and free.altitude_error_vehicle is None
    none = mission_view(hold, 5.0, [], level=True)
    assert none.centroid_enu_m is None and none.tracking_error_m is None
    assert none.altitude_error_max_m is None


def test_the_view_of_a_route_before_its_start_and_after_its_end():
    """44 m from (0, 0, 30) to (44, 0, 30) starting at 2 s: before the start r is on the
    start, nothing flown; long after its end r rests on the goal, all 44 m flown; the
    route's end is carried (finite); a loop has none."""
    before = mission_view(ROUTE, 1.0, _vs())
    assert before.reference_enu_m == (0.0, 0.0, 30.0) and before.progress_m == 0.0
    assert before.tracking_error_m == pytest.approx(math.sqrt(4 + 4 + 1))
    after = mission_view(ROUTE, 100.0, _vs())
    assert after.reference_enu_m == pytest.approx((44.0, 0.0, 30.0))
    assert after.progress_m == pytest.approx(44.0) and after.length_m == pytest.approx(44.0)
    assert after.end_s == pytest.approx(ROUTE.end_s) and 2.0 + 44.0 / 5.0 < after.end_s < 20.0
    assert after.loop is False
    loop = mission_view(LOOP, 3.0, _vs())
    assert loop.loop is True and loop.end_s is None


def _st(origin, state="formation", route=None):
    return SimpleNamespace(mission_origin_s=origin, state=state, route=route)


def test_no_reference_no_sample():
    """paper-6dof has no mission terms: nothing to follow, whatever the agents say."""
    tr = MissionTracker(config.load("configs/paper-6dof.yaml"))
    assert tr.plan is None and tr.level is False and tr.reference is None
    tr.take({1: _st(10.0)})
    assert tr.sample(_vs(), {1: 20.0}) is None and tr.points_enu_m() is None


def test_the_mission_clock_is_the_median_origin_of_the_engaged_agents():
    """Agents flying the law (formation) engaged at 10, 12, 11 s: the clock's 0 is 11 s (an
    agent still taking off, origin 20 s, does not count while some fly). With none flying the
    law, all origins count: 5 and 7 s -> the upper median, 7 s. An agent without an origin
    never counts; no origin at all leaves it unset."""
    tr = MissionTracker(config.load("configs/takeoff-join.yaml"))
    tr.take({1: _st(10.0), 2: _st(12.0), 3: _st(11.0), 4: _st(20.0, "takeoff"), 5: _st(None)})
    assert tr.origin_s == 11.0
    tr.take({1: _st(5.0, "ready"), 2: _st(7.0, "ready"), 3: _st(None, "formation")})
    assert tr.origin_s == 7.0
    fresh = MissionTracker(config.load("configs/takeoff-join.yaml"))
    fresh.take({1: _st(None), 2: _st(None, "ready")})
    assert fresh.origin_s is None and fresh.sample(_vs(), {1: 1.0}) is None


def test_sample_time_is_the_mean_state_time_less_the_origin():
    """Origin 11 s; states of vehicles 1 and 2 at 20 and 22 s (3 has none; 9 is not in the
    line): mission time 21 - 11 = 10 s. The config's hold of takeoff-join is the reference
    (source "hold"). No state time of the line's vehicles, or a non-finite one: no sample."""
    cfg = config.load("configs/takeoff-join.yaml")
    tr = MissionTracker(cfg)
    tr.take({1: _st(11.0)})
    s = tr.sample(_vs(), {1: 20.0, 2: 22.0, 9: 1000.0})
    assert s.t_mission_s == pytest.approx(10.0) and s.source == "hold"
    assert s.reference_enu_m == pytest.approx(tuple(tr.plan.hold.point_enu_m))
    assert s.altitude_error_max_m is None                     # takeoff-join is not level
    assert tr.sample(_vs(), {9: 20.0}) is None
    assert tr.sample(_vs(), {1: math.inf}) is None
    assert tr.points_enu_m().shape == (1, 3)


def test_the_config_route_is_followed_level():
    """ring10 flies its configured route in level flight: source "config", the altitude error
    judged (vehicle 3, 3 m above the others)."""
    tr = MissionTracker(config.load("configs/ring10.yaml"))
    assert tr.level is True and tr.reference is tr.plan.route
    tr.take({1: _st(0.0)})
    s = tr.sample(_vs(), {1: 5.0, 2: 5.0, 3: 5.0})
    assert s.source == "config" and s.altitude_error_vehicle is not None
    assert s.t_mission_s == pytest.approx(5.0)
    assert tr.points_enu_m(50.0).shape[1] == 3


def test_the_route_most_agents_report_is_followed():
    """Two agents report the 44 m route, one still the config's (no route): the route is
    followed (source "route"). Once most report none, the config's reference is back."""
    tr = MissionTracker(config.load("configs/takeoff-join.yaml"))
    spec = ROUTE.spec()
    tr.take({1: _st(1.0, route=spec), 2: _st(1.0, route=spec), 3: _st(1.0)})
    assert tr.route is not None and tr.route.spec() == spec and tr.reference is tr.route
    s = tr.sample(_vs(), {1: 101.0})
    assert s.source == "route" and s.reference_enu_m == pytest.approx((44.0, 0.0, 30.0))
    assert s.end_s == pytest.approx(ROUTE.end_s)
    tr.take({1: _st(1.0), 2: _st(1.0), 3: _st(1.0, route=spec)})
    assert tr.route is None and tr.reference is tr.plan.hold


def test_a_tie_between_routes_does_not_depend_on_the_statuses_order():
    a, b = ROUTE.spec(), Route((0.0, 0.0, 30.0), ((0.0, 44.0, 30.0),), 5.0, 2.0, False,
                               4.0).spec()
    picks = []
    for order in ((a, b), (b, a)):
        tr = MissionTracker(config.load("configs/takeoff-join.yaml"))
        tr.take({1: _st(1.0, route=order[0]), 2: _st(1.0, route=order[1])})
        picks.append(tr.route.spec())
    assert picks[0] == picks[1]


def test_a_route_that_does_not_build_is_counted_and_keeps_the_last_one():
    """A malformed route (missing keys, a zero speed) is counted and the route in force
    stays; agents without an origin are not voting (nothing changes)."""
    tr = MissionTracker(config.load("configs/takeoff-join.yaml"))
    spec = ROUTE.spec()
    tr.take({1: _st(1.0, route=spec)})
    good = tr.route
    tr.take({1: _st(1.0, route={"start_enu_m": [0, 0, 0]})})
    tr.take({1: _st(1.0, route={**spec, "speed_mps": 0.0})})
    tr.take({1: _st(1.0, route={**spec, "waypoints_enu_m": 5})})
    tr.take({1: _st(1.0, route={**spec, "speed_mps": "fast"})})
    assert tr.bad_routes == 4 and tr.route is good
    tr.take({1: _st(None, route=None)})
    assert tr.route is good


def test_routes_are_built_once_and_at_most_64_kept():
    """The same spec again is the same Route (built once); the cache stops at 64 specs."""
    tr = MissionTracker(config.load("configs/takeoff-join.yaml"))
    spec = ROUTE.spec()
    tr.take({1: _st(1.0, route=spec)})
    first = tr.route
    tr.take({1: _st(1.0, route=json.loads(json.dumps(spec)))})
    assert tr.route is first
    for k in range(70):
        tr.take({1: _st(1.0, route={**spec, "t_start_s": float(k + 10)})})
    assert len(tr._routes) == 64
    last = tr.route
    tr.take({1: _st(1.0, route={**spec, "t_start_s": 79.0})})
    assert tr.route is not last and tr.route.spec() == last.spec()     # not kept: built again


def test_the_same_route_is_one_vote_whatever_its_key_order():
    """Two agents report the 44 m route with their keys in different orders, a third another
    route: the 44 m route has two votes (the spec is compared as sorted JSON)."""
    a = ROUTE.spec()
    a_rev = dict(reversed(list(a.items())))
    other = Route((0.0, 0.0, 30.0), ((0.0, 44.0, 30.0),), 5.0, 2.0, False, 4.0).spec()
    b = {"waypoints_enu_m": other["waypoints_enu_m"],
         **{k: v for k, v in other.items() if k != "waypoints_enu_m"}}
    tr = MissionTracker(config.load("configs/takeoff-join.yaml"))
    tr.take({1: _st(1.0, route=a), 2: _st(1.0, route=a_rev), 3: _st(1.0, route=b)})
    assert tr.route.spec() == a


def test_the_path_is_drawn_every_5_m_by_default():
    tr = MissionTracker(config.load("configs/ring10.yaml"))
    assert np.array_equal(tr.points_enu_m(), tr.plan.route.points_enu_m(5.0))
    assert not np.array_equal(tr.points_enu_m(), tr.plan.route.points_enu_m(6.0))


def test_a_reference_without_an_end_has_none():
    """A reference that states no end (no ``end_s``) is never judged: end None."""
    class Still:
        length_m, loop = 0.0, False

        def state(self, t):
            return np.array([0.0, 0.0, 30.0]), np.zeros(3), np.zeros(3)

        def progress_m(self, t):
            return 0.0
    assert mission_view(Still(), 1.0, _vs()).end_s is None
