"""The ``mission_stalled`` rule (``swarmctl.monitor.stall``) on hand-made samples.

The rule's numbers (StallRule): judged from the route's expected end + 15 s; arrived
within max(3 m, 10 % of the route's length); "at its floor" within 0.5 m of the safety
layer's floor barrier. Here min_height_m = 2 m and the barrier 1 m above it (3 m above
home), d_o = 15 m.
"""
import math

import pytest

from swarmctl.monitor.health import Limits, ObstacleSample, VehicleSample
from swarmctl.monitor.stall import (
    STALL_KEY,
    StallRule,
    arrival_tolerance_m,
    is_stalled,
    judged,
    mission_outcomes,
    stall_alert,
    stall_constraints,
)

LIM = Limits(delta_m=5.0, comm_radius_m=50.0, delta_o_m=5.0, eps_m=0.1, detection_m=50.0,
             min_height_m=2.0, obstacle_active_m=15.0, floor_barrier_m=1.0)


def _v(vid, x, h=30.0, **kw):
    return VehicleSample(vid, (float(x), 0.0, h), height_above_home_m=h, **kw)


def test_only_a_finite_end_is_judged():
    assert judged(12.0) and judged(0.0)
    assert not judged(None) and not judged(math.inf) and not judged(math.nan)


@pytest.mark.parametrize("length,tol", [(0.0, 3.0), (30.0, 3.0), (50.0, 5.0), (200.0, 20.0)])
def test_the_arrival_tolerance_is_3_m_or_a_tenth_of_the_route(length, tol):
    assert arrival_tolerance_m(length) == pytest.approx(tol)


def test_a_rule_of_its_own_is_used():
    """A rule with a 5 s settle and a 1 m floor: 5 s after the end it is judged; 20 m of
    route with 10 % and 1 m: 2 m tolerance."""
    rule = StallRule(settle_s=5.0, tolerance_min_m=1.0)
    assert arrival_tolerance_m(20.0, rule) == pytest.approx(2.0)
    assert is_stalled(15.0, 10.0, 20.0, 2.5, rule)
    assert not is_stalled(14.9, 10.0, 20.0, 2.5, rule)
    assert not is_stalled(15.0, 10.0, 20.0, 1.9, rule)


def test_stalled_strictly_beyond_the_tolerance_from_end_plus_settle_on():
    """Route of 30 m ending at 10 s: judged from 25 s; 3 m from the goal is arrived, 3.01 m
    is not; no tracking error (no vehicle), not judged."""
    assert not is_stalled(25.0, 10.0, 30.0, 3.0)
    assert is_stalled(25.0, 10.0, 30.0, 3.01)
    assert not is_stalled(24.99, 10.0, 30.0, 3.01)
    assert not is_stalled(100.0, 10.0, 30.0, None)


def test_constraints_in_id_order_hold_before_not_flying():
    """Vehicle 3 on hold (a held vehicle is not ok either: it is named as on hold only),
    vehicle 1 failed, vehicle 2 fine: 1 then 3."""
    vs = [_v(3, 20.0, ok=False, on_hold=True), _v(2, 10.0), _v(1, 0.0, ok=False)]
    assert stall_constraints(vs, [], LIM) == (
        "vehicle 1 not flying its part (failed or link lost)", "vehicle 3 on hold")


@pytest.mark.parametrize("h,named", [(2.5, True), (3.5, True), (3.51, False), (1.0, True)])
def test_at_its_floor_up_to_half_a_metre_above_the_barrier(h, named):
    """The barrier rests a vehicle at 3 m above home; up to 3.5 m (inclusive) it is at its
    floor, and lower too."""
    got = stall_constraints([_v(1, 0.0, h=h)], [], LIM)
    assert (got == (f"vehicle 1 at its floor ({h:.1f} m above home, min_height_m = 2 m)",)) \
        is named, got
    assert got == () or named


def test_the_floor_is_named_only_when_it_is_in_the_way():
    """r(t) above the centroid (the floor does not hold a climb), no floor configured, or no
    height known: the floor is not named."""
    low = [_v(1, 0.0, h=3.0)]
    assert stall_constraints(low, [], LIM, reference_below_centroid=False) == ()
    assert stall_constraints(low, [], Limits(5.0, 50.0, 5.0, 0.1, 50.0)) == ()
    assert stall_constraints([VehicleSample(1, (0.0, 0.0, 3.0))], [], LIM) == ()


