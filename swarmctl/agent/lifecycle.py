"""Agent lifecycle: a pure state machine.

connect -> preflight -> arm -> takeoff -> ready -> formation -> (hold | land) -> landed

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
    HOLD = "hold"            # autopilot position hold (PX4 AUTO.LOITER / ArduCopter LOITER)
    LAND = "land"
    LANDED = "landed"
    LINK_LOST = "link_lost"  # autopilot silent: it runs its own failsafe
    FAILED = "failed"        # refused to fly (e.g. vehicle misconfigured)


FLYING = {Phase.TAKEOFF, Phase.READY, Phase.FORMATION, Phase.HOLD}


class Event(str, enum.Enum):
    CONNECTED = "connected"
    PREFLIGHT_OK = "preflight_ok"
    PREFLIGHT_REFUSED = "preflight_refused"
    ARMED = "armed"
    AT_START = "at_start"
    NEIGHBOURS_READY = "neighbours_ready"
    LINK_LOST = "link_lost"
    LINK_BACK = "link_back"
    ALL_NEIGHBOURS_LOST = "all_neighbours_lost"
    INVARIANT_BREACH = "invariant_breach"
    CMD_HOLD = "cmd_hold"
    CMD_LAND = "cmd_land"
    CMD_RESUME = "cmd_resume"
    CMD_TAKEOFF = "cmd_takeoff"
    DISARMED = "disarmed"


@dataclass(frozen=True)
class FaultPolicy:
    """What a fault does to a flying vehicle ("hold" or "land")."""

    on_all_neighbours_lost: str = "hold"
    on_invariant_breach: str = "hold"
    on_link_back: str = "hold"


def next_phase(phase: Phase, event: Event, policy: FaultPolicy = FaultPolicy()) -> Phase:
    """The transition function. Events that do not apply leave the phase unchanged."""
    table = {
        (Phase.CONNECT, Event.CONNECTED): Phase.PREFLIGHT,
        (Phase.PREFLIGHT, Event.PREFLIGHT_OK): Phase.ARM,
        (Phase.PREFLIGHT, Event.PREFLIGHT_REFUSED): Phase.FAILED,
        (Phase.ARM, Event.PREFLIGHT_REFUSED): Phase.FAILED,
        (Phase.ARM, Event.ARMED): Phase.TAKEOFF,
        (Phase.TAKEOFF, Event.AT_START): Phase.READY,
        (Phase.READY, Event.NEIGHBOURS_READY): Phase.FORMATION,
        (Phase.HOLD, Event.CMD_RESUME): Phase.FORMATION,
        (Phase.LANDED, Event.CMD_TAKEOFF): Phase.ARM,
        (Phase.LINK_LOST, Event.LINK_BACK): Phase(policy.on_link_back),
    }
    if (phase, event) in table:
        return table[(phase, event)]
    if event == Event.LINK_LOST and phase not in (Phase.LANDED, Phase.FAILED, Phase.CONNECT):
        return Phase.LINK_LOST
    if event == Event.DISARMED and phase in (Phase.LAND, Phase.HOLD, Phase.FORMATION, Phase.READY):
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
    return phase
