"""A mission that does not arrive raises `mission_stalled`, with what holds it.

The rule (monitor.stall): a route with an expected end whose centroid is still farther than
max(3 m, 10 % of the route's length) from r(t) = the goal once 15 s have passed beyond that
end. Checked through the shared per-line step (``MonitorCore.step``) with the mission sample
of the real ``Route`` (44 m at 5 m/s, as the goto seen stalling on ArduCopter SITL): no
alert before end + settle, the alert after, its text naming the floor / the hold / the
obstacle, cleared on arrival; and the monitor's summary saying whether the mission arrived.
"""
import math

import pytest

from swarmctl import config
from swarmctl.control.reference import Route
from swarmctl.monitor import MonitorCore, ObstacleSample, VehicleSample, limits_from_config
from swarmctl.monitor.mission import mission_view
from swarmctl.monitor.service import mission_summary
from swarmctl.monitor.stall import STALL_KEY, arrival_tolerance_m, is_stalled, mission_outcomes

CFG = config.load("configs/paper-6dof.yaml")
LIM = limits_from_config(CFG)
FLOOR_M = CFG.mission.min_height_m
START = (0.0, 0.0, 30.0)
GOAL = (44.0, 0.0, 30.0)
ROUTE = Route(START, (GOAL,), 5.0, 2.0, False, 4.0)
END_S = ROUTE.end_s            # mission time r(t) rests on the goal
TRI = ((0.0, 8.0, 0.0), (-7.0, -4.0, 0.0), (7.0, -4.0, 0.0))   # slots about the centroid


def _vehicles(centroid, *, on_hold=(), height_m=None):
    """Three vehicles about ``centroid``; ``height_m``: {vehicle id: height above home}."""
    height_m = height_m or {}
    out = []
    for vid, off in enumerate(TRI, 1):
        p = tuple(c + o for c, o in zip(centroid, off))
        out.append(VehicleSample(vid, p, ok=vid not in on_hold, on_hold=vid in on_hold,
                                 height_above_home_m=height_m.get(vid, p[2])))
    return out


def _step(core, t_mission_s, vehicles, obstacles=()):
    ms = mission_view(ROUTE, t_mission_s, vehicles, source="route")
    core.step(t_mission_s, vehicles, list(obstacles), mission=ms)
    return core.active.get(STALL_KEY)


SHORT = (25.0, 0.0, 30.0)       # 19 m short of the goal (the SITL goto)


def test_the_route_and_the_tolerance():
    assert ROUTE.length_m == pytest.approx(44.0)
    assert arrival_tolerance_m(44.0) == pytest.approx(4.4)
    assert arrival_tolerance_m(10.0) == 3.0
    assert not is_stalled(END_S + 14.9, END_S, 44.0, 19.0)
    assert is_stalled(END_S + 15.0, END_S, 44.0, 19.0)
    assert not is_stalled(END_S + 60.0, END_S, 44.0, 4.3)       # arrived, within 4.4 m
    assert not is_stalled(1e6, None, 44.0, 19.0)                 # a loop / a hold: no end
    assert not is_stalled(1e6, math.inf, 44.0, 19.0)


def test_no_alert_before_end_plus_settle_then_one_naming_the_floor():
    core = MonitorCore(LIM)
    low = {2: FLOOR_M + 0.2}     # vehicle 2 on its floor; r(t) below the centroid
    short = (SHORT[0], SHORT[1], SHORT[2] + 3.0)
    for t in (END_S - 5.0, END_S, END_S + 10.0, END_S + 14.9):
        assert _step(core, t, _vehicles(short, height_m=low)) is None, t
    text = _step(core, END_S + 15.5, _vehicles(short, height_m=low))
    assert text is not None
    assert "vehicle 2 at its floor" in text and f"min_height_m = {FLOOR_M:g} m" in text
    assert "tolerance 4.4 m" in text
    raised = [e for e in core.events if e["kind"] == "alert" and "mission stalled" in e["text"]]
    assert len(raised) == 1
    # persists: logged once; cleared on the first line with the centroid on the goal
    assert _step(core, END_S + 20.0, _vehicles(short, height_m=low)) is not None
    assert _step(core, END_S + 30.0, _vehicles(GOAL)) is None
    assert [e["kind"] for e in core.events if "mission stalled" in e["text"]] == \
        ["alert", "alert_cleared"]


