"""The take-off join in the agent (agent/join.py): what it takes from what it hears.

Facts: a vehicle counts as through a stage when heard at that stage's end point
after the ones before, in order, or on a later leg and no earlier one (heard
first mid-crossing, it has climbed; climbing past the start point it will later
descend onto is not being there); ready at its start point (FLAG_READY) it
is through all; a vehicle begins a stage when the vehicles the plan makes it wait
for are through the one before, not before. The moving reference runs along the
leg at the plan's speed and stops at its end. A join that cannot go on holds the
vehicle (JOIN_TIMEOUT: takeoff -> hold).
"""
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.join import Progress, reference, tolerance_m
from swarmctl.agent.lifecycle import Event, Phase, next_phase
from swarmctl.bus.codec import FLAG_READY
from swarmctl.domain.takeoff import JoinParams, plan_from_config, plan_join


def heard(p, flags=0):
    return NS(state=NS(position_enu_m=np.asarray(p, float), flags=flags))


@pytest.fixture
def plan():
    return plan_from_config(config.load("configs/takeoff-join.yaml"), 0.0)


def test_stage_ends_count_in_order():
    # vehicle 2 stands below its start point: it climbs through it to its layer and
    # later descends onto it
    homes = [[0.0, 0, 0], [8, 12, 0], [16, 0, 0]]
    starts = [[16.0, 12, 5], [8, 12, 5], [0, 12, 5]]
    plan = plan_join(homes, starts, JoinParams(5.0, 1.0, 3.0, 2.0))
    assert plan.kind == "layered"
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(w[3, 1])})                  # at its start point, climbing
    assert pr.done[1] == 0
    pr.hear({2: heard(w[1, 1] + [0, 0, -0.3])})   # at its layer, within 0.5 m
    assert pr.done[1] == 2                        # its transit is a point: through it too
    pr.hear({2: heard(w[3, 1])})                  # at its start point again, descended
    assert pr.done[1] == 3


def test_heard_only_on_its_way_it_is_through_the_stages_before(plan):
    """A vehicle that waits for nobody leaves its layer at once: heard first in the
    middle of its crossing, it has climbed (vehicle 1 may cross below it)."""
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(0.5 * (w[1, 1] + w[2, 1]))})
    assert pr.done[1] == 1 and pr.may_begin(1, 0)


def test_a_vehicle_waits_for_the_climber_it_would_meet(plan):
    pr = Progress(plan, [1, 2, 3], 0.5)
    assert plan.waits[1][0] == (1,)           # vehicle 1 crosses vehicle 2's climb
    assert not pr.may_begin(1, 0) and pr.missing(1, 0) == [2]
    assert pr.may_begin(1, 2)                 # vehicle 3 crosses above every climb
    pr.hear({2: heard([8.0, 0.0, 6.0])})      # still climbing
    assert not pr.may_begin(1, 0)


def test_ready_at_its_start_is_through_every_stage(plan):
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard([8.0, 12.0, 5.0], FLAG_READY)})
    assert pr.done[1] == plan.stages


def test_the_reference_runs_along_the_leg_and_stops_at_its_end():
    p0, p1 = np.zeros(3), np.array([6.0, 8.0, 0.0])
    p, v = reference(p0, p1, 2.0, 1.0)
    assert p == pytest.approx([1.2, 1.6, 0]) and v == pytest.approx([1.2, 1.6, 0])
    p, v = reference(p0, p1, 2.0, 9.0)
    assert p == pytest.approx(p1) and not v.any()


def test_tolerance_is_half_the_margin_at_most():
    cfg = config.load("configs/takeoff-join.yaml")
    assert 2 * tolerance_m(cfg) <= cfg.mission.takeoff_margin_m


def test_a_join_that_cannot_go_on_holds():
    assert next_phase(Phase.TAKEOFF, Event.JOIN_TIMEOUT) == Phase.HOLD
    assert next_phase(Phase.FORMATION, Event.JOIN_TIMEOUT) == Phase.FORMATION


# --- the join in flight (fly), on a stand-in agent and link --------------------------
import asyncio  # noqa: E402

