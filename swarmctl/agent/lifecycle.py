"""Agent lifecycle: a pure state machine.

connect -> preflight -> arm -> takeoff -> ready -> formation -> (hold | land) -> landed

A vehicle already flying when its agent starts (agent/adopt.py) is adopted from
preflight: airborne -> hold (the agent's own, with the safety layer on), landing ->
land; the same from arm, should a take-off find the vehicle in the air.

After preflight the agent arms by itself only when the policy allows it
(``mission.auto_arm``); otherwise it waits on the ground in ``landed`` for the
operator's ``takeoff``, which (as after a landing) goes landed -> arm. An arm
or take-off the autopilot refuses leaves the vehicle on the ground (landed).
Faults (lost autopilot link, lost every neighbour, an invariant breach) and
operator commands move a flying vehicle to hold or land. The machine only
decides; the agent performs the MAVLink actions the new state needs.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass


class Phase(str, enum.Enum):
    CONNECT = "connect"
    PREFLIGHT = "preflight"
    ARM = "arm"
    TAKEOFF = "takeoff"
    READY = "ready"          # at the formation start point, waiting for neighbours
    FORMATION = "formation"  # streaming SET_ATTITUDE_TARGET from the controller
    HOLD = "hold"            # position hold: the agent's with the safety layer (agent/hold.py),
                             # else the autopilot's (PX4 AUTO.LOITER / ArduCopter GUIDED target)
    LAND = "land"
    LANDED = "landed"        # on the ground: landed, or waiting for the operator's takeoff
    LINK_LOST = "link_lost"  # autopilot silent: it runs its own failsafe
    FAILED = "failed"        # refused to fly (e.g. vehicle misconfigured)


FLYING = {Phase.TAKEOFF, Phase.READY, Phase.FORMATION, Phase.HOLD}


class Event(str, enum.Enum):
    CONNECTED = "connected"
    PREFLIGHT_OK = "preflight_ok"
    PREFLIGHT_REFUSED = "preflight_refused"
    ARMED = "armed"
    ARM_FAILED = "arm_failed"              # the autopilot refused to arm or to take off
    AT_START = "at_start"
    NEIGHBOURS_READY = "neighbours_ready"
    READY_TIMEOUT = "ready_timeout"        # some initial neighbours heard, not all ready in time
    LINK_LOST = "link_lost"
    LINK_BACK = "link_back"
    ALL_NEIGHBOURS_LOST = "all_neighbours_lost"
    INVARIANT_BREACH = "invariant_breach"
    CMD_HOLD = "cmd_hold"
    CMD_LAND = "cmd_land"
    CMD_RESUME = "cmd_resume"
    CMD_TAKEOFF = "cmd_takeoff"
    DISARMED = "disarmed"
    JOIN_TIMEOUT = "join_timeout"          # the take-off join cannot go on: hold where it is
    ADOPT_AIRBORNE = "adopt_airborne"      # the vehicle is flying already (agent/adopt.py)
    ADOPT_LANDING = "adopt_landing"        # ... and landing: it goes on landing
    CONTROL_RATE_LOW = "control_rate_low"  # the host cannot step the law: the autopilot holds


@dataclass(frozen=True)
class FaultPolicy:
    """What a fault does to a flying vehicle ("hold" or "land"), and whether
    the agent arms by itself after preflight (``auto_arm``; else it waits on
    the ground for the operator's takeoff)."""

    on_all_neighbours_lost: str = "hold"
    on_invariant_breach: str = "hold"
    on_link_back: str = "hold"
    auto_arm: bool = True


def next_phase(phase: Phase, event: Event, policy: FaultPolicy = FaultPolicy()) -> Phase:
    """The transition function. Events that do not apply leave the phase unchanged."""
    table = {
        (Phase.CONNECT, Event.CONNECTED): Phase.PREFLIGHT,
        (Phase.PREFLIGHT, Event.PREFLIGHT_OK): Phase.ARM if policy.auto_arm else Phase.LANDED,
        (Phase.PREFLIGHT, Event.PREFLIGHT_REFUSED): Phase.FAILED,
        (Phase.PREFLIGHT, Event.ADOPT_AIRBORNE): Phase.HOLD,
        (Phase.PREFLIGHT, Event.ADOPT_LANDING): Phase.LAND,
        (Phase.ARM, Event.ADOPT_AIRBORNE): Phase.HOLD,
        (Phase.ARM, Event.ADOPT_LANDING): Phase.LAND,
        (Phase.ARM, Event.PREFLIGHT_REFUSED): Phase.FAILED,
        (Phase.ARM, Event.ARMED): Phase.TAKEOFF,
        (Phase.ARM, Event.ARM_FAILED): Phase.LANDED,
        (Phase.TAKEOFF, Event.AT_START): Phase.READY,
        (Phase.TAKEOFF, Event.JOIN_TIMEOUT): Phase.HOLD,
        (Phase.READY, Event.NEIGHBOURS_READY): Phase.FORMATION,
        (Phase.READY, Event.READY_TIMEOUT): Phase.FORMATION,
        (Phase.READY, Event.ALL_NEIGHBOURS_LOST): Phase(policy.on_all_neighbours_lost),
        (Phase.HOLD, Event.CMD_RESUME): Phase.FORMATION,
        (Phase.LANDED, Event.CMD_TAKEOFF): Phase.ARM,
        (Phase.LINK_LOST, Event.LINK_BACK): Phase(policy.on_link_back),
    }
    if (phase, event) in table:
        return table[(phase, event)]
    if event == Event.LINK_LOST and phase not in (Phase.LANDED, Phase.FAILED, Phase.CONNECT):
        return Phase.LINK_LOST
    if event == Event.DISARMED and phase in (Phase.TAKEOFF, Phase.LAND, Phase.HOLD,
                                             Phase.FORMATION, Phase.READY):
        return Phase.LANDED
    if phase in FLYING:
        if event == Event.CMD_LAND:
            return Phase.LAND
        if event == Event.CMD_HOLD and phase != Phase.TAKEOFF:
            return Phase.HOLD
        if event == Event.ALL_NEIGHBOURS_LOST and phase == Phase.FORMATION:
            return Phase(policy.on_all_neighbours_lost)
        if event == Event.INVARIANT_BREACH and phase == Phase.FORMATION:
            return Phase(policy.on_invariant_breach)
        if event == Event.CONTROL_RATE_LOW and phase == Phase.FORMATION:
            return Phase.HOLD
    return phase
