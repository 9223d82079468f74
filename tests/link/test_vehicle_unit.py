"""VehicleLink's own rules (swarmctl/link/vehicle.py), message by message.

A real :class:`VehicleLink` with a stand-in channel (records what is sent; the test
hands it real pymavlink messages, packed and parsed, so sysid and compid are on the
wire) and, where time matters, a clock the test sets. Rules: the link locks onto the
autopilot's HEARTBEAT (component 1, not sysid 0, not MAV_AUTOPILOT_INVALID, of the
configured sysid); only the vehicle's component 1 updates the state (a gimbal's or
another vehicle's messages do not), STATUSTEXT from any of its components is kept;
units as common.xml defines them (GLOBAL_POSITION_INT degE7 / mm / cm/s NED,
SYS_STATUS mV with UINT16_MAX unknown, TIMESYNC answered with tc1 = our ns); the link
is lost when no HEARTBEAT came for ``link_timeout_s`` of the link's clock.
"""
from __future__ import annotations

import asyncio
import math
import os
import time
import types

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from _received import SYS, ack, rx  # noqa: E402
from swarmctl import frames  # noqa: E402
from swarmctl.link import packets as pk  # noqa: E402
from swarmctl.link import vehicle as vmod  # noqa: E402
from swarmctl.link.channel import ChannelCounters  # noqa: E402
from swarmctl.link.errors import VehicleConfigError, VehicleLinkError  # noqa: E402
from swarmctl.link.flavours import get_flavour  # noqa: E402
from swarmctl.link.vehicle import DEFAULT_STREAMS_HZ, VehicleLink, _initial_fields  # noqa: E402

ORIGIN = (47.397742, 8.545594, 488.0)


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


class StandIn:
    def __init__(self, link):
        self.link = link
        self.sent: list = []
        self.signing = None
        self.counters = ChannelCounters()
        self.relock_allowed = False
        self.reply = lambda msg: []
        self.opened = self.closed = False

    async def open(self, handler):
        self.opened = True
        self.handler = handler

    async def close(self):
        self.closed = True

    def send(self, msg):
        self.sent.append(msg)
        target = (getattr(msg, "target_system", None), getattr(msg, "target_component", 1))
        if target[0] is not None and target != (self.link.sysid, 1):
            return                            # not for the autopilot: it does not answer
        for r in self.reply(msg) or ():
            asyncio.get_running_loop().call_soon(self.link._on_message, r)

    def input_pending(self):
        return "pending"

    def of(self, mtype):
        return [m for m in self.sent if m.get_type() == mtype]


def make(flavour="ardupilot", connected=True, **kw):
    kw.setdefault("sysid", SYS)
    kw.setdefault("origin_lla", ORIGIN)
    v = VehicleLink("udpout:127.0.0.1:9", **kw)
    ap = StandIn(v)
    v.channel = ap
    v._cmd_lock = asyncio.Lock()
    if connected:
        v.flavour = get_flavour(flavour)
        v._connected = True
        v._fields = _initial_fields(v.sysid, flavour)
    return v, ap


def heartbeat(v=None, mode="STABILIZE", armed=False, sysid=SYS, compid=1, autopilot=None,
              custom=None, base=None, status=4):
    fl = v.flavour if v is not None and v.flavour is not None else get_flavour("ardupilot")
    if custom is None:
        custom = fl.encode_mode(mode)[0]
    if base is None:
        base = pk.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (pk.MAV_MODE_FLAG_SAFETY_ARMED if armed
                                                       else 0)
    ap_id = fl.autopilot_id if autopilot is None else autopilot
    return rx(mav.MAVLink_heartbeat_message(2, ap_id, base, custom, status, 3), sysid, compid)


def gpi(lat=47.3978, lon=8.5457, alt_m=500.0, rel_m=12.0, vn=1.0, ve=2.0, vd=-0.5, tb=1234):
    return rx(mav.MAVLink_global_position_int_message(
        tb, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt_m * 1000)),
        int(round(rel_m * 1000)), int(vn * 100), int(ve * 100), int(vd * 100), 0))


def run(coro, timeout_s=20.0):
    async def main():
        return await asyncio.wait_for(coro, timeout_s)
    return asyncio.run(main())


# --- construction ------------------------------------------------------------------------
def test_our_identity_is_a_gcs_component_190_or_an_onboard_computer_191():
    assert VehicleLink("udpout:127.0.0.1:9").channel.source_component == 190
    assert VehicleLink("udpout:127.0.0.1:9", onboard=True).channel.source_component == 191
    v = VehicleLink("udpout:127.0.0.1:9", onboard=True, source_component=42, source_system=7)
    assert (v.channel.source_system, v.channel.source_component) == (7, 42)
    assert VehicleLink("udpout:127.0.0.1:9").channel.source_system == 255


def test_the_channel_locks_onto_the_configured_sysid_and_peer():
    v = VehicleLink("udpin:127.0.0.1:0", sysid=4, peer="127.0.0.1:14580")
    assert v.channel.lock_sysid == 4 and v.channel.peer == ("127.0.0.1", 14580)
    assert v.sysid == 4 and v.compid == 1 and v.conn_str == "udpin:127.0.0.1:0"


