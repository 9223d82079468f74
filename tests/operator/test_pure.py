"""Pure parts: formation validation and blend, operator obstacles, monitor rules, status codec,
and the command handler against a stand-in agent (no I/O)."""
import asyncio
import itertools
import json
from types import SimpleNamespace

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent import reconfigure as rc
from swarmctl.agent.commands import handle_command
from swarmctl.agent.controller import AgentController
from swarmctl.agent.lifecycle import Phase, next_phase
from swarmctl.agent.operator_obstacles import ObstacleCommandError, OperatorObstacles
from swarmctl.bus import codec, records
from swarmctl.bus.records import CommandRequest, VehicleStatus
from swarmctl import monitor as mon

CFG = config.load("configs/paper-6dof.yaml")


# --- formation ------------------------------------------------------------------
def test_linked_pairs_are_the_initial_edges():
    assert rc.linked_pairs(CFG) == {(1, 2), (1, 3), (2, 3)}


@pytest.mark.parametrize("args,why", [
    ({"distance_m": 50.0}, "< 49.6 m = Delta - eps - safety.margin_m"),
    ({"distance_m": 49.95}, "< 49.6 m = Delta - eps - safety.margin_m"),   # the saturated loop's bound
    ({"distance_m": 5.2}, "> 5.4 m = delta + eps + safety.margin_m"),
    ({"pairs": {"1-2": 10, "1-3": 12, "2-3": 30}}, "triangle inequality"),
    ({"pairs": {"1-9": 30}}, "vehicle 9 is not in the swarm"),
    ({"pairs": {"1-1": 30}}, "itself"),
    ({"shape": {"1": [0, 0, 0], "2": [30, 0, 0]}}, "no offset for vehicles [3]"),
    ({"distance_m": 30, "pairs": {"1-2": 30}}, "exactly one"),
    ({"distance_m": float("nan")}, "finite"),
    ({"distance_m": 30, "duration_s": -1}, "duration_s"),
    ({"distance_m": 30, "start_s": 1.0}, "in the past"),
])
def test_refusals_say_why(args, why):
    with pytest.raises(rc.FormationError, match=None) as e:
        rc.plan(CFG, 1, args, 100.0, {2: 40.0, 3: 40.0})
    assert why in str(e.value)


def test_gram_check_refuses_what_3d_cannot_hold():
    five = [1, 2, 3, 4, 5]
    equal = {rc.pair_key(a, b): 10.0 for a, b in itertools.combinations(five, 2)}
    with pytest.raises(rc.FormationError, match="Gram rank > 3"):
        rc.check_realisable(five, equal)
    four = {k: v for k, v in equal.items() if 5 not in k}
    rc.check_realisable(five[:4], four)                         # regular tetrahedron
    bad = dict(four)
    bad[(1, 2)] = 19.9      # every triangle holds, but no tetrahedron has these edges
    with pytest.raises(rc.FormationError, match="not Euclidean"):
        rc.check_realisable(five[:4], bad)
    # not every pair linked: only linked cliques are checked
    rc.check_realisable(five, equal, linked={(1, 2), (2, 3), (3, 4), (4, 5)})


def test_shape_gives_distances_and_schedule_blends_smoothly():
    shape = {"1": [0, 0, 0], "2": [30, 0, 0], "3": [15, 20, 0]}
    sched, table = rc.plan(CFG, 1, {"shape": shape, "duration_s": 10, "delay_s": 1}, 50.0,
                           {2: 40.0, 3: 40.0})
    assert table[(1, 2)] == 30.0 and table[(1, 3)] == pytest.approx(25.0)
    assert sched.start_s == 51.0
    assert sched.desired_at(50.0) == {2: 40.0, 3: 40.0}
    assert sched.desired_at(56.0) == {2: 35.0, 3: 32.5}          # smoothstep(0.5) = 0.5
    assert sched.desired_at(70.0) == {2: 30.0, 3: pytest.approx(25.0)}
    f = [sched.fraction(51.0 + x) for x in np.linspace(0, 10, 101)]
    assert np.all(np.diff(f) >= 0) and f[1] < 0.01 and f[-2] > 0.99   # zero slope at both ends


