"""What the agent does on and near the ground: arm, take off (also again after
a landing) to its start point, wait there for its neighbours, and leave the
vehicle safe when the agent exits.

Autopilots refuse to arm in their land mode (PX4: AUTO.LAND carries
``mode_req_prevent_arming`` in commander's mode requirements; ArduCopter:
LAND is not an arming mode), and a landed vehicle is still in it. So before
arming on the ground the agent switches to the flavour's take-off mode
(ArduCopter GUIDED) or, where it has none, its hold mode (PX4 AUTO.LOITER,
the mode PX4 boots in and arms from).
"""
from __future__ import annotations

import asyncio

import numpy as np

from ..bus.codec import FLAG_READY
from ..link.errors import VehicleLinkError
from . import adopt
from .lifecycle import Event, Phase

SAFE_EXIT_TIMEOUT_S = 10.0      # wall time the exit's mode switch / disarm may take
ON_GROUND_REL_ALT_M = 0.5       # without EXTENDED_SYS_STATE: below this above home = on the ground
MAV_LANDED_STATE_ON_GROUND = 1


def on_ground(st) -> bool:
    """MAV_LANDED_STATE_ON_GROUND, or (no EXTENDED_SYS_STATE) within 0.5 m of home."""
    if st.landed_state is not None and st.landed_state != 0:
        return st.landed_state == MAV_LANDED_STATE_ON_GROUND
    return st.rel_alt_m is not None and st.rel_alt_m < ON_GROUND_REL_ALT_M


async def leave_land_mode(link) -> None:
    """On the ground in the land mode (which refuses arming): switch to a mode that arms."""
    fl = link.flavour
    if link.state.mode == fl.land_mode:
        await link.set_mode(fl.takeoff_mode or fl.hold_mode)


async def arm_on_ground(link, timeout_s: float = 30.0) -> None:
    await leave_land_mode(link)
    await link.arm(timeout_s=timeout_s)


async def take_off(agent, stop: asyncio.Event) -> None:
    """Phase ARM: take off to the start point's height (from the ground or after
    a landing). A refusal is logged and leaves the vehicle on the ground
    (ARM_FAILED -> landed; the operator's ``takeoff`` retries); ``stop`` ends
    the attempt."""
    link = agent.link
    try:
        st = await link.wait_until(lambda s: s.p_enu_m is not None, 30.0,
                                   "a position (GLOBAL_POSITION_INT)")
        reading = adopt.read(st, link.flavour.land_mode, link.flavour.return_modes)
        adopted = adopt.adoption(agent, reading, before_takeoff=True)
        if adopted is not None:       # a take-off from the air would fly it to the start height
            adopt.fire_adoption(agent, adopted, reading)
            return
        target = joined_climb_target(agent, st.p_enu_m)
        alt = float(target[2] - st.p_enu_m[2])
        if not alt > 1.0:
            agent._log("refused", f"start point {agent.start_enu_m.tolist()} is only "
                                  f"{alt:.1f} m above the vehicle: not taking off")
            agent.fire(Event.PREFLIGHT_REFUSED)
            return
        agent._log("takeoff", f"to {alt:.1f} m above home"
                   + (f" (the take-off join's layer, {agent.join_plan.kind} plan keeping "
                      f">= {agent.join_plan.min_separation_m:.1f} m)" if agent.join_active
                      else ""))

        async def go():
            await leave_land_mode(link)
            await link.takeoff(alt, wait=False)
        if not await unless_stopped(go(), stop):
            agent._log("takeoff", "take-off abandoned: the agent is stopping")
            return
    except VehicleLinkError as exc:
        agent._log("command_failed", f"take-off: {exc}")
        agent._check_link()
        if agent.phase == Phase.ARM:
            agent.fire(Event.ARM_FAILED)
        return
    agent.fire(Event.ARMED)


def joined_climb_target(agent, p_enu_m) -> np.ndarray:
    """Where this take-off climbs to, and whether it flies the join
    (``agent.join_active``): the plan's first waypoint when the vehicle stands at
    its home (the first take-off), else, as after a landing elsewhere, straight up
    to the start point's height (logged)."""
    plan, i = agent.join_plan, agent._index
    agent.join_active = False
    if plan is None:
        return agent.start_enu_m
    off = float(np.linalg.norm(np.asarray(p_enu_m)[:2] - plan.waypoints_enu_m[0, i, :2]))
    if off > agent.cfg.mission.start_tolerance_m:
        agent._log("takeoff", f"{off:.1f} m from its home: no take-off join, straight up")
        return agent.start_enu_m
    agent.join_active = True
    return plan.waypoints_enu_m[1, i]