def test_signing_keys_and_provisioning():
    """A key signs the link; unsigned frames are refused unless provisioning (the
    autopilot has no key yet); RADIO_STATUS is taken unsigned (radios cannot sign).
    Provisioning without a key is a configuration error."""
    key = bytes(range(32))
    v = VehicleLink("udpout:127.0.0.1:9", signing_key=key)
    assert v.channel.signing is not None and v.channel.signing.allow_unsigned is False
    assert v.provision_signing is False
    v = VehicleLink("udpout:127.0.0.1:9", signing_key=key, provision_signing=True)
    assert v.channel.signing.allow_unsigned is True and v.provision_signing is True
    assert vmod.UNSIGNED_OK_MSG_IDS == {pk.MSG_RADIO_STATUS}
    with pytest.raises(VehicleConfigError, match="^provision_signing needs a signing key$"):
        VehicleLink("udpout:127.0.0.1:9", provision_signing=True)
    assert VehicleLink("udpout:127.0.0.1:9").channel.signing is None


def test_streams_default_and_are_the_links_own_copy():
    v = VehicleLink("udpout:127.0.0.1:9")
    assert v.streams_hz == DEFAULT_STREAMS_HZ and v.streams_hz is not DEFAULT_STREAMS_HZ
    v.streams_hz[33] = 1.0
    assert DEFAULT_STREAMS_HZ[33] == 50.0
    w = VehicleLink("udpout:127.0.0.1:9", streams_hz={33: 5.0}, link_timeout_s=2)
    assert w.streams_hz == {33: 5.0} and w.link_timeout_s == 2.0
    assert isinstance(w.link_timeout_s, float)


def test_no_state_before_the_first_heartbeat():
    v, _ = make(connected=False)
    with pytest.raises(VehicleLinkError, match="not connected"):
        v.state
    assert v.vehicle_time_s() is None
    assert v.input_pending() == "pending"


# --- HEARTBEAT -----------------------------------------------------------------------------
def test_the_heartbeat_sets_armed_mode_and_status():
    clock = Clock(50.0)
    v, _ = make(clock=clock)
    v._on_message(heartbeat(v, "GUIDED", armed=True, status=4))
    s = v.state
    assert (s.armed, s.mode, s.custom_mode, s.system_status) == (True, "GUIDED", 4, 4)
    assert v.counters.heartbeats_rx == 1 and s.link_age_s == 0.0
    clock.t = 52.5
    assert v.state.link_age_s == 2.5
    v._on_message(heartbeat(v, custom=4, base=pk.MAV_MODE_FLAG_SAFETY_ARMED))   # no custom flag
    assert v.state.mode == "UNKNOWN" and v.state.armed
    v._on_message(heartbeat(v, custom=9, base=1))        # LAND, disarmed
    assert v.state.mode == "LAND" and not v.state.armed and v.state.custom_mode == 9


def test_only_the_vehicles_autopilot_heartbeat_counts():
    v, _ = make()
    v._on_message(heartbeat(v, "GUIDED", sysid=4))                   # another vehicle
    v._on_message(heartbeat(v, "GUIDED", compid=154))                # our gimbal
    assert v.counters.heartbeats_rx == 0 and v.state.mode == "UNKNOWN"
    assert v._seen_hb == {(4, 1, 2, 3), (SYS, 154, 2, 3)}


def test_a_heartbeat_after_a_lost_link_regains_it():
    v, ap = make()
    v._lost = True
    ap.relock_allowed = True
    v._stalled_since_hb_s = 0.7
    v._on_message(heartbeat(v))
    assert not v._lost and ap.relock_allowed is False and not v.state.link_lost
    assert v.events[-1][1:] == ("link_regained", f"sysid {SYS}")
    assert v._stalled_since_hb_s == 0.0
    n = len(v.events)
    v._on_message(heartbeat(v))
    assert len(v.events) == n                      # only once


def test_the_first_heartbeat_creates_the_state_of_the_flavour():
    v, _ = make(connected=False)
    v.flavour = get_flavour("px4")
    v._connected = True
    v._on_message(heartbeat(v, "OFFBOARD"))
    s = v.state
    assert (s.sysid, s.flavour, s.mode, s.p_enu_m, s.time_boot_ms) == (SYS, "px4", "OFFBOARD",
                                                                       None, None)


def test_nothing_updates_the_state_before_connect():
    v, _ = make(connected=False)
    v._on_message(heartbeat(v))
    assert v._fields is None and v.counters.heartbeats_rx == 0
    assert v._seen_hb == {(SYS, 1, 2, 3)}


# --- telemetry -----------------------------------------------------------------------------
def test_global_position_int_is_the_swarm_position_velocity_and_height():
    """degE7 / mm AMSL / mm above home / cm/s NED: the ENU position from the origin, the
    velocity (east = vy, north = vx, up = -vz), lla and the height above home."""
    clock = Clock(10.0)
    v, _ = make(clock=clock)
    v._on_message(gpi(vn=1.0, ve=2.0, vd=-0.5, tb=1234))
    s = v.state
    want_p = frames.lla_to_enu_one(47.3978, 8.5457, 500.0, ORIGIN)
    assert np.allclose(s.p_enu_m, want_p, atol=1e-3)
    assert np.allclose(s.v_enu_mps, [2.0, 1.0, 0.5])
    assert s.lla == pytest.approx((47.3978, 8.5457, 500.0)) and s.rel_alt_m == 12.0
    assert s.time_boot_ms == 1234 and v.vehicle_time_s() == pytest.approx(1.234)
    assert v.position_seq == 1 and s.position_age_s == 0.0
    assert s.attitude_age_s == math.inf
    clock.t = 10.25
    assert v.state.position_age_s == 0.25