def test_install_drives_desired_override_through_a_tick_hook():
    class A:
        cfg, vehicle_id, tick_hooks = CFG, 1, []
        controller = AgentController(CFG, 1)
    a = A()
    sched, _ = rc.plan(CFG, 1, {"distance_m": 30, "duration_s": 10, "delay_s": 0}, 0.0,
                       rc.current_desired(a, 0.0))
    rc.install(a, sched)
    rc.install(a, sched)                 # replaced, not stacked
    assert len(a.tick_hooks) == 1
    for hook in a.tick_hooks:
        hook(a, 5.0)
    assert a.controller.desired_m(2) == pytest.approx(35.0)


# --- operator obstacles -----------------------------------------------------------
def test_operator_obstacle_surface_point_range_and_path():
    reg = OperatorObstacles(detection_range_m=50.0)
    reg.add("b", {"position_m": [0, 0, 0], "velocity_mps": [1, 0, 0], "radius_m": 2}, now_s=10.0)
    (h,) = reg.heard(12.0, [12.0, 0, 0])      # centre at x = 2 by then; nearest surface x = 4
    assert np.allclose(h.p_enu_m, [4.0, 0, 0]) and np.allclose(h.v_enu_mps, [1, 0, 0])
    assert reg.heard(12.0, [60.0, 0, 0]) == []            # 56 m from the surface: not detected
    reg.move("b", {"velocity_mps": [0, 1, 0]}, now_s=12.0)  # new velocity from where it is
    (oid, c, v, r), = reg.states(14.0)
    assert np.allclose(c, [2, 2, 0]) and r == 2
    reg.add("w", {"waypoints_m": [[0, 0, 0], [10, 0, 0]], "speed_mps": 5}, now_s=0.0)
    assert np.allclose(reg.obstacles["w"].state(1.0)[0], [5, 0, 0])
    for bad in ({"position_m": [0, 0]}, {"position_m": [0, 0, float("inf")]}, {},
                {"position_m": [0, 0, 0], "radius_m": -1}):
        with pytest.raises(ObstacleCommandError):
            reg.add("x", bad, 0.0)
    with pytest.raises(ObstacleCommandError, match="exists"):
        reg.add("b", {"position_m": [0, 0, 0]}, 0.0)
    reg.remove("b")
    with pytest.raises(ObstacleCommandError, match="no operator obstacle b"):
        reg.remove("b")


# --- monitor ----------------------------------------------------------------------
def _lim(**kw):
    return mon.Limits(5.0, 50.0, 5.0, 0.1, 50.0, frozenset({(1, 2), (1, 3), (2, 3)}), **kw)


def test_health_line_numbers_and_heard_graph():
    vs = [mon.VehicleSample(1, (0, 0, 0), heard=frozenset({2, 3})),
          mon.VehicleSample(2, (40, 0, 0), heard=frozenset({1})),
          mon.VehicleSample(3, (0, 30, 0), heard=frozenset({1}))]
    obs = [mon.ObstacleSample("o", (0, -10, 0), (0, 3, 0), radius_m=1.0)]
    line = mon.health_line(7.0, vs, obs, _lim())
    assert line.min_pair_m == 30.0 and line.min_pair == (1, 3)
    assert line.max_link_m == 50.0 and line.max_link == (2, 3) and line.lost_links == ((2, 3),)
    assert line.min_obstacle_m == 9.0 and line.min_obstacle == (1, "o")
    assert line.max_closing_mps == pytest.approx(3.0)
    assert line.heard_edges == 2                      # 2-3 is neither heard nor in band
    assert line.lambda2 == pytest.approx(1.0)         # path graph 2-1-3
    keys = {a.key for a in mon.alerts(line, _lim())}
    assert keys == {"link", "lost:2-3"}
    alone = mon.health_line(0.0, [mon.VehicleSample(1, (0, 0, 0), heard=frozenset()),
                                  mon.VehicleSample(2, (10, 0, 0), heard=frozenset())], [], _lim())
    assert alone.lambda2 == 0.0 and "lambda2" in {a.key for a in mon.alerts(alone, _lim())}


def test_alert_rules_fraction_and_envelope():
    vs = [mon.VehicleSample(1, (0, 0, 0)), mon.VehicleSample(2, (5.4, 0, 0))]
    obs = [mon.ObstacleSample("f", (-30, 0, 0), (32, 0, 0))]
    line = mon.health_line(0.0, vs, obs, _lim())
    found = {a.key: a.text for a in mon.alerts(line, _lim())}
    assert "pair" in found and "margin 8%" in found["pair"]          # (5.4 - 5) / 5
    assert "closing:f" in found and "32.0 m/s > the 30.0 m/s it guarantees" in found["closing:f"]
    assert "closing:f" not in {a.key for a in mon.alerts(mon.health_line(0.0, vs, obs, _lim(
        envelope_mps=35.0)), _lim(envelope_mps=35.0))}
    assert "pair" not in {a.key for a in mon.alerts(line, _lim(alert_fraction=0.05))}


