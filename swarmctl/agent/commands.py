"""Operator commands an agent answers (over a Zenoh queryable).

Every request gets an accept or a refusal with the reason, and is logged in
the agent's events (kind ``command``) as received, with the outcome.

| command | args | effect |
| --- | --- | --- |
| ``formation_set`` | one of ``distance_m`` / ``pairs`` / ``shape`` / ``preset``; ``duration_s``; ``delay_s`` or ``start_s`` | smoothstep of d_ij (and a preset's slots) to the new table (``reconfigure``) |
| ``formation_goto`` | ``goal_m``, [``speed_mps``, ``from_m``, ``delay_s`` or ``start_s``] | the virtual leader r(t) to a point (``missions.plan_reference``) |
| ``formation_route`` | ``waypoints_m``, [``speed_mps``, ``loop``, ``from_m``, ...] | r(t) along a route |
| ``formation_velocity`` | ``velocity_mps``, ``duration_s``, [``from_m``, ...] | r(t) at a velocity for a time |
| ``formation_stop_mission`` | [``delay_s`` or ``start_s``] | r(t) brakes to rest and holds there (``missions.plan_stop``) |
| ``obstacle_add`` | ``id``, ``radius_m``, ``position_m`` [+ ``velocity_mps``] or ``waypoints_m`` + ``speed_mps`` | operator obstacle (``operator_obstacles``) |
| ``obstacle_move`` | ``id`` and any of the above | new path from now |
| ``obstacle_remove`` | ``id`` | |
| ``arm`` | | arm a landed vehicle (``takeoff`` arms too) |
| ``takeoff`` ``hold`` ``land`` | | lifecycle events |
| ``resume`` | | hold -> formation; refused when the formation would drop back to hold at once |
| ``stop`` | ``hold_s`` (default 2), [``level_z_m``] | a 3-D formation first levels at ``level_z_m``; hold, then land after ``hold_s`` of vehicle time |
"""
from __future__ import annotations

import asyncio
import json
import math
import re

import numpy as np

from ..bus.codec import FLAG_READY
from ..bus.records import CommandReply, CommandRequest
from ..domain.airspace import band_of, band_refusal, barrier_gap_m, fence_refusal
from ..link.errors import VehicleLinkError
from . import airspace, ground, missions, reconfigure
from .lifecycle import FLYING, Event, Phase
from .operator_obstacles import ObstacleCommandError, registry

_LIFECYCLE = {"hold": Event.CMD_HOLD, "land": Event.CMD_LAND, "takeoff": Event.CMD_TAKEOFF}
STOP_HOLD_S = 2.0
_LANDING = (Phase.LAND, Phase.LANDED)
_OBSTACLE_ID_RE = re.compile(r"^[A-Za-z0-9_-]{1,16}$")


class Refused(Exception):
    """A command refused; the message is the reason."""


def handle_command(agent, req: CommandRequest) -> CommandReply:
    """Dispatch one request; log it with its outcome."""
    handler = _HANDLERS.get(req.command)
    try:
        if handler is None:
            raise Refused(f"unknown command {req.command!r} (known: {', '.join(sorted(_HANDLERS))})")
        reason, data = handler(agent, dict(req.args or {}))
        rep = CommandReply(True, reason, data=data)
    except (Refused, reconfigure.FormationError, ObstacleCommandError) as exc:
        rep = CommandReply(False, str(exc), data={"phase": agent.phase.value})
    args = json.dumps(req.args, separators=(",", ":"), sort_keys=True, default=str)[:300]
    outcome = "accepted" if rep.accepted else "refused"
    detail = f": {rep.reason}" if rep.reason else ""
    agent._log("command", f"{req.command} {args} from {req.sender} [{req.request_id}] "
                          f"{outcome}{detail}")
    return rep


# --- lifecycle ------------------------------------------------------------------
# a repeat: the phases in which a lifecycle command finds the vehicle already where it
# would take it (accepted as a no-op, "already <phase>", logged as such)
ALREADY = {"hold": (Phase.HOLD,), "land": _LANDING,
           "takeoff": (Phase.TAKEOFF, Phase.READY, Phase.FORMATION)}


def _lifecycle(command: str):
    ev = _LIFECYCLE[command]

    def run(agent, args):
        before = agent.phase
        if ev == Event.CMD_TAKEOFF and before in FLYING:
            raise Refused(_airborne_text(agent))
        if before in ALREADY[command]:
            return f"already {before.value}", {"phase": before.value}
        after = agent.fire(ev)
        if after == before:
            raise Refused(f"{command} does not apply in phase {before.value}")
        return f"{before.value} -> {after.value}", {"phase": after.value}
    return run