def test_a_position_without_a_fix_is_counted_invalid_and_sets_no_origin():
    v, _ = make(origin_lla=None)
    v._on_message(gpi(lat=0.0, lon=0.0))
    assert v.origin_lla is None and v.counters.invalid_telemetry == 1
    assert v.position_seq == 0 and v.state.p_enu_m is None
    v._on_message(gpi(lat=0.0, lon=8.5))                 # on the equator: a fix
    assert v.origin_lla == pytest.approx((0.0, 8.5, 500.0))
    assert v.position_seq == 1 and np.allclose(v.state.p_enu_m, 0.0, atol=1e-6)
    assert v.events[-1][1] == "origin"
    v._on_message(gpi(lat=47.0, lon=8.0))                # the origin stays the first fix
    assert v.origin_lla == pytest.approx((0.0, 8.5, 500.0))


def test_the_origin_is_taken_from_a_fix_at_longitude_zero_too():
    v, _ = make(origin_lla=None)
    v._on_message(gpi(lat=51.4779, lon=0.0))             # Greenwich
    assert v.origin_lla == pytest.approx((51.4779, 0.0, 500.0))


def test_the_attitude_quaternion_is_the_swarm_rotation_and_body_rates():
    clock = Clock(3.0)
    v, _ = make(clock=clock)
    c, s = math.cos(math.radians(15)), math.sin(math.radians(15))
    v._on_message(rx(mav.MAVLink_attitude_quaternion_message(77, c, 0, 0, s, 0.1, 0.2, 0.3)))
    st = v.state
    # NED yaw 30 deg (nose 30 deg east of north) = ENU yaw 60 deg
    assert frames.rot_to_euler_zyx(st.r_enu_flu)[2] == pytest.approx(math.radians(60))
    assert np.allclose(st.omega_flu_rps, [0.1, -0.2, -0.3])       # FRD -> FLU
    assert st.attitude_age_s == 0.0 and st.time_boot_ms == 77
    v._on_message(rx(mav.MAVLink_attitude_quaternion_message(78, 2.0, 0, 0, 0, 0, 0, 0)))
    assert v.counters.invalid_telemetry == 1
    assert frames.rot_to_euler_zyx(v.state.r_enu_flu)[2] == pytest.approx(math.radians(60))


def test_landed_state_battery_acks_and_params():
    v, _ = make()
    v._on_message(rx(mav.MAVLink_extended_sys_state_message(0, 2)))
    assert v.state.landed_state == 2
    status = [0] * 13
    status[4] = 12600                                           # voltage_battery, mV
    v._on_message(rx(mav.MAVLink_sys_status_message(*status)))
    assert v.state.battery_v == pytest.approx(12.6)
    status[4] = 65535                                           # UINT16_MAX: unknown
    v._on_message(rx(mav.MAVLink_sys_status_message(*status)))
    assert v.state.battery_v is None
    v._on_message(ack(400, 0))
    assert v.counters.acks_rx == 1
    v._on_message(rx(mav.MAVLink_param_value_message(b"GUID_OPTIONS", 8.0, 6, 10, 0)))
    assert v.params == {"GUID_OPTIONS": 8} and v.param_types == {"GUID_OPTIONS": 6}
    assert type(v.params["GUID_OPTIONS"]) is int                # INT32 (6): an int, not 8.0
    v._on_message(rx(mav.MAVLink_param_value_message(b"ANGLE_MAX", 3000.0, 4, 10, 1)))
    assert v.params["ANGLE_MAX"] == 3000 and v.param_types["ANGLE_MAX"] == 4


def test_px4_told_c_cast_decodes_int_params_as_values():
    """AUTOPILOT_VERSION said PARAM_ENCODE_C_CAST: an INT32 3 arrives as 3.0, whatever the
    flavour's default (PX4's is bytewise)."""
    v, _ = make("px4")
    v.param_bytewise = False
    v._on_message(rx(mav.MAVLink_param_value_message(b"COM_OBL_RC_ACT", 3.0, 6, 10, 0)))
    assert v.params["COM_OBL_RC_ACT"] == 3 and v.param_types["COM_OBL_RC_ACT"] == 6


def test_px4_int_params_decode_bytewise():
    v, _ = make("px4")
    v.param_bytewise = True
    wire = float(np.frombuffer(np.int32(3).tobytes(), np.float32)[0])
    v._on_message(rx(mav.MAVLink_param_value_message(b"COM_OBL_RC_ACT", wire, 6, 10, 0)))
    assert v.params["COM_OBL_RC_ACT"] == 3


def test_telemetry_from_another_component_or_vehicle_is_not_the_vehicles():
    v, _ = make()
    v._on_message(rx(mav.MAVLink_extended_sys_state_message(0, 2), SYS, 154))
    v._on_message(rx(mav.MAVLink_extended_sys_state_message(0, 2), 4, 1))
    v._on_message(rx(mav.MAVLink_global_position_int_message(
        1, 473978000, 85457000, 500000, 0, 0, 0, 0, 0), SYS, 154))
    assert v.state.landed_state is None and v.position_seq == 0


