"""The bridge: N emulated autopilots over one vectorised rigid-body simulation.

Embedding API (asyncio)::

    bridge = Bridge(vehicles=[VehicleSpec(id=1), ...], obstacles=[...],
                    options=BridgeOptions(speedup=2.0))
    async with bridge:                 # opens UDP/TCP links, runs frames
        ...                            # bridge.truth(), bridge.stats()
    # or: await bridge.run(duration_s=10)
    # deterministic, no sockets: link = bridge.attach_memory_link(1); bridge.step(0.02)

One frame (``frame_s``, default 20 ms): every vehicle's state machine writes
its demand, the autopilot controllers turn demands into thrust + attitude
setpoints, ``dynamics.step_rigid_body`` runs ``frame_s / physics_dt_s``
times (>= 500 Hz, inner attitude loop inside), then due telemetry is sent.
Vehicle time (``t_s``) is the boot time used in every time_boot_ms.
"""
from __future__ import annotations

import asyncio
import dataclasses
import logging
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from swarmctl import frames
from swarmctl.domain.wind import WindField, wind_force_enu_n
from sitl_bridge import autopilot_control as ac
from sitl_bridge import dynamics, obstacles as obstacle_paths, packets, telemetry
from sitl_bridge import flavours as fl
from sitl_bridge.clock import LockstepGate, RealtimePacer
from sitl_bridge.flavours import get_flavour
from sitl_bridge.spec import BridgeOptions, VehicleSpec, airframe_params
from sitl_bridge.transport import MemoryLink, open_udp, serve_tcp
from sitl_bridge.vehicle import Vehicle

log = logging.getLogger("sitl_bridge")


def _why(exc: OSError) -> str:
    """The OS's own words for a bind error (asyncio wraps them in a longer text)."""
    if exc.errno and exc.errno > 0:
        return os.strerror(exc.errno)
    return exc.strerror or str(exc)


@dataclass(frozen=True)
class VehicleTruth:
    """True state of one vehicle in the swarm ENU frame (body FLU)."""

    id: int
    t_s: float
    p_enu_m: np.ndarray
    v_enu_mps: np.ndarray
    r_enu_flu: np.ndarray
    omega_flu_rps: np.ndarray
    thrust_n: np.ndarray
    on_ground: bool
    armed: bool
    mode: str


@dataclass(frozen=True)
class ObstacleStates:
    ids: list
    p_enu_m: np.ndarray     # (M,3)
    v_enu_mps: np.ndarray   # (M,3)
    radius_m: np.ndarray    # (M,)


MAX_VEHICLE_ID, MAX_SYSID = 65535, 250


def check_ids(specs: Sequence[VehicleSpec]) -> None:
    """ValueError in one line unless swarm ids are unique in 1..65535 and MAVLink sysids
    unique in 1..250 within this bridge (sysids repeat only across bridge processes,
    each vehicle on its own links: a ground station tells them apart by link there)."""
    ids = [s.id for s in specs]
    bad = [i for i in ids if not (isinstance(i, int) and 1 <= i <= MAX_VEHICLE_ID)]
    if bad:
        raise ValueError(f"vehicle ids must be integers in 1..{MAX_VEHICLE_ID}: {bad}")
    if len(set(ids)) != len(ids):
        raise ValueError(f"vehicle id {sorted({i for i in ids if ids.count(i) > 1})} "
                         "used more than once")
    seen: dict[int, int] = {}
    for s in specs:
        sid = s.mavlink_sysid
        if not (isinstance(sid, int) and 1 <= sid <= MAX_SYSID):
            raise ValueError(f"vehicle {s.id}: MAVLink sysid {sid!r} is not in 1..{MAX_SYSID}"
                             + ("; set vehicles[].sysid" if s.sysid is None else ""))
        if sid in seen:
            raise ValueError(f"vehicles {seen[sid]} and {s.id} both have MAVLink sysid {sid} "
                             "in one bridge: give one another vehicles[].sysid or serve them "
                             "from separate bridges (sitl-bridge --vehicles)")
        seen[sid] = s.id