def _airborne_text(agent) -> str:
    """Why ``takeoff`` does nothing to a vehicle in the air (e.g. one adopted airborne)."""
    st = agent.link.state if agent.link is not None and agent.link.flavour is not None else None
    height = "" if st is None or st.rel_alt_m is None else f", {st.rel_alt_m:.1f} m above home"
    nxt = ("; `resume` or a formation command flies it in the formation"
           if agent.phase == Phase.HOLD else "")
    return f"already airborne (phase {agent.phase.value}{height}{nxt})"


def _arm(agent, args):
    if agent.phase != Phase.LANDED:
        raise Refused(f"arm applies to a landed vehicle; phase is {agent.phase.value} "
                      f"(takeoff arms a landed vehicle and takes it off)")
    if agent.link is None or agent.link.state.armed:
        raise Refused("already armed" if agent.link is not None else "no autopilot link")
    _spawn(agent, _arm_task(agent))
    return "arming", {"phase": agent.phase.value}


def _resume(agent, args):
    """hold -> formation, only when the formation would not leave again at once:
    the agent's own fault rules (every neighbour lost, a pair within delta, an
    obstacle within delta_o) would put it back on hold in its first step."""
    if agent.phase == Phase.FORMATION:
        return "already formation", {"phase": agent.phase.value}
    if agent.phase != Phase.HOLD:
        raise Refused(f"resume applies to a vehicle on hold; phase is {agent.phase.value}")
    why = resume_blocker(agent)
    if why is not None:
        raise Refused(f"resume would not take effect: {why}; the vehicle stays on hold")
    after = agent.fire(Event.CMD_RESUME)
    return f"{Phase.HOLD.value} -> {after.value}", {"phase": after.value}


def resume_blocker(agent) -> str | None:
    """Why the formation cannot resume now (None: it can), by the rules of
    ``Agent._formation_loop`` and ``Agent._check_invariants``."""
    st = agent.link.state if agent.link is not None and agent.link.flavour is not None else None
    if st is None or st.link_lost or st.p_enu_m is None:
        return "no position from the autopilot"
    heard = agent.bus.neighbours() if agent.bus is not None else {}
    rejoin = getattr(agent, "rejoin", None)   # agent/rejoin.py: flies back to where it heard them
    can_rejoin = rejoin is not None and rejoin.enabled and bool(rejoin.last_heard_enu_m)
    if agent.initial_neighbours and not heard and not can_rejoin:
        return (f"no neighbour heard (of {sorted(agent.initial_neighbours)}) and none heard "
                f"before to rejoin: the agent would leave formation again (all neighbours lost)")
    geo = agent.cfg.geometry
    p = st.p_enu_m
    for vid, h in sorted(heard.items()):
        d = math.dist(h.state.position_enu_m, p)
        if d <= geo.min_separation_m:
            return f"pair {agent.vehicle_id}-{vid} at {d:.2f} m <= delta = {geo.min_separation_m:g} m"
    obs = [(oid, h.obstacle.position_enu_m) for oid, h in sorted(agent.bus.obstacles().items())] \
        if agent.bus is not None else []
    if agent.extra_obstacles is not None:
        obs += [(o.obstacle_id, o.p_enu_m)
                for o in agent.extra_obstacles(agent, agent._vehicle_time(), p)]
    for oid, c in obs:
        d = math.dist(c, p)
        if d <= geo.obstacle_min_separation_m:
            return (f"obstacle {oid} at {d:.2f} m <= delta_o = {geo.obstacle_min_separation_m:g} m "
                    f"(invariant breach)")
    return None


async def _arm_task(agent) -> None:
    try:
        await ground.arm_on_ground(agent.link, timeout_s=30.0)
        agent._log("command_done", "armed")
    except Exception as exc:   # reported in the events, never raised into the loop
        agent._log("command_failed", f"arm: {exc}")


