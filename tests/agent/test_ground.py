"""What the agent does on and near the ground (swarmctl/agent/ground.py), on a stand-in
link and agent (no autopilot, no bus: the module's own decisions only).

Facts pinned here:
- on the ground: MAV_LANDED_STATE_ON_GROUND (1) when EXTENDED_SYS_STATE says anything
  but UNDEFINED (0), else less than 0.5 m above home;
- autopilots refuse to arm in their land mode: a vehicle in it is switched to the
  flavour's take-off mode (ArduCopter GUIDED), else its hold mode (PX4 AUTO.LOITER),
  before arming or taking off; in any other mode nothing is switched;
- a take-off climbs to the start point's height (or the join's layer) only when that is
  more than 1 m above the vehicle; an airborne vehicle is adopted, not taken off;
- TAKEOFF -> READY when within the start tolerance of the start height (strictly) and
  slower than 1 m/s (strictly); disarmed on the ground -> landed;
- READY -> FORMATION when every initial neighbour says FLAG_READY; after strictly more
  than ready_timeout_s of vehicle time: on with those that are, or, none heard at all,
  ALL_NEIGHBOURS_LOST;
- the exit leaves an airborne vehicle in the autopilot's hold (a landing one landing),
  disarms one armed on the ground, and reports what it could not do.
"""
import asyncio
import dataclasses
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl.agent import ground
from swarmctl.agent.lifecycle import Event, Phase, next_phase
from swarmctl.bus.codec import FLAG_READY
from swarmctl.link.errors import VehicleLinkError
from swarmctl.link.flavours import ARDUPILOT, PX4
from swarmctl.link.state import VehicleState

IN_AIR, ON_GROUND, LANDING = 2, 1, 4


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 10.0))


pytestmark = pytest.mark.usefixtures("bounded_12s")   # (tests/agent/conftest.py)


class Link:
    """The calls the module makes on a link, recorded; ``fail`` names the ones that raise."""

    def __init__(self, flavour=PX4, fail=(), **state):
        self.flavour = flavour
        self.state = VehicleState(1, flavour.name if hasattr(flavour, "name") else "px4",
                                  **state)
        self.calls = []
        self.fail = set(fail)
        self.position_seq = 0

    def _do(self, name, *args):
        self.calls.append((name, *args))
        if name in self.fail:
            raise VehicleLinkError(f"{name} failed")

    async def set_mode(self, mode):
        self._do("set_mode", mode)
        self.state = dataclasses.replace(self.state, mode=mode)

    async def arm(self, timeout_s):
        self._do("arm", timeout_s)

    async def takeoff(self, alt, wait):
        self._do("takeoff", alt, wait)

    async def hold(self):
        self._do("hold")

    async def disarm(self):
        self._do("disarm")

    async def wait_until(self, pred, timeout_s, what):
        self._do("wait_until")
        self.waited = (timeout_s, what)
        assert pred(self.state)
        return self.state


class Agent:
    """An agent's lifecycle (the real transition table), its log and the pieces read."""

    def __init__(self, link=None, phase=Phase.ARM, states=(), heard=(), times=(),
                 plan=None, tol=1.0, ready_timeout_s=5.0, start=(0.0, 0.0, 10.0),
                 initial=(2, 3)):
        self.link, self.phase = link, phase
        self.events, self.logs = [], []
        self.cfg = NS(mission=NS(start_tolerance_m=tol, ready_timeout_s=ready_timeout_s))
        self.start_enu_m = np.asarray(start, float)
        self.join_plan, self._index, self.join_active = plan, 0, None
        self.initial_neighbours = list(initial)
        self._states, self._heard, self._times = list(states), list(heard), list(times)
        self.checked_link = 0
        self.bus = NS(process=lambda: None, neighbours=self._neighbours)
        self.telemetry_seqs, self.telemetry_timeouts = [], []

    def fire(self, ev):
        self.events.append(ev)
        self.phase = next_phase(self.phase, ev)
        return self.phase

    def _log(self, kind, text):
        self.logs.append((kind, text))

    def _check_link(self):
        self.checked_link += 1

    def _vehicle_time(self):
        return self._times.pop(0) if len(self._times) > 1 else self._times[0]

    def _neighbours(self):
        return self._heard.pop(0) if len(self._heard) > 1 else self._heard[0]

    async def _telemetry(self, stop, seq, timeout_s):
        self.telemetry_seqs.append(seq)
        self.telemetry_timeouts.append(timeout_s)
        if not self._states:
            stop.set()
            return None
        st = self._states.pop(0)
        return None if st is None else (st, len(self.telemetry_seqs) + 10)