def test_an_obstacle_is_named_within_d_o_of_its_nearest_vehicle():
    """Obstacles of radius 2 m: b's surface 10 m from vehicle 2 (at x = 10), a's 14.99 m from
    vehicle 1: both named, by id; c's 15 m away is not (within means < d_o); without d_o no
    obstacle is named."""
    vs = [_v(1, 0.0), _v(2, 10.0)]
    obs = [ObstacleSample("c", (-17.0, 20.0, 30.0), radius_m=2.0),
           ObstacleSample("b", (22.0, 0.0, 30.0), radius_m=2.0),
           ObstacleSample("a", (-16.99, 0.0, 30.0), radius_m=2.0)]
    # c: centre distance to vehicle 1 is sqrt(17^2 + 20^2) = 26.25 m: surface 24.25 m
    got = stall_constraints(vs, obs, LIM)
    assert got == ("obstacle a 15.0 m from vehicle 1 (within d_o = 15 m)",
                   "obstacle b 10.0 m from vehicle 2 (within d_o = 15 m)")
    edge = [ObstacleSample("e", (-17.0, 0.0, 30.0), radius_m=2.0)]
    assert stall_constraints(vs, edge, LIM) == ()
    no_d_o = Limits(5.0, 50.0, 5.0, 0.1, 50.0, min_height_m=2.0)
    assert stall_constraints(vs, obs, no_d_o) == ()
    assert stall_constraints([], obs, LIM) == ()


def _mission(t, err, end=10.0, length=30.0, ref=(30.0, 0.0, 30.0), c=(27.0, 0.0, 31.0)):
    return {"t_mission_s": t, "end_s": end, "tracking_error_m": err, "length_m": length,
            "reference_enu_m": list(ref) if ref else ref,
            "centroid_enu_m": list(c) if c else c}


def test_the_alert_text_names_the_error_the_tolerance_the_delay_and_the_holds():
    """30 m route ended at 10 s, at 40 s the centroid is 4 m short: stalled 30 s after its
    end, tolerance 3 m; vehicle 2 on hold named."""
    vs = [_v(1, 0.0), _v(2, 10.0, ok=False, on_hold=True)]
    a = stall_alert(_mission(40.0, 4.0), vs, [], LIM)
    assert a.key == STALL_KEY == "mission_stalled"
    assert a.text == ("mission stalled: centroid 4.0 m from the goal (tolerance 3.0 m) 30 s "
                      "after the route's expected end; held by vehicle 2 on hold")
    none = stall_alert(_mission(40.0, 4.0), [_v(1, 0.0)], [], LIM)
    assert none.text.endswith("; no constraint seen (no vehicle at its floor or on hold, no "
                              "obstacle within d_o)")
    two = stall_alert(_mission(40.0, 4.0), [_v(1, 0.0, ok=False), _v(2, 10.0, on_hold=True)],
                      [], LIM)
    assert two.text.endswith("held by vehicle 1 not flying its part (failed or link lost); "
                             "vehicle 2 on hold")


def test_no_alert_without_a_mission_a_time_or_a_stall():
    assert stall_alert(None, [_v(1, 0.0)], [], LIM) is None
    assert stall_alert(_mission(None, 4.0), [_v(1, 0.0)], [], LIM) is None
    assert stall_alert(_mission(24.0, 4.0), [_v(1, 0.0)], [], LIM) is None     # before 25 s
    assert stall_alert(_mission(40.0, 3.0), [_v(1, 0.0)], [], LIM) is None     # arrived
    assert stall_alert(_mission(40.0, 4.0, end=None), [_v(1, 0.0)], [], LIM) is None


def test_a_missing_length_means_the_3_m_floor_of_the_tolerance():
    """No route length: tolerance 3 m (2.9 m from the goal has arrived, 3.1 m has not)."""
    assert stall_alert(_mission(40.0, 2.9, length=None), [_v(1, 0.0)], [], LIM) is None
    a = stall_alert(_mission(40.0, 3.1, length=None), [_v(1, 0.0)], [], LIM)
    assert a is not None and "(tolerance 3.0 m)" in a.text


def test_the_floor_is_named_when_r_is_below_the_centroid_or_either_is_unknown():
    """Vehicle 1 at 3 m above home (on its floor barrier): named when r(t) is below the
    centroid (r_z 30 < c_z 31) or when r(t) or the centroid is not known; not when r(t) is
    above it (r_z 32) or level with it (the floor does not hold a level or a climbing
    formation)."""
    vs = [_v(1, 0.0, h=3.0)]
    floor = "vehicle 1 at its floor"
    assert floor in stall_alert(_mission(40.0, 4.0), vs, [], LIM).text
    assert floor in stall_alert(_mission(40.0, 4.0, ref=None), vs, [], LIM).text
    assert floor in stall_alert(_mission(40.0, 4.0, c=None), vs, [], LIM).text
    assert floor not in stall_alert(_mission(40.0, 4.0, ref=(30.0, 0.0, 32.0)), vs, [], LIM).text
    assert floor not in stall_alert(_mission(40.0, 4.0, ref=(30.0, 0.0, 31.0)), vs, [], LIM).text


def _row(t, err, source="route", length=30.0, end=10.0):
    return {"t_s": t, "t_mission_s": t, "source": source, "length_m": length, "end_s": end,
            "tracking_error_m": err}


