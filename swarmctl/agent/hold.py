"""Phase HOLD: the agent holds the vehicle itself, with the safety layer on, and hands
it to the autopilot's own hold only when it cannot fly it.

After an invariant breach, on the operator's ``hold`` and when it adopts a vehicle that
was flying before it started (agent/adopt.py) the agent streams
SET_ATTITUDE_TARGET (PX4 in OFFBOARD, ArduCopter in GUIDED with attitude targets; an
adopted vehicle is taken there from the autopilot's own hold): the hold law (H1) toward the point where the hold began, at the heading
it had then, through the same safety layer as the formation (H2): separation from
the neighbours it hears, clearance from the obstacles it hears and the operator's,
the floor (docs/paper-mapping.md item 30). An obstacle flown at a held vehicle is
avoided and the vehicle flies back to its hold point afterwards; every sample gets
its setpoint (a lockstep frame never waits for a held vehicle).

The autopilot's own hold (PX4 AUTO.LOITER, ArduCopter GUIDED position target,
``VehicleLink.hold``) is the fallback:

- entering attitude mode fails (the vehicle was not in it: e.g. an operator's
  hold at the start point): the agent asks for the autopilot's hold;
- the agent stops (Ctrl-C / SIGTERM: ``ground.safe_exit`` asks for it);
- the agent's loop stalls or its link is lost: the setpoints stop and the
  autopilot's own failsafe takes over (PX4 COM_OF_LOSS_T then COM_OBL_RC_ACT,
  ArduCopter GUID_TIMEOUT); if the autopilot left the attitude mode by itself
  the agent leaves it there (it does not overrule a failsafe) until resume;
- holds the agent did not decide in flight (after the autopilot link came back,
  all neighbours lost, at the start point without neighbours, a take-off join
  that timed out) stay the autopilot's, as before.
"""
from __future__ import annotations

import asyncio
import math
import time

import numpy as np

from ..config import G_MPS2
from ..frames import euler_zyx_to_rot, heading_enu_rad, quat_ned_frd_from_euler_enu_flu
from ..link.errors import VehicleLinkError
from .ground import on_ground
from .handover import hold_setpoint, step_due
from .hold_law import hold_step
from .lifecycle import Event, Phase
from .pacing import newest_sample, rate_too_low

# the events whose hold the agent flies (the others' is the autopilot's)
AGENT_HOLD_EVENTS = frozenset({Event.INVARIANT_BREACH, Event.CMD_HOLD, Event.ADOPT_AIRBORNE})
# why the agent's hold ended in the autopilot's
ATTITUDE_MODE_FAILED = "attitude_mode_failed"
AUTOPILOT_LEFT = "autopilot_left"
RATE_LOW = "control_rate_low"          # the host cannot step the hold (agent/pacing.py)


def flown_by_agent(event: Event) -> bool:
    """Whether the hold that ``event`` starts is the agent's (else the autopilot's)."""
    return event in AGENT_HOLD_EVENTS


async def run(agent, stop: asyncio.Event) -> None:
    """Phase HOLD: the agent's hold while it can fly it, else the autopilot's."""
    why = await fly(agent, stop) if agent.hold_by_agent else "autopilot"
    if why is None:
        return
    agent.hold_by_agent = False
    if why != AUTOPILOT_LEFT:
        await agent._safe(agent.link.hold(), "hold")
    await agent._idle(stop, {Phase.HOLD})


class HoldTrack:
    """What one hold saw: the closest obstacle (m), the farthest the vehicle was from its
    hold point (m), the breaches seen (logged once each while they last)."""

    def __init__(self, p_hold_enu_m: np.ndarray):
        self.p_hold_enu_m = p_hold_enu_m
        self.closest_obstacle_m = math.inf
        self.farthest_m = 0.0
        self.breaching: set = set()

    def update(self, p_enu_m, obstacles) -> None:
        p = np.asarray(p_enu_m, float)
        self.farthest_m = max(self.farthest_m, float(np.linalg.norm(p - self.p_hold_enu_m)))
        for o in obstacles:
            self.closest_obstacle_m = min(self.closest_obstacle_m,
                                          float(np.linalg.norm(p - np.asarray(o.p_enu_m, float))))

    def summary(self) -> str:
        near = ("no obstacle heard" if not math.isfinite(self.closest_obstacle_m)
                else f"closest obstacle {self.closest_obstacle_m:.2f} m")
        return f"{near}, at most {self.farthest_m:.2f} m from the hold point"