def st(z=10.0, v=(0.0, 0.0, 0.0), armed=True, landed_state=None, rel_alt_m=None):
    return VehicleState(1, "px4", armed=armed, landed_state=landed_state,
                        p_enu_m=np.array([0.0, 0.0, z]), v_enu_mps=np.asarray(v, float),
                        rel_alt_m=rel_alt_m)


def nb(flags):
    return NS(state=NS(flags=flags, position_enu_m=np.zeros(3)))


# --- on_ground ------------------------------------------------------------------
@pytest.mark.parametrize("landed_state, rel_alt, on", [
    (ON_GROUND, 30.0, True),      # EXTENDED_SYS_STATE says so: believed over the height
    (IN_AIR, 0.0, False),
    (LANDING, 0.1, False),
    (3, 0.1, False),              # taking off
    (0, 0.49, True),              # UNDEFINED: the height decides, 0.5 m the bound
    (0, 0.5, False),
    (None, 0.49, True),
    (None, 0.5, False),
    (None, -0.2, True),           # barometer drift below home
    (None, None, False),          # nothing known: not taken for on the ground
    (0, None, False),
])
def test_on_ground_is_the_landed_state_else_within_half_a_metre_of_home(landed_state, rel_alt,
                                                                        on):
    assert ground.on_ground(NS(landed_state=landed_state, rel_alt_m=rel_alt)) is on


# --- land mode, arming ------------------------------------------------------------
@pytest.mark.parametrize("flavour, mode, switched_to", [
    (PX4, "AUTO.LAND", "AUTO.LOITER"),       # PX4 has no take-off mode: its hold mode
    (ARDUPILOT, "LAND", "GUIDED"),           # ArduCopter: its take-off mode
    (PX4, "AUTO.LOITER", None),
    (ARDUPILOT, "GUIDED", None),
    (ARDUPILOT, "AUTO.LAND", None),          # another flavour's land mode is not this one's
])
def test_a_vehicle_in_its_land_mode_is_switched_to_a_mode_that_arms(flavour, mode, switched_to):
    link = Link(flavour, mode=mode)
    run(ground.arm_on_ground(link, timeout_s=7.0))
    want = ([("set_mode", switched_to)] if switched_to else []) + [("arm", 7.0)]
    assert link.calls == want


def test_arm_on_ground_waits_30_s_by_default():
    link = Link(PX4, mode="AUTO.LOITER")
    run(ground.arm_on_ground(link))
    assert link.calls == [("arm", 30.0)]


# --- joined_climb_target ----------------------------------------------------------
def _plan(home_xy=(0.0, 0.0), layer_z=7.0):
    w = np.zeros((3, 1, 3))
    w[0, 0] = [*home_xy, 0.0]
    w[1, 0] = [*home_xy, layer_z]
    w[2, 0] = [5.0, 5.0, 10.0]
    return NS(waypoints_enu_m=w, kind="layered", min_separation_m=2.0)


def test_without_a_join_plan_it_climbs_to_its_start_point():
    agent = Agent(plan=None)
    assert agent.join_active is None
    assert ground.joined_climb_target(agent, np.zeros(3)).tolist() == [0.0, 0.0, 10.0]
    assert agent.join_active is False