def test_statustext_of_any_of_the_vehicles_components_is_kept():
    v, _ = make()
    v._on_message(rx(mav.MAVLink_statustext_message(3, b"PreArm: Need Position Estimate")))
    v._on_message(rx(mav.MAVLink_statustext_message(6, b"gimbal ok"), SYS, 154))
    v._on_message(rx(mav.MAVLink_statustext_message(6, b"not ours"), 4, 1))
    assert [(s, t) for _t, s, t in v.statustext] == [(3, "PreArm: Need Position Estimate"),
                                                     (6, "gimbal ok")]
    assert v.counters.statustexts_rx == 2


def test_a_timesync_request_is_answered_with_our_time_and_their_ts1():
    v, ap = make()
    before = time.monotonic_ns()
    v._on_message(rx(mav.MAVLink_timesync_message(0, 123456789)))
    after = time.monotonic_ns()
    (m,) = ap.of("TIMESYNC")
    assert m.ts1 == 123456789 and before <= m.tc1 <= after
    v._on_message(rx(mav.MAVLink_timesync_message(5, 1)))       # an answer: not answered
    assert len(ap.of("TIMESYNC")) == 1


@pytest.mark.parametrize("caps, bytewise", [(16, True), (131072, False), (16 | 131072, True),
                                            (0, None), (4, None)])
def test_autopilot_version_says_how_param_ints_are_encoded(caps, bytewise):
    """MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE (16) or _C_CAST (131072); neither:
    the flavour's default stays (None)."""
    v, _ = make()
    v._on_message(rx(mav.MAVLink_autopilot_version_message(caps, 0, 0, 0, 0, [0] * 8, [0] * 8,
                                                           [0] * 8, 0, 0, 0)))
    assert v.param_bytewise is bytewise


def test_every_message_bumps_the_version_and_the_snapshot_is_cached_per_change():
    clock = Clock(1.0)
    v, _ = make(clock=clock)
    a = v.state
    assert v.state is a
    v._on_message(rx(mav.MAVLink_extended_sys_state_message(0, 1)))
    b = v.state
    assert b is not a and b.landed_state == 1
    clock.t = 1.0005                        # the same millisecond: the same snapshot
    assert v.state is b
    clock.t = 1.002
    assert v.state is not b
    v._lost = True
    assert v.state.link_lost


# --- waits -----------------------------------------------------------------------------------
def test_next_position_returns_at_once_when_a_newer_sample_is_there():
    v, _ = make()
    v._on_message(gpi())
    assert run(v.next_position(0, 0.01)) == 1


def test_next_position_waits_for_the_next_sample():
    v, _ = make()

    async def go():
        asyncio.get_running_loop().call_later(0.05, v._on_message, gpi())
        n = await v.next_position(0, 5.0)
        return n, list(v._pos_waiters)
    assert run(go()) == (1, [])


def test_next_position_times_out_as_a_link_error_and_leaves_no_waiter():
    v, _ = make()
    with pytest.raises(VehicleLinkError, match=r"^sys3: no position sample within 0.05 s$"):
        run(v.next_position(0, 0.05), timeout_s=2.0)
    assert v._pos_waiters == []


def test_next_position_is_woken_by_a_lost_link():
    v, _ = make()

    async def go():
        asyncio.get_running_loop().call_later(0.05, v._wake_waiters)
        await v.next_position(0, 5.0)
    with pytest.raises(VehicleLinkError, match="link lost"):
        run(go())


def test_wait_until_rechecks_on_every_message_and_times_out_naming_what():
    v, _ = make()
    assert run(v.wait_until(lambda s: s.mode == "UNKNOWN", 0.01)).mode == "UNKNOWN"

    async def go():
        asyncio.get_running_loop().call_later(0.05, v._on_message, heartbeat(v, "LAND"))
        return await v.wait_until(lambda s: s.mode == "LAND", 5.0)
    assert run(go()).mode == "LAND"
    with pytest.raises(VehicleLinkError, match=r"^sys3: timed out after 0.05 s waiting for "
                                               r"mode GUIDED; state "):
        run(v.wait_until(lambda s: s.mode == "GUIDED", 0.05, "mode GUIDED"))
    assert v._waiters == []


def test_waiting_for_the_lost_link_itself_ends_when_it_is_lost():
    v, _ = make()

    async def go():
        def lose():
            v._lost = True
            v._wake_waiters()
        asyncio.get_running_loop().call_later(0.05, lose)
        return await v.wait_until(lambda s: s.link_lost, 5.0)
    assert run(go()).link_lost


def test_a_predicate_that_raises_fails_its_own_waiter_only():
    v, _ = make()

    async def go():
        bad = asyncio.ensure_future(v._wait(lambda m: 1 / 0, 5.0))
        good = asyncio.ensure_future(v._wait(lambda m: m.get_type() == "HEARTBEAT", 5.0))
        await asyncio.sleep(0)
        v._on_message(heartbeat(v))
        with pytest.raises(ZeroDivisionError):
            await bad
        return (await good).get_type()
    assert run(go()) == "HEARTBEAT"


# --- lost link -------------------------------------------------------------------------------
def test_the_heartbeat_is_overdue_after_link_timeout_of_the_links_clock():
    clock = Clock(0.0)
    v, _ = make(clock=clock, link_timeout_s=3.0)
    v._on_message(heartbeat(v))
    clock.t = 3.0
    assert not v._heartbeat_overdue()                  # at the timeout: not yet
    clock.t = 3.001
    assert v._heartbeat_overdue()
    v._stalled_since_hb_s = 0.5                         # our own loop's lateness is not
    assert not v._heartbeat_overdue()                   # charged to the autopilot
    clock.t = 3.502
    assert v._heartbeat_overdue()
    v._t_resumed = 1.0                                  # resumed from a stall at t = 1 s:
    clock.t = 3.9                                       # a whole timeout from then
    assert not v._heartbeat_overdue()
    clock.t = 4.001
    assert v._heartbeat_overdue()
    v._t_resumed = 2.0
    assert not v._heartbeat_overdue()
    clock.t = 5.001
    assert v._heartbeat_overdue()
    v._lost = True
    assert not v._heartbeat_overdue()                   # lost once, not again
    v._lost = False
    v._connected = False
    assert not v._heartbeat_overdue()


