"""The lifecycle's transition function (swarmctl/agent/lifecycle.py), pure.

Each case is a rule the agent relies on: what a fault does to a flying
vehicle, what an operator command may change, and that everything else
leaves the phase alone (so a late or repeated event cannot move a vehicle)."""
import pytest

from swarmctl.agent.lifecycle import FLYING, Event, FaultPolicy, Phase, next_phase

P, E = Phase, Event
LAND_POLICY = FaultPolicy(on_all_neighbours_lost="land", on_invariant_breach="land",
                          on_link_back="land")


@pytest.mark.parametrize("phase,event,after", [
    # the start: connect -> preflight -> arm -> takeoff -> ready -> formation
    (P.CONNECT, E.CONNECTED, P.PREFLIGHT),
    (P.PREFLIGHT, E.PREFLIGHT_OK, P.ARM),
    (P.PREFLIGHT, E.PREFLIGHT_REFUSED, P.FAILED),
    (P.ARM, E.PREFLIGHT_REFUSED, P.FAILED),
    (P.ARM, E.ARMED, P.TAKEOFF),
    (P.TAKEOFF, E.AT_START, P.READY),
    (P.READY, E.NEIGHBOURS_READY, P.FORMATION),
    # an arm/take-off the autopilot refused leaves the vehicle on the ground
    (P.ARM, E.ARM_FAILED, P.LANDED),
    # starting without every neighbour ready names its own reason
    (P.READY, E.READY_TIMEOUT, P.FORMATION),
    # nobody heard at the start point: not the formation alone, the fault policy
    (P.READY, E.ALL_NEIGHBOURS_LOST, P.HOLD),
    # faults in formation (default policy: hold)
    (P.FORMATION, E.INVARIANT_BREACH, P.HOLD),
    (P.FORMATION, E.ALL_NEIGHBOURS_LOST, P.HOLD),
    # the autopilot link: lost from any phase with a vehicle to lose, back -> hold
    (P.FORMATION, E.LINK_LOST, P.LINK_LOST),
    (P.TAKEOFF, E.LINK_LOST, P.LINK_LOST),
    (P.ARM, E.LINK_LOST, P.LINK_LOST),
    (P.LAND, E.LINK_LOST, P.LINK_LOST),
    (P.LINK_LOST, E.LINK_BACK, P.HOLD),
    # disarmed (landed, or the autopilot's own disarm) -> landed
    (P.LAND, E.DISARMED, P.LANDED),
    (P.HOLD, E.DISARMED, P.LANDED),
    (P.FORMATION, E.DISARMED, P.LANDED),
    (P.READY, E.DISARMED, P.LANDED),
    (P.TAKEOFF, E.DISARMED, P.LANDED),
    # operator commands
    (P.LANDED, E.CMD_TAKEOFF, P.ARM),
    (P.FORMATION, E.CMD_HOLD, P.HOLD),
    (P.READY, E.CMD_HOLD, P.HOLD),
    (P.HOLD, E.CMD_RESUME, P.FORMATION),
    (P.FORMATION, E.CMD_LAND, P.LAND),
    (P.TAKEOFF, E.CMD_LAND, P.LAND),
    (P.HOLD, E.CMD_LAND, P.LAND),
])
def test_transition(phase, event, after):
    assert next_phase(phase, event) == after


@pytest.mark.parametrize("phase,event,after", [
    (P.FORMATION, E.INVARIANT_BREACH, P.LAND),
    (P.FORMATION, E.ALL_NEIGHBOURS_LOST, P.LAND),
    (P.READY, E.ALL_NEIGHBOURS_LOST, P.LAND),
    (P.LINK_LOST, E.LINK_BACK, P.LAND),
])
def test_the_fault_policy_chooses_hold_or_land(phase, event, after):
    assert next_phase(phase, event, LAND_POLICY) == after


def test_without_auto_arm_preflight_waits_on_the_ground_for_the_operators_takeoff():
    gate = FaultPolicy(auto_arm=False)
    assert next_phase(P.PREFLIGHT, E.PREFLIGHT_OK, gate) == P.LANDED
    assert next_phase(P.LANDED, E.CMD_TAKEOFF, gate) == P.ARM     # then as after a landing
    assert next_phase(P.ARM, E.ARMED, gate) == P.TAKEOFF


@pytest.mark.parametrize("phase,event", [
    (P.TAKEOFF, E.CMD_HOLD),            # the autopilot flies the take-off; land is the way out
    (P.LANDED, E.CMD_HOLD),
    (P.LANDED, E.CMD_LAND),
    (P.LANDED, E.CMD_RESUME),
    (P.FORMATION, E.CMD_RESUME),
    (P.FORMATION, E.CMD_TAKEOFF),       # takeoff restarts only a landed vehicle
    (P.HOLD, E.CMD_TAKEOFF),
    (P.HOLD, E.INVARIANT_BREACH),       # faults act on the formation, not on a hold
    (P.HOLD, E.ALL_NEIGHBOURS_LOST),
    (P.LAND, E.CMD_HOLD),               # a landing is not interrupted by hold
    (P.LANDED, E.LINK_LOST),            # nothing flying to lose
    (P.FAILED, E.LINK_LOST),
    (P.CONNECT, E.LINK_LOST),
    (P.FAILED, E.CMD_TAKEOFF),          # a refused vehicle stays refused
    (P.LINK_LOST, E.CMD_RESUME),        # no commands without the autopilot
    (P.LINK_LOST, E.CMD_HOLD),
    (P.LANDED, E.DISARMED),
    (P.ARM, E.DISARMED),                # not yet armed: disarmed says nothing
])
def test_events_that_do_not_apply_leave_the_phase(phase, event):
    assert next_phase(phase, event) == phase


def test_only_the_listed_events_leave_the_ground_or_the_failure():
    """From landed only takeoff or a refusal leaves; failed is final."""
    for ev in Event:
        after = next_phase(P.LANDED, ev)
        assert after == P.LANDED or (ev, after) == (E.CMD_TAKEOFF, P.ARM), ev
        assert next_phase(P.FAILED, ev) == P.FAILED, ev


def test_cmd_land_lands_every_flying_phase_and_moves_nothing_else():
    for phase in Phase:
        after = next_phase(phase, E.CMD_LAND)
        assert after == (P.LAND if phase in FLYING else phase), phase
