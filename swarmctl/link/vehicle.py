"""VehicleLink: the async API an agent uses to fly ONE autopilot.

Protocol behaviour follows mavlink common.xml and the PX4/ArduPilot facts in
/work/shared/protocol-notes.md; what differs per autopilot is in
:mod:`swarmctl.link.flavours`. Nothing here depends on our SITL bridge.

Usage::

    async with VehicleLink("udpin:0.0.0.0:14540", origin_lla=o) as v:
        await v.connect()
        sem = await v.check_setpoint_semantics(allow_set=False)
        await v.takeoff(10.0)
        await v.enter_attitude_mode()
        v.send_attitude_target(r_enu_flu=r, thrust_norm=v.thrust_from_force(f, m, r))
"""
from __future__ import annotations

import asyncio
import collections
import logging
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from swarmctl.link import packets as pk
from swarmctl.link.channel import Channel
from swarmctl.link.actions import FlightActions
from swarmctl.link.errors import (MAV_RESULT_ACCEPTED, VehicleCommandError, VehicleConfigError,
                                  VehicleLinkError, result_name)
from swarmctl.link.flavours import Flavour, SetpointSemantics, flavour_for_autopilot
from swarmctl.link.signing import Signing
from swarmctl.link.state import VehicleState, attitude_from_quat_msg, position_from_gpi

log = logging.getLogger(__name__)
WATCHDOG_PERIOD_S = 0.2
# a watchdog pass this much later than its period means our own loop was stalled
WATCHDOG_STALL_S = 1.0
# lateness above this (shorter stalls of a loaded host) is not charged to the autopilot
WATCHDOG_LATE_S = 0.1

__all__ = ["VehicleLink", "VehicleLinkError", "VehicleCommandError", "VehicleConfigError",
           "VehicleState", "DEFAULT_STREAMS_HZ"]

DEFAULT_STREAMS_HZ: dict[int, float] = {
    pk.MSG_GLOBAL_POSITION_INT: 50.0, pk.MSG_ATTITUDE_QUATERNION: 50.0,
    pk.MSG_LOCAL_POSITION_NED: 10.0, pk.MSG_HEARTBEAT: 1.0, pk.MSG_SYS_STATUS: 2.0,
    pk.MSG_EXTENDED_SYS_STATE: 2.0,
}


@dataclass
class LinkCounters:
    heartbeats_rx: int = 0
    setpoints_tx: int = 0
    commands_tx: int = 0
    acks_rx: int = 0
    statustexts_rx: int = 0
    link_lost_events: int = 0
    invalid_telemetry: int = 0   # GPI without a fix (lat=lon=0), broken quaternions


# Taken unsigned on a signing link, as the autopilots do: radios cannot sign RADIO_STATUS.
UNSIGNED_OK_MSG_IDS = frozenset({pk.MSG_RADIO_STATUS})


_TELEMETRY_FIELDS = ("landed_state", "p_enu_m", "v_enu_mps", "lla", "rel_alt_m", "r_enu_flu",
                     "omega_flu_rps", "battery_v", "time_boot_ms")


def _initial_fields(sysid: int, flavour: str) -> dict:
    return {"sysid": sysid, "flavour": flavour, "armed": False, "mode": "UNKNOWN",
            "custom_mode": 0, "system_status": 0, **dict.fromkeys(_TELEMETRY_FIELDS)}


