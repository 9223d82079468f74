"""How an agent reads the vehicle it starts under (swarmctl/agent/adopt.py), pure: which
signals of the autopilot make a vehicle airborne, and that where they disagree the
reading is the safe one (airborne: held, not taken off from the ground it is not on)."""
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from swarmctl.agent import adopt
from swarmctl.agent.lifecycle import Event, Phase, next_phase
from swarmctl.link.flavours import ARDUPILOT, PX4
from swarmctl.link.state import VehicleState

ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4


def _state(armed=True, mode="AUTO.LOITER", landed_state=None, rel_alt_m=None, climb_mps=0.0):
    known = rel_alt_m is not None
    return VehicleState(1, "px4", armed=armed, mode=mode, landed_state=landed_state,
                        p_enu_m=np.array([0.0, 0.0, rel_alt_m]) if known else None,
                        v_enu_mps=np.array([0.0, 0.0, climb_mps]) if known else None,
                        rel_alt_m=rel_alt_m)


@pytest.mark.parametrize("why,state,airborne,landing", [
    ("hovering where the last agent left it", _state(landed_state=IN_AIR, rel_alt_m=25.0),
     True, False),
    ("landed_state alone says in the air", _state(landed_state=IN_AIR, rel_alt_m=0.2), True, False),
    ("taking off (AUTO.TAKEOFF) counts as airborne",
     _state(mode="AUTO.TAKEOFF", landed_state=TAKEOFF, rel_alt_m=3.0), True, False),
    ("signals disagree: ON_GROUND but 25 m above home -> airborne",
     _state(landed_state=ON_GROUND, rel_alt_m=25.0), True, False),
    ("signals disagree: ON_GROUND but sinking at 1.5 m/s -> airborne",
     _state(landed_state=ON_GROUND, rel_alt_m=0.3, climb_mps=-1.5), True, False),
    ("no EXTENDED_SYS_STATE (an ArduCopter not asked for it): height decides",
     _state(mode="GUIDED", rel_alt_m=12.0), True, False),
    ("armed and nothing else heard: not taken for landed", _state(), True, False),
    ("landing in the land mode: it goes on landing",
     _state(mode="AUTO.LAND", landed_state=LANDING, rel_alt_m=8.0), True, True),
    ("landed_state LANDING in another mode (PX4 AUTO.RTL descending)",
     _state(mode="AUTO.RTL", landed_state=LANDING, rel_alt_m=4.0), True, True),
    ("armed on the ground (the operator's arm): as before",
     _state(landed_state=ON_GROUND, rel_alt_m=0.3), False, False),
    ("armed on the ground without EXTENDED_SYS_STATE, baro drift 0.6 m: as before",
     _state(mode="GUIDED", rel_alt_m=0.6, climb_mps=0.1), False, False),
    ("disarmed is on the ground whatever the height reads",
     _state(armed=False, landed_state=IN_AIR, rel_alt_m=25.0), False, False),
])
def test_reading(why, state, airborne, landing):
    r = adopt.read(state, land_mode="AUTO.LAND")
    assert (r.airborne, r.landing) == (airborne, landing), (why, r.text)


def test_the_reading_names_every_signal_it_used():
    r = adopt.read(_state(landed_state=IN_AIR, rel_alt_m=25.04, climb_mps=-0.04), "AUTO.LAND")
    assert r.text == ("armed, AUTO.LOITER, landed_state in the air, height above home 25.0 m, "
                      "climb -0.0 m/s")
    assert r.has_position
    assert not adopt.read(_state(), "AUTO.LAND").has_position


@pytest.mark.parametrize("phase", [Phase.PREFLIGHT, Phase.ARM])
def test_adoption_events_put_the_vehicle_on_hold_or_landing(phase):
    """From preflight (the first phase decided) and from arm (a take-off that finds the
    vehicle in the air): airborne -> hold, landing -> land; never landed or take-off."""
    assert next_phase(phase, Event.ADOPT_AIRBORNE) == Phase.HOLD
    assert next_phase(phase, Event.ADOPT_LANDING) == Phase.LAND


