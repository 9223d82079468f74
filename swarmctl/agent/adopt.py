"""The first phase after preflight: an agent started under a vehicle that is already
flying adopts it instead of taking it for landed.

A vehicle can be in the air when its agent starts: an agent stopped with Ctrl-C leaves
it in the autopilot's own hold (PX4 AUTO.LOITER, ArduCopter GUIDED with a position
target: ``ground.safe_exit``), or its agent died and the autopilot's failsafe holds it.
Before the agent decides its first phase it reads what the autopilot says:

- HEARTBEAT ``base_mode`` (armed) and ``custom_mode`` (the mode);
- EXTENDED_SYS_STATE ``landed_state`` (PX4 sends it on its onboard link and on request;
  ArduCopter only on request, as the link asks for it at connect: its ON_GROUND is
  ``land_complete``, LANDING its landing modes, TAKEOFF a take-off in progress, else
  IN_AIR);
- GLOBAL_POSITION_INT ``relative_alt`` (height above home) and ``vz`` (climb rate).

A disarmed vehicle is on the ground: the agent goes on as before. An armed one is
airborne when any signal says so (they may disagree, or EXTENDED_SYS_STATE may never
come: prefer the safe reading): landed_state in the air, taking off or landing, more
than ``ADOPT_HEIGHT_M`` above home, or climbing or sinking faster than
``ADOPT_CLIMB_MPS``. An airborne vehicle in its land mode (or landed_state LANDING)
is left landing (phase land); one in its autopilot's return mode (PX4 AUTO.RTL,
ArduCopter RTL and SMART_RTL: a return a failsafe or the operator chose, which ends
landed) is left to the autopilot, which flies it home and lands it (phase land, no land
command sent); any other is held by the agent itself with the safety layer on (phase
hold, agent/hold.py), or, without a position to hold at, by the autopilot. An armed
vehicle on the ground stays as before.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..link.errors import VehicleLinkError
from .lifecycle import Event

MAV_LANDED_STATE_UNDEFINED = 0
MAV_LANDED_STATE_ON_GROUND = 1
MAV_LANDED_STATE_IN_AIR = 2
MAV_LANDED_STATE_TAKEOFF = 3
MAV_LANDED_STATE_LANDING = 4
LANDED_STATE_NAMES = {MAV_LANDED_STATE_ON_GROUND: "on the ground",
                      MAV_LANDED_STATE_IN_AIR: "in the air",
                      MAV_LANDED_STATE_TAKEOFF: "taking off",
                      MAV_LANDED_STATE_LANDING: "landing"}

# above home: airborne whatever landed_state says (a landed PX4 SIH's barometer drifts by
# about half a metre; ground.ON_GROUND_REL_ALT_M is the same reading's other side)
ADOPT_HEIGHT_M = 1.0
ADOPT_CLIMB_MPS = 0.5           # |climb|: a vehicle standing on the ground does not move
STATE_WAIT_S = 3.0              # how long an armed vehicle's agent waits for the signals


@dataclass(frozen=True)
class Reading:
    """What the autopilot says of its vehicle and what the agent makes of it."""

    airborne: bool
    landing: bool          # airborne, in the land mode or landed_state LANDING
    has_position: bool     # a position to hold at (GLOBAL_POSITION_INT)
    text: str              # the signals, for the log line
    returning: bool = False  # airborne in a return mode: the autopilot flies it home, lands


def read(st, land_mode: str, return_modes: frozenset = frozenset()) -> Reading:
    """The reading of one state snapshot (``link.VehicleState``), pure; ``return_modes``:
    the flavour's modes that fly the vehicle home and land it."""
    ls = st.landed_state if st.landed_state not in (None, MAV_LANDED_STATE_UNDEFINED) else None
    height = st.rel_alt_m
    climb = None if st.v_enu_mps is None else float(st.v_enu_mps[2])
    parts = ["armed" if st.armed else "disarmed", st.mode,
             "landed_state " + (LANDED_STATE_NAMES.get(ls, str(ls)) if ls is not None
                                else "not reported"),
             "height above home " + ("unknown" if height is None else f"{height:.1f} m"),
             "climb " + ("unknown" if climb is None else f"{climb:+.1f} m/s")]
    text = ", ".join(parts)
    has_pos = st.p_enu_m is not None and height is not None
    if not st.armed:
        return Reading(False, False, has_pos, text)
    airborne = (ls in (MAV_LANDED_STATE_IN_AIR, MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_LANDING)
                or (height is not None and math.isfinite(height) and height > ADOPT_HEIGHT_M)
                or (climb is not None and math.isfinite(climb) and abs(climb) > ADOPT_CLIMB_MPS))
    if ls is None and height is None:
        airborne = True     # armed and nothing else known: not taken for landed
    returning = airborne and st.mode in return_modes
    landing = airborne and (ls == MAV_LANDED_STATE_LANDING or st.mode == land_mode or returning)
    return Reading(airborne, landing, has_pos, text, returning)


def lands_by_itself(st, flavour) -> bool:
    """Whether the autopilot is flying the vehicle home to land by itself (a return mode):
    phase land then sends no land command, which would put it down where it is."""
    return st.mode in flavour.return_modes


async def take_reading(link, wait_s: float = STATE_WAIT_S) -> Reading:
    """The vehicle's reading once its signals are in: at once for a disarmed vehicle
    (on the ground whatever else it says), else after a position and landed_state have
    arrived or ``wait_s`` of the link's clock (what has come by then is read)."""
    fl = link.flavour
    if link.state.armed:
        try:
            await link.wait_until(
                lambda s: s.p_enu_m is not None and s.rel_alt_m is not None
                and s.landed_state not in (None, MAV_LANDED_STATE_UNDEFINED),
                wait_s, "position and EXTENDED_SYS_STATE")
        except VehicleLinkError:
            pass            # the autopilot does not send one of them: read the others
    return read(link.state, fl.land_mode, fl.return_modes)


def adoption(agent, reading: Reading, before_takeoff: bool = False) -> Event | None:
    """The event that adopts an airborne vehicle (None: it is on the ground), logged with
    what the autopilot said; sets whose hold it is (``agent.hold_by_agent``) once fired."""
    if not reading.airborne:
        return None
    st = agent.link.state
    where = ("" if st.rel_alt_m is None else f" at {st.rel_alt_m:.1f} m above home")
    why = "already airborne: not taking off; " if before_takeoff else ""
    if reading.returning:
        agent._log("adopt", f"{why}adopted a returning vehicle{where} ({st.mode}): the "
                            f"autopilot flies it home and lands it [{reading.text}]")
        return Event.ADOPT_LANDING
    if reading.landing:
        agent._log("adopt", f"{why}adopted a landing vehicle{where} ({st.mode}): it lands "
                            f"[{reading.text}]")
        return Event.ADOPT_LANDING
    how = ("holding with the safety layer on" if reading.has_position
           else "no position heard: the autopilot holds it")
    agent._log("adopt", f"{why}adopted an airborne vehicle{where} ({st.mode}): {how} "
                        f"[{reading.text}]")
    return Event.ADOPT_AIRBORNE


def fire_adoption(agent, event: Event, reading: Reading) -> None:
    """Fire ``event`` (ADOPT_AIRBORNE / ADOPT_LANDING); the hold is the agent's only
    where it has a position to hold at."""
    agent.fire(event)
    if event == Event.ADOPT_AIRBORNE:
        agent.hold_by_agent = reading.has_position


__all__ = ["ADOPT_CLIMB_MPS", "ADOPT_HEIGHT_M", "Reading", "adoption", "fire_adoption",
           "lands_by_itself", "read", "take_reading"]
