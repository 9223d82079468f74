"""The operator commands one agent answers (swarmctl/agent/commands.py), on a stand-in
agent (no autopilot, no bus): every request is accepted or refused with its reason and
logged as received with its outcome.

Facts pinned here (the command table of the module, the lifecycle's transitions and the
config: configs/paper-6dof.yaml, delta = delta_o = 5 m):
- a lifecycle command already where it would take the vehicle is accepted as "already
  <phase>"; one that does not apply is refused naming the phase; takeoff of a vehicle
  in the air says it is airborne;
- arm applies to a landed, disarmed vehicle with a link;
- resume applies on hold only, and only when the formation would not drop back to hold
  at once: a position, a neighbour heard (or one heard before to rejoin), no pair within
  delta, no obstacle within delta_o (at the bound: refused);
- stop: hold_s in [0, 600] s (default 2); a take-off or hold_s 0 lands at once; a 3-D
  formation with level_z_m levels first; else hold and land hold_s of vehicle time later;
- the level is reached when this vehicle and every neighbour flying the formation
  (FLAG_READY) are within 0.5 m of it;
- mission commands start delay_s (default 1 s) after receipt, or at start_s (vehicle
  time, at most 0.5 s in the past) on the mission clock;
- obstacle ids are 1-16 of [A-Za-z0-9_-], never a scenario obstacle's.
"""
import asyncio
import json
import signal
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent import commands as cm
from swarmctl.agent.controller import AgentController
from swarmctl.agent.lifecycle import Phase, next_phase
from swarmctl.bus.codec import FLAG_READY
from swarmctl.bus.records import CommandRequest
from swarmctl.link.errors import VehicleLinkError

CFG = config.load("configs/paper-6dof.yaml")


def arun(coro):
    """asyncio.run, failing after 12 s also when a loop stops awaiting (wait_for cannot
    cancel a loop that never yields)."""
    def hung(signum, frame):
        raise TimeoutError("the test hung")
    old = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, 12.0)
    try:
        return asyncio.run(coro)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


class Bus:
    def __init__(self, heard=None, obstacles=None):
        self.heard = {vid: NS(state=NS(position_enu_m=np.array(p, float), flags=f))
                      for vid, (p, f) in (heard or {}).items()}
        self.obs = {oid: NS(obstacle=NS(position_enu_m=np.array(p, float)))
                    for oid, p in (obstacles or {}).items()}

    def neighbours(self):
        return self.heard

    def obstacles(self):
        return self.obs


class Link:
    def __init__(self, p=(0.0, 0.0, 10.0), armed=True, rel_alt_m=None, link_lost=False,
                 flavour="px4"):
        self.flavour = flavour
        self.state = NS(p_enu_m=None if p is None else np.array(p, float), armed=armed,
                        rel_alt_m=rel_alt_m, link_lost=link_lost)
        self.position_seq = 0
        self.samples = 0
        self.on_sample = None
        self.fail = False

    async def next_position(self, after_seq, timeout_s):
        await asyncio.sleep(0.001)
        self.samples += 1
        if self.on_sample is not None:
            self.on_sample(self)
        if self.fail:
            raise VehicleLinkError("no telemetry")
        return after_seq + 1


class Agent:
    def __init__(self, phase=Phase.FORMATION, cfg=CFG, heard=None, obstacles=None, **link):
        self.cfg, self.vehicle_id, self.phase = cfg, 1, phase
        self.controller = AgentController(cfg, 1)
        self.tick_hooks, self.extra_obstacles, self.logs = [], None, []
        self.link = Link(**link)
        self.initial_neighbours = {2: None, 3: None}
        default = {2: ((30.0, 0.0, 10.0), FLAG_READY), 3: ((0.0, 30.0, 10.0), FLAG_READY)}
        self.bus = Bus(default if heard is None else heard, obstacles)
        self.t = 100.0

    def _vehicle_time(self):
        return self.t

    def fire(self, ev):
        self.phase = next_phase(self.phase, ev)
        return self.phase

    def _log(self, kind, text):
        self.logs.append((kind, text))


def send(agent, command, args=None, rid="r1"):
    """handle_command with the handler built afresh by its factory (``_lifecycle``,
    ``_reference``): the same handler as the module's table holds, built in the test."""
    fresh = (cm._lifecycle(command) if command in cm._LIFECYCLE else
             cm._reference(command) if command in ("formation_goto", "formation_route",
                                                   "formation_velocity") else None)
    saved = cm._HANDLERS.get(command)
    if fresh is not None:
        cm._HANDLERS[command] = fresh
    try:
        return cm.handle_command(agent, CommandRequest(command, rid, args or {}, sender="op"))
    finally:
        if fresh is not None:
            cm._HANDLERS[command] = saved


# --- the handler ------------------------------------------------------------------
def test_an_unknown_command_is_refused_naming_the_known_ones():
    a = Agent()
    rep = send(a, "fly_to_moon", {"x": 1})
    assert not rep.accepted and rep.data == {"phase": "formation"}
    assert rep.reason == ("unknown command 'fly_to_moon' (known: " + ", ".join(cm.COMMANDS) + ")")
    assert list(cm.COMMANDS) == sorted(cm.COMMANDS) and "formation_set" in cm.COMMANDS
    assert a.logs == [("command", f'fly_to_moon {{"x":1}} from op [r1] refused: {rep.reason}')]


