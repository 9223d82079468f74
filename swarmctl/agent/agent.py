"""One vehicle's agent: autopilot over MAVLink, neighbours over Zenoh.

The same code flies a bridge vehicle in CI, ArduPilot/PX4 SITL on a desk and
a real autopilot: it only uses `swarmctl.link.VehicleLink` (MAVLink) and
`swarmctl.bus.NeighbourBus` (Zenoh). The control loop is driven by vehicle
time (the autopilot's time_boot_ms), so it follows speedup and lockstep.
"""
from __future__ import annotations

import asyncio
import gc
import logging
import math
import time

import numpy as np

from ..bus.cells import CellGrid
from ..bus.codec import FLAG_READY, heard_sliding
from ..bus.records import VehicleStatus
from ..bus.filters import LinkParams, NeighbourParams
from ..bus.plausibility import plausibility_from_config
from ..aio import wait_any
from ..bus.records import CommandRequest
from ..bus.commands import serve_commands
from ..bus.neighbours import NeighbourBus
from ..config import G_MPS2, ScenarioCfg
from ..control import graph
from ..frames import heading_enu_rad, quat_ned_frd_from_euler_enu_flu
from ..link import packets as pk
from ..link.errors import VehicleLinkError
from ..link.flavours import VehicleConfigError
from ..link.vehicle import DEFAULT_STREAMS_HZ, VehicleLink
from ..signing_key import load_key
from .controller import AgentController, AgentSetpoint, HeardNeighbour, HeardObstacle
from .fleet import StepRequest
from . import adopt, airspace, ground, hold, join, publishing, warmup
from .handover import Breach, invariant_breaches, step_due
from .actuation import ActuationIdentifier, full_throttle_thrust_n
from .hover import HoverThrottle
from .lifecycle import Event, FaultPolicy, Phase, next_phase
from .pacing import RateWatch, newest_sample, rate_too_low
from .rejoin import RejoinTracker
from .options import AgentOptions, AgentStats, VehicleClock
from .status import vehicle_status

# What the agent reads at the control rate, and streams it does not use switched
# off on its link (PX4 sends them by default; one link's streams only).
AGENT_STREAMS_HZ = {**DEFAULT_STREAMS_HZ, pk.MSG_ATTITUDE: 0.0, pk.MSG_ATTITUDE_TARGET: 0.0,
                    pk.MSG_VFR_HUD: 0.0}

log = logging.getLogger(__name__)


