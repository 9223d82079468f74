"""An agent's status line (swarmctl/agent/status.py), from a stand-in agent: each field is
what the link, the bus, the stats and the config say, worked out by hand.

Facts: heights are above home (GLOBAL_POSITION_INT relative_alt); the floor margin is
that height minus mission.min_height_m, the ceiling margin the ceiling in force minus it
(the agent's, else mission.max_height_m); the fence margin is the fence radius minus the
horizontal distance from its axis; shares are of the control steps; the hover estimate
is clamped to [0, 1] and dropped when not finite; the last 8 events are sent, numbered
from the first event the agent logged, each text cut at 240 characters; d_ij are sent
only where they differ from the config's by more than 0.5 mm.
"""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent import status as stt
from swarmctl.agent.controller import AgentController
from swarmctl.agent.lifecycle import Phase

OVR = ["mission.fence={centre_enu_m: [10.0, 0.0], radius_m: 200.0}", "mission.max_height_m=60",
       "formation.altitude_band_m=[5,40]"]
CFG = config.load("configs/paper-6dof.yaml", overrides=OVR)
PLAIN = config.load("configs/paper-6dof.yaml")


def yaw_rot(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def agent(cfg=CFG, connected=True, **kw):
    link = NS(flavour=NS(name="px4") if connected else None,
              state=NS(p_enu_m=np.array([40.0, 40.0, 25.0]), v_enu_mps=np.array([3.0, 4.0, 0.0]),
                       mode="OFFBOARD", armed=1, rel_alt_m=22.5, r_enu_flu=yaw_rot(0.5)),
              rejected_counts=lambda: {"sysid": 2})
    bus = NS(neighbours=lambda: {3: NS(age_s=0.12345), 2: NS(age_s=1.0)},
             obstacles=lambda: {"o1": None}, counters=NS(dropped={"range": 4}),
             own_out_of_range={"speed": 1})
    a = NS(vehicle_id=1, phase=Phase.FORMATION, cfg=cfg, link=link, bus=bus,
           stats=NS(last_setpoint_wall_s=None, control_steps=10, saturated_steps=2,
                    safety_active_steps=5, hover_estimate=0.41),
           controller=AgentController(cfg, 1), events=[], extra_obstacles=None,
           _vehicle_time=lambda: 123.5)
    for k, v in kw.items():
        setattr(a, k, v)
    return a


def test_the_status_of_a_flying_vehicle():
    s = stt.vehicle_status(agent())
    assert (s.vehicle_id, s.state, s.t_s, s.flavour, s.mode, s.armed) == (
        1, "formation", 123.5, "px4", "OFFBOARD", True)
    assert s.neighbours_heard == 2 and s.link_ages_s == {"2": 1.0, "3": 0.123}
    assert list(s.link_ages_s) == ["2", "3"]
    assert s.obstacles_heard == 1 and s.last_setpoint_age_s is None
    assert s.saturation_fraction == 0.2 and s.safety_active_fraction == 0.5
    assert s.position_enu_m == (40.0, 40.0, 25.0) and s.speed_mps == 5.0
    assert s.height_above_home_m == 22.5
    assert s.floor_margin_m == pytest.approx(22.5 - CFG.mission.min_height_m)
    assert s.max_height_m == 60.0 and s.ceiling_source == "mission.max_height_m"
    assert s.ceiling_margin_m == 37.5
    assert s.altitude_band_m == [5.0, 40.0]
    assert s.fence_m == [10.0, 0.0, 200.0, 1.0]
    assert s.fence_margin_m == pytest.approx(200.0 - 50.0)       # (40, 40) is 50 m from (10, 0)
    assert s.hover_estimate == 0.41 and s.yaw_enu_rad == pytest.approx(0.5)
    assert s.link_rejected == {"sysid": 2} and s.bus_dropped == {"range": 4}
    assert s.own_state_out_of_range == {"speed": 1}
    assert s.desired_m == {} and s.operator_obstacles == [] and s.rejoining == []
    assert s.recent_events == []


def test_a_setpoint_age_is_measured_on_the_monotonic_clock(monkeypatch):
    monkeypatch.setattr(stt.time, "monotonic", lambda: 50.0)
    a = agent()
    a.stats.last_setpoint_wall_s = 49.75
    assert stt.vehicle_status(a).last_setpoint_age_s == 0.25


def test_before_the_link_is_up_the_vehicle_parts_are_empty():
    a = agent(PLAIN, connected=False)
    a.stats.control_steps = 0
    s = stt.vehicle_status(a)
    assert (s.flavour, s.mode, s.armed) == ("", "", False)
    assert s.position_enu_m is None and s.speed_mps is None and s.height_above_home_m is None
    assert s.floor_margin_m is None and s.ceiling_margin_m is None and s.yaw_enu_rad is None
    assert s.saturation_fraction == 0.0 and s.safety_active_fraction == 0.0
    assert s.max_height_m is None and s.ceiling_source is None
    assert s.altitude_band_m is None and s.fence_m is None and s.fence_margin_m is None


def test_without_a_bus_or_link_nothing_is_heard():
    a = agent(PLAIN)
    a.bus = None
    a.link = None
    s = stt.vehicle_status(a)
    assert s.neighbours_heard == 0 and s.obstacles_heard == 0 and s.link_ages_s == {}
    assert s.link_rejected == {} and s.bus_dropped == {} and s.own_state_out_of_range == {}


def test_a_height_unknown_has_no_margins_and_no_ceiling_margin_without_one():
    a = agent(PLAIN)
    a.link.state.rel_alt_m = None
    a.link.state.r_enu_flu = None
    s = stt.vehicle_status(a)
    assert s.height_above_home_m is None and s.floor_margin_m is None
    assert s.ceiling_margin_m is None and s.yaw_enu_rad is None
    a = agent(PLAIN)
    s = stt.vehicle_status(a)
    assert s.floor_margin_m == pytest.approx(20.5) and s.ceiling_margin_m is None


def test_the_agents_ceiling_wins_over_the_configs():
    a = agent(ceiling=NS(height_m=45.0, source="FENCE_ALT_MAX"))
    s = stt.vehicle_status(a)
    assert (s.max_height_m, s.ceiling_source, s.ceiling_margin_m) == (45.0, "FENCE_ALT_MAX", 22.5)


@pytest.mark.parametrize("x, want", [(0.41, 0.41), (1.3, 1.0), (-0.2, 0.0), (None, None),
                                     (float("nan"), None), (float("inf"), None)])
def test_the_hover_estimate_is_clamped_to_0_1_and_finite(x, want):
    a = agent()
    a.stats.hover_estimate = x
    assert stt.vehicle_status(a).hover_estimate == want


def test_the_last_8_events_are_sent_numbered_and_cut():
    a = agent()
    a.events = [{"t_s": 1.00049 + k, "kind": "k", "text": f"e{k}" + "x" * 300}
                for k in range(11)]
    ev = stt.vehicle_status(a).recent_events
    assert [e["n"] for e in ev] == list(range(3, 11))
    assert ev[0] == {"n": 3, "t_s": 4.0, "kind": "k", "text": ("e3" + "x" * 300)[:240]}
    a.events = a.events[:2]
    assert [e["n"] for e in stt.vehicle_status(a).recent_events] == [0, 1]


def test_reference_fields_name_the_mission_clock_and_the_route():
    assert stt.reference_fields(None) == {}
    ctl = NS(mission_origin_s=12, reference=NS(spec=lambda: {"kind": "goto"}))
    assert stt.reference_fields(ctl) == {"mission_origin_s": 12.0, "route": {"kind": "goto"}}
    ctl = NS(mission_origin_s=None, reference=None)
    assert stt.reference_fields(ctl) == {"mission_origin_s": None, "route": None}
    ctl = NS(mission_origin_s=None, reference=NS(spec="not callable"))
    assert stt.reference_fields(ctl)["route"] is None


def test_actuation_fields_only_once_identified():
    a = agent()
    assert stt.actuation_fields(a) == {}
    a.actuation = object()
    a.controller = NS(lookahead_s=0.12345, guaranteed_obstacle_mps=3.456)
    assert stt.actuation_fields(a) == {"lookahead_s": 0.123, "guaranteed_obstacle_mps": 3.46}
    a.controller = NS(lookahead_s=0.1, guaranteed_obstacle_mps=None)
    assert stt.actuation_fields(a)["guaranteed_obstacle_mps"] is None
    a.controller = NS(lookahead_s=0.1, guaranteed_obstacle_mps=-1.0)
    assert stt.actuation_fields(a)["guaranteed_obstacle_mps"] == 0.0
    a.controller = None
    assert stt.actuation_fields(a) == {}


def test_rejoining_lists_the_lost_neighbours_when_rejoin_is_on():
    assert stt._rejoining(agent()) == []
    assert stt._rejoining(agent(rejoin=NS(enabled=False, lost_ids=(2,)))) == []
    assert stt._rejoining(agent(rejoin=NS(enabled=True, lost_ids=(3.0, 2)))) == [3, 2]


def test_finite_clamps_and_drops():
    assert stt._finite(5.0) == 5.0 and stt._finite(5, 0.0, 1.0) == 1.0
    assert stt._finite(-5, 0.0, 1.0) == 0.0 and stt._finite(None) is None
    assert stt._finite(float("nan")) is None and type(stt._finite(3)) is float


def test_desired_sends_only_the_d_ij_that_differ_from_the_configs():
    """paper-6dof: every d_ij 40 m; vehicle 1's override 2 -> 40.0004 (same), 3 -> 30."""
    a = agent(PLAIN)
    assert stt._desired(a, None) == {}
    a.controller.desired_override_m = {2: 40.0004, 3: 30.0}
    assert stt._desired(a, None) == {"3": 30.0}
    a.controller.desired_override_m = {2: 40.0006, 3: float("nan")}
    assert stt._desired(a, None) == {"2": 40.001}
    a.controller.desired_override_m = {2: 0.0, 3: -1.0}
    assert stt._desired(a, None) == {}


def test_desired_follows_a_formation_set_in_progress():
    from swarmctl.agent import reconfigure as rc
    a = agent(PLAIN)
    a._formation_schedule = rc.Schedule(100.0, 47.0, {2: 40.0, 3: 40.0}, {2: 30.0, 3: 40.0})
    assert stt._desired(a, None) == {"2": 35.0}             # 123.5 s: halfway
    a._formation_schedule = NS(desired_at=lambda t: 1 / 0)
    assert stt._desired(a, None) == {}                       # never fails a status line


def test_desired_caches_the_config_table_per_config():
    a = agent(PLAIN)
    a.controller.desired_override_m = {2: 30.0}
    stt._desired(a, None)
    assert stt._CONFIG_D[id(PLAIN)][0] is PLAIN
    b = agent(config.load("configs/paper-6dof.yaml", overrides=["formation.desired_m=30"]))
    b.controller.desired_override_m = {2: 30.0, 3: 20.0}
    assert stt._desired(b, None) == {"3": 20.0}


def test_operator_obstacles_at_the_agents_time():
    from swarmctl.agent.operator_obstacles import OperatorObstacles
    reg = OperatorObstacles(50.0)
    reg.add("rock", {"position_m": [1.00049, 2, 3], "velocity_mps": [1, 0, 0], "radius_m": 2},
            120.0)
    a = agent(extra_obstacles=reg)
    assert stt._operator_obstacles(a) == [{"id": "rock", "p_enu_m": [4.5, 2.0, 3.0],
                                           "v_enu_mps": [1.0, 0.0, 0.0], "radius_m": 2.0}]
    assert stt._operator_obstacles(agent(extra_obstacles=lambda *x: [])) == []


def test_the_status_line_carries_the_agents_own_parts():
    """vehicle_status puts in the line what its helpers work out of the agent: the d_ij
    override in force, the operator obstacles, the lost neighbours it rejoins, the
    mission clock and route, and the identified actuation (a stand-in controller)."""
    from swarmctl.agent.operator_obstacles import OperatorObstacles
    reg = OperatorObstacles(50.0)
    reg.add("rock", {"position_m": [1, 2, 3], "velocity_mps": [0, 0, 0], "radius_m": 2}, 120.0)
    ctl = NS(desired_override_m={3: 30.0}, desired_m=lambda o: {3: 30.0}.get(o, 40.0),
             mission_origin_s=7.5, reference=NS(spec=lambda: {"kind": "goto"}),
             lookahead_s=0.25, guaranteed_obstacle_mps=3.0)
    a = agent(PLAIN, controller=ctl, extra_obstacles=reg, actuation=object(),
              rejoin=NS(enabled=True, lost_ids=(3, 2)))
    s = stt.vehicle_status(a)
    assert s.desired_m == {"3": 30.0}
    assert s.operator_obstacles == [{"id": "rock", "p_enu_m": [1.0, 2.0, 3.0],
                                     "v_enu_mps": [0.0, 0.0, 0.0], "radius_m": 2.0}]
    assert s.rejoining == [3, 2]
    assert (s.mission_origin_s, s.route) == (7.5, {"kind": "goto"})
    assert (s.lookahead_s, s.guaranteed_obstacle_mps) == (0.25, 3.0)


def test_event_times_are_sent_to_the_millisecond():
    """t_s 2.23456 is sent as 2.235 (not 2 nor 2.2346)."""
    a = agent()
    a.events = [{"t_s": 2.23456, "kind": "k", "text": "t"}]
    assert stt.vehicle_status(a).recent_events[0]["t_s"] == 2.235


def test_operator_obstacle_velocities_are_sent_to_the_mm_per_s():
    """A velocity of (1.23456, -0.5, 0) m/s is sent as (1.235, -0.5, 0.0)."""
    def states(t):
        return [("rock", (0.0, 0.0, 0.0), (1.23456, -0.5, 0.0), 2.0)]
    a = agent(extra_obstacles=NS(states=states))
    assert stt._operator_obstacles(a)[0]["v_enu_mps"] == [1.235, -0.5, 0.0]


def test_a_d_ij_below_1_m_that_differs_is_sent():
    """An override of 0.5 m (config 40 m) is sent: only d <= 0 is dropped."""
    a = agent(PLAIN)
    a.controller.desired_override_m = {2: 0.5}
    assert stt._desired(a, None) == {"2": 0.5}


def test_a_d_ij_for_a_pair_the_config_lacks_is_sent():
    """A schedule naming a vehicle the config lacks (99): its d is sent whatever it is
    (1.0 m included), not compared with a config d_ij."""
    a = agent(PLAIN, _formation_schedule=NS(desired_at=lambda t: {99: 1.0, 98: 30.0}))
    assert stt._desired(a, None) == {"98": 30.0, "99": 1.0}


def test_the_config_table_is_worked_out_once_per_config(monkeypatch):
    """The config's d_ij table is computed on the first status with an override and then
    taken from the cache while the config is the same object; another config object (a
    reload, even at the same id) is computed afresh."""
    from swarmctl.agent import reconfigure as rc
    calls = []
    real = rc.config_distances

    def counting(cfg):
        calls.append(cfg)
        return real(cfg)
    monkeypatch.setattr(rc, "config_distances", counting)
    monkeypatch.setattr(stt, "_CONFIG_D", {})
    a = agent(PLAIN)
    a.controller.desired_override_m = {3: 30.0}
    assert stt._desired(a, None) == {"3": 30.0}
    assert stt._desired(a, None) == {"3": 30.0}
    assert calls == [PLAIN] and stt._CONFIG_D == {id(PLAIN): (PLAIN, stt._CONFIG_D[id(PLAIN)][1])}
    other = config.load("configs/paper-6dof.yaml", overrides=["formation.desired_m=30"])
    stt._CONFIG_D[id(other)] = (PLAIN, {})            # a stale entry at the new config's id
    b = agent(other)
    b.controller.desired_override_m = {3: 30.0, 2: 20.0}
    assert stt._desired(b, None) == {"2": 20.0}
    assert calls == [PLAIN, other] and stt._CONFIG_D[id(other)][0] is other