def test_the_hold_is_named():
    core = MonitorCore(LIM)
    text = _step(core, END_S + 20.0, _vehicles((2.9, 0.0, 30.0), on_hold=(1,)))
    assert text is not None and "vehicle 1 on hold" in text


def test_an_obstacle_within_d_o_is_named():
    d_o = CFG.geometry.obstacle_active_m
    core = MonitorCore(LIM)
    vs = _vehicles(SHORT)
    # 5 m radius, its surface d_o / 2 ahead of vehicle 3 (at x = 32)
    box = ObstacleSample("box", (32.0 + 5.0 + d_o / 2, -4.0, 30.0), radius_m=5.0)
    text = _step(core, END_S + 20.0, vs, [box])
    assert text is not None and "obstacle box" in text and "vehicle 3" in text
    far = ObstacleSample("box", (200.0, 0.0, 30.0), radius_m=5.0)
    core2 = MonitorCore(LIM)
    text = _step(core2, END_S + 20.0, vs, [far])
    assert "obstacle box" not in text and "no constraint seen" in text


def test_an_arrived_mission_raises_nothing():
    core = MonitorCore(LIM)
    near = (GOAL[0] - 4.0, GOAL[1], GOAL[2])      # within 4.4 m
    for t in (END_S + 15.0, END_S + 40.0):
        assert _step(core, t, _vehicles(near)) is None


def test_the_summary_says_whether_each_mission_arrived():
    def rows(centroid, times):
        return [{"t_s": t, **mission_view(ROUTE, t, _vehicles(centroid), source="route")
                 .as_dict()} for t in times]
    stalled = rows(SHORT, [END_S - 1.0, END_S + 20.0])
    ms = mission_summary(stalled)
    assert ms["arrived"] is False
    assert ms["missions"][-1]["tracking_error_final_m"] == pytest.approx(19.0, abs=0.01)
    assert ms["missions"][-1]["stalled"] is True
    assert mission_summary(rows(GOAL, [END_S + 1.0]))["arrived"] is True
    # not yet at its end: not arrived (the route had not ended)
    assert mission_outcomes(rows(GOAL, [END_S - 1.0]))[-1]["arrived"] is False
    # a new route is a new mission
    other = Route(GOAL, ((44.0, 30.0, 30.0),), 5.0, END_S + 30.0, False, 4.0)
    more = [{"t_s": 99.0, **mission_view(other, other.end_s + 1.0,
                                         _vehicles((44.0, 30.0, 30.0))).as_dict()}]
    out = mission_outcomes(stalled + more)
    assert [m["arrived"] for m in out] == [False, True]


@pytest.mark.parametrize("above_floor_m,named", [(1.0, True), (1.4, True), (1.6, False),
                                                 (3.0, False)])
def test_at_its_floor_means_at_the_safety_layers_floor_barrier(above_floor_m, named):
    """The safety layer stops a descent 1 m above min_height_m (its floor barrier); a
    vehicle resting there, within 0.5 m, is at its floor (on the bridge: 3.0 m above home
    with min_height_m = 2 m)."""
    assert LIM.floor_barrier_m == 1.0
    core = MonitorCore(LIM)
    short = (SHORT[0], SHORT[1], SHORT[2] + 3.0)
    text = _step(core, END_S + 20.0, _vehicles(short, height_m={1: FLOOR_M + above_floor_m}))
    assert ("vehicle 1 at its floor" in text) is named, text