from swarmctl.agent import join  # noqa: E402
from swarmctl.link.errors import VehicleLinkError  # noqa: E402


pytestmark = pytest.mark.usefixtures("bounded_12s")   # (tests/agent/conftest.py)


class _Link:
    def __init__(self, fail=()):
        self.fail, self.calls, self.rots, self.quats = set(fail), [], [], []
        self.state = NS(r_enu_flu=np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]))  # yaw 90 deg
        self.position_seq = 7

    async def enter_attitude_mode(self):
        self.calls.append(("attitude",))
        if "attitude" in self.fail:
            raise VehicleLinkError("OFFBOARD refused")

    async def hold(self):
        self.calls.append(("hold",))
        if "hold" in self.fail:
            raise VehicleLinkError("no ACK")

    def thrust_from_force(self, force, mass, rot, hover_thrust):
        self.calls.append(("thrust", tuple(np.round(force, 9)), mass, hover_thrust))
        self.rots.append(rot)
        return 0.42

    def send_attitude_target(self, q_ned_frd, thrust_norm):
        self.calls.append(("send", thrust_norm))
        self.quats.append(q_ned_frd)


class _Flyer:
    """Vehicle 2 of configs/takeoff-join.yaml (index 1): climb 6 m to its layer at z 11,
    transit 12 m north at 3 m/s, then (once vehicle 1 is through its transit) descent
    6 m at 2 m/s onto its start point (8, 12, 5)."""

    def __init__(self, samples, fail=()):
        self.cfg = config.load("configs/takeoff-join.yaml")
        self.join_plan = join.plan_for(self)
        self._index, self.phase = 1, Phase.TAKEOFF
        self.link = _Link(fail)
        self.mass_kg, self.controller = 1.5, NS(limits=(1.0, 2.0, 3.0))
        self.samples, self.heard = list(samples), {}
        self.events, self.logs, self.hover = [], [], []
        self.bus = NS(process=lambda: None, neighbours=lambda: self.heard)
        self.seqs, self.timeouts = [], []

    def _vehicle_time(self):
        return 0.0

    async def _telemetry(self, stop, seq, timeout_s):
        self.seqs.append(seq)
        self.timeouts.append(timeout_s)
        if not self.samples:
            stop.set()
            return None
        s = self.samples.pop(0)
        if s is None:
            return None
        t, p, v, extra = s
        if "heard" in extra:
            self.heard = extra["heard"]
        st = NS(p_enu_m=np.array(p, float), v_enu_mps=np.array(v, float),
                time_boot_ms=int(round(t * 1000)), armed=extra.get("armed", True),
                landed_state=extra.get("landed_state"), rel_alt_m=None)
        return st, 100 + len(self.seqs)

    def fire(self, ev):
        self.events.append(ev)
        self.phase = next_phase(self.phase, ev)
        return self.phase

    def _log(self, kind, text):
        self.logs.append((kind, text))

    def _ensure_hover(self):
        self.hover.append("ensure")

    def _hover_sample(self, st, t):
        self.hover.append(("sample", t, st.time_boot_ms))
        return 0.5

    def _hover_sent(self, thrust, st):
        self.hover.append(("sent", thrust, st.time_boot_ms))


def _fly(agent, monkeypatch):
    setpoints = []

    def hold_setpoint(p, v, p_ref, mass, yaw, limits):
        setpoints.append((tuple(p), tuple(np.round(v, 9)), tuple(np.round(p_ref, 9)),
                          mass, round(yaw, 9), limits))
        return np.array([0.0, 0.0, mass * 9.81]), (0.0, 0.0, yaw)
    monkeypatch.setattr(join, "hold_setpoint", hold_setpoint)
    asyncio.run(asyncio.wait_for(join.fly(agent, asyncio.Event()), 10.0))
    return setpoints


STILL = (0.0, 0.0, 0.0)
ONE_THROUGH = {1: heard([16.0, 12.0, 5.0])}        # vehicle 1 at its start point: through all