def test_the_watchdog_declares_the_link_lost_once_and_tells_everyone():
    """No HEARTBEAT for 0.3 s of the link's clock: lost, counted once, the channel may
    re-lock, callbacks run (one raising does not stop the next), waiters are woken."""
    clock = Clock(0.0)
    v, ap = make(clock=clock, link_timeout_s=0.3)
    calls = []

    def broken():
        calls.append("broken")
        raise RuntimeError("callback bug")
    v.on_link_lost += [broken, lambda: calls.append("ok")]

    async def go():
        v._on_message(heartbeat(v))
        task = asyncio.ensure_future(v._watchdog_loop())
        waiter = asyncio.ensure_future(v.wait_until(lambda s: s.mode == "GUIDED", 30.0))
        await asyncio.sleep(0.3)
        assert not v._lost
        clock.t = 0.31
        with pytest.raises(VehicleLinkError, match="link lost"):
            await asyncio.wait_for(waiter, 5.0)
        await asyncio.sleep(0.5)                        # more passes: lost only once
        task.cancel()
    run(go())
    assert v._lost and ap.relock_allowed is True
    assert v.counters.link_lost_events == 1 and calls == ["broken", "ok"]
    assert v.events[-1][1:] == ("link_lost", "no HEARTBEAT for 0.3 s")


def test_a_stall_of_our_own_loop_is_not_charged_to_the_autopilot():
    """The loop blocked for 1.5 s (a starved host) while the link's timeout is 1 s: the
    watchdog, late by more than WATCHDOG_STALL_S, gives the autopilot a whole timeout
    from its return; the link is not lost."""
    v, ap = make(link_timeout_s=1.0)

    async def go():
        v._on_message(heartbeat(v))
        task = asyncio.ensure_future(v._watchdog_loop())
        await asyncio.sleep(0.05)
        time.sleep(1.5)                                 # the stall
        await asyncio.sleep(0.3)
        lost = v._lost
        task.cancel()
        return lost
    assert run(go()) is False
    assert v._stalled_since_hb_s > 1.0


def test_short_stalls_add_up_against_the_silence():
    """Passes late by 0.15 s (more than WATCHDOG_LATE_S, less than WATCHDOG_STALL_S)
    add their lateness to the time not charged to the autopilot."""
    v, ap = make(link_timeout_s=10.0)

    async def go():
        v._on_message(heartbeat(v))
        task = asyncio.ensure_future(v._watchdog_loop())
        for _ in range(3):
            await asyncio.sleep(0.05)
            time.sleep(0.35)                            # a pass 0.15 s late or more
        await asyncio.sleep(0.05)
        task.cancel()
    run(go())
    assert 0.45 <= v._stalled_since_hb_s < 1.5
    assert v._t_resumed == -math.inf


def test_a_pass_on_time_adds_no_stall():
    v, ap = make(link_timeout_s=10.0)

    async def go():
        v._on_message(heartbeat(v))
        task = asyncio.ensure_future(v._watchdog_loop())
        await asyncio.sleep(0.5)
        task.cancel()
    run(go())
    assert v._stalled_since_hb_s < 0.2


# --- connect ---------------------------------------------------------------------------------
def _autopilot(v, ap, sysid=SYS, autopilot=3, caps=None, refuse=()):
    def reply(m):
        if m.get_type() == "HEARTBEAT":
            out = [heartbeat(None, sysid=sysid, compid=154, autopilot=8),
                   heartbeat(None, sysid=0, autopilot=autopilot),
                   heartbeat(None, sysid=sysid, autopilot=8)]
            return out + [heartbeat(None, sysid=sysid, autopilot=autopilot, custom=0)]
        if m.get_type() == "COMMAND_LONG":
            if m.command == 512:
                if caps is None:
                    return [ack(512, 3, sysid)]
                return [ack(512, 0, sysid), rx(mav.MAVLink_autopilot_version_message(
                    caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0), sysid)]
            if m.command == 511 and int(m.param1) in refuse:
                return [ack(511, 4, sysid)]
            return [ack(m.command, 0, sysid)]
        return []
    ap.reply = reply