async def wait_at_start(agent, stop: asyncio.Event) -> None:
    """Phase TAKEOFF: at the start point's height and nearly still -> AT_START."""
    tol = agent.cfg.mission.start_tolerance_m
    while not stop.is_set() and agent.phase == Phase.TAKEOFF:
        got = await agent._telemetry(stop, -1, 1.0)
        if got is None:
            continue
        st = got[0]
        if (abs(st.p_enu_m[2] - agent.start_enu_m[2]) < tol
                and np.linalg.norm(st.v_enu_mps) < 1.0):
            agent.fire(Event.AT_START)
            return
        if not st.armed and on_ground(st):   # e.g. the autopilot's preflight disarm
            agent._log("fault", "disarmed on the ground during take-off")
            agent.fire(Event.DISARMED)
            return
        await asyncio.sleep(0.05)


async def wait_neighbours(agent, stop: asyncio.Event) -> None:
    """Phase READY: on when every initial neighbour says it is at its start point
    (FLAG_READY). After ``mission.ready_timeout_s``: on with those that are
    (READY_TIMEOUT), or, when none of them is heard at all, the fault policy
    (ALL_NEIGHBOURS_LOST): a formation of one is not started."""
    t_ready = agent._vehicle_time()
    initial = agent.initial_neighbours
    seq = agent.link.position_seq
    while not stop.is_set() and agent.phase == Phase.READY:
        agent.bus.process()
        heard = agent.bus.neighbours()
        ready = [vid for vid in initial if vid in heard and heard[vid].state.flags & FLAG_READY]
        if len(ready) == len(initial):
            agent.fire(Event.NEIGHBOURS_READY)
            return
        if agent._vehicle_time() - t_ready > agent.cfg.mission.ready_timeout_s:
            if initial and not set(initial) & set(heard):
                agent._log("ready_timeout", f"no neighbour of {sorted(initial)} heard in "
                                            f"{agent.cfg.mission.ready_timeout_s:g} s: "
                                            "not starting the formation alone")
                agent.fire(Event.ALL_NEIGHBOURS_LOST)
                return
            missing = sorted(set(initial) - set(ready))
            agent._log("ready_timeout", f"starting without neighbours {missing} ready")
            agent.fire(Event.READY_TIMEOUT)
            return
        # look again at the next position sample (vehicle time), not after a wall-time
        # interval: in lockstep 20 ms of wall were 0.2-0.4 s of vehicle time, and the agents
        # engaged that far apart
        got = await agent._telemetry(stop, seq, 0.2)
        if got is not None:
            seq = got[1]


async def unless_stopped(coro, stop: asyncio.Event) -> bool:
    """Run ``coro`` to its end (True) unless ``stop`` is set first (cancelled, False)."""
    task = asyncio.ensure_future(coro)
    waiter = asyncio.ensure_future(stop.wait())
    try:
        await asyncio.wait({task, waiter}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        waiter.cancel()
    if task.done():
        task.result()       # its exception, if any
        return True
    task.cancel()
    try:
        await task
    except (asyncio.CancelledError, VehicleLinkError):
        pass
    return False


async def safe_exit(agent) -> None:
    """The agent is exiting (SIGINT/SIGTERM, --duration): leave the vehicle in a
    state that needs no companion. Airborne: the autopilot's position hold
    (landing vehicles keep landing); on the ground: disarmed. Bounded in time;
    each outcome is logged (kind ``exit``)."""
    link = agent.link
    if link is None or link.flavour is None:
        return
    st = link.state
    if st.link_lost:
        agent._log("exit", "autopilot link lost: the vehicle is in its own failsafe")
        return
    try:
        async with asyncio.timeout(SAFE_EXIT_TIMEOUT_S):
            if st.armed and not on_ground(st):
                if agent.phase == Phase.LAND or st.mode == link.flavour.land_mode:
                    agent._log("exit", f"airborne and landing ({st.mode}): left to the autopilot")
                    return
                await link.hold()
                height = "" if st.rel_alt_m is None else f" at {st.rel_alt_m:.1f} m above home"
                agent._log("exit", f"airborne: position hold ({link.state.mode}){height}")
            elif st.armed:
                await link.disarm()
                agent._log("exit", "on the ground: disarmed")
            else:
                agent._log("exit", "on the ground, disarmed: nothing to do")
    except (VehicleLinkError, TimeoutError) as exc:
        agent._log("exit", f"could not make the vehicle safe: {type(exc).__name__}: {exc}")


__all__ = ["arm_on_ground", "joined_climb_target", "leave_land_mode", "on_ground", "safe_exit",
           "take_off",
           "unless_stopped", "wait_at_start", "wait_neighbours"]