def test_closing_alert_judges_each_vehicle_by_the_speed_its_agent_guarantees():
    """A vehicle whose agent identified a slower actuation guarantees delta_o only up to its
    own guaranteed_obstacle_mps: an obstacle closing at 25 m/s is an alert for it (20 m/s
    guaranteed), not for one that guarantees 28 m/s, whatever the config's envelope."""
    obs = [mon.ObstacleSample("f", (-30, 0, 0), (25, 0, 0))]
    slow = [mon.VehicleSample(1, (0, 0, 0), guaranteed_obstacle_mps=20.0)]
    fast = [mon.VehicleSample(1, (0, 0, 0), guaranteed_obstacle_mps=28.0)]
    lim = _lim(envelope_mps=30.0)
    found = {a.key: a.text for a in mon.alerts(mon.health_line(0.0, slow, obs, lim), lim)}
    assert "25.0 m/s > the 20.0 m/s it guarantees" in found["closing:f"]
    assert "closing:f" not in {a.key for a in mon.alerts(mon.health_line(0.0, fast, obs, lim), lim)}


def test_health_line_reports_the_lowest_height_and_alerts_near_the_floor():
    lim = mon.Limits(5.0, 50.0, 5.0, 0.1, 50.0, min_height_m=2.0)
    vs = [mon.VehicleSample(1, (0, 0, 0), height_above_home_m=30.0),
          mon.VehicleSample(2, (40, 0, 0), height_above_home_m=2.1),
          mon.VehicleSample(3, (0, 30, 0))]                      # height not known
    line = mon.health_line(0.0, vs, [], lim)
    assert (line.lowest_height_m, line.lowest_height) == (2.1, 2)
    found = {a.key: a.text for a in mon.alerts(line, lim)}
    assert "floor" in found and "vehicle 2 at 2.10 m above home: margin 5%" in found["floor"]
    high = mon.health_line(0.0, vs[:1], [], lim)
    assert "floor" not in {a.key for a in mon.alerts(high, lim)}
    extra = mon.health_extra(mon.to_swarm_health(line, lim, ()))
    assert (extra["lowest_height_m"], extra["lowest_height"], extra["min_height_m"]) == (2.1, 2, 2.0)


def test_the_ceiling_alert_judges_each_vehicle_by_its_own_ceiling_a_fence_below_the_config():
    """The config's ceiling is 39 m; vehicle 2's autopilot has its altitude fence at 32 m
    (its status: max_height_m 32, FENCE_ALT_MAX). At 29.5 m vehicle 2 is within 10 % of
    its own ceiling (the one its safety layer keeps) though 24 % under the config's, and
    vehicle 1 higher at 30 m is 23 % under the config's: the alert names vehicle 2, its
    fence and its 32 m, and the payload and the CLI's health line carry it. Without
    vehicle 2's fence nobody is near a ceiling."""
    lim = mon.Limits(5.0, 50.0, 5.0, 0.1, 50.0, min_height_m=2.0, max_height_m=39.0)
    vs = [mon.VehicleSample(1, (0, 0, 0), height_above_home_m=30.0),
          mon.VehicleSample(2, (40, 0, 0), height_above_home_m=29.5, max_height_m=32.0,
                            ceiling_source="FENCE_ALT_MAX")]
    line = mon.health_line(0.0, vs, [], lim)
    assert line.nearest_ceiling == (2, 29.5, 32.0, "FENCE_ALT_MAX")
    assert (line.highest_height_m, line.highest_height) == (30.0, 1)
    found = {a.key: a.text for a in mon.alerts(line, lim)}
    assert found["ceiling"] == ("vehicle 2 at 29.50 m above home: margin 8% of its ceiling "
                                "FENCE_ALT_MAX = 32 m"), found
    h = mon.to_swarm_health(line, lim, mon.alerts(line, lim))
    from swarmctl.cli import operator_view as ov
    view = ov.health_view((records.decode_health(records.encode_health(h)), 0.0), 0.1)
    assert any("FENCE_ALT_MAX = 32 m" in a for a in view["alerts"]), view["alerts"]
    assert "(max 32 FENCE_ALT_MAX of vehicle 2)" in ov.health_text(view), ov.health_text(view)
    config_only = [vs[0], mon.VehicleSample(2, (40, 0, 0), height_above_home_m=29.5)]
    line = mon.health_line(0.0, config_only, [], lim)
    assert line.nearest_ceiling == (1, 30.0, 39.0, "mission.max_height_m")
    assert "ceiling" not in {a.key for a in mon.alerts(line, lim)}