def test_every_command_is_logged_with_its_args_sender_id_and_outcome():
    a = Agent(Phase.HOLD)
    rep = send(a, "hold", {"b": 2, "a": [1, 2]}, rid="h9")
    assert rep.accepted and rep.reason == "already hold" and rep.data == {"phase": "hold"}
    assert a.logs == [("command", 'hold {"a":[1,2],"b":2} from op [h9] accepted: already hold')]


def test_the_logged_args_are_cut_at_300_characters():
    a = Agent(Phase.HOLD)
    send(a, "hold", {"pad": "x" * 400})
    text = a.logs[0][1]
    assert text == "hold " + json.dumps({"pad": "x" * 400}, separators=(",", ":"))[:300] + \
        " from op [r1] accepted: already hold"


def test_an_accepted_reply_without_a_reason_logs_no_colon(monkeypatch):
    monkeypatch.setitem(cm._HANDLERS, "noop", lambda agent, args: ("", {"k": 1}))
    a = Agent()
    rep = send(a, "noop")
    assert rep.accepted and rep.data == {"k": 1}
    assert a.logs == [("command", "noop {} from op [r1] accepted")]


def test_a_request_without_args_passes_an_empty_mapping():
    a = Agent(Phase.HOLD)
    rep = cm.handle_command(a, CommandRequest("land", "x", None))
    assert rep.accepted and a.phase == Phase.LAND
    assert a.logs[0][1] == "land null from operator [x] accepted: hold -> land"


# --- lifecycle -----------------------------------------------------------------------
@pytest.mark.parametrize("command, phase, reason, after", [
    ("hold", Phase.FORMATION, "formation -> hold", Phase.HOLD),
    ("hold", Phase.HOLD, "already hold", Phase.HOLD),
    ("land", Phase.HOLD, "hold -> land", Phase.LAND),
    ("land", Phase.LAND, "already land", Phase.LAND),
    ("land", Phase.LANDED, "already landed", Phase.LANDED),
    ("takeoff", Phase.LANDED, "landed -> arm", Phase.ARM),
])
def test_lifecycle_commands_move_the_phase_or_say_it_is_there(command, phase, reason, after):
    a = Agent(phase)
    rep = send(a, command)
    assert rep.accepted and rep.reason == reason and a.phase == after
    assert rep.data == {"phase": after.value}


@pytest.mark.parametrize("command, phase", [("hold", Phase.LANDED), ("land", Phase.CONNECT),
                                            ("takeoff", Phase.CONNECT), ("hold", Phase.LAND)])
def test_a_lifecycle_command_that_does_not_apply_is_refused_naming_the_phase(command, phase):
    a = Agent(phase)
    rep = send(a, command)
    assert not rep.accepted and a.phase == phase
    assert rep.reason == f"{command} does not apply in phase {phase.value}"
    assert rep.data == {"phase": phase.value}


@pytest.mark.parametrize("phase", [Phase.TAKEOFF, Phase.READY, Phase.FORMATION])
def test_takeoff_in_the_air_says_it_is_airborne(phase):
    a = Agent(phase, rel_alt_m=12.34)
    rep = send(a, "takeoff")
    assert not rep.accepted
    assert rep.reason == f"already airborne (phase {phase.value}, 12.3 m above home)"


def test_takeoff_on_hold_says_how_to_fly_it_in_the_formation():
    a = Agent(Phase.HOLD)
    assert send(a, "takeoff").reason == ("already airborne (phase hold; `resume` or a "
                                        "formation command flies it in the formation)")
    a.link.flavour = None                    # not connected yet: no height
    a.link.state.rel_alt_m = 5.0
    assert send(a, "takeoff").reason.startswith("already airborne (phase hold; ")
    a.link = None
    assert send(a, "takeoff").reason.startswith("already airborne (phase hold; ")


# --- arm -----------------------------------------------------------------------------
def test_arm_applies_to_a_landed_vehicle_only():
    rep = send(Agent(Phase.HOLD), "arm")
    assert not rep.accepted and rep.reason == (
        "arm applies to a landed vehicle; phase is hold (takeoff arms a landed vehicle and "
        "takes it off)")


def test_arm_of_an_armed_vehicle_or_without_a_link_is_refused():
    assert send(Agent(Phase.LANDED, armed=True), "arm").reason == "already armed"
    a = Agent(Phase.LANDED)
    a.link = None
    assert send(a, "arm").reason == "no autopilot link"