def _whole_join():
    return [(0.0, (8, 0, 8), (0, 0, 2), {}),          # climbing
            (1.0, (8, 0, 11), STILL, {}),             # at its layer
            (2.0, (8, 0, 11), STILL, {}),             # transit begins (waits for nobody)
            (4.0, (8, 6, 11), (0, 3, 0), {}),
            None,                                     # a sample missed: the leg goes on
            (6.0, (8, 12, 11), STILL, {}),            # at the transit's end, r(t) there too
            (6.5, (8, 12, 11), STILL, {}),            # vehicle 1 not through: waits
            (7.0, (8, 12, 11), STILL, {"heard": ONE_THROUGH}),   # descent begins
            (10.0, (8, 12, 5), STILL, {})]            # at its start point


def test_the_join_flies_each_leg_in_turn_to_the_start_point(monkeypatch):
    a = _Flyer(_whole_join())
    sp = _fly(a, monkeypatch)
    assert a.events == [Event.AT_START] and a.phase == Phase.READY
    assert a.logs == [("takeoff", "join: at its layer 11.0 m; legs transit, descent 1"),
                      ("takeoff", "join: transit"), ("takeoff", "join: descent 1")]
    assert a.link.calls[0] == ("attitude",) and a.link.calls[-1] == ("hold",)
    yaw = round(np.pi / 2, 9)
    # the reference runs along the leg; the velocity fed to the PD is v - v_ref
    assert sp == [
        ((8, 0, 11), (0, -3, 0), (8, 0, 11), 1.5, yaw, (1.0, 2.0, 3.0)),       # t 2: leg starts
        ((8, 6, 11), (0, 0, 0), (8, 6, 11), 1.5, yaw, (1.0, 2.0, 3.0)),        # t 4: 6 m on
        ((8, 12, 11), (0, 0, 0), (8, 12, 11), 1.5, yaw, (1.0, 2.0, 3.0)),      # t 6: its end
        ((8, 12, 11), (0, 0, 0), (8, 12, 11), 1.5, yaw, (1.0, 2.0, 3.0)),      # waits there
        ((8, 12, 11), (0, 0, 2), (8, 12, 11), 1.5, yaw, (1.0, 2.0, 3.0)),      # descent starts
        ((8, 12, 5), (0, 0, 0), (8, 12, 5), 1.5, yaw, (1.0, 2.0, 3.0))]
    sends = [c for c in a.link.calls if c[0] == "send"]
    thrusts = [c for c in a.link.calls if c[0] == "thrust"]
    assert sends == [("send", 0.42)] * 6
    assert thrusts[0] == ("thrust", (0.0, 0.0, round(1.5 * 9.81, 9)), 1.5, 0.5)
    assert a.hover[0] == "ensure"
    assert a.hover[1:3] == [("sample", 2.0, 2000), ("sent", 0.42, 2000)]
    assert a.seqs[:2] == [-1, -1] and a.seqs[2] == 7 and a.seqs[3] == 103
    assert set(a.timeouts) == {1.0}
    from swarmctl.frames import euler_zyx_to_rot, quat_ned_frd_from_euler_enu_flu
    yaw_r = np.pi / 2
    assert all(np.allclose(r, euler_zyx_to_rot((0.0, 0.0, yaw_r))) for r in a.link.rots)
    q = quat_ned_frd_from_euler_enu_flu(0.0, 0.0, yaw_r)
    assert len(a.link.quats) == 6 and all(np.allclose(x, q) for x in a.link.quats)


def test_the_climb_ends_within_the_tolerance_and_slower_than_1_mps(monkeypatch):
    """Tolerance min(1.5, 0.5 x 1.0) = 0.5 m: 0.5 m off or 1 m/s is not there yet."""
    a = _Flyer([(0.0, (8, 0, 10.5), STILL, {}), (0.5, (8, 0, 11), (0, 0.6, 0.8), {}),
                None, (1.0, (8, 0, 10.51), (0, 0.6, 0.79), {})])
    a.join_plan.waypoints_enu_m[2, 1, 2] = 13.0       # the layer is stage 1's end, not 2's
    sleeps = []
    real_sleep = asyncio.sleep

    async def sleep(d):
        sleeps.append(d)
        await real_sleep(0)
    monkeypatch.setattr(join.asyncio, "sleep", sleep)
    _fly(a, monkeypatch)
    assert a.logs[0] == ("takeoff", "join: at its layer 11.0 m; legs transit, descent 1")
    assert a.link.calls[0] == ("attitude",)
    assert a.seqs == [-1, -1, -1, -1, 7] and set(a.timeouts) == {1.0}
    assert sleeps == [0.05, 0.05]