def _stop(agent, args):
    hold_s = reconfigure._finite_number(args.get("hold_s", STOP_HOLD_S), "hold_s")
    if not 0.0 <= hold_s <= 600.0:
        raise Refused("hold_s must be in [0, 600] s")
    phase = agent.phase
    if phase in _LANDING:
        return f"already {phase.value}", {"phase": phase.value}
    if phase in (Phase.CONNECT, Phase.PREFLIGHT, Phase.ARM, Phase.FAILED, Phase.LINK_LOST):
        raise Refused(f"cannot stop in phase {phase.value}: not under the agent's control")
    if phase == Phase.TAKEOFF or hold_s == 0.0:
        after = agent.fire(Event.CMD_LAND)
        return f"{phase.value} -> {after.value}", {"phase": after.value}
    level_z = args.get("level_z_m")
    if (level_z is not None and phase == Phase.FORMATION
            and not agent.controller.mission_params.level):
        # a 3-D formation may have vehicles above one another: level it first, so that
        # landing straight down keeps every pair's horizontal distance (> delta) to the ground
        level_z = reconfigure._finite_number(level_z, "level_z_m")
        agent.controller.level_z_m = level_z
        _spawn(agent, _level_then_land(agent, level_z, hold_s))
        return (f"leveling at {level_z:.2f} m, then hold {hold_s:g} s and land",
                {"phase": phase.value, "level_z_m": level_z})
    after = agent.fire(Event.CMD_HOLD) if phase != Phase.HOLD else phase
    t_land = agent._vehicle_time() + hold_s
    _spawn(agent, _land_at(agent, t_land))
    return (f"{phase.value} -> {after.value}, land at vehicle time {t_land:.2f} s",
            {"phase": after.value, "land_at_s": t_land})


LEVEL_TOL_M = 0.5
LEVEL_TIMEOUT_S = 90.0


def leveling_heights(heard) -> list[float]:
    """The heights of the heard neighbours that level with this vehicle: those flying the
    formation (FLAG_READY). One on hold or landing (a vehicle the operator held, or one
    an agent adopted in the air) does not level: waited for, it held a `stop` for the
    whole LEVEL_TIMEOUT_S while it descended."""
    return [float(h.state.position_enu_m[2]) for h in heard if h.state.flags & FLAG_READY]


def level_reached(z_m: float, neighbour_z_m, level_z_m: float, tol_m: float = LEVEL_TOL_M) -> bool:
    """This vehicle and every neighbour it hears within ``tol_m`` of the level altitude."""
    return all(abs(z - level_z_m) <= tol_m for z in [z_m, *neighbour_z_m])


async def _level_then_land(agent, level_z_m: float, hold_s: float) -> None:
    """Fly the level-flight law until this vehicle and the neighbours it hears are within
    LEVEL_TOL_M of ``level_z_m`` (at most LEVEL_TIMEOUT_S of vehicle time), then hold and land."""
    link = agent.link
    t_end = agent._vehicle_time() + LEVEL_TIMEOUT_S
    deadline = asyncio.get_running_loop().time() + 10.0 * LEVEL_TIMEOUT_S
    while agent.phase == Phase.FORMATION and agent._vehicle_time() < t_end \
            and asyncio.get_running_loop().time() < deadline:
        try:
            await link.next_position(link.position_seq, 0.5)
        except VehicleLinkError:
            await asyncio.sleep(0.05)
            continue
        p = link.state.p_enu_m
        nbz = leveling_heights(agent.bus.neighbours().values())
        if p is not None and level_reached(float(p[2]), nbz, level_z_m):
            break
    agent._log("command", f"stop: level at {level_z_m:.2f} m "
                          f"{'reached' if agent._vehicle_time() < t_end else 'timed out'}; holding")
    if agent.phase not in _LANDING:
        if agent.phase != Phase.HOLD:
            agent.fire(Event.CMD_HOLD)
        await _land_at(agent, agent._vehicle_time() + hold_s)


async def _land_at(agent, t_land_s: float) -> None:
    """Land at vehicle time t_land_s: checked on every position sample (vehicle
    time, 50 Hz), so the land follows within a sample whatever the speed-up;
    bounded by 10x the hold in wall time."""
    deadline = asyncio.get_running_loop().time() + 10.0 * max(t_land_s - agent._vehicle_time(), 1.0)
    link = agent.link
    while agent._vehicle_time() < t_land_s and asyncio.get_running_loop().time() < deadline:
        try:
            await link.next_position(link.position_seq, 0.5)
        except VehicleLinkError:          # no telemetry: wait in wall time
            await asyncio.sleep(0.05)
    if agent.phase not in _LANDING:
        agent.fire(Event.CMD_LAND)


def _spawn(agent, coro) -> None:
    tasks = agent.__dict__.setdefault("_operator_tasks", set())
    t = asyncio.get_running_loop().create_task(coro)
    tasks.add(t)
    t.add_done_callback(tasks.discard)