@pytest.mark.parametrize("xy, joins", [
    ((0.0, 0.0), True),
    ((0.6, 0.8), True),        # 1.0 m off its home: at the tolerance, still at home
    ((0.61, 0.8), False),      # beyond it: straight up
    ((3.0, 4.0), False),
])
def test_the_join_flies_only_from_the_home_within_the_start_tolerance(xy, joins):
    """Only the horizontal offset counts (the home's height in the plan is nominal)."""
    agent = Agent(plan=_plan(), tol=1.0)
    target = ground.joined_climb_target(agent, np.array([*xy, -3.0]))
    assert agent.join_active is joins
    if joins:
        assert target.tolist() == [0.0, 0.0, 7.0] and agent.logs == []
    else:
        assert target.tolist() == [0.0, 0.0, 10.0]
        off = float(np.hypot(*xy))
        assert agent.logs == [("takeoff", f"{off:.1f} m from its home: no take-off join, "
                                          "straight up")]


def test_the_join_uses_this_vehicles_column_of_the_plan():
    w = np.zeros((3, 2, 3))
    w[0, 1] = [10.0, 0.0, 0.0]
    w[1, 1] = [10.0, 0.0, 4.0]
    agent = Agent(plan=NS(waypoints_enu_m=w), tol=0.5)
    agent._index = 1
    assert ground.joined_climb_target(agent, np.array([10.0, 0.0, 0.0])).tolist() == [10, 0, 4]
    assert agent.join_active is True


# --- take_off ----------------------------------------------------------------------
def _takeoff(agent, stop=None):
    run(ground.take_off(agent, stop or asyncio.Event()))
    return agent


def _ground_link(z=0.0, **kw):
    return Link(PX4, mode="AUTO.LOITER", armed=False, p_enu_m=np.array([0.0, 0.0, z]),
                v_enu_mps=np.zeros(3), rel_alt_m=0.0, landed_state=ON_GROUND, **kw)


@pytest.mark.parametrize("start_z, takes_off", [(1.0, False), (1.01, True), (10.0, True)])
def test_it_takes_off_only_to_a_start_point_more_than_1_m_up(start_z, takes_off):
    link = _ground_link()
    agent = _takeoff(Agent(link, start=(0.0, 0.0, start_z)))
    assert link.waited == (30.0, "a position (GLOBAL_POSITION_INT)")
    if takes_off:
        assert link.calls[-1] == ("takeoff", pytest.approx(start_z), False)
        assert agent.events == [Event.ARMED] and agent.phase == Phase.TAKEOFF
        assert agent.logs == [("takeoff", f"to {start_z:.1f} m above home")]
    else:
        assert [c[0] for c in link.calls] == ["wait_until"]
        assert agent.events == [Event.PREFLIGHT_REFUSED]
        assert agent.logs == [("refused", f"start point [0.0, 0.0, {start_z}] is only "
                                          f"{start_z:.1f} m above the vehicle: not taking off")]


def test_the_climb_is_measured_from_where_the_vehicle_stands():
    link = _ground_link(z=-4.0)
    _takeoff(Agent(link, start=(0.0, 0.0, 6.0)))
    assert link.calls[-1] == ("takeoff", pytest.approx(10.0), False)


def test_a_take_off_from_the_land_mode_switches_out_of_it_first():
    link = _ground_link()
    link.state = dataclasses.replace(link.state, mode="AUTO.LAND")
    _takeoff(Agent(link))
    assert [c[0] for c in link.calls] == ["wait_until", "set_mode", "takeoff"]
    assert link.calls[1] == ("set_mode", "AUTO.LOITER")


def test_a_join_take_off_climbs_to_its_layer_and_says_so():
    link = _ground_link()
    agent = _takeoff(Agent(link, plan=_plan(layer_z=7.0)))
    assert link.calls[-1] == ("takeoff", pytest.approx(7.0), False)
    assert agent.logs == [("takeoff", "to 7.0 m above home (the take-off join's layer, "
                                      "layered plan keeping >= 2.0 m)")]


def test_an_airborne_vehicle_is_adopted_not_taken_off():
    link = Link(PX4, mode="AUTO.LOITER", armed=True, p_enu_m=np.array([0.0, 0.0, 20.0]),
                v_enu_mps=np.zeros(3), rel_alt_m=20.0, landed_state=IN_AIR)
    agent = _takeoff(Agent(link))
    assert [c[0] for c in link.calls] == ["wait_until"]
    assert agent.events == [Event.ADOPT_AIRBORNE] and agent.phase == Phase.HOLD
    assert agent.hold_by_agent is True
    assert agent.logs[0][0] == "adopt"
    assert agent.logs[0][1].startswith("already airborne: not taking off; adopted an airborne")