@pytest.mark.parametrize("phase", [Phase.CONNECT, Phase.FORMATION, Phase.LANDED, Phase.TAKEOFF])
def test_adoption_events_do_nothing_elsewhere(phase):
    assert next_phase(phase, Event.ADOPT_AIRBORNE) == phase
    assert next_phase(phase, Event.ADOPT_LANDING) == phase


@pytest.mark.parametrize("flavour,mode", [(PX4, "AUTO.RTL"), (ARDUPILOT, "RTL"),
                                          (ARDUPILOT, "SMART_RTL")])
def test_a_vehicle_found_returning_is_left_to_its_autopilot(flavour, mode):
    """An agent restarted while a failsafe (or the operator) has the vehicle on its way home
    in the autopilot's return mode: it must not hold it where it is (which cancels the
    return) nor send a land command (which puts it down under it): the reading says
    returning, the adoption fires the landing event with a line that says so, and phase
    land leaves the mode alone. In the hold mode, or on the ground, it is not returning."""
    st = _state(mode=mode, landed_state=IN_AIR, rel_alt_m=30.0)
    r = adopt.read(st, flavour.land_mode, flavour.return_modes)
    assert (r.airborne, r.landing, r.returning) == (True, True, True)
    assert adopt.lands_by_itself(st, flavour)
    logged = []
    agent = SimpleNamespace(link=SimpleNamespace(state=st),
                            _log=lambda kind, text: logged.append((kind, text)))
    assert adopt.adoption(agent, r) == Event.ADOPT_LANDING
    assert logged == [("adopt", f"adopted a returning vehicle at 30.0 m above home ({mode}): "
                                f"the autopilot flies it home and lands it [{r.text}]")]
    held = _state(mode=flavour.hold_mode, landed_state=IN_AIR, rel_alt_m=30.0)
    h = adopt.read(held, flavour.land_mode, flavour.return_modes)
    assert (h.airborne, h.landing, h.returning) == (True, False, False)
    assert not adopt.lands_by_itself(held, flavour)
    assert not adopt.lands_by_itself(_state(mode=flavour.land_mode), flavour)   # it is landing
    grounded = adopt.read(_state(armed=False, mode=mode, rel_alt_m=0.0), flavour.land_mode,
                          flavour.return_modes)
    assert not grounded.returning


class _Link:
    """A stand-in for the vehicle link: its state, and a record of the wait asked for."""

    def __init__(self, state, flavour=PX4, fail=False):
        self.state, self.flavour, self.fail, self.waits = state, flavour, fail, []

    async def wait_until(self, pred, timeout_s, what):
        self.waits.append((pred, timeout_s, what))
        if self.fail:
            from swarmctl.link.errors import VehicleLinkError
            raise VehicleLinkError("timed out")
        return self.state


def test_take_reading_waits_for_an_armed_vehicles_signals_only():
    """A disarmed vehicle is read at once (on the ground whatever else it says). An armed
    one waits, at most ``wait_s``, for a position, its height above home and a landed state
    other than UNDEFINED; if they never all come (an ArduCopter not asked for
    EXTENDED_SYS_STATE), what has come is read. The reading uses the flavour's land and
    return modes."""
    import asyncio
    ground = _Link(_state(armed=False, rel_alt_m=0.1))
    assert not asyncio.run(adopt.take_reading(ground, wait_s=2.5)).airborne
    assert ground.waits == []
    link = _Link(_state(mode="AUTO.RTL", landed_state=IN_AIR, rel_alt_m=30.0))
    r = asyncio.run(adopt.take_reading(link, wait_s=2.5))
    assert r.returning and r.landing                          # PX4's return mode
    (pred, timeout_s, what), = link.waits
    assert timeout_s == 2.5 and what == "position and EXTENDED_SYS_STATE"
    assert pred(_state(landed_state=IN_AIR, rel_alt_m=30.0))
    assert not pred(_state(landed_state=0, rel_alt_m=30.0))           # UNDEFINED
    assert not pred(_state(landed_state=None, rel_alt_m=30.0))
    assert not pred(_state(landed_state=IN_AIR))                       # no position
    import dataclasses
    half = dataclasses.replace(_state(landed_state=IN_AIR, rel_alt_m=30.0), rel_alt_m=None)
    assert not pred(half)                                              # no height
    late = _Link(_state(mode="GUIDED", rel_alt_m=12.0), ARDUPILOT, fail=True)
    r = asyncio.run(adopt.take_reading(late))
    assert r.airborne and not r.landing and late.waits[0][1] == adopt.STATE_WAIT_S