async def fly(agent, stop: asyncio.Event) -> str | None:
    """Hold under the agent's control until the phase changes or ``stop`` (None), or
    why it cannot (ATTITUDE_MODE_FAILED, AUTOPILOT_LEFT)."""
    link = agent.link
    modes = link.flavour.attitude_modes
    try:
        if link.state.mode not in modes:
            await link.enter_attitude_mode()
        agent._ensure_hover()
    except VehicleLinkError as exc:
        agent._log("command_failed", f"hold: attitude mode: {exc}: the autopilot holds")
        return ATTITUDE_MODE_FAILED
    st = link.state
    if agent.phase != Phase.HOLD or stop.is_set():
        return None
    p_hold = np.array(st.p_enu_m, float)
    yaw = heading_enu_rad(st.r_enu_flu)
    agent.hold_point_enu_m = p_hold
    agent._log("hold", f"the agent holds at ({p_hold[0]:.1f}, {p_hold[1]:.1f}, {p_hold[2]:.1f}) "
                       f"m, heading {math.degrees(yaw):.0f} deg, with the safety layer on")
    track = HoldTrack(p_hold)
    dt = 1.0 / agent.cfg.controller.rate_hz
    next_t = None
    seq = link.position_seq
    if link.setpoint_position_seq != seq:
        seq -= 1            # the sample already here went unanswered: answer it
    why = None
    agent.rate_watch.reset()
    try:
        while not stop.is_set() and agent.phase == Phase.HOLD:
            got = await newest_sample(agent, await agent._telemetry(stop, seq, 1.0))
            if got is None:
                continue
            st, seq = got
            if st.mode not in modes:
                agent._log("hold", f"the autopilot left {link.flavour.attitude_mode} "
                                   f"({st.mode}): it holds by itself")
                why = AUTOPILOT_LEFT
                break
            if not st.armed and on_ground(st):
                agent.fire(Event.DISARMED)
                break
            t = st.time_boot_ms / 1000.0
            due, next_t = step_due(t, next_t, dt)
            if not due:
                continue
            if agent.options.bus_sync_s > 0.0:
                await agent.bus.wait_for_frame(t, dt, agent.options.bus_sync_s)
            step(agent, st, t, p_hold, yaw, track)
            if rate_too_low(agent, t, seq, "hold"):
                why = RATE_LOW
                break
    finally:
        agent._log("hold", f"hold ended ({agent.phase.value}): {track.summary()}")
    return why


def step(agent, st, t_s: float, p_hold_enu_m, yaw_enu_rad: float, track: HoldTrack) -> None:
    """One hold setpoint for the sample ``st`` at vehicle time ``t_s``
    (``hold_law.hold_step``, the same for an agent of a fleet)."""
    link = agent.link
    nbs, obs = agent.heard_inputs(st, t_s)
    sp = hold_step(agent.controller, st.p_enu_m, st.v_enu_mps, p_hold_enu_m, yaw_enu_rad, nbs,
                   obs, agent._floor_z(st), agent._ceiling_z(st))
    force = sp.u_n + np.array([0.0, 0.0, agent.mass_kg * G_MPS2])
    h = agent._hover_sample(st, t_s)
    thrust = link.thrust_from_force(force, agent.mass_kg, sp.r_des_enu_flu, hover_thrust=h)
    link.send_attitude_target(q_ned_frd=quat_ned_frd_from_euler_enu_flu(*sp.euler_des_rad),
                              thrust_norm=thrust)
    agent._hover_sent(thrust, st)
    agent.last_setpoint = sp
    stats = agent.stats
    stats.setpoints_sent += 1
    stats.hold_steps += 1
    stats.hold_safety_active_steps += int(sp.safety_active)
    stats.last_setpoint_wall_s = time.monotonic()
    track.update(st.p_enu_m, obs)
    now = set()
    for b in agent.invariant_breaches(st.p_enu_m, nbs, obs, sp.floor_margin_m,
                                      sp.ceiling_margin_m):
        key = (b.kind, b.other)
        now.add(key)
        if key not in track.breaching:       # once while it lasts: nothing to change phase to
            agent._log("invariant_breach", f"{b.text} (on hold)")
    track.breaching = now


async def hover_until(agent, stop: asyncio.Event, t_go_s: float):
    """Level, hover thrust, until vehicle time t_go_s: every agent engages the
    controller the same delay after its neighbours were all ready, whatever
    its autopilot's hand-over takes (PX4 needs > 1 s of setpoints first).
    Returns the ``(state, seq)`` sample at t_go_s (not yet answered)."""
    r = agent.link.state.r_enu_flu
    yaw = heading_enu_rad(r)
    p_hold = None
    seq = agent.link.position_seq
    if agent.link.setpoint_position_seq != seq:
        # the sample already here went unanswered (the phase that ended on it stopped
        # streaming): answer it, or a lockstep frame waits out its whole bound for us
        seq -= 1
    while not stop.is_set() and agent.phase == Phase.FORMATION:
        got = await agent._telemetry(stop, seq, 1.0)
        if got is None:
            continue
        st, seq = got
        t = st.time_boot_ms / 1000.0
        if t >= t_go_s - 1e-9:
            return got
        p_hold = np.array(st.p_enu_m, dtype=float) if p_hold is None else p_hold
        # Held where the hand-over began, not level at open-loop hover thrust: the
        # vehicles then engage from rest at the points the autopilots held, whenever
        # each one's t_go falls (Zenoh's delivery decides which frame that is), and
        # an estimator transient cannot drift them apart before (12) acts.
        force, euler = hold_setpoint(st.p_enu_m, st.v_enu_mps, p_hold, agent.mass_kg, yaw,
                                     agent.controller.limits)
        h = agent._hover_sample(st, t)          # the estimator learns during the hover too
        thrust = agent.link.thrust_from_force(force, agent.mass_kg, euler_zyx_to_rot(euler),
                                             hover_thrust=h)
        agent.link.send_attitude_target(q_ned_frd=quat_ned_frd_from_euler_enu_flu(*euler),
                                       thrust_norm=thrust)
        agent._hover_sent(thrust, st)
    return None


__all__ = ["AGENT_HOLD_EVENTS", "HoldTrack", "flown_by_agent", "fly", "hover_until", "run",
           "step"]
