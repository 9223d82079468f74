"""The take-off join in flight: each agent flies its own legs of the plan every agent
computes from the config (swarmctl/domain/takeoff.py), with no coordination but
what it hears on the bus.

Stage 0 (the climb at the home to the vehicle's layer) is the autopilot's own
take-off (agent/ground.py ``take_off``, MAV_CMD_NAV_TAKEOFF: straight up). The
later legs are flown in the flavour's attitude-setpoint mode (PX4 OFFBOARD,
ArduPilot GUIDED, as the formation is) with the hand-over's PD hold
(agent/handover.py) on a reference that moves along the straight leg at the
plan's speed (velocity fed forward), then holds at its end.

Vehicle i begins stage k once each vehicle of ``plan.waits[k][i]`` has finished
stage k - 1: heard within the tolerance of the end points of its stages in
order, or of a later leg and of no earlier one (a vehicle climbing past the
start point it will later descend onto is not yet "there"), or ready at its
start point (FLAG_READY). A vehicle of that
set not done within ``mission.ready_timeout_s`` of vehicle time leaves this one
holding where it is (JOIN_TIMEOUT -> hold), logged.
"""
from __future__ import annotations

import asyncio

import numpy as np

from ..bus.codec import FLAG_READY
from ..domain.takeoff import JoinRefused, plan_from_config, segment_distance
from ..frames import euler_zyx_to_rot, heading_enu_rad, quat_ned_frd_from_euler_enu_flu
from ..link.errors import VehicleLinkError
from .ground import on_ground
from .handover import hold_setpoint
from .lifecycle import Event, Phase

ARRIVED_SPEED_MPS = 0.5     # a leg's end reached: within the tolerance and this slow


def tolerance_m(cfg) -> float:
    """How far off its waypoint a vehicle counts as there: within the half of the
    margin each of a pair may use (2 x this <= mission.takeoff_margin_m)."""
    return min(cfg.mission.start_tolerance_m, 0.5 * cfg.mission.takeoff_margin_m)


def plan_for(agent):
    """The join this agent flies (None: no homes, the take-off as before), refused
    in one line (JoinRefused) when it cannot keep the separation. The homes given as
    [E, N] stand at the lowest start point here: the plan's legs after the climb, its
    waits and its verdict do not depend on that height, only its nominal timeline."""
    cfg = agent.cfg
    if not cfg.has_homes:
        return None
    plan = plan_from_config(cfg, float(cfg.start_positions()[:, 2].min()))
    return None if plan.trivial else plan


class Progress:
    """How many stages each vehicle is known to have finished (from what is heard)."""

    def __init__(self, plan, ids, tol_m: float):
        self.plan, self.ids, self.tol = plan, list(ids), tol_m
        self.done = [0] * len(self.ids)

    def hear(self, heard: dict) -> None:
        w, last = self.plan.waypoints_enu_m, self.plan.stages
        for j, vid in enumerate(self.ids):
            h = heard.get(vid)
            if h is None:
                continue
            if h.state.flags & FLAG_READY:
                self.done[j] = last
                continue
            p = np.asarray(h.state.position_enu_m, float)
            # on a leg and on no earlier one: it is flying that stage, so through the ones
            # before (a vehicle that does not wait for anyone leaves its stage end at once,
            # maybe before it is heard there); on two legs (climbing past the start point
            # it will later descend onto) only the earlier one counts
            on = [m for m in range(last) if segment_distance(p, p, w[m, j], w[m + 1, j])
                  < self.tol]
            if on:
                self.done[j] = max(self.done[j], on[0])
            # at its stage ends in order (each is held until its barrier)
            while (self.done[j] < last
                   and np.linalg.norm(p - w[self.done[j] + 1, j]) < self.tol):
                self.done[j] += 1

    def may_begin(self, k: int, i: int) -> bool:
        return all(self.done[j] >= k for j in self.plan.waits[k][i])

    def missing(self, k: int, i: int) -> list[int]:
        return [self.ids[j] for j in self.plan.waits[k][i] if self.done[j] < k]


def reference(p0, p1, speed_mps: float, t_s: float):
    """The moving reference on the straight leg p0 -> p1: (position, velocity)."""
    d = np.asarray(p1, float) - p0
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return np.asarray(p1, float), np.zeros(3)
    run = min(speed_mps * max(t_s, 0.0), length)
    u = d / length
    return p0 + u * run, (u * speed_mps if run < length else np.zeros(3))