@pytest.mark.parametrize("flavour, mode", [(PX4, "AUTO.LAND"), (PX4, "AUTO.RTL"),
                                           (ARDUPILOT, "LAND"), (ARDUPILOT, "SMART_RTL")])
def test_an_airborne_vehicle_landing_or_returning_is_left_landing(flavour, mode):
    """In the flavour's land mode or one of its return modes (landed_state in the air)."""
    link = Link(flavour, mode=mode, armed=True, p_enu_m=np.array([0.0, 0.0, 20.0]),
                v_enu_mps=np.zeros(3), rel_alt_m=20.0, landed_state=IN_AIR)
    agent = _takeoff(Agent(link))
    assert agent.events == [Event.ADOPT_LANDING] and agent.phase == Phase.LAND
    assert agent.logs[0][1].startswith("already airborne: not taking off; adopted a ")


def test_a_refused_take_off_leaves_the_vehicle_landed_and_is_logged():
    link = _ground_link(fail={"takeoff"})
    agent = _takeoff(Agent(link))
    assert agent.events == [Event.ARM_FAILED] and agent.phase == Phase.LANDED
    assert agent.logs[-1] == ("command_failed", "take-off: takeoff failed")
    assert agent.checked_link == 1


def test_a_failed_take_off_after_the_link_was_lost_fires_nothing_more():
    """_check_link may have moved the phase (link lost): ARM_FAILED is only for phase arm."""
    link = _ground_link(fail={"takeoff"})
    agent = Agent(link)
    agent._check_link = lambda: setattr(agent, "phase", Phase.LINK_LOST)
    _takeoff(agent)
    assert agent.events == [] and agent.phase == Phase.LINK_LOST


def test_a_stop_during_the_take_off_abandons_it_without_arming():
    link = _ground_link()
    stop = asyncio.Event()

    async def never(alt, wait):
        link.calls.append(("takeoff", alt, wait))
        stop.set()
        await asyncio.sleep(30.0)
    link.takeoff = never
    agent = _takeoff(Agent(link), stop)
    assert agent.events == []
    assert agent.logs[-1] == ("takeoff", "take-off abandoned: the agent is stopping")


# --- wait_at_start -----------------------------------------------------------------
@pytest.mark.parametrize("z, v, arrives", [
    (10.0, (0.0, 0.0, 0.0), True),
    (10.99, (0.0, 0.0, 0.0), True),
    (9.01, (0.0, 0.6, 0.8), False),     # |v| = 1 m/s: not nearly still
    (9.01, (0.0, 0.59, 0.8), True),
    (11.0, (0.0, 0.0, 0.0), False),     # |dz| = tolerance: not there
    (9.0, (0.0, 0.0, 0.0), False),
])
def test_at_start_within_the_tolerance_of_its_height_and_slower_than_1_mps(z, v, arrives):
    agent = Agent(phase=Phase.TAKEOFF, states=[st(z, v)], tol=1.0)
    run(ground.wait_at_start(agent, asyncio.Event()))
    assert agent.events == ([Event.AT_START] if arrives else [])


def test_at_start_goes_on_past_missing_samples_until_there():
    agent = Agent(phase=Phase.TAKEOFF, states=[None, st(3.0), None, st(10.2)])
    sleeps = []
    real_sleep = asyncio.sleep

    async def sleep(d):
        sleeps.append(d)
        await real_sleep(0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ground.asyncio, "sleep", sleep)
        run(ground.wait_at_start(agent, asyncio.Event()))
    assert agent.events == [Event.AT_START] and agent.phase == Phase.READY
    assert agent.telemetry_seqs == [-1, -1, -1, -1]
    assert agent.telemetry_timeouts == [1.0] * 4
    assert sleeps == [0.05]                        # after the one sample that was not there


@pytest.mark.parametrize("armed, landed_state, disarms", [
    (False, ON_GROUND, True), (False, IN_AIR, False), (True, ON_GROUND, False)])