class Bridge:
    def __init__(self, vehicles: Sequence[VehicleSpec], obstacles: Sequence = (),
                 options: BridgeOptions | None = None, **option_overrides):
        self.options = dataclasses.replace(options or BridgeOptions(), **option_overrides)
        o = self.options
        o.validate()
        specs = list(vehicles)
        check_ids(specs)
        self.specs = specs
        self.obstacles = list(obstacles)
        n = len(specs)
        self.t_s = 0.0
        self.frames_done = 0
        # called after every frame's physics, before its telemetry goes out (a recorder
        # that must see every frame; the asyncio supervisor wakes less often in lockstep)
        self.frame_hooks: list = []
        self.demand = ac.DemandArrays.zeros(n)
        self.home_enu_m = np.array([s.resolved_home_enu_m(o.origin_lla) for s in specs],
                                   float).reshape(n, 3)
        self.start_enu_m = np.array([s.resolved_start_enu_m(o.origin_lla) for s in specs],
                                    float).reshape(n, 3)
        self.vehicles = [Vehicle(s, i, get_flavour(s.flavour), self) for i, s in enumerate(specs)]
        self._by_id = {v.id: v for v in self.vehicles}
        hover = np.array([s.airframe.hover_throttle_true if s.airframe.hover_throttle_true
                          else v.params[v.flavour.hover_param]
                          for s, v in zip(specs, self.vehicles)], float)
        self.hover_throttle_true = hover
        self.airframe = airframe_params(specs, hover, o.ground_z_m)
        self.n_per_throttle = self.airframe.mass_kg * dynamics.G_MPS2 / hover
        self.substeps = max(1, int(round(o.frame_s / o.physics_dt_s)))
        self.physics_dt_s = o.frame_s / self.substeps
        start = self.start_enu_m
        st = dynamics.initial_state(start, yaw_rad=np.array([s.start_yaw_enu_rad for s in specs]))
        ground = o.ground_z_m
        on_ground = np.zeros(n, bool) if ground is None else start[:, 2] <= ground + 1e-6
        self.state = dataclasses.replace(st, on_ground=on_ground)
        self.home_lla = frames.enu_to_lla(self.home_enu_m, o.origin_lla).reshape(n, 3)
        self.home_affine = telemetry.home_frame_affine(self.home_lla, o.origin_lla)
        self._home_e7mm = [(int(round(a * 1e7)), int(round(b * 1e7)), int(round(c * 1000)))
                           for a, b, c in self.home_lla]
        self.thrust_cmd_n = np.zeros(n)
        # wind (swarmctl/domain/wind.py): one gust stream per vehicle, advanced every frame
        self.wind = None if o.wind is None else WindField(o.wind, n)
        self.air_drag_nspm = (np.array(o.air_drag_nspm, float).reshape(n, 3)
                              if o.air_drag_nspm is not None else self.airframe.drag_nspm)
        self.snapshot: packets.TelemetrySnapshot | None = None
        self._gate = None
        self._pacer = None
        self._stop: asyncio.Event | None = None
        self._servers: list = []
        self._udp_links: list = []
        self._tg: asyncio.TaskGroup | None = None
        self._next_drop_report_s = o.drop_report_period_s
        self._obstacle_cache: tuple[float, ObstacleStates] | None = None

    # --- embedding API ----------------------------------------------------------
    def vehicle(self, vehicle_id: int) -> Vehicle:
        return self._by_id[vehicle_id]

    def attach_memory_link(self, vehicle_id: int) -> MemoryLink:
        v = self._by_id[vehicle_id]
        link = MemoryLink(v, self.t_s)
        v.add_link(link)
        return link

    def step(self, dt_s: float | None = None) -> None:
        """Advance ``dt_s`` (rounded to whole frames; default one frame) synchronously."""
        n = 1 if dt_s is None else max(1, int(round(dt_s / self.options.frame_s)))
        for _ in range(n):
            self._frame()

    def sever_links(self, vehicle_id: int, severed: bool = True) -> None:
        """Fault injection: cut (or restore) every MAVLink link of one vehicle, both ways."""
        for link in self._by_id[vehicle_id].links:
            link.sever(severed)

    def truth(self) -> dict[int, VehicleTruth]:
        st = self.state
        r = st.r_enu_flu
        return {v.id: VehicleTruth(v.id, self.t_s, st.p_enu_m[i].copy(), st.v_enu_mps[i].copy(),
                                   r[i].copy(), st.omega_flu_rps[i].copy(), float(st.thrust_n[i]),
                                   bool(st.on_ground[i]), v.armed, v.mode)
                for i, v in enumerate(self.vehicles)}

    def obstacle_states(self, t_s: float | None = None) -> ObstacleStates:
        """Obstacle states at ``t_s`` (default: now). The last answer is kept: the
        run's recorder and obstacle publisher ask for the same instant."""
        t = self.t_s if t_s is None else float(t_s)
        cached = self._obstacle_cache
        if cached is not None and cached[0] == t:
            return cached[1]
        p, v = obstacle_paths.obstacle_states(self.obstacles, t)
        out = ObstacleStates([o.obstacle_id for o in self.obstacles], p, v,
                             np.array([o.radius_m for o in self.obstacles], float))
        self._obstacle_cache = (t, out)
        return out

    def stats(self) -> dict:
        per = {}
        for v in self.vehicles:
            tx = v.tx_msgs_closed_links + sum(link.channel.tx_msgs for link in v.links)
            per[v.id] = {"rx_msgs": v.rx_msgs, "tx_msgs": tx,
                         "dropped": dict(v.drops), "ignored": dict(v.ignored), "dropped_total": sum(v.drops.values()),
                         "links": [l.kind for l in v.links], "mode": v.mode, "armed": v.armed}
        p, g = self._pacer, self._gate
        return {"t_s": self.t_s, "frames": self.frames_done,
                "overruns": p.overruns if p else 0, "max_lag_s": p.max_lag_s if p else 0.0,
                "mean_overrun_lag_s": (p.lag_sum_s / p.overruns) if p and p.overruns else 0.0,
                "resyncs": p.resyncs if p else 0,
                "lockstep_timeouts": g.timeouts if g else 0,
                "dropped_total": sum(x["dropped_total"] for x in per.values()),
                "vehicles": per}

    def reset_timing_stats(self) -> None:
        """Restart the overrun / lag counters (e.g. per measurement interval)."""
        if self._pacer is not None:
            p = self._pacer
            p.overruns, p.max_lag_s, p.lag_sum_s = 0, 0.0, 0.0

    def ports(self, vehicle_id: int) -> dict:
        """Actual addresses (after binding port 0) of one vehicle's links."""
        out = {}
        for link, vid in self._udp_links:
            if vid == vehicle_id and link.transport is not None:
                out["udp_local"] = link.transport.get_extra_info("sockname")[:2]
                out["udp_remote"] = link.remote
        for server, vid in self._servers:
            if vid == vehicle_id:
                out["tcp"] = server.sockets[0].getsockname()[:2]
        return out

    # --- async runtime ------------------------------------------------------------
    async def __aenter__(self) -> "Bridge":
        o = self.options
        self._stop = asyncio.Event()
        self._gate = LockstepGate(
            o.lockstep_timeout_s, o.lockstep_idle_s,
            None if o.lockstep_max_speedup is None else o.frame_s / o.lockstep_max_speedup,
        ) if o.lockstep else None
        self._pacer = None if o.lockstep else RealtimePacer(o.frame_s, o.speedup)
        try:
            await self._open_links()
        except OSError:
            await self._close_transports()
            raise
        self._tg = asyncio.TaskGroup()
        await self._tg.__aenter__()
        self._tg.create_task(self._frame_loop(None))
        return self

    async def _open_links(self) -> None:
        """Bind every vehicle's links; OSError names the vehicle, link and address."""
        for v in self.vehicles:
            ports = v.spec.resolved_ports()
            if ports.udp_local is not None or ports.udp_remote is not None:
                local = ports.udp_local or ("127.0.0.1", 0)
                try:
                    link = await open_udp(v, local, ports.udp_remote, self.t_s)
                except OSError as exc:
                    raise OSError(f"vehicle {v.id}: cannot bind UDP {local[0]}:{local[1]}: "
                                  f"{_why(exc)}") from exc
                v.add_link(link)
                self._udp_links.append((link, v.id))
            if ports.tcp_listen is not None:
                host, port = ports.tcp_listen
                try:
                    server = await serve_tcp(v, ports.tcp_listen, lambda: self.t_s)
                except OSError as exc:
                    raise OSError(f"vehicle {v.id}: cannot listen on TCP {host}:{port}: "
                                  f"{_why(exc)}") from exc
                self._servers.append((server, v.id))

    async def __aexit__(self, *exc) -> None:
        self._stop.set()
        try:
            await self._tg.__aexit__(*exc)
        finally:
            await self._close_transports()

    async def run(self, duration_s: float | None = None) -> None:
        """Serve until ``stop()`` or until vehicle time reaches ``duration_s``."""
        async with self:
            await self.run_until(duration_s)

    async def run_until(self, duration_s: float | None = None) -> None:
        """Inside ``async with bridge``: wait for ``stop()`` or vehicle time ``duration_s``."""
        while not self._stop.is_set() and (duration_s is None or self.t_s < duration_s):
            try:
                await asyncio.wait_for(self._stop.wait(), 0.05)
            except TimeoutError:
                pass

    def stop(self) -> None:
        if self._stop is not None:
            self._stop.set()

    def release_lockstep(self) -> None:
        """The clients are done (a run's end): lockstep frames stop waiting for their
        setpoints (the world idles on while they close their links)."""
        if self._gate is not None:
            self._gate.release()

    def on_setpoint(self) -> None:
        if self._gate is not None:
            self._gate.notify()

    async def _frame_loop(self, duration_s):
        while not self._stop.is_set():
            if self._gate is not None:
                await self._gate.wait(self.vehicles)
            else:
                await self._pacer.wait()
            if self._stop.is_set():
                break
            self._frame()

    async def _close_transports(self):
        for link, _ in self._udp_links:
            link.closed = True
            if link.transport is not None:
                link.transport.close()
        for server, _ in self._servers:
            server.close()
        for v in self.vehicles:
            for link in list(v.links):
                if link.kind == "tcp":
                    link.closed = True
                    link.writer.close()
        for server, _ in self._servers:
            try:
                await asyncio.wait_for(server.wait_closed(), 1.0)
            except TimeoutError:
                pass
        self._udp_links.clear()
        self._servers.clear()

    # --- one frame ------------------------------------------------------------------
    def _frame(self) -> None:
        st = self.state
        r = st.r_enu_flu
        yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
        t = self.t_s
        for i, v in enumerate(self.vehicles):
            v.update(t, st.p_enu_m[i], float(yaw[i]), bool(st.on_ground[i]))
        a = self.airframe
        thrust_cmd, euler_des, weight = ac.autopilot_commands(
            self.demand, st.p_enu_m, st.v_enu_mps, r, a.mass_kg, a.drag_nspm,
            self.n_per_throttle, a.thrust_max_n)
        a_wind = None
        if self.wind is not None:   # drag on the air-relative velocity, held for the frame
            a_wind = wind_force_enu_n(st.v_enu_mps, self.wind.w_enu_mps, self.air_drag_nspm,
                                      a.drag_nspm) / a.mass_kg[:, None]
            self.wind.step(self.options.frame_s)
        st, _torque = dynamics.step_rigid_body_n(st, thrust_cmd, euler_des, a, self.physics_dt_s,
                                                 self.substeps, accel_ext_enu_mps2=a_wind)
        self.state = st
        self.thrust_cmd_n = thrust_cmd
        self.frames_done += 1
        self.t_s = t = self.frames_done * self.options.frame_s
        for i, v in enumerate(self.vehicles):
            v.landed = bool(st.on_ground[i])
            v.after_physics(t, float(thrust_cmd[i]), float(weight[i]))
        for hook in self.frame_hooks:
            hook()
        self._send_telemetry(t)
        if t >= self._next_drop_report_s:
            self._next_drop_report_s = t + self.options.drop_report_period_s
            for v in self.vehicles:
                v.report_drops()

    def _send_telemetry(self, t) -> None:
        """Due streamed messages on every link; the snapshot only if something is due."""
        self.snapshot = None
        payloads = packets.PAYLOADS
        snap = None
        for v in self.vehicles:
            i = v.index
            for link in v.links:
                due = link.streams.due(t)
                if due:
                    if snap is None:
                        snap = self._take_snapshot()
                    ch = link.channel
                    for mid in due:
                        fast = payloads.get(mid)
                        if fast is not None:     # the high-rate telemetry: payload bytes
                            ch.encode_payload(mid, fast[0], fast[1](snap, i))
                            continue
                        msg = self._build(v, mid, snap)
                        if msg is not None:
                            link.send(msg)
                link.flush()
                link.handled_this_frame = 0

    def _take_snapshot(self) -> packets.TelemetrySnapshot:
        st = self.state
        self.snapshot = telemetry.snapshot(
            self.t_s, st.p_enu_m, st.v_enu_mps, st.q_enu_flu, st.omega_flu_rps,
            self.thrust_cmd_n / self.n_per_throttle, self.home_lla, self.home_affine,
            self.options.origin_lla)
        return self.snapshot

    def message_for(self, v: Vehicle, msg_id: int):
        """One message on request (REQUEST_MESSAGE), None if not provided."""
        snap = self._take_snapshot() if self.snapshot is None else self.snapshot
        return self._build(v, msg_id, snap)

    def _build(self, v: Vehicle, mid: int, snap):
        i, f = v.index, v.flavour
        if mid == fl.HEARTBEAT:
            return packets.heartbeat(*f.heartbeat_modes(v.mode, v.armed, v.in_failsafe),
                                     f.mav_autopilot)
        if mid == fl.ATTITUDE_QUATERNION:
            return packets.attitude_quaternion(snap, i)
        if mid == fl.GLOBAL_POSITION_INT:
            return packets.global_position_int(snap, i)
        if mid == fl.LOCAL_POSITION_NED:
            return packets.local_position_ned(snap, i)
        if mid == fl.ATTITUDE:
            return packets.attitude(snap, i)
        if mid == fl.SYS_STATUS:
            return packets.sys_status(*f.sys_status_bits(v))
        if mid == fl.EXTENDED_SYS_STATE:
            return packets.extended_sys_state(self._landed_state(v))
        if mid == fl.ATTITUDE_TARGET:
            tgt = v.target
            if tgt is None:
                return packets.attitude_target(snap.time_boot_ms, snap.floats[i][packets.F_Q], 0.0)
            return packets.attitude_target(snap.time_boot_ms, tgt.q_ned_frd, tgt.throttle)
        if mid == fl.VFR_HUD:
            return packets.vfr_hud(snap, i)
        if mid in (fl.HOME_POSITION, fl.GPS_GLOBAL_ORIGIN) and not v.ready():
            return None     # home and EKF origin are set once the estimator has a position
        if mid == fl.HOME_POSITION:
            return packets.home_position(self._home_e7mm[i], snap.time_usec)
        if mid == fl.GPS_GLOBAL_ORIGIN:
            return packets.gps_global_origin(self._home_e7mm[i], snap.time_usec)
        if mid == fl.AUTOPILOT_VERSION:
            return packets.autopilot_version(f.capabilities, f.flight_sw_version, v.id)
        return None

    @staticmethod
    def _landed_state(v: Vehicle) -> int:
        if v.landed:
            return packets.MAV_LANDED_STATE_ON_GROUND
        if v.mode in ("AUTO.TAKEOFF",) or v.takeoff_z_enu_m is not None:
            return packets.MAV_LANDED_STATE_TAKEOFF
        if v.mode in ("AUTO.LAND", "LAND"):
            return packets.MAV_LANDED_STATE_LANDING
        return packets.MAV_LANDED_STATE_IN_AIR