class VehicleLink(FlightActions):
    """One autopilot over one :class:`Channel`.

    ``sysid=None`` locks onto the first autopilot HEARTBEAT (component 1).
    ``origin_lla`` is the swarm origin (lat_deg, lon_deg, alt_m AMSL);
    ``None`` takes the vehicle's first GLOBAL_POSITION_INT (single-vehicle use).
    We are ``source_system``/``source_component`` (default 255/190, a GCS;
    ``onboard=True``: HEARTBEAT type ONBOARD_CONTROLLER from component 191).
    ``peer`` (udpin only, ``HOST:PORT``): the autopilot's address, else the
    channel locks to the first one that sends an autopilot HEARTBEAT of ``sysid``.
    ``signing_key`` (32 bytes): MAVLink 2 signing on this link (everything sent is
    signed, unsigned or badly signed frames are dropped and counted);
    ``provision_signing``: first give the key to the autopilot (SETUP_SIGNING).
    """

    def __init__(self, conn_str: str, *, sysid: int | None = None,
                 origin_lla: tuple[float, float, float] | None = None, baud: int = 57600,
                 source_system: int = 255, source_component: int | None = None,
                 onboard: bool = False, tlog_path=None,
                 streams_hz: dict[int, float] | None = None,
                 link_timeout_s: float = 3.0,
                 clock: Callable[[], float] = time.monotonic,
                 peer: str | None = None, signing_key: bytes | None = None,
                 provision_signing: bool = False) -> None:
        if source_component is None:   # MAV_COMP_ID_ONBOARD_COMPUTER / _MISSIONPLANNER
            source_component = 191 if onboard else 190
        signing = None
        if signing_key is not None:
            signing = Signing(signing_key, accept_unsigned=UNSIGNED_OK_MSG_IDS.__contains__)
            signing.allow_unsigned = bool(provision_signing)
        elif provision_signing:
            raise VehicleConfigError("provision_signing needs a signing key")
        self.provision_signing = bool(provision_signing)
        self.channel = Channel(conn_str, baud=baud, source_system=source_system,
                               source_component=source_component, tlog_path=tlog_path,
                               peer=peer, lock_sysid=sysid, signing=signing)
        self.conn_str = conn_str
        self.sysid = sysid
        self.compid = 1
        self.origin_lla = origin_lla
        self.onboard = onboard
        self.streams_hz = dict(DEFAULT_STREAMS_HZ if streams_hz is None else streams_hz)
        self.link_timeout_s = float(link_timeout_s)
        # Seconds clock of the link's ages and lost-link timeout: wall time for a real
        # autopilot; a simulator's own time when the whole world is simulated in-process
        # (a loaded host then slows the world, not the link's patience).
        self._clock = clock
        self.flavour: Flavour | None = None
        self.semantics: SetpointSemantics | None = None
        self.param_bytewise: bool | None = None     # from AUTOPILOT_VERSION if sent
        self.params: dict[str, float | int] = {}
        self.param_types: dict[str, int] = {}
        self.stream_acks: dict[int, int | None] = {}
        self.statustext: collections.deque = collections.deque(maxlen=200)  # (t, sev, text)
        self.events: collections.deque = collections.deque(maxlen=200)      # (t, kind, text)
        self.counters = LinkCounters()
        self.on_link_lost: list[Callable[[], None]] = []
        # The latest value of every VehicleState field, updated in place per
        # message; ``state`` builds the frozen snapshot from it on demand.
        self._fields: dict | None = None
        self._version = 0                   # bumped on every change of _fields
        self._pos_seq = 0                   # valid GLOBAL_POSITION_INT samples so far
        self.setpoint_position_seq = -1     # position_seq when the last setpoint went out
        self.position_rx_perf_s: float | None = None   # wall (perf_counter) of the latest one
        self._pos_waiters: list[asyncio.Future] = []
        self._t_hb = self._t_pos = self._t_att = -math.inf
        self._lost = False
        self._t_resumed = -math.inf         # when our loop last came back from a stall
        self._stalled_since_hb_s = 0.0      # our loop's lateness since the last HEARTBEAT
        self._t0 = time.monotonic()
        self._last_setpoint: tuple[np.ndarray, float] | None = None
        self._waiters: list[tuple[Callable, asyncio.Future]] = []
        self._seen_hb: set[tuple[int, int, int, int]] = set()
        self._cmd_lock: asyncio.Lock | None = None
        self._tg: asyncio.TaskGroup | None = None
        self._tasks: list[asyncio.Task] = []
        self._connected = False
        self._snapshot_key = None
        self._snapshot = None

    # --- lifecycle --------------------------------------------------------------
    async def __aenter__(self) -> "VehicleLink":
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    async def start(self) -> None:
        """Open the channel and start the background tasks (TaskGroup):
        GCS HEARTBEAT at 1 Hz and the lost-link watchdog."""
        if self._tg is not None:
            return
        self._cmd_lock = asyncio.Lock()
        await self.channel.open(self._on_message)
        self._tg = asyncio.TaskGroup()
        await self._tg.__aenter__()
        self._tasks = [self._tg.create_task(self._heartbeat_loop()),
                       self._tg.create_task(self._watchdog_loop())]

    async def close(self) -> None:
        """Stop the background tasks, close the channel (and tlog)."""
        if self._tg is not None:
            for t in self._tasks:
                t.cancel()
            try:
                await self._tg.__aexit__(None, None, None)
            finally:
                self._tg = None
        await self.channel.close()

    async def connect(self, timeout_s: float = 15.0, request_streams: bool = True) -> Flavour:
        """Wait for the autopilot HEARTBEAT, pick the flavour, ask for streams.

        Accepts component 1 only (as MAVSDK and QGC do), sysid as configured
        or the first seen (never 0), and not GCS/onboard (autopilot 8) beats.
        """
        await self.start()

        def is_ap(m):
            return (m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                    and m.get_srcSystem() != 0 and m.autopilot != pk.MAV_AUTOPILOT_INVALID
                    and (self.sysid is None or m.get_srcSystem() == self.sysid))
        try:
            hb = await self._wait(is_ap, timeout_s)
        except TimeoutError:
            seen = ", ".join(f"sys{s}/comp{c} type{t} ap{a}" for s, c, t, a in sorted(self._seen_hb))
            want = f"sysid {self.sysid}" if self.sysid else "any sysid"
            raise VehicleLinkError(
                f"no autopilot HEARTBEAT (component 1, {want}) on {self.conn_str} within "
                f"{timeout_s:g} s; heartbeats seen: {seen or 'none'}") from None
        self.sysid = hb.get_srcSystem()
        self.flavour = flavour_for_autopilot(hb.autopilot)
        self._connected = True
        self._on_heartbeat(hb)
        self.channel.send(pk.heartbeat(self.onboard))
        self._event("connected", f"sysid {self.sysid} flavour {self.flavour.name}")
        if self.provision_signing:
            await self._provision_signing()
        if request_streams:
            await self.request_streams()
        await self._learn_param_encoding()
        return self.flavour

    # --- state ------------------------------------------------------------------
    @property
    def state(self) -> VehicleState:
        """Snapshot in the swarm frame (see :class:`VehicleState`)."""
        if self._fields is None:
            raise VehicleLinkError("not connected")
        now = self._clock()
        # Waiters re-read the state on every message; one snapshot per change and
        # millisecond serves them all (ages are then at most 1 ms old).
        key = (self._version, self._lost, int(now * 1000.0))
        if self._snapshot_key != key:
            self._snapshot_key = key
            self._snapshot = VehicleState(**self._fields, link_age_s=now - self._t_hb,
                                          position_age_s=now - self._t_pos,
                                          attitude_age_s=now - self._t_att, link_lost=self._lost)
        return self._snapshot

    def vehicle_time_s(self) -> float | None:
        f = self._fields
        tb = None if f is None else f["time_boot_ms"]
        return None if tb is None else tb * 1e-3

    def input_pending(self) -> bool:
        """Datagrams from the vehicle wait unread (Channel.input_pending)."""
        return self.channel.input_pending()

    @property
    def position_seq(self) -> int:
        """How many valid position samples (GLOBAL_POSITION_INT) arrived so far."""
        return self._pos_seq

    async def next_position(self, after_seq: int, timeout_s: float) -> int:
        """Wait (bounded) for a position sample newer than number ``after_seq``;
        returns the new ``position_seq``. The whole datagram it came in (e.g.
        the ATTITUDE_QUATERNION after it) is handled before this returns.
        Raises :class:`VehicleLinkError` on timeout or lost link."""
        if self._pos_seq != after_seq:
            return self._pos_seq
        fut = asyncio.get_running_loop().create_future()
        self._pos_waiters.append(fut)
        try:
            async with asyncio.timeout(timeout_s):
                await fut
        except TimeoutError:
            raise VehicleLinkError(f"sys{self.sysid}: no position sample within "
                                   f"{timeout_s:g} s") from None
        finally:
            if fut in self._pos_waiters:
                self._pos_waiters.remove(fut)
        return self._pos_seq

    # --- message handling (runs on the loop) ------------------------------------
    def _on_message(self, m) -> None:
        t = m.get_type()
        src = m.get_srcSystem()
        if t == "HEARTBEAT":
            self._seen_hb.add((src, m.get_srcComponent(), m.type, m.autopilot))
        if self._connected and src == self.sysid:
            if t == "HEARTBEAT" and m.get_srcComponent() == self.compid:
                self._on_heartbeat(m)
            elif t == "STATUSTEXT":
                self.counters.statustexts_rx += 1
                self.statustext.append((time.monotonic(), m.severity, str(m.text)))
                log.info("sys%d STATUSTEXT %d: %s", src, m.severity, m.text)
            elif m.get_srcComponent() == self.compid:
                self._on_telemetry(t, m)
        for pred, fut in list(self._waiters):
            if not fut.done():
                try:
                    if pred(m):
                        fut.set_result(m)
                except Exception as e:  # noqa: BLE001 - a predicate bug fails its waiter
                    fut.set_exception(e)

    def _on_heartbeat(self, m) -> None:
        self.counters.heartbeats_rx += 1
        self._t_hb = self._clock()
        self._stalled_since_hb_s = 0.0
        if self._lost:
            self._lost = False
            self.channel.relock_allowed = False
            self._event("link_regained", f"sysid {self.sysid}")
        f = self._fields
        if f is None:
            f = self._fields = _initial_fields(self.sysid, self.flavour.name)
        f["armed"] = bool(m.base_mode & pk.MAV_MODE_FLAG_SAFETY_ARMED)
        f["mode"] = (self.flavour.decode_mode(m.custom_mode)
                     if m.base_mode & pk.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else "UNKNOWN")
        f["custom_mode"] = m.custom_mode
        f["system_status"] = m.system_status
        self._version += 1

    def _on_telemetry(self, t: str, m) -> None:
        f = self._fields
        self._version += 1
        tb = getattr(m, "time_boot_ms", None)
        if tb is not None:
            f["time_boot_ms"] = tb
        if t == "GLOBAL_POSITION_INT":
            if self.origin_lla is None and (m.lat or m.lon):
                self.origin_lla = (m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)
                self._event("origin", f"swarm origin from first fix {self.origin_lla}")
            pos = position_from_gpi(m, self.origin_lla) if self.origin_lla else None
            if pos is None:
                self.counters.invalid_telemetry += 1
            else:
                f["p_enu_m"], f["v_enu_mps"], f["lla"], f["rel_alt_m"] = pos
                self._t_pos = self._clock()
                self.position_rx_perf_s = time.perf_counter()
                self._pos_seq += 1
                waiters, self._pos_waiters = self._pos_waiters, []
                for fut in waiters:
                    if not fut.done():
                        fut.set_result(None)
        elif t == "ATTITUDE_QUATERNION":
            att = attitude_from_quat_msg(m)
            if att is None:
                self.counters.invalid_telemetry += 1
            else:
                f["r_enu_flu"], f["omega_flu_rps"] = att
                self._t_att = self._clock()
        elif t == "EXTENDED_SYS_STATE":
            f["landed_state"] = m.landed_state
        elif t == "SYS_STATUS":
            f["battery_v"] = m.voltage_battery * 1e-3 if m.voltage_battery != 65535 else None
        elif t == "PARAM_VALUE":
            self._on_param_value(m)
        elif t == "COMMAND_ACK":
            self.counters.acks_rx += 1
        elif t == "TIMESYNC" and m.tc1 == 0:
            self.channel.send(pk.timesync(time.monotonic_ns(), m.ts1))
        elif t == "AUTOPILOT_VERSION":
            caps = m.capabilities
            if caps & 16:  # MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                self.param_bytewise = True
            elif caps & 131072:  # MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                self.param_bytewise = False

    def _on_param_value(self, m) -> None:
        name = str(m.param_id).rstrip("\x00")
        self.param_types[name] = m.param_type
        self.params[name] = self.flavour.decode_param(m.param_value, m.param_type,
                                                      self.param_bytewise)

    async def _wait(self, pred: Callable, timeout_s: float):
        fut = asyncio.get_running_loop().create_future()
        item = (pred, fut)
        self._waiters.append(item)
        try:
            return await asyncio.wait_for(fut, timeout_s)
        finally:
            self._waiters.remove(item)

    async def wait_until(self, cond: Callable[[VehicleState], bool], timeout_s: float,
                         what: str = "condition") -> VehicleState:
        """Wait (bounded) until ``cond(state)`` holds; re-checked on every message."""
        if cond(self.state):
            return self.state
        try:
            await self._wait(lambda _m: cond(self.state), timeout_s)
        except VehicleLinkError:
            if cond(self.state):        # e.g. waiting for link_lost itself
                return self.state
            raise
        except TimeoutError:
            raise VehicleLinkError(f"sys{self.sysid}: timed out after {timeout_s:g} s "
                                   f"waiting for {what}; state {self.state}") from None
        return self.state

    def _event(self, kind: str, text: str) -> None:
        self.events.append((time.monotonic(), kind, text))
        log.info("sys%s %s: %s", self.sysid, kind, text)

    # --- background tasks ----------------------------------------------------------
    async def _heartbeat_loop(self) -> None:
        # From the start, not only once connected: on a udpout link (or to an
        # autopilot listening with udpin) the vehicle learns our address from what
        # we send, and sends nothing until then (QGC and MAVSDK also beat at once).
        while True:
            self.channel.send(pk.heartbeat(self.onboard))
            await asyncio.sleep(1.0)

    def _heartbeat_overdue(self) -> bool:
        # Time in which our own loop did not run is not charged to the autopilot.
        since = max(self._t_hb + self._stalled_since_hb_s, self._t_resumed)
        return self._connected and not self._lost and self._clock() - since > self.link_timeout_s

    async def _watchdog_loop(self) -> None:
        last_pass = time.monotonic()
        while True:
            await asyncio.sleep(WATCHDOG_PERIOD_S)
            now = time.monotonic()
            late_s = now - last_pass - WATCHDOG_PERIOD_S
            if late_s > WATCHDOG_STALL_S:
                # Our own process was stalled (a starved host): the heartbeats of that
                # time wait in the socket behind the telemetry (asyncio reads one datagram
                # per loop pass), or, when the peer shares our process, were never sent.
                # Either way the autopilot gets a whole link_timeout_s from now.
                self._t_resumed = self._clock()
            if late_s > WATCHDOG_LATE_S:
                # Shorter stalls add up: a throttled host runs us in bursts, and only the
                # time our loop ran counts against the autopilot's silence.
                self._stalled_since_hb_s += late_s
            last_pass = now
            if self._heartbeat_overdue():
                self._lost = True
                # an autopilot (or its router) restarted on another address is heard again
                self.channel.relock_allowed = True
                self.counters.link_lost_events += 1
                self._event("link_lost", f"no HEARTBEAT for {self.link_timeout_s:g} s")
                for cb in list(self.on_link_lost):
                    try:
                        cb()
                    except Exception:  # noqa: BLE001
                        log.exception("on_link_lost callback failed")
                self._wake_waiters()

    def _wake_waiters(self) -> None:
        for fut in [f for _, f in self._waiters] + self._pos_waiters:
            if not fut.done():
                fut.set_exception(VehicleLinkError(f"sys{self.sysid}: link lost"))

    def _need_connected(self) -> None:
        if not self._connected:
            raise VehicleLinkError("call connect() first")

    async def request_streams(self, streams_hz: dict[int, float] | None = None) -> dict:
        """SET_MESSAGE_INTERVAL (511) for every stream; never assume streams.
        Returns {msg_id: MAV_RESULT or None (no ACK)}; refusals are logged."""
        for msg_id, hz in (streams_hz or self.streams_hz).items():
            try:
                res = await self.command(
                    lambda c, i=msg_id, h=hz: pk.set_message_interval(self.sysid, self.compid, i, h, c),
                    timeout_s=0.5, retries=2)
            except VehicleCommandError:
                res = None
            self.stream_acks[msg_id] = res
            if res != MAV_RESULT_ACCEPTED:
                self._event("stream_refused", f"msg {msg_id} at {hz:g} Hz: {result_name(res)}")
        return dict(self.stream_acks)

    async def _learn_param_encoding(self, timeout_s: float = 0.5) -> None:
        """REQUEST_MESSAGE AUTOPILOT_VERSION (148): its capabilities say how
        PARAM_VALUE encodes ints; without an answer the flavour default holds."""
        self.channel.send(pk.request_message(self.sysid, self.compid, pk.MSG_AUTOPILOT_VERSION))
        try:
            await self._wait(lambda m: m.get_type() == "AUTOPILOT_VERSION"
                             and m.get_srcSystem() == self.sysid, timeout_s)
        except TimeoutError:
            pass