def test_envelope_is_the_measured_default_and_configurable():
    assert mon.obstacle_envelope_mps(CFG) == 30.0       # bench/obstacle_envelope.py, with the layer
    paper = config.load("configs/paper-6dof.yaml", overrides=["controller.safety.mode=paper"])
    assert mon.obstacle_envelope_mps(paper) == 8.0      # the paper's law alone
    other = config.load("configs/paper-6dof.yaml", overrides=["mission.obstacle_envelope_mps=6.5"])
    assert mon.limits_from_config(other).envelope_mps == 6.5


def test_health_payload_round_trips_with_extras():
    line = mon.health_line(1.0, [mon.VehicleSample(1, (0, 0, 0)), mon.VehicleSample(2, (40, 0, 0))],
                           [], _lim())
    h = records.decode_health(records.encode_health(mon.to_swarm_health(line, _lim(), ())))
    ex = mon.health_extra(h)
    assert h.min_separation_m == 40.0 and ex["max_link_m"] == 40.0 and ex["delta_m"] == 5.0


# --- status codec -----------------------------------------------------------------
def test_status_new_fields_round_trip_and_old_lines_still_decode():
    st = VehicleStatus(2, "formation", 12.5, "px4", "OFFBOARD", True, 2, 0.01, 0.1,
                       position_enu_m=(1.0, 2.0, 3.0), speed_mps=0.5,
                       link_ages_s={"1": 0.02, "3": 0.04}, obstacles_heard=1)
    assert records.decode_status(records.encode_status(st)) == st
    old = {"schema": "swarmctl.status", "version": 1, "vehicle_id": 2, "state": "hold", "t_s": 1.0}
    got = records.decode_status(json.dumps(old).encode())
    assert got.position_enu_m is None and got.link_ages_s == {}
    for bad in ({"position_enu_m": [1, 2]}, {"link_ages_s": {"x": 1}}, {"speed_mps": -1}):
        with pytest.raises(codec.DecodeError):
            records.decode_status(json.dumps({**old, **bad}).encode())


# --- command handler with a stand-in agent ----------------------------------------
class FakeBus:
    """Neighbours 2 and 3 heard at (x, y, z); obstacles by id."""

    def __init__(self, heard=None, obstacles=None):
        self.heard = {vid: SimpleNamespace(state=SimpleNamespace(position_enu_m=np.array(p, float)))
                      for vid, p in (heard or {}).items()}
        self.obs = {oid: SimpleNamespace(obstacle=SimpleNamespace(position_enu_m=np.array(p, float)))
                    for oid, p in (obstacles or {}).items()}

    def neighbours(self):
        return self.heard

    def obstacles(self):
        return self.obs


class FakeAgent:
    P = (-40.0, -30.0, 0.0)        # vehicle 1, its neighbours 40 m away

    def __init__(self, phase=Phase.FORMATION):
        self.cfg, self.vehicle_id, self.phase = CFG, 1, phase
        self.controller = AgentController(CFG, 1)
        self.tick_hooks, self.extra_obstacles, self.events = [], None, []
        self.link = SimpleNamespace(flavour="px4", state=SimpleNamespace(
            link_lost=False, p_enu_m=np.array(self.P), armed=True), position_seq=0,
            next_position=self._next_position)
        self.initial_neighbours = {2: None, 3: None}
        self.bus = FakeBus({2: (0.0, -30.0, 0.0), 3: (-40.0, 10.0, 0.0)})
        self.t = 100.0

    def _vehicle_time(self):
        return self.t

    async def _next_position(self, after_seq, timeout_s):   # a position sample every 10 ms
        await asyncio.sleep(0.01)
        return after_seq + 1

    def fire(self, ev):
        self.phase = next_phase(self.phase, ev)
        return self.phase

    def _log(self, kind, text):
        self.events.append({"t_s": self.t, "kind": kind, "text": text})