def test_arm_arms_in_the_background_and_logs_the_outcome(monkeypatch):
    calls = []

    async def arm_on_ground(link, timeout_s):
        calls.append(timeout_s)
        if link.fail:
            raise VehicleLinkError("denied")

    monkeypatch.setattr(cm.ground, "arm_on_ground", arm_on_ground)

    async def main(fail):
        a = Agent(Phase.LANDED, armed=False)
        a.link.fail = fail
        rep = send(a, "arm")
        assert rep.accepted and rep.reason == "arming" and rep.data == {"phase": "landed"}
        assert len(a._operator_tasks) == 1
        await asyncio.wait_for(asyncio.gather(*a._operator_tasks), 5.0)
        await asyncio.sleep(0)
        assert a._operator_tasks == set()          # done tasks are dropped
        return a.logs[1:]
    assert arun(main(False)) == [("command_done", "armed")]
    assert arun(main(True)) == [("command_failed", "arm: denied")]
    assert calls == [30.0, 30.0]


# --- resume ----------------------------------------------------------------------------
def test_resume_in_formation_is_already_there_and_elsewhere_refused():
    rep = send(Agent(Phase.FORMATION), "resume")
    assert rep.accepted and rep.reason == "already formation"
    rep = send(Agent(Phase.LAND), "resume")
    assert not rep.accepted
    assert rep.reason == "resume applies to a vehicle on hold; phase is land"


def test_resume_on_hold_with_neighbours_heard_flies_the_formation():
    a = Agent(Phase.HOLD)
    rep = send(a, "resume")
    assert rep.accepted and rep.reason == "hold -> formation" and a.phase == Phase.FORMATION
    assert rep.data == {"phase": "formation"}


@pytest.mark.parametrize("link", [dict(p=None), dict(link_lost=True), dict(flavour=None)])
def test_resume_without_a_position_is_refused(link):
    a = Agent(Phase.HOLD, **link)
    rep = send(a, "resume")
    assert rep.reason == ("resume would not take effect: no position from the autopilot; the "
                          "vehicle stays on hold")
    assert a.phase == Phase.HOLD


def test_resume_with_no_link_is_refused():
    a = Agent(Phase.HOLD)
    a.link = None
    assert cm.resume_blocker(a) == "no position from the autopilot"


def test_resume_with_nobody_heard_is_refused_unless_it_can_rejoin():
    a = Agent(Phase.HOLD, heard={})
    assert cm.resume_blocker(a) == ("no neighbour heard (of [2, 3]) and none heard before to "
                                    "rejoin: the agent would leave formation again (all "
                                    "neighbours lost)")
    a.rejoin = NS(enabled=True, last_heard_enu_m={2: (50.0, 0.0, 10.0)})
    assert cm.resume_blocker(a) is None
    a.rejoin = NS(enabled=False, last_heard_enu_m={2: (50.0, 0.0, 10.0)})
    assert cm.resume_blocker(a) is not None
    a.rejoin = NS(enabled=True, last_heard_enu_m={})
    assert cm.resume_blocker(a) is not None
    a.bus = None
    a.rejoin = None
    assert cm.resume_blocker(a).startswith("no neighbour heard")
    a.initial_neighbours = {}
    assert cm.resume_blocker(a) is None           # nobody to lose: a formation of one


@pytest.mark.parametrize("d, blocked", [(5.0, True), (5.01, False), (3.0, True)])
def test_resume_is_refused_with_a_pair_within_delta(d, blocked):
    a = Agent(Phase.HOLD, heard={2: ((d, 0.0, 10.0), 0), 3: ((0.0, 30.0, 10.0), 0)})
    why = cm.resume_blocker(a)
    if blocked:
        assert why == f"pair 1-2 at {d:.2f} m <= delta = 5 m"
    else:
        assert why is None


@pytest.mark.parametrize("d, blocked", [(5.0, True), (5.01, False)])
def test_resume_is_refused_with_an_obstacle_within_delta_o(d, blocked):
    a = Agent(Phase.HOLD, obstacles={"rock": (0.0, 0.0, 10.0 + d)})
    why = cm.resume_blocker(a)
    if blocked:
        assert why == f"obstacle rock at {d:.2f} m <= delta_o = 5 m (invariant breach)"
    else:
        assert why is None


def test_resume_counts_the_agents_own_obstacles_too():
    a = Agent(Phase.HOLD)
    seen = []

    def extra(agent, t, p):
        seen.append((t, tuple(p)))
        return [NS(obstacle_id="op1", p_enu_m=np.array([4.0, 0.0, 10.0]))]
    a.extra_obstacles = extra
    assert cm.resume_blocker(a) == "obstacle op1 at 4.00 m <= delta_o = 5 m (invariant breach)"
    assert seen == [(100.0, (0.0, 0.0, 10.0))]


# --- stop ------------------------------------------------------------------------------
@pytest.mark.parametrize("hold_s", [-0.01, 600.01, "2", float("inf")])
def test_stop_refuses_a_hold_outside_0_to_600_s(hold_s):
    rep = send(Agent(), "stop", {"hold_s": hold_s})
    assert not rep.accepted and "hold_s" in rep.reason


@pytest.mark.parametrize("phase", [Phase.LAND, Phase.LANDED])
def test_stop_while_landing_is_already_done(phase):
    rep = send(Agent(phase), "stop")
    assert rep.accepted and rep.reason == f"already {phase.value}"


@pytest.mark.parametrize("phase", [Phase.CONNECT, Phase.PREFLIGHT, Phase.ARM, Phase.FAILED,
                                   Phase.LINK_LOST])