async def fly(agent, stop: asyncio.Event) -> None:
    """Phase TAKEOFF with a join plan: at the climb's end, then every later leg in
    turn, then AT_START (the READY wait for the neighbours follows as before)."""
    plan, i, link = agent.join_plan, agent._index, agent.link
    cfg = agent.cfg
    tol = tolerance_m(cfg)
    w = plan.waypoints_enu_m
    progress = Progress(plan, cfg.vehicle_ids, tol)
    # the climb: the autopilot's take-off, to the layer
    while not stop.is_set() and agent.phase == Phase.TAKEOFF:
        got = await agent._telemetry(stop, -1, 1.0)
        if got is None:
            continue
        st = got[0]
        agent.bus.process()
        progress.hear(agent.bus.neighbours())
        if np.linalg.norm(st.p_enu_m - w[1, i]) < tol and np.linalg.norm(st.v_enu_mps) < 1.0:
            break
        if not st.armed and on_ground(st):
            agent._log("fault", "disarmed on the ground during take-off")
            agent.fire(Event.DISARMED)
            return
        await asyncio.sleep(0.05)
    if stop.is_set() or agent.phase != Phase.TAKEOFF:
        return
    progress.done[i] = 1
    agent._log("takeoff", f"join: at its layer {w[1, i, 2]:.1f} m; legs "
                          + ", ".join(plan.stage_names[1:]))
    try:
        await link.enter_attitude_mode()
    except VehicleLinkError as exc:
        agent._log("command_failed", f"join: attitude mode: {exc}")
        agent.fire(Event.JOIN_TIMEOUT)
        return
    agent._ensure_hover()
    r = link.state.r_enu_flu
    yaw = heading_enu_rad(r)
    k, t_leg, t_wait = 1, None, agent._vehicle_time()
    seq = link.position_seq
    while not stop.is_set() and agent.phase == Phase.TAKEOFF:
        got = await agent._telemetry(stop, seq, 1.0)
        if got is None:
            continue
        st, seq = got
        t = st.time_boot_ms / 1000.0
        agent.bus.process()
        progress.hear(agent.bus.neighbours())
        if t_leg is None:
            if progress.may_begin(k, i):
                t_leg = t
                agent._log("takeoff", f"join: {plan.stage_names[k]}")
            elif t - t_wait > cfg.mission.ready_timeout_s:
                agent._log("fault", f"join: vehicles {progress.missing(k, i)} not through the "
                                    f"stage before {plan.stage_names[k]} in "
                                    f"{cfg.mission.ready_timeout_s:g} s: holding here")
                agent.fire(Event.JOIN_TIMEOUT)
                return
        if t_leg is None:
            p_ref, v_ref = w[k, i], np.zeros(3)
        else:
            p_ref, v_ref = reference(w[k, i], w[k + 1, i], plan.leg_speed_mps[k, i], t - t_leg)
        force, euler = hold_setpoint(st.p_enu_m, np.asarray(st.v_enu_mps) - v_ref, p_ref,
                                     agent.mass_kg, yaw, agent.controller.limits)
        h = agent._hover_sample(st, t)
        thrust = link.thrust_from_force(force, agent.mass_kg, euler_zyx_to_rot(euler),
                                        hover_thrust=h)
        link.send_attitude_target(q_ned_frd=quat_ned_frd_from_euler_enu_flu(*euler),
                                  thrust_norm=thrust)
        agent._hover_sent(thrust, st)
        if (t_leg is not None and not v_ref.any()
                and np.linalg.norm(st.p_enu_m - w[k + 1, i]) < tol
                and np.linalg.norm(st.v_enu_mps) < ARRIVED_SPEED_MPS):
            k, t_leg, t_wait = k + 1, None, t
            progress.done[i] = k
            if k == plan.stages:
                # at the start point: the autopilot holds it through the READY wait, as
                # after a vertical take-off (nobody streams setpoints there)
                try:
                    await link.hold()
                except VehicleLinkError as exc:
                    agent._log("command_failed", f"join: hold at the start point: {exc}")
                agent.fire(Event.AT_START)
                return


__all__ = ["JoinRefused", "Progress", "fly", "plan_for", "reference",
           "tolerance_m"]