def test_handler_replies_and_logs_every_command():
    a = FakeAgent()
    rep = handle_command(a, CommandRequest("formation_set", "r1", {"distance_m": 60}))
    assert not rep.accepted and "Delta" in rep.reason and a.tick_hooks == []
    rep = handle_command(a, CommandRequest("formation_set", "r2", {"distance_m": 30}))
    assert rep.accepted and rep.data["start_s"] == 101.0
    rep = handle_command(a, CommandRequest("obstacle_add", "r3", {"id": "op1", "position_m": [0, 0, 0]}))
    assert rep.accepted
    rep = handle_command(a, CommandRequest("obstacle_add", "r4", {"id": "o1", "position_m": [0, 0, 0]}))
    assert not rep.accepted and "scenario obstacle" in rep.reason
    assert not handle_command(a, CommandRequest("obstacle_add", "r4b", {"id": "bad id!"})).accepted
    assert not handle_command(a, CommandRequest("fly_to_moon", "r5")).accepted
    assert not handle_command(a, CommandRequest("arm", "r6")).accepted    # flying already
    assert handle_command(a, CommandRequest("hold", "r7")).accepted and a.phase == Phase.HOLD
    rep = handle_command(a, CommandRequest("hold", "r8"))       # already holding: a no-op,
    assert rep.accepted and rep.reason == "already hold"         # logged as the CLI says it
    assert handle_command(a, CommandRequest("resume", "r9")).accepted and a.phase == Phase.FORMATION
    assert [e["kind"] for e in a.events] == ["command"] * 10
    assert "refused" in a.events[0]["text"] and "accepted" in a.events[1]["text"]


def test_stop_holds_then_lands_after_hold_s():
    async def go():
        a = FakeAgent()
        rep = handle_command(a, CommandRequest("stop", "s", {"hold_s": 2.0}))
        assert rep.accepted and a.phase == Phase.HOLD and rep.data["land_at_s"] == 102.0
        await asyncio.sleep(0.1)
        assert a.phase == Phase.HOLD
        a.t = 102.5
        for _ in range(40):
            await asyncio.sleep(0.05)
            if a.phase == Phase.LAND:
                break
        assert a.phase == Phase.LAND
        assert handle_command(a, CommandRequest("stop", "s2")).accepted   # idempotent
        t = FakeAgent(Phase.TAKEOFF)
        assert handle_command(t, CommandRequest("stop", "s3")).accepted and t.phase == Phase.LAND
        assert not handle_command(FakeAgent(Phase.ARM), CommandRequest("stop", "s4")).accepted
    asyncio.run(go())


# --- resume: refused when the formation would drop back to hold at once -------------
def _held(**bus):
    a = FakeAgent(Phase.HOLD)
    if bus:
        a.bus = FakeBus(**bus)
    return a


@pytest.mark.parametrize("bus,why", [
    # every neighbour lost: the formation loop leaves again (all neighbours lost)
    ({"heard": {}}, "no neighbour heard"),
    # a pair inside delta = 5 m, an obstacle inside delta_o = 5 m: _check_invariants breaches
    ({"heard": {2: (-37.0, -30.0, 0.0)}}, "pair 1-2 at 3.00 m <= delta = 5 m"),
    ({"heard": {2: (0.0, -30.0, 0.0)}, "obstacles": {"o1": (-40.0, -26.0, 0.0)}},
     "obstacle o1 at 4.00 m <= delta_o = 5 m"),
])
def test_resume_is_refused_with_the_reason_when_it_cannot_take_effect(bus, why):
    a = _held(**bus)
    rep = handle_command(a, CommandRequest("resume", "r"))
    assert not rep.accepted and why in rep.reason and "stays on hold" in rep.reason
    assert a.phase == Phase.HOLD


def test_resume_after_a_split_is_accepted_when_the_vehicle_can_fly_back_to_its_neighbours():
    """Nobody heard, but the last heard positions are known: with the rejoin policy the
    formation flies toward them (agent/rejoin.py) instead of dropping back to hold."""
    from swarmctl.agent.rejoin import RejoinTracker
    a = _held(heard={})
    a.rejoin = RejoinTracker(a.initial_neighbours, 49.6)
    a.rejoin.update(FakeAgent.P, {2: (20.0, -30.0, 0.0)})       # heard once, 60 m away
    assert a.rejoin.lost_ids == (2,)
    rep = handle_command(a, CommandRequest("resume", "r"))
    assert rep.accepted and a.phase == Phase.FORMATION