def test_a_climb_that_never_gets_there_flies_no_leg(monkeypatch):
    a = _Flyer([(0.0, (8, 0, 10.5), STILL, {}), (0.5, (8, 0, 11), (0, 0.6, 0.8), {})])
    _fly(a, monkeypatch)
    assert a.logs == [] and a.link.calls == [] and a.events == []


def test_disarmed_on_the_ground_in_the_climb_is_landed(monkeypatch):
    a = _Flyer([(0.0, (8, 0, 5), STILL, {"armed": False, "landed_state": 1})])
    _fly(a, monkeypatch)
    assert a.events == [Event.DISARMED] and a.phase == Phase.LANDED
    assert a.logs == [("fault", "disarmed on the ground during take-off")]
    a = _Flyer([(0.0, (8, 0, 5), STILL, {"armed": False, "landed_state": 2})])
    _fly(a, monkeypatch)
    assert a.events == []


def test_no_attitude_mode_holds_the_vehicle(monkeypatch):
    a = _Flyer([(1.0, (8, 0, 11), STILL, {})], fail={"attitude"})
    _fly(a, monkeypatch)
    assert a.events == [Event.JOIN_TIMEOUT] and a.phase == Phase.HOLD
    assert a.logs[-1] == ("command_failed", "join: attitude mode: OFFBOARD refused")
    assert a.hover == []


@pytest.mark.parametrize("last, arrives", [
    ((6.0, (8, 12, 11), STILL, {}), True),
    ((6.0, (8, 12.5, 11), STILL, {}), False),          # 0.5 m off: not there
    ((6.0, (8, 12, 11), (0, 0.3, 0.4), {}), False),    # 0.5 m/s: not slow enough
    ((5.9, (8, 12, 11), STILL, {}), False),            # r(t) still 0.3 m short of the end
])
def test_the_transit_ends_at_its_end_point_slow_with_the_reference_there(monkeypatch, last,
                                                                         arrives):
    """Arrived at the last sample: the next one, with vehicle 1 through, begins the descent;
    not arrived, that sample only ends the transit."""
    a = _Flyer(_whole_join()[:5] + [last, (7.0, (8, 12, 11), STILL, {"heard": ONE_THROUGH})])
    _fly(a, monkeypatch)
    assert (a.logs[-1] == ("takeoff", "join: descent 1")) is arrives
    assert a.phase == Phase.TAKEOFF and a.events == []


@pytest.mark.parametrize("t_late, times_out", [(66.0, False), (66.01, True)])
def test_a_stage_waits_ready_timeout_s_for_the_vehicles_before_it(monkeypatch, t_late,
                                                                    times_out):
    """ready_timeout_s = 60 s from the transit's end (t = 6 s): strictly after it the join
    holds the vehicle, naming who it waited for."""
    a = _Flyer(_whole_join()[:6] + [(t_late, (8, 12, 11), STILL, {})])
    _fly(a, monkeypatch)
    if times_out:
        assert a.events == [Event.JOIN_TIMEOUT] and a.phase == Phase.HOLD
        assert a.logs[-1] == ("fault", "join: vehicles [1] not through the stage before "
                                       "descent 1 in 60 s: holding here")
    else:
        assert a.events == [] and a.logs[-1] == ("takeoff", "join: transit")


def test_a_failed_hold_at_the_start_point_is_logged_and_the_vehicle_is_at_start(monkeypatch):
    a = _Flyer(_whole_join(), fail={"hold"})
    _fly(a, monkeypatch)
    assert a.events == [Event.AT_START]
    assert a.logs[-1] == ("command_failed", "join: hold at the start point: no ACK")


def test_tolerance_is_the_start_tolerance_or_half_the_margin_whichever_is_less():
    cfg = NS(mission=NS(start_tolerance_m=1.5, takeoff_margin_m=2.0))
    assert tolerance_m(cfg) == 1.0
    cfg = NS(mission=NS(start_tolerance_m=0.3, takeoff_margin_m=1.0))
    assert tolerance_m(cfg) == 0.3