def test_stop_is_refused_where_the_agent_does_not_control_the_vehicle(phase):
    rep = send(Agent(phase), "stop")
    assert rep.reason == f"cannot stop in phase {phase.value}: not under the agent's control"


def test_stop_in_the_take_off_or_with_no_hold_lands_at_once():
    a = Agent(Phase.TAKEOFF)
    rep = send(a, "stop", {"hold_s": 5})
    assert rep.reason == "takeoff -> land" and a.phase == Phase.LAND
    a = Agent(Phase.FORMATION)
    rep = send(a, "stop", {"hold_s": 0})
    assert rep.reason == "formation -> land" and rep.data == {"phase": "land"}


def test_stop_holds_then_lands_hold_s_of_vehicle_time_later():
    async def main():
        a = Agent(Phase.FORMATION)
        rep = send(a, "stop")                                  # default 2 s
        assert rep.reason == "formation -> hold, land at vehicle time 102.00 s"
        assert rep.data == {"phase": "hold", "land_at_s": 102.0}
        for _ in range(20):
            await asyncio.sleep(0.005)
        assert a.phase == Phase.HOLD                           # vehicle time stands still
        a.t = 101.99
        await asyncio.sleep(0.02)
        assert a.phase == Phase.HOLD
        a.t = 102.0
        for _ in range(200):
            await asyncio.sleep(0.005)
            if a.phase == Phase.LAND:
                break
        assert a.phase == Phase.LAND
        b = Agent(Phase.HOLD)
        rep = send(b, "stop", {"hold_s": 3})
        assert rep.reason == "hold -> hold, land at vehicle time 103.00 s"
        for t in b._operator_tasks:
            t.cancel()
    arun(main())


def test_the_land_rides_out_lost_samples_until_its_vehicle_time():
    """No position sample (the link raises): it waits 50 ms of wall time and looks again;
    it lands once vehicle time reaches the land time, not before."""
    async def main():
        a = Agent(Phase.HOLD)
        a.link.fail = True
        seen = []

        def tick(link):
            seen.append((a.t, a.phase))
            a.t += 0.5
        a.link.on_sample = tick
        await asyncio.wait_for(cm._land_at(a, 101.0), 5.0)
        return a, seen
    a, seen = arun(main())
    assert a.phase == Phase.LAND
    assert seen == [(100.0, Phase.HOLD), (100.5, Phase.HOLD)]


def test_the_land_does_not_land_a_vehicle_already_landing():
    a = Agent(Phase.LANDED)
    a.t = 200.0
    arun(asyncio.wait_for(cm._land_at(a, 150.0), 5.0))
    assert a.phase == Phase.LANDED and a.link.samples == 0


def test_a_level_z_in_a_3d_formation_levels_first():
    async def main():
        a = Agent(Phase.FORMATION)
        rep = send(a, "stop", {"hold_s": 4, "level_z_m": 12.5})
        assert rep.reason == "leveling at 12.50 m, then hold 4 s and land"
        assert rep.data == {"phase": "formation", "level_z_m": 12.5}
        assert a.controller.level_z_m == 12.5
        for t in a._operator_tasks:
            t.cancel()
        rep = send(Agent(Phase.FORMATION), "stop", {"level_z_m": "high"})
        assert not rep.accepted and "level_z_m must be a finite number" in rep.reason
        b = Agent(Phase.HOLD)                  # on hold: no leveling, hold and land
        assert send(b, "stop", {"level_z_m": 12.5}).reason.startswith("hold -> hold")
        assert b.controller.level_z_m is None
        for t in b._operator_tasks:
            t.cancel()
    arun(main())


def test_leveling_waits_for_the_neighbours_flying_the_formation_only():
    heard = [NS(state=NS(position_enu_m=(0, 0, 20.0), flags=FLAG_READY)),
             NS(state=NS(position_enu_m=(0, 0, 3.0), flags=0)),
             NS(state=NS(position_enu_m=(0, 0, 11.0), flags=FLAG_READY | 4))]
    assert cm.leveling_heights(heard) == [20.0, 11.0]


@pytest.mark.parametrize("z, nbz, reached", [
    (10.5, [9.5, 10.0], True), (10.51, [10.0], False), (10.0, [9.49], False),
    (10.0, [], True)])
def test_the_level_is_reached_within_half_a_metre_for_all(z, nbz, reached):
    assert cm.level_reached(z, nbz, 10.0) is reached
    assert cm.level_reached(z, nbz, 10.0, tol_m=0.01) is (z == 10.0 and not nbz)


def test_level_then_land_flies_until_level_then_holds_and_lands():
    async def main():
        a = Agent(Phase.FORMATION, p=(0.0, 0.0, 14.0),
                  heard={2: ((30.0, 0.0, 14.0), FLAG_READY)})
        samples = iter([14.0, 13.0, 12.2, 12.1])

        def descend(link):
            z = next(samples, 12.1)
            link.state.p_enu_m = np.array([0.0, 0.0, z])
            a.bus.heard[2].state.position_enu_m = np.array([30.0, 0.0, z])
        a.link.on_sample = descend
        await asyncio.wait_for(cm._level_then_land(a, 12.0, 0.0), 5.0)
        return a
    a = arun(main())
    assert a.link.samples == 3 and a.phase == Phase.LAND
    assert a.logs == [("command", "stop: level at 12.00 m reached; holding")]