def test_connect_locks_onto_the_autopilot_heartbeat_and_asks_for_streams():
    """Among a gimbal's, a sysid-0 and a GCS's (autopilot 8) HEARTBEATs, the autopilot's
    (sysid 6, PX4) is the one: flavour px4, sysid learned; streams asked at their rates
    (interval us = 1e6 / Hz), one refused and noted; AUTOPILOT_VERSION asked for."""
    v, ap = make(connected=False, sysid=None)
    _autopilot(v, ap, sysid=6, autopilot=12, caps=16, refuse=(245,))

    async def go():
        async with v:
            return await v.connect(timeout_s=5.0)
    fl = run(go())
    assert fl.name == "px4" and v.sysid == 6 and v.flavour is fl
    assert ap.opened and ap.closed
    cmds = ap.of("COMMAND_LONG")
    intervals = {int(m.param1): m.param2 for m in cmds if m.command == 511}
    assert intervals == {mid: 1e6 / hz for mid, hz in DEFAULT_STREAMS_HZ.items()}
    assert all((m.target_system, m.target_component) == (6, 1) for m in cmds)
    assert v.stream_acks == {**{mid: 0 for mid in DEFAULT_STREAMS_HZ}, 245: 4}
    assert [e[2] for e in v.events if e[1] == "stream_refused"] == [
        "msg 245 at 2 Hz: FAILED"]
    assert [m.param1 for m in cmds if m.command == 512] == [148]
    assert v.param_bytewise is True
    assert v.events[0][1:] == ("connected", "sysid 6 flavour px4")
    assert ap.of("HEARTBEAT")                                    # we beat too


def test_connect_to_a_given_sysid_ignores_other_vehicles():
    v, ap = make(connected=False, sysid=7)
    _autopilot(v, ap, sysid=6)
    with pytest.raises(VehicleLinkError) as err:
        run(v.connect(timeout_s=0.3, request_streams=False))
    msg = str(err.value)
    assert msg.startswith("no autopilot HEARTBEAT (component 1, sysid 7) on udpout:127.0.0.1:9 "
                          "within 0.3 s; heartbeats seen: ")
    assert "sys6/comp1 type2 ap3" in msg and "sys0/comp1 type2 ap3" in msg
    assert v.flavour is None and not v._connected


def test_connect_with_nothing_heard_says_none_and_any_sysid():
    v, ap = make(connected=False, sysid=None)
    with pytest.raises(VehicleLinkError, match=r"\(component 1, any sysid\) .* within 0.2 s; "
                                               r"heartbeats seen: none$"):
        run(v.connect(timeout_s=0.2))


def test_connect_without_streams_still_learns_the_param_encoding():
    v, ap = make(connected=False, sysid=SYS)
    _autopilot(v, ap, caps=131072)
    run(v.connect(timeout_s=5.0, request_streams=False))
    assert not [m for m in ap.of("COMMAND_LONG") if m.command == 511]
    assert v.param_bytewise is False and v.stream_acks == {}


def test_the_param_encoding_is_learnt_from_the_version_that_answers_the_request():
    """REQUEST_MESSAGE AUTOPILOT_VERSION (512, param1 148): the ACK and other telemetry
    come first, the version 0.1 s later; the wait ends with the version (not with the
    first message, not at its 5 s bound)."""
    v, ap = make()

    def reply(m):
        if m.get_type() == "COMMAND_LONG" and m.command == 512:
            loop = asyncio.get_running_loop()
            loop.call_later(0.1, v._on_message, rx(mav.MAVLink_autopilot_version_message(
                131072, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0), 4))
            loop.call_later(0.2, v._on_message, rx(mav.MAVLink_autopilot_version_message(
                16, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)))
            return [ack(512, 0), rx(mav.MAVLink_extended_sys_state_message(0, 1))]
        return []
    ap.reply = reply
    run(v._learn_param_encoding(timeout_s=5.0), timeout_s=2.0)
    (m,) = ap.of("COMMAND_LONG")
    assert (m.command, m.param1, m.target_system, m.target_component) == (512, 148, SYS, 1)
    assert v.param_bytewise is True


def test_no_version_leaves_the_flavour_default_after_the_bound():
    v, ap = make()
    run(v._learn_param_encoding(timeout_s=0.1), timeout_s=2.0)
    assert v.param_bytewise is None


def test_unanswered_streams_are_none_and_noted():
    v, ap = make()
    run(v.request_streams({33: 10.0}))
    assert v.stream_acks == {33: None}
    assert v.events[-1][1:] == ("stream_refused", "msg 33 at 10 Hz: no ACK")
    assert [m.confirmation for m in ap.of("COMMAND_LONG")] == [0, 1]     # 2 tries


def test_start_twice_opens_once_and_close_ends_the_tasks():
    v, ap = make(connected=False)

    async def go():
        await v.start()
        tg = v._tg
        await v.start()
        assert v._tg is tg
        await asyncio.sleep(0.05)
        await v.close()
        assert v._tg is None and ap.closed
        return len(ap.of("HEARTBEAT"))
    assert run(go()) == 1                 # the GCS HEARTBEAT at once, then 1 Hz
    assert ap.of("HEARTBEAT")[0].type == pk.MAV_TYPE_GCS


# --- defaults and counters, one rule each (added for the surviving mutants) -----------------
def test_the_link_defaults_a_serial_baud_no_tlog_and_a_3_s_lost_link_timeout():
    """A serial link runs at 57600 baud unless told (the SiK radios' and the autopilots'
    TELEM default); no tlog is written unless a path is given; a vehicle is lost after
    3 s without HEARTBEAT (peers treat ~3-5 s of silence at 1 Hz as lost)."""
    v = VehicleLink("udpout:127.0.0.1:9")
    assert v.channel.baud == 57600 and v.channel.tlog_path is None
    assert v.link_timeout_s == 3.0
    w = VehicleLink("udpout:127.0.0.1:9", baud=921600, tlog_path="/tmp/x.tlog")
    assert w.channel.baud == 921600 and str(w.channel.tlog_path) == "/tmp/x.tlog"