class Agent:
    """Lifecycle + control loop of one vehicle. Use ``await agent.run(stop)``."""

    def __init__(self, cfg: ScenarioCfg, vehicle_id: int, session, options: AgentOptions):
        self.cfg = cfg
        self.vehicle_id = int(vehicle_id)
        self.session = session
        self.options = options
        self.controller = AgentController(cfg, self.vehicle_id)
        self.phase = Phase.CONNECT
        auto_arm = options.auto_arm if options.auto_arm is not None else cfg.mission.auto_arm
        # rejoin first (agent/rejoin.py); hold once mission.rejoin_timeout_s has passed. Not
        # in the comparison case (38): it preserves no link, so it rejoins none either
        self._rejoin = (cfg.mission.on_all_neighbours_lost == "rejoin"
                        and cfg.controller.connectivity_preservation)
        lost = cfg.mission.on_all_neighbours_lost
        self.policy = FaultPolicy("hold" if lost == "rejoin" else lost,
                                  cfg.mission.on_invariant_breach, auto_arm=bool(auto_arm))
        self.events: list[dict] = []
        self.stats = AgentStats()
        self.last_setpoint: AgentSetpoint | None = None
        self.link: VehicleLink | None = None
        self.bus: NeighbourBus | None = None
        self.t_formation_s: float | None = None
        self.engaged = False                # the controller is streaming setpoints
        self.hold_by_agent = False          # the hold is the agent's own (agent/hold.py)
        self.hold_point_enu_m: np.ndarray | None = None    # where the agent's last hold began
        self._done = False                  # the flight ended: background loops stop
        self._wake = asyncio.Event()
        # Extension points (operator commands, swarmctl/agent/commands.py):
        #   command_handler(agent, CommandRequest) -> CommandReply (or awaitable)
        #   tick_hooks: [hook(agent, t_s)] before each control step
        #   extra_obstacles(agent, t_s, p_enu_m) -> [HeardObstacle] (operator-defined)
        self.command_handler = None
        self.tick_hooks: list = []
        self.extra_obstacles = None
        # the config's ceiling until the autopilot's fence is read at connect (airspace.py)
        self.ceiling = airspace.effective_ceiling(cfg.mission.max_height_m, None, None)
        idx = cfg.vehicle_ids.index(self.vehicle_id)
        self._index = idx
        v = cfg.vehicles[idx]
        self.start_enu_m = np.array(v.start_enu_m, float)
        # the take-off join from the homes (domain/takeoff.py; None: straight up as before),
        # flown on a take-off from the home (join_active)
        self.join_plan = join.plan_for(self)
        self.join_active = False
        self.mass_kg = cfg.airframe_of(v).mass_kg
        self._drag_z_over_m = cfg.airframe_of(v).drag_nspm[2] / self.mass_kg
        self._hover: HoverThrottle | None = None      # from the formation's hover on
        self.actuation: ActuationIdentifier | None = None   # ditto (agent/actuation.py)
        p0 = cfg.start_positions()
        dist = np.linalg.norm(p0 - p0[idx], axis=1)
        geo = cfg.geometry
        comm = np.minimum(cfg.comm_radii_m(), cfg.comm_radii_m()[idx])   # Delta_ij to each
        linked = graph.in_band(dist, geo.min_separation_m, comm, geo.eps_m)
        self.initial_neighbours = {cfg.vehicle_ids[k]: p0[k] for k in np.flatnonzero(linked)}
        safety = self.controller.safety
        limit = (safety.comm_limit_m if safety is not None else geo.comm_radius_m - geo.eps_m)
        if cfg.mixed_comm:    # the same slack below each pair's own Delta_ij
            limit = {cfg.vehicle_ids[k]: float(limit - geo.comm_radius_m + comm[k])
                     for k in np.flatnonzero(linked)}
        self.rejoin = RejoinTracker(self.initial_neighbours, limit, enabled=self._rejoin)
        # the control rate in vehicle time (agent/pacing.py): too low, the autopilot holds
        self.rate_watch = RateWatch(cfg.controller.rate_hz)

    # --- events --------------------------------------------------------------------
    def _log(self, kind: str, text: str) -> None:
        t = self._vehicle_time()
        self.events.append({"t_s": t, "kind": kind, "text": f"vehicle {self.vehicle_id}: {text}"})
        log.info("vehicle %d %s: %s", self.vehicle_id, kind, text)

    def _vehicle_time(self) -> float:
        t = self.link.vehicle_time_s() if self.link is not None and self.link.flavour else None
        return float(t) if t is not None else 0.0

    def fire(self, event: Event) -> Phase:
        """Apply one lifecycle event (also used by operator commands)."""
        before = self.phase
        self.phase = next_phase(self.phase, event, self.policy)
        if self.phase != before:
            if self.phase == Phase.HOLD:
                self.hold_by_agent = hold.flown_by_agent(event)
            self._log("lifecycle", f"{before.value} -> {self.phase.value} ({event.value})")
            self._wake.set()
        return self.phase

    # --- main ----------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> None:
        geo = self.cfg.geometry
        bus_cfg = self.cfg.bus
        own_comm_m = self.cfg.comm_radius_of(self.cfg.vehicles[self._index])   # Delta_i
        params = NeighbourParams(
            comm_radius_m=own_comm_m,
            # a neighbour is heard within min(Delta_i, its Delta_j), its Delta by its id
            neighbour_comm_m=(tuple(self.cfg.comm_radius_by_id().items())
                              if self.cfg.mixed_comm else None),
            detection_range_m=geo.obstacle_detection_m or geo.comm_radius_m,
            timeout_s=bus_cfg.neighbour_timeout_s,
            link=LinkParams(bus_cfg.loss_prob, bus_cfg.latency_s, bus_cfg.jitter_s,
                            bus_cfg.seed * 1000 + self.vehicle_id),
            plausibility=plausibility_from_config(self.cfg))
        o = self.cfg.swarm.origin
        vcfg = self.cfg.vehicles[self._index]
        # the autopilot's MAVLink sysid on its own link (the swarm id is for the bus)
        self.link = VehicleLink(self.options.mavlink_url, sysid=vcfg.mavlink_sysid,
                                origin_lla=(o.lat_deg, o.lon_deg, o.alt_m),
                                tlog_path=self.options.tlog_path, onboard=True,
                                link_timeout_s=self.options.link_timeout_s,
                                clock=self.options.clock,
                                baud=self.options.baud, streams_hz=AGENT_STREAMS_HZ,
                                peer=vcfg.autopilot_addr,
                                signing_key=(load_key(vcfg.signing_key_file)
                                             if vcfg.signing_key_file else None),
                                provision_signing=self.options.provision_signing)
        async with self.link:
            clock = VehicleClock(self.link)
            cells = None if not bus_cfg.spatial else CellGrid(
                bus_cfg.cell_side_m(self.cfg.comm_max_m), own_comm_m, bus_cfg.cell_margin_m)
            async with NeighbourBus(self.session, self.cfg.swarm.name, self.vehicle_id, params,
                                    clock, cells=cells, feed=self.options.bus_feed) as bus:
                self.bus = bus
                try:
                    async with serve_commands(self.session, self.cfg.swarm.name,
                                              self._on_command, target=self.vehicle_id,
                                              verifier=self.options.command_verifier):
                        try:
                            await self._lifecycle(stop)
                        finally:
                            if self.options.safe_exit and self.phase != Phase.CONNECT:
                                await ground.safe_exit(self)
                except VehicleConfigError as exc:
                    self.fire(Event.PREFLIGHT_REFUSED)
                    self._log("refused", str(exc))
                    raise
                finally:
                    self._publish_status()

    def _on_command(self, req: CommandRequest):
        if self.command_handler is None:
            from .commands import handle_command
            self.command_handler = handle_command
        return self.command_handler(self, req)

    async def _lifecycle(self, stop: asyncio.Event) -> None:
        link = self.link
        if not await ground.unless_stopped(link.connect(timeout_s=self.options.connect_timeout_s),
                                           stop):
            return
        self.fire(Event.CONNECTED)
        allow = self.cfg.mission.allow_param_set if self.options.allow_param_set is None \
            else self.options.allow_param_set
        sem = await link.check_setpoint_semantics(allow_set=allow)
        for note in sem.notes:
            self._log("preflight", note)
        self.ceiling = airspace.ceiling_at_connect(self.cfg, sem)
        self._log("preflight", self.ceiling.text())
        await warmup.before_flight(self)       # numba compiles now, not in the first step
        reading = await adopt.take_reading(link)      # a vehicle flying already is adopted
        adopted = adopt.adoption(self, reading)
        if adopted is not None:
            adopt.fire_adoption(self, adopted, reading)
        else:
            self.fire(Event.PREFLIGHT_OK)
        if self.phase == Phase.LANDED:
            self._log("preflight", "mission.auto_arm is off: on the ground until the operator's "
                                   "`swarmctl takeoff`")
        status_every = 1.0 / self.cfg.mission.status_hz
        async with asyncio.TaskGroup() as tg:
            tg.create_task(publishing.status_loop(self, stop, status_every))
            tg.create_task(publishing.state_publisher(self, stop))
            try:
                await self._fly(stop)
            finally:
                self._done = True
                self._wake.set()

    async def _fly(self, stop: asyncio.Event) -> None:
        link = self.link
        while not stop.is_set():
            phase = self.phase
            if phase == Phase.ARM:
                await ground.take_off(self, stop)
            elif phase == Phase.TAKEOFF:
                await (join.fly if self.join_active else ground.wait_at_start)(self, stop)
            elif phase == Phase.READY:
                await ground.wait_neighbours(self, stop)
            elif phase == Phase.FORMATION:
                await self._formation(stop)
            elif phase == Phase.HOLD:     # the agent's hold, else the autopilot's (agent/hold.py)
                await hold.run(self, stop)
            elif phase == Phase.LAND:
                if not adopt.lands_by_itself(link.state, link.flavour):
                    await self._safe(link.land(), "land")
                await self._idle(stop, {Phase.LAND})
            elif phase == Phase.LINK_LOST:
                await self._wait_link_back(stop)
            else:  # LANDED, FAILED: nothing to fly; wait for a command or the end
                await self._idle(stop, {phase})

    async def _safe(self, coro, what: str) -> None:
        try:
            await coro
        except VehicleLinkError as exc:
            self._log("command_failed", f"{what}: {exc}")

    async def _idle(self, stop: asyncio.Event, phases: set) -> None:
        while not stop.is_set() and self.phase in phases:
            self._wake.clear()
            await wait_any(stop, self._wake, 0.5)
            self._check_link()
            st = self.link.state
            if self.phase in (Phase.LAND, Phase.HOLD) and not st.armed and ground.on_ground(st):
                self.fire(Event.DISARMED)

    def _check_link(self) -> None:
        if self.link.state.link_lost and self.phase != Phase.LINK_LOST:
            self._log("fault", "autopilot link lost: the vehicle runs its own failsafe")
            self.fire(Event.LINK_LOST)

    async def _wait_link_back(self, stop: asyncio.Event) -> None:
        while not stop.is_set() and self.phase == Phase.LINK_LOST:
            await wait_any(stop, self._wake, 0.5)
            if not self.link.state.link_lost:
                self._log("fault", "autopilot link back")
                self.fire(Event.LINK_BACK)

    async def _telemetry(self, stop: asyncio.Event, after_seq: int = -1,
                         timeout_s: float = 1.0):
        """Wait (bounded) for a position sample newer than number ``after_seq``
        (-1: any sample, also one already there): the control step runs on each
        new GLOBAL_POSITION_INT, not on whichever message of the frame arrives
        first. Returns ``(state, seq)`` or ``None`` on timeout / lost link."""
        link = self.link
        try:
            if after_seq >= 0 or link.position_seq == 0:
                await link.next_position(max(after_seq, 0), timeout_s)
        except VehicleLinkError:
            self._check_link()
            return None
        st = link.state
        if st.p_enu_m is None or st.time_boot_ms is None:
            return None
        return st, link.position_seq

    async def _formation(self, stop: asyncio.Event) -> None:
        link = self.link
        t_go = self._vehicle_time() + self.cfg.mission.engage_delay_s
        try:
            if link.state.mode not in link.flavour.attitude_modes:   # (not from its own hold)
                await link.enter_attitude_mode()
            self._ensure_hover()
            first = await hold.hover_until(self, stop, t_go)
        except VehicleLinkError as exc:
            self._log("command_failed", f"attitude mode: {exc}")
            self.fire(Event.CMD_HOLD)
            self.hold_by_agent = False     # it cannot fly the vehicle: the autopilot's hold
            return
        r = link.state.r_enu_flu
        self.controller.reset(heading_enu_rad(r, default=None))
        dt = 1.0 / self.cfg.controller.rate_hz
        # the vehicle time of the sample the first step answers (the link's clock has moved on)
        self.t_formation_s = (first[0].time_boot_ms / 1000.0 if first is not None
                              else self._vehicle_time())
        self.engaged = True
        # everything built so far (config, kernels, links) out of the cyclic collector's
        # sight: its full collections walked it all, a pause of tens of ms in the loop
        gc.freeze()
        self._log("formation", "controller engaged")
        try:
            await self._formation_loop(stop, dt, first)
        finally:
            self.engaged = False

    async def _formation_loop(self, stop: asyncio.Event, dt: float, first=None) -> None:
        """``first``: the sample that ended the hover, answered by the first step
        (a sample without a setpoint would stall a lockstep frame)."""
        fleet = self.options.fleet
        if fleet is not None:
            fleet.join()
            try:
                await self._formation_steps(stop, dt, first)
            finally:
                fleet.leave()
        else:
            await self._formation_steps(stop, dt, first)

    async def _formation_steps(self, stop: asyncio.Event, dt: float, first) -> None:
        next_t = None
        seq = self.link.position_seq
        lost_since = None
        self.rate_watch.reset()
        while not stop.is_set() and self.phase == Phase.FORMATION:
            got, first = first, None
            if got is None:
                got = await newest_sample(self, await self._telemetry(stop, seq, 1.0))
            if got is None:
                continue
            st, seq = got
            t = st.time_boot_ms / 1000.0
            due, next_t = step_due(t, next_t, dt)     # (a quarter period early counts)
            if not due:
                continue
            if self.options.bus_sync_s > 0.0:
                await self.bus.wait_for_frame(t, dt, self.options.bus_sync_s)
            rx_s = self.link.position_rx_perf_s
            wall0 = time.perf_counter()
            await self._control_tick(st, t, dt)
            if self.options.record_latency:
                # position sample parsed on the loop -> setpoint handed to the socket (wall)
                done = time.perf_counter()
                self.stats.compute_s.append(done - wall0)
                self.stats.latency_s.append(done - (rx_s if rx_s is not None else wall0))
            if rate_too_low(self, t, seq, "formation"):
                self.fire(Event.CONTROL_RATE_LOW)
                break
            if self.initial_neighbours and not self.bus.heard_ids():
                lost_since = t if lost_since is None else lost_since
                patience = (self.cfg.mission.rejoin_timeout_s if self._rejoin
                            else self.cfg.bus.neighbour_timeout_s)
                if t - lost_since > patience:
                    self._log("fault", "no neighbour heard" + (f" in {patience:g} s of rejoin"
                                                               if self._rejoin else "")
                              + ": leaving formation")
                    self.fire(Event.ALL_NEIGHBOURS_LOST)
            else:
                lost_since = None

    def _ensure_hover(self) -> None:
        """The hover throttle estimator, from the first attitude-mode flight on."""
        if self._hover is None:
            link = self.link
            self._hover = HoverThrottle(
                link.semantics.hover_thrust, link.semantics.angle_boost,
                self._drag_z_over_m, 1.0 / self.cfg.controller.rate_hz,
                link.flavour.attitude_modes, enabled=self.cfg.mission.hover_estimator)
        if self.actuation is None:
            self.actuation = ActuationIdentifier(link.semantics.attitude_lag_s,
                                                 1.0 / self.cfg.controller.rate_hz)
            self._apply_actuation()

    def _apply_actuation(self) -> None:
        """The identified lag and full-throttle thrust into the barriers (item 31)."""
        self.controller.set_actuation(
            self.actuation.lag_s, full_throttle_thrust_n(self.mass_kg, self.stats.hover_estimate),
            self.actuation.drag_per_s, self.link.semantics.tilt_max_rad)

    def _hover_sample(self, st, t_s: float) -> float:
        """The hover throttle for this step (agent/hover.py), from the new sample."""
        h = self._hover.for_sample(t_s, float(st.v_enu_mps[2]), st.mode)
        self.stats.hover_estimate = None if self._hover.est is None else h
        return h

    def _hover_sent(self, throttle: float, st) -> None:
        self._hover.sent(throttle, 1.0 if st.r_enu_flu is None else float(st.r_enu_flu[2, 2]))

    def heard_inputs(self, st, t_s: float) -> tuple[list, list]:
        """The neighbours heard and the obstacles (heard + the operator's) for the step on
        the sample ``st`` at vehicle time ``t_s`` (the tick hooks run first)."""
        self.bus.process()
        nbs = [HeardNeighbour(vid, s.position_enu_m, s.velocity_enu_mps, heard_sliding(s))
               for vid, s in self.bus.latest_states()]
        obs = [HeardObstacle(oid, h.obstacle.position_enu_m, h.obstacle.velocity_enu_mps)
               for oid, h in sorted(self.bus.obstacles().items())]
        for hook in self.tick_hooks:
            hook(self, t_s)
        if self.extra_obstacles is not None:
            obs = obs + list(self.extra_obstacles(self, t_s, st.p_enu_m))
        return nbs, obs

    async def _control_tick(self, st, t_s: float, dt_s: float) -> None:
        nbs, obs = self.heard_inputs(st, t_s)
        before = self.rejoin.lost_ids
        lost, lost_p = self.rejoin.update(st.p_enu_m, {nb.vehicle_id: nb.p_enu_m for nb in nbs})
        if lost != before:
            self._log("rejoin", f"flying toward the last heard positions of {list(lost)}" if lost
                      else f"rejoined {list(before)}")
        floor_z, ceiling_z, home_z = self._floor_z(st), self._ceiling_z(st), airspace.home_z_m(st)
        if self.options.fleet is None:
            sp = self.controller.step(st.p_enu_m, st.v_enu_mps, nbs, obs, dt_s,
                                      floor_z_m=floor_z, lost_ids=lost, lost_p_enu_m=lost_p,
                                      t_s=t_s, ceiling_z_m=ceiling_z, home_z_m=home_z)
        else:     # the same step, batched with the process's other agents (agent/fleet.py)
            sp = await self.options.fleet.step(StepRequest(
                self.controller, st.p_enu_m, st.v_enu_mps, nbs, obs, dt_s,
                floor_z, lost, lost_p, t_s, ceiling_z, home_z))
        force = sp.u_n + np.array([0.0, 0.0, self.mass_kg * G_MPS2])
        h = self._hover_sample(st, t_s)
        thrust = self.link.thrust_from_force(force, self.mass_kg, sp.r_des_enu_flu, hover_thrust=h)
        self.link.send_attitude_target(q_ned_frd=quat_ned_frd_from_euler_enu_flu(*sp.euler_des_rad),
                                       thrust_norm=thrust)
        self._hover_sent(thrust, st)
        if self.actuation.sample(sp.r_des_enu_flu, st.r_enu_flu, sp.u_n / self.mass_kg,
                                 st.v_enu_mps) or self.stats.control_steps % 500 == 250:
            self._apply_actuation()          # (and the hover estimate's thrust, now and then)
        self.bus.publish_own(t_s, st.p_enu_m, st.v_enu_mps, sp.s_mps, flags=FLAG_READY)
        self.last_setpoint = sp
        self.stats.control_steps += 1
        self.stats.setpoints_sent += 1
        self.stats.saturated_steps += int(sp.thrust_saturated or sp.tilt_saturated)
        self.stats.safety_active_steps += int(sp.safety_active)
        self.stats.last_setpoint_wall_s = time.monotonic()
        self._check_invariants(st.p_enu_m, nbs, obs, sp.floor_margin_m, sp.ceiling_margin_m)

    def _floor_z(self, st) -> float:
        """The safety layer's floor in the swarm frame: home + mission.min_height_m
        (home from the autopilot's height above home; NaN before it is known)."""
        return airspace.floor_z_m(self.cfg, st)

    def _ceiling_z(self, st) -> float:
        """The ceiling in the swarm frame: home + the ceiling in force (``self.ceiling``:
        the config's or the autopilot's fence, the lower; NaN: none or home not known)."""
        return airspace.ceiling_z_m(self.ceiling, st)

    def invariant_breaches(self, p, nbs, obs, floor_margin_m: float = math.inf,
                           ceiling_margin_m: float = math.inf) -> list[Breach]:
        """What of delta, delta_o, the floor and the ceiling is broken at ``p``
        (agent/handover.py)."""
        geo, mi = self.cfg.geometry, self.cfg.mission
        return invariant_breaches(self.vehicle_id, p, nbs, obs, geo.min_separation_m,
                                  geo.obstacle_min_separation_m, floor_margin_m,
                                  mi.min_height_m, ceiling_margin_m, self.ceiling.height_m,
                                  mi.fence, self.ceiling.source)

    def _check_invariants(self, p, nbs, obs, floor_margin_m: float = math.inf,
                          ceiling_margin_m: float = math.inf) -> None:
        for b in self.invariant_breaches(p, nbs, obs, floor_margin_m, ceiling_margin_m):
            self._breach(b.text)

    def _breach(self, text: str) -> None:
        self._log("invariant_breach", text)
        self.fire(Event.INVARIANT_BREACH)

    def status(self) -> VehicleStatus:
        return vehicle_status(self)

    def _publish_status(self) -> None:
        if self.bus is None:
            return
        try:
            self.bus.publish_status(self.status())
        except (ValueError, RuntimeError) as exc:  # bus closing
            log.debug("status not published: %s", exc)


__all__ = ["Agent", "AgentOptions", "AgentStats", "VehicleClock"]