def test_level_then_land_times_out_after_90_s_of_vehicle_time():
    async def main():
        a = Agent(Phase.FORMATION, p=(0.0, 0.0, 14.0))

        def tick(link):
            a.t += 10.0
        a.link.on_sample = tick
        await asyncio.wait_for(cm._level_then_land(a, 12.0, 0.0), 5.0)
        return a
    a = arun(main())
    assert a.link.samples == 9                         # 100 -> 190 s of vehicle time
    assert a.logs == [("command", "stop: level at 12.00 m timed out; holding")]
    assert a.phase == Phase.LAND


def test_level_then_land_leaves_a_landing_vehicle_alone_and_rides_out_lost_samples():
    async def main():
        a = Agent(Phase.FORMATION)
        n = []

        def lose_then_land(link):
            n.append(1)
            link.fail = len(n) < 3
            if len(n) == 4:
                a.phase = Phase.LAND
        a.link.on_sample = lose_then_land
        a.link.state.p_enu_m = np.array([0.0, 0.0, 20.0])
        await asyncio.wait_for(cm._level_then_land(a, 12.0, 0.0), 5.0)
        return a
    a = arun(main())
    assert a.phase == Phase.LAND and a.link.samples == 4


# --- formation_set -------------------------------------------------------------------
def test_formation_set_installs_the_blend_and_says_to_what():
    a = Agent()
    rep = send(a, "formation_set", {"distance_m": 30, "duration_s": 5, "delay_s": 2})
    assert rep.accepted
    assert rep.reason == "d_ij -> 30 m (all pairs) from vehicle time 102.00 s over 5 s"
    assert rep.data == {"start_s": 102.0, "duration_s": 5.0, "to_m": {"2": 30.0, "3": 30.0}}
    assert len(a.tick_hooks) == 1
    rep = send(a, "formation_set", {"pairs": {"1-2": 31}, "duration_s": 5})
    assert rep.reason.startswith("d_ij -> 1-2 31 m, 1-3 30 m, 2-3 30 m from")


def test_the_table_in_a_few_words():
    assert cm._table_text({(1, 2): 30.004, (1, 3): 29.996}) == "30 m (all pairs)"
    six = {(1, k): 10.0 + k for k in range(2, 8)}
    assert cm._table_text(six) == ("1-2 12 m, 1-3 13 m, 1-4 14 m, 1-5 15 m, 1-6 16 m, "
                                   "1-7 17 m")
    seven = {(1, k): 10.0 if k < 5 else 12.5 for k in range(2, 9)}
    assert cm._table_text(seven) == "10 m (3 pairs), 12.5 m (4 pairs)"
    four = {(1, k): float(k % 4) for k in range(2, 10)}
    assert cm._table_text(four) == "0 m (2 pairs), 1 m (2 pairs), 2 m (2 pairs), 3 m (2 pairs)"
    five = {(1, k): float(k % 5) + 1 for k in range(2, 10)}
    assert cm._table_text(five) == "8 pairs from 1 to 5 m (5 values)"
    assert cm._table_text({(1, 2): 30.0}, {"type": "ring", "spacing_m": 30}) == \
        "preset ring, spacing 30 m: 30 m (all pairs)"
    assert cm._table_text({(1, 2): 30.0}, "ring") == "30 m (all pairs)"


# --- mission commands: timing ----------------------------------------------------------
class Ctl:
    def __init__(self, origin=None, mission_time_s=0.0):
        self.mission_origin_s, self.mission_time_s = origin, mission_time_s
        self.synced = []

    def sync_mission_clock(self, t):
        self.synced.append(t)


def _delay(args, origin=None, mission_time_s=0.0, now=100.0):
    a = NS(_vehicle_time=lambda: now, controller=Ctl(origin, mission_time_s))
    got = cm._start_delay(a, args)
    assert a.controller.synced == [now]
    return got


def test_a_mission_command_starts_delay_s_after_receipt_default_1_s():
    assert _delay({}) == (101.0, 1.0)
    assert _delay({"delay_s": 2.5}) == (102.5, 2.5)
    assert _delay({"delay_s": 0}) == (100.0, 0.0)


def test_start_s_is_the_same_mission_instant_in_every_agent():
    """Mission clock origin 40 s of vehicle time, mission time 59.8 (a step behind now):
    start_s 105 is mission time 65, 5.2 s from the clock's now, at vehicle time 105."""
    start, delay = _delay({"start_s": 105.0}, origin=40.0, mission_time_s=59.8)
    assert delay == pytest.approx(5.2) and start == pytest.approx(105.0)
    start, delay = _delay({"start_s": 105.0}, origin=40.0, mission_time_s=70.0)
    assert delay == 0.0 and start == pytest.approx(110.0)       # passed on the clock: now


def test_start_s_without_a_mission_clock_counts_from_now():
    assert _delay({"start_s": 104.0}) == (104.0, 4.0)
    assert _delay({"start_s": 99.5}) == (100.0, 0.0)