def test_a_signing_link_takes_radio_status_unsigned_and_nothing_else():
    """MAVLink 2 signing: a SiK radio injects RADIO_STATUS (#109) unsigned (it has no
    key), so the autopilots accept that id unsigned; every other unsigned frame is
    refused once the link signs."""
    key = bytes(range(32))
    sg = VehicleLink("udpout:127.0.0.1:9", signing_key=key).channel.signing
    enc = mav.MAVLink(None, SYS, 1)
    radio = mav.MAVLink_radio_status_message(200, 190, 100, 5, 3, 0, 0).pack(enc)
    beat = mav.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(enc)
    assert sg.check(radio, pk.MSG_RADIO_STATUS, SYS, 68) is None
    assert sg.check(beat, pk.MSG_HEARTBEAT, SYS, 1) == "unsigned"


def test_an_onboard_computer_beats_as_one_from_the_first_heartbeat_on():
    """onboard=True: every HEARTBEAT we send (the 1 Hz loop and the one connect sends)
    is MAV_TYPE_ONBOARD_CONTROLLER (18), not GCS (6)."""
    v, ap = make(connected=False, sysid=SYS, onboard=True)
    _autopilot(v, ap)

    async def go():
        async with v:
            await v.connect(timeout_s=5.0, request_streams=False)
    run(go())
    beats = ap.of("HEARTBEAT")
    assert len(beats) >= 2 and {m.type for m in beats} == {pk.MAV_TYPE_ONBOARD_CONTROLLER}
    assert ap.handler == v._on_message                       # the channel hands us its input


def test_the_gcs_heartbeat_goes_out_at_1_hz(monkeypatch):
    """Our HEARTBEAT is sent once a second (common.xml: HEARTBEAT at 1 Hz): the loop
    sleeps 1 s between beats (asyncio.sleep of vehicle.py recorded, no wall time)."""
    v, ap = make(connected=False)
    slept = []

    async def sleep(s):
        slept.append(s)
        if len(slept) >= 2:
            raise asyncio.CancelledError
    monkeypatch.setattr(vmod, "asyncio", types.SimpleNamespace(sleep=sleep))
    with pytest.raises(asyncio.CancelledError):
        asyncio.run(v._heartbeat_loop())
    assert slept == [1.0, 1.0] and len(ap.of("HEARTBEAT")) == 2


def test_before_any_setpoint_no_position_sample_counts_as_answered():
    """The position sample number of the last setpoint starts below every sample number
    (-1): neither before the first GLOBAL_POSITION_INT (seq 0) nor after it (seq 1)
    does the link claim a setpoint answered that sample; no receive time before one."""
    v, _ = make()
    assert v.position_rx_perf_s is None
    assert v.setpoint_position_seq != v.position_seq
    v._on_message(gpi())
    assert v.setpoint_position_seq != v.position_seq == 1


def test_the_first_setpoint_is_stamped_from_the_links_start():
    """SET_ATTITUDE_TARGET time_boot_ms is the sender's ms since boot: a link made just now
    stamps its first setpoint with a few ms at most."""
    v, ap = make()
    ap.send_payload = lambda *a, build: ap.send(build())
    v.send_attitude_target(q_ned_frd=np.array([1.0, 0, 0, 0]), thrust_norm=0.5)
    assert 0 <= ap.of("SET_ATTITUDE_TARGET")[0].time_boot_ms < 5000


def test_nothing_is_sent_before_connect_and_the_error_says_so():
    """No SET_ATTITUDE_TARGET before the autopilot's HEARTBEAT was seen (connect), and no
    thrust mapping before its setpoint semantics were read."""
    v, ap = make(connected=False)
    with pytest.raises(VehicleLinkError, match=r"^call connect\(\) first$"):
        v.send_attitude_target(q_ned_frd=np.array([1.0, 0, 0, 0]), thrust_norm=0.5)
    with pytest.raises(VehicleConfigError, match="check_setpoint_semantics"):
        v.thrust_from_force(np.array([0.0, 0.0, 9.8]), 1.0)     # no semantics yet
    assert ap.sent == []


def test_statustext_and_events_keep_the_last_200():
    """Bounded memory on a chatty autopilot: the newest 200 STATUSTEXTs and events."""
    v, _ = make()
    for i in range(201):
        v._on_message(rx(mav.MAVLink_statustext_message(6, f"t{i}".encode())))
        v._event("e", f"e{i}")
    assert len(v.statustext) == 200 and v.statustext[0][2] == "t1"
    assert len(v.events) == 200 and v.events[0][2] == "e1"


def test_telemetry_survives_the_next_heartbeat_and_the_link_is_not_lost():
    """A HEARTBEAT updates armed/mode/status only: the position already received stays;
    link_lost is the bool False (not merely falsy) after a regained link."""
    v, _ = make()
    v._on_message(gpi())
    v._on_message(heartbeat(v, "GUIDED"))
    assert v.state.p_enu_m is not None and v.state.rel_alt_m == 12.0
    v._lost = True
    v._on_message(heartbeat(v, "GUIDED"))
    assert v.state.link_lost is False