def test_resume_refused_for_an_operator_obstacle_inside_delta_o_accepted_once_it_is_gone():
    a = _held()
    add = {"id": "rock", "position_m": [-40.0, -30.0, 3.0], "radius_m": 0.0}
    assert handle_command(a, CommandRequest("obstacle_add", "o", add)).accepted
    rep = handle_command(a, CommandRequest("resume", "r1"))
    assert not rep.accepted and "obstacle rock at 3.00 m <= delta_o" in rep.reason
    assert handle_command(a, CommandRequest("obstacle_remove", "x", {"id": "rock"})).accepted
    rep = handle_command(a, CommandRequest("resume", "r2"))
    assert rep.accepted and a.phase == Phase.FORMATION


def test_resume_outside_hold_says_so():
    rep = handle_command(FakeAgent(Phase.LANDED), CommandRequest("resume", "r"))
    assert not rep.accepted and "applies to a vehicle on hold; phase is landed" in rep.reason


def test_health_line_counts_vehicles_on_hold():
    lim = mon.limits_from_config(CFG)
    vs = [mon.VehicleSample(1, (0, 0, 0)), mon.VehicleSample(2, (40, 0, 0), ok=False, on_hold=True),
          mon.VehicleSample(3, (20, 30, 0))]
    line = mon.health_line(1.0, vs, [], lim)
    assert (line.vehicles_total, line.vehicles_ok, line.on_hold) == (3, 2, (2,))
    assert mon.health_extra(mon.to_swarm_health(line, lim, ()))["on_hold"] == [2]


# --- operator input rules (CLI and agents) and repeats -------------------------------
from swarmctl.bus.records import CommandReply  # noqa: E402
from swarmctl.bus.commands import CommandArgsError, check_args  # noqa: E402
from swarmctl.cli import inputs, operator as op, send  # noqa: E402
from swarmctl.cli.errors import UsageError  # noqa: E402


@pytest.mark.parametrize("command,args,why", [
    ("formation_set", {"distance_m": 30, "duration_s": 0}, "duration_s = 0 must be > 0"),
    ("formation_set", {"distance_m": 30, "pairs": {"1-2": 30}}, "exactly one"),
    ("formation_set", {"pairs": {"12": 30}}, "expected I-J"),
    ("formation_set", {"pairs": {"2-2": 30}}, "itself"),
    ("formation_set", {"pairs": {"1-2": float("nan")}}, "not a finite number"),
    ("formation_set", {"shape": {"1": [0, 0]}}, "shape 1"),
    ("obstacle_add", {"id": "r", "position_m": [0, 0, 0], "waypoints_m": [[0, 0, 0], [1, 0, 0]]},
     "not both"),
    ("obstacle_add", {"id": "r", "waypoints_m": [[0, 0, 0]]}, "at least 2 points"),
    ("obstacle_add", {"id": "r", "waypoints_m": [[0, 0, 0], [1, 0, 0]], "velocity_mps": [1, 0, 0]},
     "velocity_mps goes with position_m"),
    ("obstacle_add", {"id": "r", "position_m": [0, 0, 0], "speed_mps": 2}, "go with waypoints_m"),
    ("obstacle_add", {"id": "bad id!", "position_m": [0, 0, 0]}, "obstacle id"),
    ("obstacle_move", {"id": "rock"}, "nothing to change"),
    ("stop", {"hold_s": -1}, "hold_s = -1 must be >= 0"),
])
def test_command_argument_rules_refuse_with_the_reason(command, args, why):
    with pytest.raises(CommandArgsError, match=None) as e:
        check_args(command, args)
    assert why in str(e.value)


def test_command_argument_rules_pass_what_the_agents_act_on():
    for command, args in [("formation_set", {"distance_m": 30, "duration_s": 10, "delay_s": 1}),
                          ("formation_set", {"pairs": {"2-1": 30}, "start_s": 5.0}),
                          ("obstacle_add", {"id": "r", "position_m": [0, 0, 0],
                                            "velocity_mps": [1, 0, 0], "radius_m": 1}),
                          ("obstacle_add", {"id": "w", "waypoints_m": [[0, 0, 0], [9, 0, 0]],
                                            "speed_mps": 2, "loop": True}),
                          ("obstacle_move", {"id": "r", "velocity_mps": [0, 1, 0]}),
                          ("obstacle_remove", {"id": "r"}), ("stop", {"hold_s": 0}),
                          ("takeoff", {"alt_m": 30}), ("land", {})]:
        check_args(command, args)