def test_start_s_more_than_half_a_second_late_is_refused():
    with pytest.raises(cm.Refused) as e:
        _delay({"start_s": 99.49})
    assert str(e.value) == ("start_s = 99.49 s is in the past (vehicle time 100.00 s): give a "
                            "later --at, or --start-in")


def test_the_brake_text_says_from_what_speed_to_where():
    assert cm._brake_text(NS(brake_s=0.0)) == ""
    r = NS(brake_s=2.5, start_velocity_enu_mps=(3.0, 4.0, 0.0), stop_enu_m=(1.04, 2.0, 30.0),
           brake_m=6.25)
    assert cm._brake_text(r) == ("r(t) brakes from 5.0 m/s to rest at (1.0, 2.0, 30.0) m "
                                 "(6.2 m on, 2.5 s)")


# --- mission commands: routes ----------------------------------------------------------
def _ring(phase=Phase.FORMATION, **link):
    cfg = config.load("configs/ring10.yaml", overrides=["obstacles=[]",
                                                        "mission.route.start_s=100000"])
    a = Agent(phase, cfg=cfg, **link)
    a.controller.step(np.zeros(3), np.zeros(3), [], [], 0.02, t_s=0.0)
    a.t = a.controller.mission_time_s = 20.0
    return a


def test_a_goto_is_planned_and_installed_with_its_length_speed_and_end():
    a = _ring()
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    goal = (r0 + [30.0, 40.0, 0.0]).tolist()
    rep = send(a, "formation_goto", {"goal_m": goal, "speed_mps": 2.5})
    assert rep.accepted, rep.reason
    assert rep.reason.startswith("route of 50 m at 2.50 m/s from vehicle time 21.00 s, ends ")
    assert rep.data["start_s"] == 21.0 and rep.data["length_m"] == pytest.approx(50.0)
    assert rep.data["speed_mps"] == 2.5 and rep.data["brake_s"] == 0.0
    assert rep.data["duration_s"] > 20.0
    assert f"ends {rep.data['duration_s']:.1f} s later" in rep.reason
    assert a.controller.reference_state(1000.0)[0] == pytest.approx(goal)


def test_a_looped_route_loops_and_its_replacement_brakes_first():
    a = _ring()
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    loop = [(r0 + d).tolist() for d in ([100, 0, 0], [100, 100, 0], [0, 100, 0])]
    rep = send(a, "formation_route", {"waypoints_m": loop, "loop": True})
    assert rep.accepted and rep.reason.endswith(", loops") and rep.data["duration_s"] is None
    a.t = a.controller.mission_time_s = 80.0
    rep = send(a, "formation_goto", {"goal_m": r0.tolist()})
    assert rep.accepted and "; it replaces the moving reference there: r(t) brakes from " in \
        rep.reason and rep.reason.endswith(" first")
    assert rep.data["brake_s"] > 0.0


def test_a_goto_to_where_the_reference_rests_is_already_there():
    a = _ring()
    r0 = a.controller.reference_state(21.0)[0]
    rep = send(a, "formation_goto", {"goal_m": list(r0)})
    assert rep.accepted and rep.reason.startswith("already at the goal")
    assert rep.data == {"phase": "formation"}


def test_a_route_below_the_floor_or_over_the_ceiling_is_refused():
    a = _ring(rel_alt_m=30.0)
    a.link.state.p_enu_m = np.array(a.controller.reference_state(21.0)[0])
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    mi = a.cfg.mission
    down = (r0 + [10, 0, -(30.0 - mi.min_height_m)]).tolist()
    rep = send(a, "formation_goto", {"goal_m": down})
    assert not rep.accepted and "at or below mission.min_height_m" in rep.reason
    assert rep.reason.endswith(": give a goal inside the airspace (floor, ceiling, altitude "
                               "band, fence)")
    a.ceiling = NS(height_m=35.0)
    rep = send(a, "formation_goto", {"goal_m": (r0 + [10, 0, 5.0]).tolist()})
    assert not rep.accepted and "at or above mission.max_height_m = 35 m" in rep.reason
    rep = send(a, "formation_goto", {"goal_m": (r0 + [10, 0, 4.0]).tolist()})
    assert rep.accepted, rep.reason


def test_a_route_with_no_link_is_planned_without_the_height_checks():
    a = _ring()
    a.link = None
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    assert send(a, "formation_goto", {"goal_m": (r0 + [10, 0, -100]).tolist()}).accepted


def test_stop_mission_holds_a_reference_at_rest_then_says_it_is_at_rest():
    """The config's route is installed far later: a stop replaces it with a hold where r(t)
    rests (no brake); a second stop finds nothing to stop."""
    a = _ring()
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    rep = send(a, "formation_stop_mission")
    assert rep.accepted and rep.reason == ("mission stopped from vehicle time 21.00 s: r(t) "
                                           f"holds at ({r0[0]:.1f}, {r0[1]:.1f}, "
                                           f"{r0[2]:.1f}) m")
    assert rep.data == {"start_s": 21.0, "hold_enu_m": pytest.approx(r0.tolist()),
                        "brake_s": 0.0}
    rep = send(a, "formation_stop_mission")
    assert rep.accepted and rep.reason == ("already at rest: the reference rests at ("
                                           + ", ".join(f"{x:.2f}" for x in r0) + ") m")
    assert rep.data == {"phase": "formation"}


