"""Commands, parameters, flight actions and attitude setpoints of :class:`VehicleLink`.

A mixin so vehicle.py stays readable; it uses VehicleLink's channel, state
and waits. COMMAND_LONG is sent until its COMMAND_ACK (wall-time bounds), and
a command whose effect shows in the state is retried until done on the link's
clock (:mod:`swarmctl.link.deadline`). Commands: MAV_CMD_COMPONENT_ARM_DISARM (400),
MAV_CMD_DO_SET_MODE (176), MAV_CMD_NAV_TAKEOFF (22), MAV_CMD_NAV_LAND (21);
messages: PARAM_REQUEST_READ/PARAM_SET/PARAM_VALUE, SET_ATTITUDE_TARGET,
SETUP_SIGNING (256).
"""
from __future__ import annotations

import asyncio
import math
import time
from typing import Callable

import numpy as np

from swarmctl import frames
from swarmctl.link import packets as pk
from swarmctl.link.deadline import Deadline, pause
from swarmctl.link.errors import (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS, VehicleCommandError,
                                  VehicleConfigError, VehicleLinkError, result_name)
from swarmctl.link.flavours import SetpointSemantics, thrust_norm_from_force
from swarmctl.link.signing import is_signed
from swarmctl.link.state import VehicleState


class FlightActions:
    # --- link security (docs/security.md) ---------------------------------------------
    async def _provision_signing(self, tries: int = 3, wait_s: float = 2.0) -> None:
        """SETUP_SIGNING with our key until the autopilot's HEARTBEATs arrive signed
        with it; from then on unsigned frames are refused. VehicleLinkError if not."""
        sg = self.channel.signing
        for _ in range(tries):
            self.channel.send(pk.setup_signing(self.sysid, self.compid, sg.key,
                                               sg.next_timestamp()))
            try:
                await self._wait(lambda m: m.get_type() == "HEARTBEAT" and is_signed(m)
                                 and m.get_srcSystem() == self.sysid
                                 and m.get_srcComponent() == self.compid, wait_s)
            except TimeoutError:
                continue
            sg.allow_unsigned = False
            self._event("signing", "autopilot provisioned: its frames are signed with our key")
            return
        raise VehicleLinkError(f"sys{self.sysid}: SETUP_SIGNING sent {tries} times but no signed "
                               f"HEARTBEAT came back within {tries * wait_s:g} s (an autopilot "
                               "already holding another key refuses it unless signed with that "
                               "key; provision over a trusted link, see docs/security.md)")

    def rejected_counts(self) -> dict[str, int]:
        """What this link refused so far, by reason (non-zero counts only): frames
        from other addresses than the autopilot's, and signing rejects."""
        c = self.channel.counters
        out = {"foreign_datagrams": c.foreign_datagrams, "spoofed_frames": c.spoofed_frames}
        if self.channel.signing is not None:
            out.update(self.channel.signing.rejected)
        return {k: int(v) for k, v in out.items() if v}

    # --- commands ----------------------------------------------------------------
    async def command(self, build: Callable[[int], object], timeout_s: float = 1.0,
                      retries: int = 3) -> int:
        """Send a COMMAND_LONG (``build(confirmation)``) until its COMMAND_ACK.

        Resends with confirmation+1 on silence (bounded); IN_PROGRESS waits on.
        Returns the MAV_RESULT; raises :class:`VehicleCommandError` on no ACK.
        """
        self._need_connected()
        msg0 = build(0)
        cmd = msg0.command
        async with self._cmd_lock:
            for attempt in range(retries):
                msg = msg0 if attempt == 0 else build(attempt)
                self.channel.send(msg)
                self.counters.commands_tx += 1
                deadline = time.monotonic() + timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    try:
                        ack = await self._wait(
                            lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd
                            and m.get_srcSystem() == self.sysid, left)
                    except TimeoutError:
                        break
                    if ack.result != MAV_RESULT_IN_PROGRESS:
                        return ack.result
                    deadline = time.monotonic() + timeout_s
        raise VehicleCommandError(f"sys{self.sysid}: no COMMAND_ACK for command {cmd} after "
                                  f"{retries} tries", None, self._recent_text())

    def _recent_text(self, since: float = -math.inf) -> tuple[str, ...]:
        return tuple(txt for t, _s, txt in self.statustext if t >= since)[-5:]

    async def _until_accepted(self, what: str, build, done: Callable[[VehicleState], bool],
                              timeout_s: float, retry_interval_s: float) -> None:
        """Command until ACCEPTED and ``done(state)`` (bounded by ``timeout_s`` of
        the link's clock: vehicle time when the world is simulated in-process,
        see :mod:`swarmctl.link.deadline`). Refusals (e.g. ArduPilot 'PreArm: ...'
        / 'Need Position Estimate' STATUSTEXT while the EKF settles) are retried
        every retry_interval_s."""
        deadline = Deadline(timeout_s, self._clock)
        last = None
        while True:
            t_try = time.monotonic()
            try:
                last = await self.command(build)
            except VehicleCommandError as e:
                last = e.result
            if last == MAV_RESULT_ACCEPTED:
                try:
                    await self.wait_until(done, min(3.0, max(0.1, deadline.left_s())), what)
                    return
                except VehicleLinkError:
                    if self._lost:
                        raise
            left = deadline.left_s()
            if left <= 0:
                raise VehicleCommandError(
                    f"sys{self.sysid} ({self.flavour.name}): {what} failed within {timeout_s:g} s, "
                    f"last result {result_name(last)}; autopilot says: "
                    f"{list(self._recent_text(t_try - retry_interval_s)) or 'nothing'}",
                    last, self._recent_text())
            await pause(min(retry_interval_s, left), self._clock)

    # --- parameters ----------------------------------------------------------------
    async def read_params(self, names, timeout_s: float = 1.0, retries: int = 3) -> dict:
        """PARAM_REQUEST_READ (#20) for each name, resent for the missing ones
        (bounded). Returns {name: value} of those answered (PARAM_VALUE #22),
        decoded per the flavour/capability (PX4 ints bytewise)."""
        self._need_connected()
        names = list(dict.fromkeys(names))
        want = set(names)
        got: dict = {}

        def answer(m):
            if (m.get_type() == "PARAM_VALUE" and m.get_srcSystem() == self.sysid
                    and m.get_srcComponent() == self.compid):
                n = str(m.param_id).rstrip("\x00")
                if n in want:
                    got[n] = self.params[n]
            return want <= set(got)
        for _ in range(retries):
            for n in names:
                if n not in got:
                    self.channel.send(pk.param_request_read(self.sysid, self.compid, n))
            try:
                await self._wait(answer, timeout_s)
                break
            except TimeoutError:
                continue
        return {n: got[n] for n in names if n in got}

    async def set_param(self, name: str, value: float, param_type: int | None = None,
                        timeout_s: float = 1.0, retries: int = 3):
        """PARAM_SET (#23), confirmed by the echoed PARAM_VALUE; returns the new
        value. The type is the one the autopilot reported (read first)."""
        self._need_connected()
        if param_type is None:
            if name not in self.param_types:
                await self.read_params([name], timeout_s, retries)
            param_type = self.param_types.get(name, pk.PARAM_TYPE_REAL32)
        wire = self.flavour.encode_param(value, param_type, self.param_bytewise)
        for _ in range(retries):
            self.channel.send(pk.param_set(self.sysid, self.compid, name, wire, param_type))
            try:
                await self._wait(lambda m: m.get_type() == "PARAM_VALUE"
                                 and m.get_srcSystem() == self.sysid
                                 and m.get_srcComponent() == self.compid
                                 and str(m.param_id).rstrip("\x00") == name
                                 and math.isclose(self.params.get(name, math.nan), value,
                                                  rel_tol=1e-6, abs_tol=1e-6), timeout_s)
                self._event("param_set", f"{name} = {value}")
                return self.params[name]
            except TimeoutError:
                continue
        raise VehicleLinkError(f"sys{self.sysid}: PARAM_SET {name}={value} not confirmed after "
                               f"{retries} tries (now {self.params.get(name)})")

    async def check_setpoint_semantics(self, allow_set: bool = False) -> SetpointSemantics:
        """Read the flavour's params and make sure SET_ATTITUDE_TARGET thrust
        means thrust. Raises :class:`VehicleConfigError` naming the param and
        the fix; with ``allow_set`` the link sets the params instead."""
        self._need_connected()
        params = await self.read_params(self.flavour.params)
        sem = self.flavour.check_semantics(params, allow_set)
        for name, value in sem.to_set.items():
            await self.set_param(name, value)
        self.semantics = sem
        self._event("semantics", f"{sem}")
        return sem

    # --- flight actions ----------------------------------------------------------
    async def arm(self, timeout_s: float = 60.0, retry_interval_s: float = 2.0) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM (400) until armed in HEARTBEAT; refusals
        retried (ArduPilot refuses until the EKF has a position, ~40 s)."""
        await self._until_accepted("arm", lambda c: pk.arm(self.sysid, self.compid, confirmation=c),
                                   lambda s: s.armed, timeout_s, retry_interval_s)

    async def disarm(self, force: bool = False, timeout_s: float = 10.0) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM param1=0 (force=21196 in flight)."""
        await self._until_accepted(
            "disarm", lambda c: pk.disarm(self.sysid, self.compid, force, c),
            lambda s: not s.armed, timeout_s, 1.0)

    async def set_mode(self, name: str, timeout_s: float = 15.0,
                       retry_interval_s: float = 1.0) -> None:
        """MAV_CMD_DO_SET_MODE (176) with the flavour's numbers; done when the
        HEARTBEAT shows the mode. Refusals retried (bounded)."""
        self._need_connected()
        name = name.upper()
        custom, p2, p3 = self.flavour.encode_mode(name)
        if self.state.mode == name:
            return
        await self._until_accepted(
            f"mode {name}", lambda c: pk.do_set_mode(self.sysid, self.compid, p2, p3, c),
            lambda s: s.mode == name, timeout_s, retry_interval_s)

    async def takeoff(self, alt_m: float, wait: bool = True, timeout_s: float = 60.0,
                      arm_timeout_s: float = 60.0) -> None:
        """MAV_CMD_NAV_TAKEOFF (22) to ``alt_m`` above home.

        ArduPilot: GUIDED, arm, takeoff (param7 above home). PX4: arm, takeoff
        (param7 AMSL = home + alt_m; the vehicle enters AUTO.TAKEOFF).
        ``wait``: until relative altitude >= 90 % of alt_m.
        """
        self._need_connected()
        if self.flavour.takeoff_mode:
            await self.set_mode(self.flavour.takeoff_mode)
        if not self.state.armed:
            await self.arm(arm_timeout_s)
        if self.flavour.name == "px4" and self.state.home_amsl_m is None:
            await self.wait_until(lambda s: s.home_amsl_m is not None, 5.0, "GLOBAL_POSITION_INT")
        p7 = self.flavour.takeoff_param7(alt_m, self.state.home_amsl_m)
        res = await self.command(lambda c: pk.nav_takeoff(self.sysid, self.compid, p7, c))
        if res != MAV_RESULT_ACCEPTED:
            raise VehicleCommandError(f"sys{self.sysid}: NAV_TAKEOFF {alt_m} m refused: "
                                      f"{result_name(res)}", res, self._recent_text())
        if wait:
            await self.wait_until(lambda s: s.rel_alt_m is not None and s.rel_alt_m >= 0.9 * alt_m,
                                  timeout_s, f"altitude {0.9 * alt_m:.1f} m")

    async def land(self, wait: bool = False, timeout_s: float = 120.0) -> None:
        """MAV_CMD_NAV_LAND (21) at the current position; falls back to the
        flavour's land mode. ``wait``: until disarmed or landed."""
        self._need_connected()
        res = await self.command(lambda c: pk.nav_land(self.sysid, self.compid, c))
        land = self.flavour.land_mode
        try:
            if res != MAV_RESULT_ACCEPTED:
                raise VehicleLinkError("NAV_LAND refused")
            await self.wait_until(lambda s: s.mode == land, 3.0, f"mode {land}")
        except VehicleLinkError:
            if self._lost:
                raise
            await self.set_mode(land)
        if wait:
            await self.wait_until(lambda s: not s.armed or s.landed_state == 1, timeout_s, "landed")

    async def hold(self, resends: int = 3, resend_interval_s: float = 0.1) -> None:
        """Hold the current position without a pilot.

        PX4: AUTO.LOITER (the navigator holds position and altitude itself).
        ArduCopter: stay in (or enter) GUIDED and send a position target at the
        current position and heading (SET_POSITION_TARGET_GLOBAL_INT): GUIDED
        flies to a position target and holds it with no timeout, and an
        attitude target later resumes attitude control without a mode change.
        Not LOITER (or ALT_HOLD/POSHOLD): they take the climb rate from the RC
        throttle stick, and with no pilot (SITL: throttle low) the vehicle
        descends, lands and disarms. BRAKE would hold too, but it cannot be
        armed in and needs a mode change to leave. The target carries no ACK,
        so it is sent ``resends`` times (the same point: idempotent)."""
        await self.set_mode(self.flavour.hold_mode)
        if not self.flavour.hold_by_position_target:
            return
        st = self.state
        if st.lla is None or st.rel_alt_m is None or st.r_enu_flu is None:
            raise VehicleLinkError(f"sys{self.sysid}: hold: no position/attitude telemetry "
                                   f"to hold at")
        r = st.r_enu_flu
        yaw_ned = math.remainder(math.pi / 2 - math.atan2(float(r[1, 0]), float(r[0, 0])),
                                 2 * math.pi)
        msg = pk.set_position_target_global_int(self.sysid, self.compid, st.lla[0], st.lla[1],
                                                st.rel_alt_m, yaw_ned)
        for k in range(max(1, resends)):
            if k:
                await asyncio.sleep(resend_interval_s)
            self.channel.send(msg)
        self._event("hold", f"position target {st.lla[0]:.7f}, {st.lla[1]:.7f}, "
                            f"{st.rel_alt_m:.2f} m above home")

    # --- attitude setpoints --------------------------------------------------------
    def send_attitude_target(self, r_enu_flu: np.ndarray | None = None,
                             q_ned_frd: np.ndarray | None = None,
                             thrust_norm: float = 0.0) -> None:
        """SET_ATTITUDE_TARGET (#82): attitude (swarm R_enu_flu or MAVLink
        quaternion) + normalized thrust, the flavour's type_mask (7). Stream
        it at > 2 Hz (PX4 offboard) and well inside GUID_TIMEOUT (ArduPilot)."""
        self._need_connected()
        q = pk.quat_ned_frd(r_enu_flu=r_enu_flu, q_ned_frd=q_ned_frd)
        ms = int((time.monotonic() - self._t0) * 1000)
        mask = self.flavour.type_mask
        self.channel.send_payload(
            *pk.set_attitude_target_payload(self.sysid, self.compid, q, thrust_norm, mask, ms),
            build=lambda: pk.set_attitude_target(self.sysid, self.compid, q, thrust_norm,
                                                 mask, ms))
        self._last_setpoint = (q, float(thrust_norm))
        self.setpoint_position_seq = self._pos_seq
        self.counters.setpoints_tx += 1

    def thrust_from_force(self, f_enu_n: np.ndarray, mass_kg: float,
                          r_des_enu_flu: np.ndarray | None = None,
                          hover_thrust: float | None = None) -> float:
        """Force (ENU, N) -> normalized thrust with the checked semantics:
        hover * (F . body_z)/(m g), body_z the current thrust axis
        (ATTITUDE_QUATERNION; the commanded one of ``r_des_enu_flu``, else F's
        direction, until telemetry arrives); angle boost pre-compensated
        where the autopilot applies it (ArduCopter ATC_ANGLE_BOOST=1).
        ``hover_thrust``: an in-flight estimate instead of the parameter."""
        if self.semantics is None:
            raise VehicleConfigError("call check_setpoint_semantics() before thrust_from_force()")
        cur = self._fields["r_enu_flu"] if self._fields is not None else None
        if cur is not None:
            bz = cur[:, 2]
        elif r_des_enu_flu is not None:
            bz = np.asarray(r_des_enu_flu, float)[:, 2]
        else:
            f = np.asarray(f_enu_n, float)
            bz = f / np.linalg.norm(f)
        return thrust_norm_from_force(f_enu_n, bz, mass_kg, self.semantics,
                                      hover_thrust=hover_thrust)

    async def enter_attitude_mode(self, r_enu_flu: np.ndarray | None = None,
                                  thrust_norm: float | None = None, rate_hz: float = 20.0,
                                  timeout_s: float = 15.0) -> None:
        """Enter the flavour's attitude-setpoint mode (PX4 OFFBOARD, ArduPilot
        GUIDED). PX4 needs a setpoint stream > 2 Hz for > 1 s first: the given
        setpoint (default level, current heading, hover thrust) is streamed for
        ``prestream_s`` of VEHICLE time (time_boot_ms: the autopilot's rule is
        on its clock, which differs from ours in lockstep or speed-up SITL) and
        during the switch. Afterwards the caller streams, at once."""
        self._need_connected()
        if r_enu_flu is None:
            r_cur = self.state.r_enu_flu
            yaw = 0.0 if r_cur is None else frames.rot_to_euler_zyx(r_cur)[2]
            r_enu_flu = frames.euler_zyx_to_rot(np.array([0.0, 0.0, yaw]))
        if thrust_norm is None:
            thrust_norm = self.semantics.hover_thrust if self.semantics else 0.5
        stop = asyncio.Event()

        async def stream():
            # One setpoint per new vehicle-time sample (so a lockstep simulator
            # advances frame by frame), at least every 1/rate_hz of wall time.
            while not stop.is_set():
                self.send_attitude_target(r_enu_flu=r_enu_flu, thrust_norm=thrust_norm)
                last = self.vehicle_time_s()
                try:
                    async with asyncio.timeout(1.0 / rate_hz):
                        # the same reading on both sides: before any timed telemetry both
                        # are None (0 != None was true at once: a loop that never yielded)
                        await self.wait_until(
                            lambda s: stop.is_set() or self.vehicle_time_s() != last,
                            1.0 / rate_hz, "next telemetry")
                except (TimeoutError, VehicleLinkError):
                    pass

        self.send_attitude_target(r_enu_flu=r_enu_flu, thrust_norm=thrust_norm)
        try:
            async with asyncio.TaskGroup() as tg:
                task = tg.create_task(stream())
                try:
                    await self._prestream(self.flavour.prestream_s, timeout_s)
                    await self.set_mode(self.flavour.attitude_mode, timeout_s)
                finally:
                    stop.set()
                await task
        except BaseExceptionGroup as group:
            # callers handle a link error, not the task group it travelled through
            link_errors = group.subgroup(VehicleLinkError)
            if link_errors is None or link_errors.exceptions != group.exceptions:
                raise
            raise link_errors.exceptions[0] from None

    async def _prestream(self, seconds: float, timeout_s: float) -> None:
        """Wait ``seconds`` of vehicle time (wall time if the vehicle sends no
        time_boot_ms), bounded by ``timeout_s`` of the link's clock."""
        if seconds <= 0:
            return
        t0_v = self.vehicle_time_s()
        if t0_v is None:
            await asyncio.sleep(seconds)
            return

        def streamed(s) -> bool:
            return (s.time_boot_ms or 0) * 1e-3 - t0_v >= seconds
        deadline = Deadline(timeout_s, self._clock)
        while not streamed(self.state) and (left := deadline.left_s()) > 0:
            try:
                await self.wait_until(streamed, min(1.0, max(0.05, left)),
                                      f"{seconds:g} s of vehicle time")
            except VehicleLinkError:
                if self._lost:
                    raise