def test_the_adoption_lines_say_what_was_found_and_who_holds_it():
    logged, fired = [], []
    agent = SimpleNamespace(_log=lambda kind, text: logged.append((kind, text)),
                            fire=fired.append, hold_by_agent=None)
    agent.link = SimpleNamespace(state=_state(landed_state=IN_AIR, rel_alt_m=25.0))
    r = adopt.read(agent.link.state, "AUTO.LAND")
    assert adopt.adoption(agent, r, before_takeoff=True) == Event.ADOPT_AIRBORNE
    assert logged[-1] == ("adopt", "already airborne: not taking off; adopted an airborne "
                                   "vehicle at 25.0 m above home (AUTO.LOITER): holding with "
                                   f"the safety layer on [{r.text}]")
    adopt.fire_adoption(agent, Event.ADOPT_AIRBORNE, r)
    assert fired == [Event.ADOPT_AIRBORNE] and agent.hold_by_agent is True
    agent.link = SimpleNamespace(state=_state())              # armed, nothing else heard
    r = adopt.read(agent.link.state, "AUTO.LAND")
    assert adopt.adoption(agent, r) == Event.ADOPT_AIRBORNE
    assert logged[-1] == ("adopt", "adopted an airborne vehicle (AUTO.LOITER): no position "
                                   f"heard: the autopilot holds it [{r.text}]")
    adopt.fire_adoption(agent, Event.ADOPT_AIRBORNE, r)
    assert agent.hold_by_agent is False
    agent.hold_by_agent = "untouched"
    agent.link = SimpleNamespace(state=_state(mode="AUTO.LAND", landed_state=LANDING,
                                              rel_alt_m=8.0))
    r = adopt.read(agent.link.state, "AUTO.LAND")
    assert adopt.adoption(agent, r) == Event.ADOPT_LANDING
    assert logged[-1] == ("adopt", "adopted a landing vehicle at 8.0 m above home (AUTO.LAND): "
                                   f"it lands [{r.text}]")
    adopt.fire_adoption(agent, Event.ADOPT_LANDING, r)
    assert fired[-1] == Event.ADOPT_LANDING and agent.hold_by_agent == "untouched"


def test_the_reading_text_and_its_thresholds_at_their_edges():
    r = adopt.read(_state(armed=False, landed_state=7, rel_alt_m=None), "AUTO.LAND")
    assert r.text == ("disarmed, AUTO.LOITER, landed_state 7, height above home unknown, "
                      "climb unknown") and not r.has_position
    assert adopt.read(_state(armed=False, rel_alt_m=0.0), "AUTO.LAND").has_position
    assert "landed_state not reported" in adopt.read(_state(), "AUTO.LAND").text
    undefined = adopt.read(_state(landed_state=0), "AUTO.LAND")          # MAV_LANDED_STATE_UNDEFINED
    assert "landed_state not reported" in undefined.text and undefined.airborne
    no_height = dataclasses.replace(_state(rel_alt_m=3.0), rel_alt_m=None)
    assert not adopt.read(no_height, "AUTO.LAND").has_position       # a position, no height
    # exactly at the thresholds: not airborne (strictly above 1 m, faster than 0.5 m/s)
    at = adopt.read(_state(landed_state=ON_GROUND, rel_alt_m=adopt.ADOPT_HEIGHT_M), "X")
    assert not at.airborne
    slow = adopt.read(_state(landed_state=ON_GROUND, rel_alt_m=0.2,
                             climb_mps=-adopt.ADOPT_CLIMB_MPS), "X")
    assert not slow.airborne


def test_take_reading_knows_the_land_mode():
    import asyncio
    link = _Link(_state(mode="AUTO.LAND", landed_state=IN_AIR, rel_alt_m=8.0))
    r = asyncio.run(adopt.take_reading(link))
    assert r.landing and not r.returning