def test_stop_mission_brakes_a_moving_reference():
    a = _ring()
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    rep = send(a, "formation_velocity", {"velocity_mps": [2.0, 0.0, 0.0], "duration_s": 60.0})
    assert rep.accepted, rep.reason
    a.t = a.controller.mission_time_s = 40.0
    rep = send(a, "formation_stop_mission", {"delay_s": 0.5})
    assert rep.accepted and rep.reason.startswith("mission stopped from vehicle time 40.50 s: "
                                                  "r(t) brakes from 2.0 m/s")
    assert rep.reason.endswith(", then holds there")
    assert rep.data["start_s"] == 40.5 and rep.data["brake_s"] > 0.0
    hold = rep.data["hold_enu_m"]
    assert a.controller.reference_state(500.0)[0] == pytest.approx(hold)
    assert hold[0] > r0[0] + 2.0 * 18.0


def test_stop_mission_without_any_reference_says_so():
    a = Agent()
    a.controller.mission = None
    rep = send(a, "formation_stop_mission")
    assert rep.accepted and rep.reason == "already at rest: no mission in force"


# --- obstacles -------------------------------------------------------------------------
@pytest.mark.parametrize("oid, ok", [("a", True), ("A-z_09", True), ("x" * 16, True),
                                     ("x" * 17, False), ("", False), ("bad id", False),
                                     ("ok\n", False), (7, False), (None, False)])
def test_obstacle_ids(oid, ok):
    if ok:
        assert cm._obstacle_id({"id": oid}) == oid
    else:
        with pytest.raises(cm.Refused, match=r"obstacle id must match \[A-Za-z0-9_-\]\{1,16\}"):
            cm._obstacle_id({"id": oid})


def test_obstacles_are_added_moved_and_removed_with_their_state_in_the_reply():
    a = Agent()
    rep = send(a, "obstacle_add", {"id": "op1", "position_m": [1.04, 2, 3],
                                   "velocity_mps": [0.5, 0, 0], "radius_m": 1.5})
    assert rep.accepted and rep.data == {"id": "op1", "t0_s": 100.0}
    assert rep.reason == ("obstacle op1 added at (1.0, 2.0, 3.0) m, v (0.5, 0.0, 0.0) m/s, "
                          "r 1.5 m, from vehicle time 100.000 s")
    a.t = 101.5
    rep = send(a, "obstacle_move", {"id": "op1", "position_m": [5, 5, 5]})
    assert rep.accepted and rep.data == {"id": "op1", "t0_s": 101.5}
    assert rep.reason.startswith("obstacle op1 moved at (5.0, 5.0, 5.0) m")
    rep = send(a, "obstacle_remove", {"id": "op1"})
    assert rep.accepted and rep.reason == "obstacle op1 removed" and rep.data == {"id": "op1"}
    assert not send(a, "obstacle_remove", {"id": "op1"}).accepted
    assert not send(a, "obstacle_move", {"id": "bad id"}).accepted


def test_a_scenario_obstacles_id_is_not_an_operators():
    a = Agent()
    oid = CFG.obstacles[0].id
    rep = send(a, "obstacle_add", {"id": oid, "position_m": [0, 0, 0]})
    assert not rep.accepted and rep.reason == f"{oid} is a scenario obstacle, not an operator one"


# --- airspace refusals through the handler, the reply's wording -------------------------
def _ring_at_home(overrides=(), **link):
    """The ring flying 30 m above a home at z = 0 (the autopilot's height above home is
    known), with extra config ``overrides``."""
    cfg = config.load("configs/ring10.yaml", overrides=["obstacles=[]",
                                                        "mission.route.start_s=100000",
                                                        *overrides])
    a = Agent(Phase.FORMATION, cfg=cfg, **link)
    a.controller.step(np.zeros(3), np.zeros(3), [], [], 0.02, t_s=0.0)
    a.t = a.controller.mission_time_s = 20.0
    a.link.state.p_enu_m = np.asarray(a.controller.reference_state(21.0)[0], float)
    return a


AIRSPACE = ": give a goal inside the airspace (floor, ceiling, altitude band, fence)"


def test_a_route_refusal_names_the_vehicle():
    a = _ring_at_home(rel_alt_m=30.0)
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    rep = send(a, "formation_goto", {"goal_m": (r0 + [10, 0, -29.0]).tolist()})
    assert not rep.accepted and rep.reason.startswith("vehicle 1 would fly 1.0 m above home")