def test_disarmed_on_the_ground_during_the_take_off_is_landed(armed, landed_state, disarms):
    agent = Agent(phase=Phase.TAKEOFF,
                  states=[st(0.0, armed=armed, landed_state=landed_state)])
    run(ground.wait_at_start(agent, asyncio.Event()))
    if disarms:
        assert agent.events == [Event.DISARMED] and agent.phase == Phase.LANDED
        assert agent.logs == [("fault", "disarmed on the ground during take-off")]
    else:
        assert agent.events == []


def test_at_start_waits_only_in_phase_takeoff():
    agent = Agent(phase=Phase.HOLD, states=[st(10.0)])
    run(ground.wait_at_start(agent, asyncio.Event()))
    assert agent.events == [] and agent.telemetry_seqs == []


# --- wait_neighbours ---------------------------------------------------------------
def _ready(heard, times, initial=(2, 3), timeout=5.0, samples=3):
    link = NS(position_seq=4)
    agent = Agent(link, phase=Phase.READY, heard=heard, times=times, initial=initial,
                  ready_timeout_s=timeout, states=[st()] * samples)
    run(ground.wait_neighbours(agent, asyncio.Event()))
    return agent


def test_formation_when_every_initial_neighbour_is_ready():
    agent = _ready([{2: nb(FLAG_READY), 3: nb(FLAG_READY | 1), 9: nb(0)}], [0.0])
    assert agent.events == [Event.NEIGHBOURS_READY] and agent.phase == Phase.FORMATION
    assert agent.telemetry_seqs == []


def test_a_vehicle_with_no_initial_neighbour_goes_on_at_once():
    agent = _ready([{}], [0.0], initial=())
    assert agent.events == [Event.NEIGHBOURS_READY]


def test_it_waits_sample_by_sample_for_the_last_neighbour():
    """Looked at again on each new position sample: the number of the last one seen."""
    agent = _ready([{2: nb(FLAG_READY), 3: nb(0)}, {2: nb(FLAG_READY), 3: nb(0)},
                    {2: nb(FLAG_READY), 3: nb(FLAG_READY)}], [0.0, 1.0, 2.0, 3.0])
    assert agent.events == [Event.NEIGHBOURS_READY]
    assert agent.telemetry_seqs == [4, 11]
    assert agent.telemetry_timeouts == [0.2, 0.2]


def test_the_ready_wait_times_out_only_strictly_after_ready_timeout_s():
    agent = _ready([{2: nb(FLAG_READY), 3: nb(0)}], [100.0, 105.0], samples=1)
    assert agent.events == []                       # 5.0 s: not yet (stopped by the test)
    agent = _ready([{2: nb(FLAG_READY), 3: nb(0)}], [100.0, 105.01])
    assert agent.events == [Event.READY_TIMEOUT] and agent.phase == Phase.FORMATION
    assert agent.logs == [("ready_timeout", "starting without neighbours [3] ready")]


def test_a_timeout_with_no_neighbour_heard_is_all_neighbours_lost():
    """A formation of one is not started: the fault policy (hold) instead."""
    agent = _ready([{9: nb(FLAG_READY)}], [0.0, 6.0], initial=(3, 2))
    assert agent.events == [Event.ALL_NEIGHBOURS_LOST] and agent.phase == Phase.HOLD
    assert agent.logs == [("ready_timeout", "no neighbour of [2, 3] heard in 5 s: "
                                            "not starting the formation alone")]


def test_a_timeout_with_one_heard_but_not_ready_starts_without_both():
    agent = _ready([{3: nb(0)}], [0.0, 6.0])
    assert agent.events == [Event.READY_TIMEOUT]
    assert agent.logs == [("ready_timeout", "starting without neighbours [2, 3] ready")]


# --- unless_stopped ---------------------------------------------------------------
def test_unless_stopped_runs_the_coroutine_to_its_end():
    async def main():
        stop = asyncio.Event()
        done = []

        async def work():
            await asyncio.sleep(0)
            done.append(1)
        assert await ground.unless_stopped(work(), stop) is True
        return done
    assert run(main()) == [1]