# --- formation ------------------------------------------------------------------
def _formation_set(agent, args):
    now = agent._vehicle_time()
    current = reconfigure.current_desired(agent, now)
    sched, table = reconfigure.plan(agent.cfg, agent.vehicle_id, args, now, current,
                                    agent.controller.slots, reconfigure.table_in_force(agent))
    reconfigure.install(agent, sched)
    return (f"d_ij -> {_table_text(table, args.get('preset'))} from vehicle time "
            f"{sched.start_s:.2f} s over {sched.duration_s:g} s",
            {"start_s": sched.start_s, "duration_s": sched.duration_s,
             "to_m": {str(k): v for k, v in sched.to_m.items()}})


def _start_delay(agent, args) -> tuple[float, float]:
    """(vehicle time the command starts at, mission time from now to then) of a mission
    command: ``delay_s`` after receipt (default 1 s), or ``start_s`` (vehicle time, the
    CLI's when the vehicles share one time base): then on the mission clock exactly
    start_s - its origin, the same instant in every agent, however late each received it.
    Syncs the mission clock first (no steps on hold or in a hand-over)."""
    now = agent._vehicle_time()
    ctl = agent.controller
    ctl.sync_mission_clock(now)
    if args.get("start_s") is None:
        delay = float(args.get("delay_s", 1.0))
        return now + delay, delay
    start = float(args["start_s"])
    if start < now - 0.5:
        raise Refused(f"start_s = {start:g} s is in the past (vehicle time {now:.2f} s): "
                      f"give a later --at, or --start-in")
    origin = ctl.mission_origin_s
    delay = (start - origin) - ctl.mission_time_s if origin is not None else start - now
    delay = max(delay, 0.0)
    return (origin + ctl.mission_time_s + delay if origin is not None else now + delay), delay


def _brake_text(route) -> str:
    """What a route that replaces a moving reference does first (empty from rest)."""
    if route.brake_s <= 0.0:
        return ""
    speed = float(np.linalg.norm(route.start_velocity_enu_mps))
    p = route.stop_enu_m
    return (f"r(t) brakes from {speed:.1f} m/s to rest at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) m "
            f"({route.brake_m:.1f} m on, {route.brake_s:.1f} s)")


def _reference(command: str):
    """formation_goto / formation_route / formation_velocity: a new r(t) for the centroid
    (missions.plan_reference), from ``delay_s`` (default 1 s) or ``start_s`` (vehicle
    time); one still moving then is replaced there (braked to rest first)."""
    def run(agent, args):
        start, delay = _start_delay(agent, args)
        ctl = agent.controller
        try:
            route = missions.plan_reference(agent.cfg, ctl, command, args, delay)
        except missions.AlreadyThere as exc:
            return str(exc), {"phase": agent.phase.value}
        link = getattr(agent, "link", None)      # an observer's stand-in agent has none
        st = link.state if link is not None and link.flavour is not None else None
        mi = agent.cfg.mission
        ceiling = getattr(agent, "ceiling", None)
        why = reconfigure.height_refusal(
            agent.vehicle_id, None if st is None else st.rel_alt_m,
            *reconfigure.climb_range_m(route.stop_enu_m, route.waypoints_enu_m),
            mi.min_height_m, mi.max_height_m if ceiling is None else ceiling.height_m)
        home = None if st is None else airspace.home_z_m(st)
        why = why or band_refusal(band_of(agent.cfg),
                                  home if home is not None and math.isfinite(home) else None,
                                  route.waypoints_enu_m)
        why = why or fence_refusal(mi.fence, barrier_gap_m(agent.cfg), agent.vehicle_id,
                                   None if st is None else st.p_enu_m, route.start_enu_m,
                                   route.waypoints_enu_m)
        if why is not None:
            raise Refused(f"{why}: give a goal inside the airspace (floor, ceiling, altitude band, fence)")
        ctl.references.install(route, route.t_start_s)
        end = "loops" if route.loop else f"ends {route.duration_s:.1f} s later"
        brake = _brake_text(route)
        return (f"route of {route.length_m:.0f} m at {route.cruise_speed_mps:.2f} m/s from vehicle "
                f"time {start:.2f} s, {end}"
                + (f"; it replaces the moving reference there: {brake} first" if brake else ""),
                {"start_s": start, "length_m": route.length_m,
                 "speed_mps": route.cruise_speed_mps, "brake_s": route.brake_s,
                 "duration_s": None if route.loop else route.duration_s})
    return run