def test_mission_outcomes_split_where_the_route_changes_and_judge_the_last_line():
    """Three missions: a 30 m route (stalled at 30 s, arrived by its last line: 2.5 m), a new
    route of 50 m (same source, other length; its last line 6 m away with a 5 m tolerance:
    not arrived), the config's hold (no end: never judged)."""
    rows = [_row(5.0, 20.0), _row(30.0, 8.0), _row(40.0, 2.5),
            _row(41.0, 40.0, length=50.0, end=60.0), _row(80.0, 6.0, length=50.0, end=60.0),
            _row(90.0, 1.0, source="hold", length=0.0, end=None)]
    out = mission_outcomes(rows)
    assert [(m["source"], m["length_m"], m["end_s"]) for m in out] == [
        ("route", 30.0, 10.0), ("route", 50.0, 60.0), ("hold", 0.0, None)]
    assert [m["stalled"] for m in out] == [True, True, False]
    assert [m["arrived"] for m in out] == [True, False, None]
    assert [m["tolerance_m"] for m in out] == [3.0, 5.0, 3.0]
    assert [m["tracking_error_final_m"] for m in out] == [2.5, 6.0, 1.0]
    assert all("_last" not in m for m in out)
    assert mission_outcomes([]) == []


def test_arrival_needs_the_end_reached_and_the_tolerance_inclusive():
    """At its last line a 30 m route ending at 10 s has arrived when t >= 10 s and the error
    <= 3 m: 3 m at 10 s has; 3 m at 9.9 s has not (r(t) still moving); 3.01 m has not; no
    error (no vehicle) has not. A route ended at a new end time is a new mission."""
    assert mission_outcomes([_row(10.0, 3.0)])[0]["arrived"] is True
    assert mission_outcomes([_row(9.9, 3.0)])[0]["arrived"] is False
    assert mission_outcomes([_row(10.0, 3.01)])[0]["arrived"] is False
    assert mission_outcomes([_row(10.0, None)])[0]["arrived"] is False
    assert len(mission_outcomes([_row(10.0, 3.0), _row(11.0, 3.0, end=12.0)])) == 2
    # a stall in the middle stays on the record after arrival
    out = mission_outcomes([_row(26.0, 9.0), _row(27.0, 1.0)])
    assert out[0]["stalled"] is True and out[0]["arrived"] is True
    # missing length counts as 0 m: the 3 m tolerance
    r = _row(30.0, 3.5, length=None)
    assert mission_outcomes([r])[0]["tolerance_m"] == 3.0
    assert mission_outcomes([r])[0]["stalled"] is True


def test_the_alert_and_the_outcomes_follow_a_rule_of_their_own():
    """A rule with a 5 s settle, a 1 m tolerance floor and a 1 m floor band: a 10 m route
    ended at 10 s is judged from 15 s with a 1 m tolerance (2 m short: stalled, named
    "(tolerance 1.0 m)"); a vehicle 2 m above its barrier (5 m above home) is at its floor;
    the outcome carries the 1 m tolerance and 1.5 m is not arrived."""
    rule = StallRule(settle_s=5.0, tolerance_min_m=1.0, floor_band_m=2.5)
    m = _mission(15.0, 2.0, length=10.0)
    a = stall_alert(m, [_v(1, 0.0, h=5.0)], [], LIM, rule)
    assert a is not None and "(tolerance 1.0 m)" in a.text and "5 s after" in a.text
    assert "vehicle 1 at its floor" in a.text
    assert stall_alert(m, [_v(1, 0.0, h=5.0)], [], LIM) is None        # the default: not yet
    rows = [_row(15.0, 1.5, length=10.0)]
    out = mission_outcomes(rows, rule)[0]
    assert out["tolerance_m"] == 1.0 and out["stalled"] is True and out["arrived"] is False
    assert mission_outcomes(rows)[0]["stalled"] is False


def test_the_tolerance_is_reported_to_the_centimetre():
    """A 33.333 m route: 10 % is 3.3333 m, reported 3.33 m."""
    assert mission_outcomes([_row(40.0, 1.0, length=33.333)])[0]["tolerance_m"] == 3.33


def test_each_line_is_judged_against_its_own_routes_length():
    """A 50 m route (tolerance 5 m) 4 m from the goal well after its end has arrived: no
    stall on the record (a 3 m tolerance would have seen one)."""
    out = mission_outcomes([_row(80.0, 4.0, length=50.0, end=60.0)])[0]
    assert out["stalled"] is False and out["arrived"] is True


def test_an_unknown_length_is_a_zero_length():
    """With no tolerance floor (tolerance_min_m = 0) an unknown length gives a 0 m
    tolerance: 0.05 m from the goal is stalled (a 1 m length would allow 0.1 m)."""
    rule = StallRule(tolerance_min_m=0.0)
    rows = [_row(40.0, 0.05, length=None)]
    out = mission_outcomes(rows, rule)[0]
    assert out["stalled"] is True and out["tolerance_m"] == 0.0 and out["arrived"] is False
    a = stall_alert(_mission(40.0, 0.05, length=None), [_v(1, 0.0)], [], LIM, rule)
    assert a is not None and "(tolerance 0.0 m)" in a.text