def test_unless_stopped_passes_on_the_coroutines_exception():
    async def main():
        async def work():
            raise VehicleLinkError("refused")
        await ground.unless_stopped(work(), asyncio.Event())
    with pytest.raises(VehicleLinkError, match="refused"):
        run(main())


@pytest.mark.parametrize("on_cancel", [None, VehicleLinkError])
def test_a_stop_cancels_the_coroutine(on_cancel):
    async def main():
        stop = asyncio.Event()
        seen = []

        async def work():
            try:
                stop.set()
                await asyncio.sleep(30.0)
            except asyncio.CancelledError:
                seen.append("cancelled")
                if on_cancel is not None:
                    raise on_cancel("link gone while cancelling")
                raise
        got = await ground.unless_stopped(work(), stop)
        return got, seen
    assert run(main()) == (False, ["cancelled"])


# --- safe_exit ---------------------------------------------------------------------
def _exit(link, phase=Phase.FORMATION):
    agent = Agent(link, phase=phase)
    run(ground.safe_exit(agent))
    return agent


def test_exit_without_a_link_or_a_flavour_does_nothing():
    assert _exit(None).logs == []
    link = Link(PX4, armed=True)
    link.flavour = None
    assert _exit(link).logs == [] and link.calls == []


def test_exit_with_the_link_lost_leaves_the_vehicle_to_its_failsafe():
    link = Link(PX4, armed=True, link_lost=True, rel_alt_m=20.0)
    assert _exit(link).logs == [("exit", "autopilot link lost: the vehicle is in its own "
                                         "failsafe")]
    assert link.calls == []


def test_exit_airborne_puts_the_vehicle_in_the_autopilots_hold():
    link = Link(PX4, armed=True, mode="OFFBOARD", rel_alt_m=20.04)
    link.hold = lambda: _set_mode(link, "AUTO.LOITER")
    assert _exit(link).logs == [("exit", "airborne: position hold (AUTO.LOITER) at 20.0 m "
                                         "above home")]
    link = Link(PX4, armed=True, mode="OFFBOARD", landed_state=IN_AIR)
    assert _exit(link).logs == [("exit", "airborne: position hold (OFFBOARD)")]
    assert link.calls == [("hold",)]


async def _set_mode(link, mode):
    link.calls.append(("hold",))
    link.state = dataclasses.replace(link.state, mode=mode)


@pytest.mark.parametrize("phase, mode", [(Phase.LAND, "OFFBOARD"), (Phase.HOLD, "AUTO.LAND")])
def test_exit_while_landing_leaves_it_landing(phase, mode):
    link = Link(PX4, armed=True, mode=mode, rel_alt_m=8.0)
    agent = _exit(link, phase)
    assert agent.logs == [("exit", f"airborne and landing ({mode}): left to the autopilot")]
    assert link.calls == []


def test_exit_armed_on_the_ground_disarms():
    link = Link(ARDUPILOT, armed=True, mode="GUIDED", rel_alt_m=0.2)
    assert _exit(link, Phase.LANDED).logs == [("exit", "on the ground: disarmed")]
    assert link.calls == [("disarm",)]


def test_exit_disarmed_has_nothing_to_do():
    link = Link(PX4, armed=False, rel_alt_m=20.0, landed_state=IN_AIR)
    assert _exit(link).logs == [("exit", "on the ground, disarmed: nothing to do")]
    assert link.calls == []


def test_exit_reports_what_it_could_not_do():
    link = Link(PX4, armed=True, rel_alt_m=0.1, fail={"disarm"})
    assert _exit(link).logs == [("exit", "could not make the vehicle safe: VehicleLinkError: "
                                         "disarm failed")]


def test_exit_is_bounded_in_time(monkeypatch):
    monkeypatch.setattr(ground, "SAFE_EXIT_TIMEOUT_S", 0.05)
    link = Link(PX4, armed=True, rel_alt_m=20.0)

    async def hangs():
        await asyncio.sleep(30.0)
    link.hold = hangs
    assert _exit(link).logs == [("exit", "could not make the vehicle safe: TimeoutError: ")]