def test_no_homes_or_a_trivial_plan_is_no_join():
    assert join.plan_for(NS(cfg=config.load("configs/paper-6dof.yaml"))) is None
    plan = join.plan_for(NS(cfg=config.load("configs/takeoff-join.yaml")))
    assert plan is not None and plan.stages == 3
    # the homes stand at the lowest start point: the climb of vehicle 2 is 5 -> 11 m
    assert plan.waypoints_enu_m[0, 1].tolist() == [8.0, 0.0, 5.0]
    # homes right below the start points: the join is the plain vertical take-off, no plan
    below = config.load("configs/takeoff-join.yaml", overrides=[
        "vehicles.0.home_enu_m=[16, 12]", "vehicles.1.home_enu_m=[8, 12]",
        "vehicles.2.home_enu_m=[0, 12]"])
    assert below.has_homes and join.plan_for(NS(cfg=below)) is None


def test_the_reference_of_a_point_leg_is_its_end_at_rest():
    p, v = reference(np.array([1.0, 2, 3]), [1, 2, 3], 2.0, 5.0)
    assert p.tolist() == [1.0, 2.0, 3.0] and p.dtype == np.float64
    assert v.shape == (3,) and not v.any()
    p, v = reference(np.zeros(3), [0.0, 1.0, 0.0], 2.0, 0.25)   # a 1 m leg is a leg
    assert p.tolist() == [0.0, 0.5, 0.0] and v.tolist() == [0.0, 2.0, 0.0]
    p, v = reference(np.zeros(3), [0.0, 0, 10], 2.0, -1.0)      # before the leg: at its start
    assert p.tolist() == [0.0, 0.0, 0.0] and v.tolist() == [0.0, 0.0, 2.0]
    p, v = reference(np.zeros(3), [0.0, 0, 10], 2.0, 5.0)       # exactly at its end: stopped
    assert p.tolist() == [0.0, 0.0, 10.0] and not v.any()


def test_progress_counts_a_stage_end_only_within_the_tolerance():
    plan = plan_from_config(config.load("configs/takeoff-join.yaml"), 5.0)
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(w[1, 1] + [0, 0.5, 0])})      # 0.5 m off its layer point, off every leg?
    assert pr.done[1] <= 1
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(w[1, 1] + [0.0, -0.49, 0])})
    assert pr.done[1] == 1
    assert pr.missing(2, 1) == [1] and not pr.may_begin(2, 1)
    pr.hear({1: heard(w[3, 0]), 9: heard([0, 0, 0])})
    assert pr.done[0] == 3 and pr.may_begin(2, 1) and pr.missing(2, 1) == []


def test_progress_goes_on_past_a_ready_vehicle_to_the_next():
    plan = plan_from_config(config.load("configs/takeoff-join.yaml"), 5.0)
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({1: heard(w[3, 0], FLAG_READY), 2: heard(w[1, 1])})
    assert pr.done[:2] == [plan.stages, 1]


def test_progress_at_exactly_the_tolerance_is_not_there():
    """Vehicle 2 (index 1): layer end (8, 0, 11); transit to (8, 12, 11)."""
    plan = plan_from_config(config.load("configs/takeoff-join.yaml"), 5.0)
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard([8.0, 6.0, 11.5])})            # 0.5 m above the transit's middle
    assert pr.done[1] == 0
    pr.hear({2: heard([8.0, 0.0, 11.5])})            # 0.5 m above its layer end
    assert pr.done[1] == 0
    pr.hear({2: heard([8.0, 6.0, 11.49])})
    assert pr.done[1] == 1


def test_a_vehicle_through_exactly_the_stage_waited_for_is_not_missing():
    plan = plan_from_config(config.load("configs/takeoff-join.yaml"), 5.0)
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(plan.waypoints_enu_m[1, 1])})   # at its layer: through stage 1
    assert pr.done[1] == 1
    assert pr.missing(1, 0) == [] and pr.may_begin(1, 0)