def test_a_goal_outside_the_altitude_band_is_refused_where_home_is_known():
    """formation.altitude_band_m [25, 40] with home 30 m below: a goal 45 m above home is
    outside the band (the formation would never arrive); with no height above home known
    the band cannot be judged and the route is flown."""
    a = _ring_at_home(["formation.altitude_band_m=[25,40]"], rel_alt_m=30.0)
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    rep = send(a, "formation_goto", {"goal_m": (r0 + [10, 0, 15.0]).tolist()})
    assert not rep.accepted
    assert rep.reason.startswith("the route puts the formation's centroid 45.0 m above home, "
                                 "outside formation.altitude_band_m [25, 40] m")
    assert rep.reason.endswith(AIRSPACE)
    assert send(a, "formation_goto", {"goal_m": (r0 + [10, 0, 5.0]).tolist()}).accepted
    a = _ring_at_home(["formation.altitude_band_m=[25,40]"], rel_alt_m=None)
    assert send(a, "formation_goto", {"goal_m": (r0 + [10, 0, 15.0]).tolist()}).accepted


def test_a_goal_outside_the_fence_is_refused_for_where_this_vehicle_would_fly():
    """mission.fence radius 1000 m at the origin: the formation moves with r(t), so this
    vehicle moves by the goal's offset: from the centre, 1050 m east is outside the fence's
    barrier, 500 m east inside; from 800 m west, 1050 m east ends 250 m from the centre."""
    a = _ring_at_home(["mission.fence={centre_enu_m: [0, 0], radius_m: 1000}"], rel_alt_m=30.0)
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    a.link.state.p_enu_m = np.array([0.0, 0.0, r0[2]])
    rep = send(a, "formation_goto", {"goal_m": (r0 + [1050.0, 0, 0]).tolist()})
    assert not rep.accepted
    gap = cm.barrier_gap_m(a.cfg)
    assert rep.reason == (f"vehicle 1 would fly 1050.0 m from the fence's centre, outside "
                          f"mission.fence (radius 1000 m, its barrier {gap:g} m inside)" + AIRSPACE)
    assert send(a, "formation_goto", {"goal_m": (r0 + [500.0, 0, 0]).tolist()}).accepted
    a = _ring_at_home(["mission.fence={centre_enu_m: [0, 0], radius_m: 1000}"], rel_alt_m=30.0)
    a.link.state.p_enu_m = np.array([-800.0, 0.0, r0[2]])
    assert send(a, "formation_goto", {"goal_m": (r0 + [1050.0, 0, 0]).tolist()}).accepted


def test_an_observers_stand_in_without_a_link_plans_routes_too():
    a = _ring()
    del a.link
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    assert send(a, "formation_goto", {"goal_m": (r0 + [10, 0, 0]).tolist()}).accepted


def test_formation_set_of_a_preset_names_it_and_distances_drop_the_slots():
    """A preset's reply says which; plain distances on a slotted formation (ring10's
    shape) end the slot term at the start (old slots would pull against the new d_ij)."""
    a = _ring()
    rep = send(a, "formation_set", {"preset": {"type": "ring", "spacing_m": 22}, "delay_s": 0})
    assert rep.accepted and rep.reason.startswith("d_ij -> preset ring, spacing 22 m: "), rep.reason
    a = _ring()
    assert a.controller.slots
    rep = send(a, "formation_set", {"distance_m": 25, "duration_s": 5, "delay_s": 0})
    assert rep.accepted, rep.reason
    for hook in a.tick_hooks:
        hook(a, a.t + 0.1)
    assert a.controller.slots == {}


def test_the_table_counts_pairs_by_their_rounded_value():
    seven = {(1, k): 10.004 if k < 5 else 12.5 for k in range(2, 9)}
    assert cm._table_text(seven) == "10 m (3 pairs), 12.5 m (4 pairs)"


def test_an_obstacles_reply_gives_each_velocity_component():
    a = Agent()
    rep = send(a, "obstacle_add", {"id": "op2", "position_m": [0, 0, 0],
                                   "velocity_mps": [1, 2, 3], "radius_m": 1})
    assert ", v (1.0, 2.0, 3.0) m/s," in rep.reason


def test_resume_in_formation_reports_the_phase():
    rep = send(Agent(), "resume")
    assert rep.reason == "already formation" and rep.data == {"phase": "formation"}


def test_a_refused_obstacle_id_says_what_an_id_is():
    rep = send(Agent(), "obstacle_add", {"id": "bad id", "position_m": [0, 0, 0]})
    assert not rep.accepted and rep.reason == "obstacle id must match [A-Za-z0-9_-]{1,16}"


def test_stop_mission_of_a_route_that_ends_before_it_starts_names_where_it_rests():
    """A goto that comes to rest within the stop's delay leaves nothing to stop: the reply
    gives where r(t) rests when the stop would start (the goal), not where it is now."""
    a = _ring()
    r0 = np.asarray(a.controller.reference_state(21.0)[0])
    goal = (r0 + [6.0, 8.0, 0.0]).tolist()
    rep = send(a, "formation_goto", {"goal_m": goal, "speed_mps": 2.0, "delay_s": 0.0})
    assert rep.accepted, rep.reason
    end = rep.data["start_s"] + rep.data["duration_s"]
    a.t = a.controller.mission_time_s = end - 0.5
    rep = send(a, "formation_stop_mission", {"delay_s": 2.0})
    assert rep.accepted and rep.reason == ("already at rest: the reference rests at ("
                                           + ", ".join(f"{x:.2f}" for x in goal) + ") m")