def test_counters_count_every_ack_invalid_sample_position_and_heartbeat():
    """Every COMMAND_ACK, HEARTBEAT, valid GLOBAL_POSITION_INT and invalid sample (no fix,
    a non-unit quaternion) is counted; the first fix becomes the origin (event)."""
    v, _ = make(origin_lla=None)
    before = time.perf_counter()
    for _ in range(2):
        v._on_message(ack(400, 0))
        v._on_message(gpi(lat=0.0, lon=0.0))                               # no fix
        v._on_message(rx(mav.MAVLink_attitude_quaternion_message(1, 2.0, 0, 0, 0, 0, 0, 0)))
    v._on_message(gpi())
    v._on_message(gpi())
    v._on_message(heartbeat(v))
    v._on_message(heartbeat(v))
    assert v.counters.acks_rx == 2 and v.counters.invalid_telemetry == 4
    assert v.counters.heartbeats_rx == 2
    assert v.position_seq == 2
    assert before <= v.position_rx_perf_s <= time.perf_counter()
    assert v.events[-1][1:] == ("origin", f"swarm origin from first fix {v.origin_lla}")


def test_capability_bit_0_says_nothing_about_param_encoding():
    """MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT (1) alone: neither PARAM_ENCODE_BYTEWISE (16)
    nor _C_CAST (131072), the flavour default stays."""
    v, _ = make()
    v._on_message(rx(mav.MAVLink_autopilot_version_message(1, 0, 0, 0, 0, [0] * 8, [0] * 8,
                                                           [0] * 8, 0, 0, 0)))
    assert v.param_bytewise is None


def test_the_statustext_is_logged_with_its_severity(caplog):
    """The autopilot's own words (STATUSTEXT severity and text) reach the operator's log."""
    v, _ = make()
    with caplog.at_level("INFO", logger=vmod.log.name):
        v._on_message(rx(mav.MAVLink_statustext_message(3, b"PreArm: Need Position Estimate")))
        v._event("kind", "text")
    assert [r.getMessage() for r in caplog.records] == [
        f"sys{SYS} STATUSTEXT 3: PreArm: Need Position Estimate", f"sys{SYS} kind: text"]


def test_the_link_is_lost_each_time_and_a_failing_callback_is_logged(caplog):
    """Lost, regained by a HEARTBEAT, lost again: two link_lost events; the callback's
    exception is logged, not raised."""
    clock = Clock(0.0)
    v, _ = make(clock=clock, link_timeout_s=0.3)

    def broken():
        raise RuntimeError("callback bug")
    v.on_link_lost.append(broken)

    async def go():
        v._on_message(heartbeat(v))
        task = asyncio.ensure_future(v._watchdog_loop())
        for t in (1.0, 2.0):
            clock.t = t
            await v.wait_until(lambda s: s.link_lost, 5.0)
            v._on_message(heartbeat(v))
        task.cancel()
    with caplog.at_level("ERROR", logger=vmod.log.name):
        run(go())
    assert v.counters.link_lost_events == 2
    assert [r.getMessage() for r in caplog.records] == ["on_link_lost callback failed"] * 2


def test_after_a_stall_the_watchdog_still_watches():
    """A stall of our loop at link time 5 s gives the autopilot a whole timeout (1 s)
    from then; after that, silence still loses the link (the watchdog kept running)."""
    clock = Clock(0.0)
    v, _ = make(clock=clock, link_timeout_s=1.0)

    async def go():
        v._on_message(heartbeat(v))
        task = asyncio.ensure_future(v._watchdog_loop())
        await asyncio.sleep(0.05)
        clock.t = 5.0
        time.sleep(1.5)  # noqa: ASYNC251 - the stall
        await asyncio.sleep(0.3)
        assert not v._lost
        clock.t = 6.5
        await v.wait_until(lambda s: s.link_lost, 5.0)
        task.cancel()
    run(go())


def test_connect_lists_every_heartbeat_seen_comma_separated():
    """No autopilot HEARTBEAT of the sysid asked for: the error lists every HEARTBEAT seen
    (sysid/component, MAV_TYPE, MAV_AUTOPILOT), sorted, comma separated."""
    v, ap = make(connected=False, sysid=7)
    _autopilot(v, ap, sysid=6)
    with pytest.raises(VehicleLinkError, match=r"heartbeats seen: sys0/comp1 type2 ap3, "
                                               r"sys6/comp1 type2 ap3, sys6/comp1 type2 ap8, "
                                               r"sys6/comp154 type2 ap8$"):
        run(v.connect(timeout_s=0.3, request_streams=False))


def test_connect_waits_15_s_by_default_and_streams_ask_with_half_a_second_each():
    """The bounds connect uses (15 s for the autopilot HEARTBEAT; each SET_MESSAGE_INTERVAL
    0.5 s for its COMMAND_ACK, 2 tries), recorded by wrapping the link's own waits."""
    v, ap = make(connected=False, sysid=SYS)
    _autopilot(v, ap)
    waits, cmds = [], []
    wait0, command0 = v._wait, v.command

    async def wait(pred, timeout_s):
        waits.append(timeout_s)
        return await wait0(pred, timeout_s)

    async def command(build, timeout_s=1.0, retries=3):
        cmds.append((timeout_s, retries))
        return await command0(build, timeout_s, retries)
    v._wait, v.command = wait, command
    run(v.connect())
    assert waits[0] == 15.0
    assert waits[-1] == 0.5             # AUTOPILOT_VERSION: answered at once if at all
    assert cmds == [(0.5, 2)] * len(DEFAULT_STREAMS_HZ)


def test_a_wait_without_a_name_times_out_waiting_for_a_condition():
    """A wait that is not named is reported as waiting for "condition"."""
    v, _ = make()
    with pytest.raises(VehicleLinkError, match=r"waiting for condition; state"):
        run(v.wait_until(lambda s: s.mode == "GUIDED", 0.05))