def test_obstacle_clearance_is_to_the_surface_against_delta_o():
    pos = {1: (0.0, 0.0, 10.0), 2: (40.0, 0.0, 10.0), 3: None}      # 3: no position yet
    # centre 6 m from vehicle 1, radius 1.5: surface 4.5 m < delta_o 5
    assert op.obstacle_clearance({"position_m": [6, 0, 10], "radius_m": 1.5}, pos, 5.0) == (1, 4.5)
    assert op.obstacle_clearance({"position_m": [6, 0, 10], "radius_m": 0.5}, pos, 5.0) is None
    hit = op.obstacle_clearance({"waypoints_m": [[38, 0, 10], [0, 50, 0]]}, pos, 5.0)
    assert hit == (2, 2.0)                                  # a path's first point counts
    assert op.obstacle_clearance({"velocity_mps": [1, 0, 0]}, pos, 5.0) is None   # move: no start


def _reply(accepted, reason, phase):
    return CommandReply(accepted, reason, data={"phase": phase})


def test_repeats_read_the_same_for_every_command(capsys):
    """land while landing (the agent refuses: not applicable) and stop while landing (the
    agent accepts a no-op) are both repeats: the same words, exit 0; a real refusal is 1."""
    assert send.report_replies("land", [(1, _reply(False, "land does not apply in phase land", "land"))]) == 0
    assert send.report_replies("stop", [(1, _reply(True, "already land", "land"))]) == 0
    assert send.report_replies("hold", [(2, _reply(False, "hold does not apply in phase hold", "hold"))]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == ["vehicle 1: land: already land (nothing to do)",
                   "vehicle 1: stop: already land (nothing to do)",
                   "vehicle 2: hold: already hold (nothing to do)"]
    assert send.report_replies("resume", [(1, _reply(False, "resume does not apply in phase land",
                                            "land"))]) == 1
    assert send.report_replies("land", [(1, None)]) == 1


@pytest.mark.parametrize("text,ok", [
    ("tcp/127.0.0.1:7447", True), ("udp/[::1]:7447", True), ("tcp/host-a.lan:7447?x=1", True),
    ("unixsock-stream//tmp/z.sock", True), ("garbage", False), ("127.0.0.1:7447", False),
    ("tcp/127.0.0.1", False), ("tcp/127.0.0.1:0", False), ("tcp/127.0.0.1:70000", False),
    ("foo/1.2.3.4:5", False), ("tcp/", False)])
def test_zenoh_endpoints_as_zenoh_parses_them(text, ok):
    if ok:
        assert inputs.zenoh_endpoint(text) == text
    else:
        with pytest.raises(UsageError, match=f"--zenoh '{text}'"):
            inputs.zenoh_endpoint(text)


@pytest.mark.parametrize("text,ok", [
    ("udpin:0.0.0.0:14540", True), ("udpout:10.0.0.2:14550", True), ("tcp:127.0.0.1:5760", True),
    ("/dev/null", True), ("COM3", True), ("garbage", False), ("udpin:0.0.0.0", False),
    ("tcp:host:port", False), ("/dev/ttyNOPE9", False)])
def test_mavlink_urls_we_can_open(text, ok):
    if ok:
        assert inputs.mavlink_url(text) == text
    else:
        with pytest.raises(UsageError, match=f"--mavlink '{text}'"):
            inputs.mavlink_url(text)


def test_zenoh_error_text_drops_the_rust_wrapper_and_build_paths():
    raw = ('Json5Err(Message { msg: "Endpoints must be of the form <protocol>/<address>: garbage '
           'at /root/.cargo/git/checkouts/zenoh-9c59/cc83980/commons/endpoint.rs:615.", '
           'location: Some(Location { line: 1, column: 2 }) }) at /root/.cargo/x/config.rs:86.')
    text = inputs.zenoh_error_text(RuntimeError(raw))
    assert text == "Endpoints must be of the form <protocol>/<address>: garbage"