def _formation_stop_mission(agent, args):
    """End the mission in force (missions.plan_stop): from ``delay_s`` / ``start_s`` r(t)
    brakes to rest where it is then and holds there."""
    start, delay = _start_delay(agent, args)
    ctl = agent.controller
    route = missions.plan_stop(agent.cfg, ctl, args, delay)
    if route is None:
        state = ctl.reference_state(ctl.mission_time_s + delay)
        where = ("no mission in force" if state is None else
                 "the reference rests at (" + ", ".join(f"{x:.2f}" for x in state[0]) + ") m")
        return f"already at rest: {where}", {"phase": agent.phase.value}
    ctl.references.install(route, route.t_start_s)
    p = route.stop_enu_m
    brake = _brake_text(route)
    return (f"mission stopped from vehicle time {start:.2f} s: "
            + (f"{brake}, then holds there" if brake else
               f"r(t) holds at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) m"),
            {"start_s": start, "hold_enu_m": [float(x) for x in p],
             "brake_s": route.brake_s})


def _table_text(table: dict, preset: dict | None = None) -> str:
    """The new d_ij in a few words: one value, up to six pairs by name, else the pairs
    counted by value (a ring of 10 has 45 pairs; every vehicle prints this line)."""
    head = (f"preset {preset.get('type')}, spacing {float(preset['spacing_m']):g} m: "
            if isinstance(preset, dict) else "")
    counts: dict[float, int] = {}
    for v in table.values():
        counts[round(float(v), 2)] = counts.get(round(float(v), 2), 0) + 1
    if len(counts) == 1:
        return f"{head}{next(iter(counts)):g} m (all pairs)"
    if len(table) <= 6:
        return head + ", ".join(f"{a}-{b} {d:.3g} m" for (a, b), d in sorted(table.items()))
    if len(counts) <= 4:
        return head + ", ".join(f"{v:g} m ({n} pairs)" for v, n in sorted(counts.items()))
    return (f"{head}{len(table)} pairs from {min(counts):g} to {max(counts):g} m "
            f"({len(counts)} values)")


# --- obstacles ------------------------------------------------------------------
def _obstacle_id(args) -> str:
    oid = args.get("id")
    if not isinstance(oid, str) or not _OBSTACLE_ID_RE.fullmatch(oid):   # "$" allows a final "\n"
        raise Refused("obstacle id must match [A-Za-z0-9_-]{1,16}")
    return oid


def _check_not_scenario(agent, oid: str) -> None:
    if oid in {o.id for o in agent.cfg.obstacles}:
        raise Refused(f"{oid} is a scenario obstacle, not an operator one")


def _obstacle_add(agent, args):
    oid = _obstacle_id(args)
    _check_not_scenario(agent, oid)
    ob = registry(agent).add(oid, args, agent._vehicle_time())
    return _obstacle_text(ob, "added"), {"id": oid, "t0_s": ob.t0_s}


def _obstacle_move(agent, args):
    oid = _obstacle_id(args)
    ob = registry(agent).move(oid, args, agent._vehicle_time())
    return _obstacle_text(ob, "moved"), {"id": oid, "t0_s": ob.t0_s}


def _obstacle_remove(agent, args):
    oid = _obstacle_id(args)
    registry(agent).remove(oid)
    return f"obstacle {oid} removed", {"id": oid}


def _obstacle_text(ob, verb: str) -> str:
    p, v = ob.state(ob.t0_s)
    return (f"obstacle {ob.obstacle_id} {verb} at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) m, "
            f"v ({v[0]:.1f}, {v[1]:.1f}, {v[2]:.1f}) m/s, r {ob.radius_m:g} m, "
            f"from vehicle time {ob.t0_s:.3f} s")


_HANDLERS = {
    "formation_set": _formation_set,
    "formation_goto": _reference("formation_goto"),
    "formation_route": _reference("formation_route"),
    "formation_velocity": _reference("formation_velocity"),
    "formation_stop_mission": _formation_stop_mission,
    "obstacle_add": _obstacle_add, "obstacle_move": _obstacle_move,
    "obstacle_remove": _obstacle_remove,
    "arm": _arm, "stop": _stop, "resume": _resume,
    **{name: _lifecycle(name) for name in _LIFECYCLE},
}
COMMANDS = tuple(sorted(_HANDLERS))

__all__ = ["COMMANDS", "Refused", "handle_command", "Phase"]
