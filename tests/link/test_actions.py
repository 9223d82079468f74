"""The link's commands, parameters and flight actions (swarmctl/link/actions.py), one
protocol rule at a time.

A real :class:`VehicleLink` whose channel is a stand-in autopilot: it records what the
link sends and answers with real pymavlink messages (packed and parsed, so ids, sysid
and compid are on the wire), handed to the link on the next loop pass as a socket would.
Rules: COMMAND_LONG resent with confirmation + 1 on silence, IN_PROGRESS waits on, only
the vehicle's COMMAND_ACK of that command counts (mavlink.io command protocol);
PARAM_REQUEST_READ / PARAM_SET confirmed by the vehicle's PARAM_VALUE; commands whose
effect shows in the HEARTBEAT retried until it shows; the ArduCopter hold target is
the current position at the current heading (SET_POSITION_TARGET_GLOBAL_INT yaw is NED:
0 north, pi/2 east).
"""
from __future__ import annotations

import asyncio
import math
import os
import types

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from _received import SYS, ack, rx  # noqa: E402
from swarmctl import frames  # noqa: E402
from swarmctl.link import packets as pk  # noqa: E402
from swarmctl.link.channel import ChannelCounters  # noqa: E402
from swarmctl.link.errors import VehicleCommandError, VehicleConfigError, VehicleLinkError  # noqa: E402
from swarmctl.link.flavours import SetpointSemantics, get_flavour  # noqa: E402
from swarmctl.link.vehicle import VehicleLink, _initial_fields  # noqa: E402

ORIGIN = (47.397742, 8.545594, 488.0)
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED, IN_PROGRESS = 0, 1, 2, 3, 4, 5


class StandIn:
    """The channel: ``reply(msg)`` (set per test) -> messages the autopilot answers with."""

    def __init__(self, link):
        self.link = link
        self.sent: list = []
        self.payloads: list = []
        self.signing = None
        self.counters = ChannelCounters()
        self.reply = lambda msg: []

    def send(self, msg):
        self.sent.append(msg)
        if (getattr(msg, "target_system", SYS), getattr(msg, "target_component", 1)) != (SYS, 1):
            return                            # not for this autopilot: it does not answer
        for r in self.reply(msg) or ():
            asyncio.get_running_loop().call_soon(self.link._on_message, r)

    def send_payload(self, msg_id, crc_extra, payload, build=None):
        self.payloads.append((msg_id, crc_extra, payload))
        self.send(build())

    def commands(self, cmd=None):
        return [m for m in self.sent if m.get_type() == "COMMAND_LONG"
                and (cmd is None or m.command == cmd)]

    def of(self, mtype):
        return [m for m in self.sent if m.get_type() == mtype]


def make(flavour="ardupilot", **kw):
    v = VehicleLink("udpout:127.0.0.1:9", sysid=SYS, origin_lla=ORIGIN, **kw)
    v.flavour = get_flavour(flavour)
    v._connected = True
    v._fields = _initial_fields(SYS, flavour)
    v._cmd_lock = asyncio.Lock()          # start() makes it; no channel is opened here
    ap = StandIn(v)
    v.channel = ap
    return v, ap


def set_fields(v, **fields):
    """Change the link's vehicle state as a received message would: the fields and the
    version its state snapshot is cached by (else a read within the same millisecond
    still sees the old snapshot)."""
    v._fields.update(fields)
    v._version += 1


def heartbeat(v, mode="STABILIZE", armed=False, sysid=SYS, compid=1):
    custom = v.flavour.encode_mode(mode)[0] if mode else 0
    base = pk.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (pk.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return rx(mav.MAVLink_heartbeat_message(2, v.flavour.autopilot_id, base, custom, 4, 3),
              sysid, compid)


def run(coro, timeout_s=20.0):
    async def main():
        return await asyncio.wait_for(coro, timeout_s)
    return asyncio.run(main())


# --- COMMAND_LONG until its ACK ----------------------------------------------------------
def test_the_vehicles_ack_of_the_command_ends_it_with_its_result():
    v, ap = make()
    ap.reply = lambda m: [ack(m.command, TEMP_REJECTED)]
    res = run(v.command(lambda c: pk.arm(SYS, 1, confirmation=c)))
    assert res == TEMP_REJECTED
    assert len(ap.commands(400)) == 1 and v.counters.commands_tx == 1


def test_acks_of_another_command_or_another_vehicle_are_not_the_answer():
    """Two tries (confirmation 0, 1), each answered only by an ACK of DO_SET_MODE and an
    ACK of the right command from sysid 4: no answer, VehicleCommandError naming the
    command and the tries, with no result."""
    v, ap = make()
    ap.reply = lambda m: [ack(176, ACCEPTED), ack(m.command, ACCEPTED, sysid=4)]
    with pytest.raises(VehicleCommandError,
                       match=r"^sys3: no COMMAND_ACK for command 400 after 2 tries$") as err:
        run(v.command(lambda c: pk.arm(SYS, 1, confirmation=c), timeout_s=0.1, retries=2))
    assert err.value.result is None
    assert [m.confirmation for m in ap.commands(400)] == [0, 1]
    assert v.counters.commands_tx == 2


def test_silence_resends_with_the_confirmation_counted_up():
    """The third try (confirmation 2) is answered: ACCEPTED after three sends."""
    v, ap = make()
    ap.reply = lambda m: [ack(m.command, ACCEPTED)] if m.confirmation == 2 else []
    res = run(v.command(lambda c: pk.arm(SYS, 1, confirmation=c), timeout_s=0.1, retries=3))
    assert res == ACCEPTED
    assert [m.confirmation for m in ap.commands(400)] == [0, 1, 2]


def test_in_progress_waits_on_with_the_timeout_restarted():
    """IN_PROGRESS at 0.3 s, ACCEPTED at 0.6 s, timeout 0.5 s: the wait restarts at the
    IN_PROGRESS (it ends at 0.8 s), so ACCEPTED is the answer to the first send."""
    v, ap = make()

    def reply(m):
        loop = asyncio.get_running_loop()
        loop.call_later(0.3, v._on_message, ack(m.command, IN_PROGRESS))
        loop.call_later(0.6, v._on_message, ack(m.command, ACCEPTED))
        return []
    ap.reply = reply
    res = run(v.command(lambda c: pk.arm(SYS, 1, confirmation=c), timeout_s=0.5, retries=2))
    assert res == ACCEPTED and len(ap.commands(400)) == 1


def test_nothing_is_commanded_before_connect():
    v, ap = make()
    v._connected = False
    for call in (v.command(lambda c: pk.arm(SYS, 1, confirmation=c)), v.read_params(["X"]),
                 v.set_param("X", 1.0), v.set_mode("GUIDED"), v.takeoff(5.0), v.land(),
                 v.check_setpoint_semantics()):
        with pytest.raises(VehicleLinkError, match="call connect"):
            run(call)
    with pytest.raises(VehicleLinkError, match="call connect"):
        v.send_attitude_target(q_ned_frd=np.array([1.0, 0, 0, 0]), thrust_norm=0.5)
    assert ap.sent == []


# --- commands whose effect shows in the state --------------------------------------------
def test_arm_refusals_are_retried_until_accepted_and_armed():
    """ArduPilot refuses twice ('PreArm: Need Position Estimate'), then accepts; the arm
    is done when the HEARTBEAT says armed."""
    v, ap = make()
    refusals = [2]

    def reply(m):
        if m.command != 400:
            return []
        if refusals[0]:
            refusals[0] -= 1
            return [rx(mav.MAVLink_statustext_message(3, b"PreArm: Need Position Estimate")),
                    ack(400, FAILED)]
        return [ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=True)]
    ap.reply = reply
    run(v.arm(timeout_s=5.0, retry_interval_s=0.01))
    assert len(ap.commands(400)) == 3 and v.state.armed
    assert all(m.param1 == 1 for m in ap.commands(400))


def test_arm_that_keeps_being_refused_fails_at_its_timeout_quoting_the_autopilot():
    v, ap = make()
    ap.reply = lambda m: [rx(mav.MAVLink_statustext_message(3, b"PreArm: Throttle too high")),
                          ack(400, FAILED)]
    with pytest.raises(VehicleCommandError) as err:
        run(v.arm(timeout_s=0.3, retry_interval_s=0.05))
    assert str(err.value).startswith(
        "sys3 (ardupilot): arm failed within 0.3 s, last result FAILED; autopilot says: "
        "['PreArm: Throttle too high'")
    assert err.value.result == FAILED
    assert len(ap.commands(400)) >= 2


def test_accepted_but_not_done_is_commanded_again_until_done():
    """ACCEPTED without the mode showing: the link waits (at least 0.1 s), then commands
    again; the second time the HEARTBEAT shows the mode."""
    v, ap = make()
    n = [0]

    def reply(m):
        n[0] += 1
        return [ack(176, ACCEPTED)] + ([heartbeat(v, "GUIDED")] if n[0] >= 2 else [])
    ap.reply = reply
    run(v.set_mode("guided", timeout_s=5.0, retry_interval_s=0.01))
    assert n[0] == 2 and v.state.mode == "GUIDED"


def test_a_lost_link_ends_the_wait_for_the_effect():
    v, ap = make()

    def reply(m):
        v._lost = True
        asyncio.get_running_loop().call_later(0.05, v._wake_waiters)
        return [ack(176, ACCEPTED)]
    ap.reply = reply
    with pytest.raises(VehicleLinkError, match="link lost"):
        run(v.set_mode("GUIDED", timeout_s=5.0, retry_interval_s=0.01))
    assert len(ap.commands(176)) == 1


def test_an_unanswered_command_is_retried_as_no_ack():
    v, ap = make()
    ap.reply = lambda m: []
    with pytest.raises(VehicleCommandError, match="last result no ACK; autopilot says: nothing"):
        run(v._until_accepted("arm", lambda c: pk.arm(SYS, 1, confirmation=c),
                              lambda s: s.armed, 0.2, 0.01), timeout_s=20)


def test_disarm_sends_param1_0_and_the_force_magic_when_forced():
    v, ap = make()
    set_fields(v, armed=True)
    ap.reply = lambda m: [ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=False)]
    run(v.disarm())
    set_fields(v, armed=True)
    run(v.disarm(force=True))
    (a, b) = ap.commands(400)
    assert (a.param1, a.param2) == (0, 0) and (b.param1, b.param2) == (0, 21196)
    assert (a.target_system, a.target_component) == (SYS, 1)
    assert not v.state.armed


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_a_refused_disarm_is_retried_after_1_s_of_the_links_clock_counting_up_confirmation():
    """On a simulated clock: FAILED, then nothing while 0.99 s pass, the retry (with
    confirmation still 0: a new command, not a resend) once 1 s passed, accepted."""
    clock = Clock()
    v, ap = make(clock=clock)
    set_fields(v, armed=True)
    n = [0]

    def reply(m):
        n[0] += 1
        if n[0] == 1:
            return [ack(400, FAILED)]
        return [ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=False)]
    ap.reply = reply

    async def go():
        task = asyncio.ensure_future(v.disarm(timeout_s=10.0))
        await asyncio.sleep(0.1)
        clock.t = 0.99
        await asyncio.sleep(0.3)
        assert len(ap.commands(400)) == 1
        clock.t = 1.0
        await asyncio.wait_for(task, 0.8)
    run(go())
    assert [m.confirmation for m in ap.commands(400)] == [0, 0] and not v.state.armed


def test_a_refused_arm_is_retried_after_2_s_of_the_links_clock():
    clock = Clock()
    v, ap = make(clock=clock)
    n = [0]

    def reply(m):
        n[0] += 1
        if n[0] == 1:
            return [ack(400, FAILED)]
        return [ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=True)]
    ap.reply = reply

    async def go():
        task = asyncio.ensure_future(v.arm(timeout_s=10.0))
        await asyncio.sleep(0.1)
        clock.t = 1.99
        await asyncio.sleep(0.3)
        assert len(ap.commands(400)) == 1
        clock.t = 2.0
        await asyncio.wait_for(task, 0.8)
    run(go())
    assert v.state.armed


def test_an_unanswered_arm_is_resent_with_confirmation_1():
    v, ap = make()
    ap.reply = lambda m: ([ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=True)]
                          if m.confirmation == 1 else [])
    run(v.arm())
    assert [m.confirmation for m in ap.commands(400)] == [0, 1]


def test_an_unanswered_disarm_is_resent_with_confirmation_1():
    v, ap = make()
    set_fields(v, armed=True)
    ap.reply = lambda m: ([ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=False)]
                          if m.confirmation == 1 else [])
    run(v.disarm())
    assert [m.confirmation for m in ap.commands(400)] == [0, 1]


def test_a_disarm_that_never_takes_names_the_disarm():
    v, ap = make()
    set_fields(v, armed=True)
    ap.reply = lambda m: [ack(400, DENIED)]
    with pytest.raises(VehicleCommandError, match=r"^sys3 \(ardupilot\): disarm failed within "
                                                  r"0.2 s, last result DENIED"):
        run(v.disarm(timeout_s=0.2))


def test_set_mode_sends_the_flavours_numbers_and_nothing_when_already_there():
    v, ap = make("px4")
    ap.reply = lambda m: [ack(176, ACCEPTED), heartbeat(v, "OFFBOARD")]
    run(v.set_mode("offboard"))
    (m,) = ap.commands(176)
    assert (m.param1, m.param2, m.param3) == (1, 6, 0)   # custom mode enabled, main 6 OFFBOARD
    run(v.set_mode("OFFBOARD"))
    assert len(ap.commands(176)) == 1


# --- take-off, land, hold ------------------------------------------------------------------
def test_ardupilot_takeoff_is_guided_arm_then_takeoff_above_home():
    v, ap = make()

    def reply(m):
        c = m.command
        if c == 176:
            return [ack(176, ACCEPTED), heartbeat(v, "GUIDED")]
        if c == 400:
            return [ack(400, ACCEPTED), heartbeat(v, "GUIDED", armed=True)]
        if c == 22:
            return [ack(22, ACCEPTED)]
        return []
    ap.reply = reply

    async def fly():
        task = asyncio.ensure_future(v.takeoff(10.0, timeout_s=5.0))
        while not ap.commands(22):
            await asyncio.sleep(0.01)
        set_fields(v, rel_alt_m=8.9)           # below 90 % of 10 m: not there yet
        v._on_message(heartbeat(v, "GUIDED", armed=True))
        await asyncio.sleep(0.05)
        assert not task.done()
        set_fields(v, rel_alt_m=9.0)           # 90 %: done
        v._on_message(heartbeat(v, "GUIDED", armed=True))
        await task
    run(fly())
    assert [m.command for m in ap.commands()] == [176, 400, 22]
    assert ap.commands(22)[0].param7 == 10.0


def test_takeoff_without_waiting_returns_after_the_ack():
    v, ap = make()
    set_fields(v, armed=True, mode="GUIDED")
    ap.reply = lambda m: [ack(m.command, ACCEPTED)]
    run(v.takeoff(10.0, wait=False))
    assert [m.command for m in ap.commands()] == [22]


def test_px4_takeoff_param7_is_amsl_home_plus_the_height():
    """PX4 has no take-off mode to set; it waits for home (GLOBAL_POSITION_INT) and sends
    param7 = home AMSL + 10 m."""
    v, ap = make("px4")
    set_fields(v, armed=True)
    ap.reply = lambda m: [ack(m.command, ACCEPTED)]

    async def fly():
        task = asyncio.ensure_future(v.takeoff(10.0, wait=False))
        await asyncio.sleep(0.05)
        assert not ap.commands()                  # waiting for home
        lat, lon, alt = ORIGIN
        v._on_message(rx(mav.MAVLink_global_position_int_message(
            1000, int(lat * 1e7), int(lon * 1e7), int((alt + 2.0) * 1000), 2000, 0, 0, 0, 0)))
        await task
    run(fly())
    (m,) = ap.commands()
    assert m.command == 22 and m.param7 == pytest.approx(488.0 + 10.0, abs=1e-3)


def test_a_refused_takeoff_raises_with_the_result():
    v, ap = make()
    set_fields(v, armed=True, mode="GUIDED")
    ap.reply = lambda m: [ack(m.command, FAILED)]
    with pytest.raises(VehicleCommandError, match=r"^sys3: NAV_TAKEOFF 10.0 m refused: FAILED$"):
        run(v.takeoff(10.0))


def test_land_accepted_shows_the_land_mode_then_waits_for_landed():
    v, ap = make()
    set_fields(v, armed=True)
    def reply(m):
        return [ack(21, ACCEPTED), heartbeat(v, "LAND", armed=True)] if m.command == 21 else []
    ap.reply = reply

    async def fly():
        task = asyncio.ensure_future(v.land(wait=True, timeout_s=5.0))
        await asyncio.sleep(0.05)
        assert not task.done()
        v._on_message(heartbeat(v, "LAND", armed=False))
        await task
    run(fly(), timeout_s=2.5)              # the mode showed at once: no 3 s fallback wait
    assert [m.command for m in ap.commands()] == [21]


def test_an_unanswered_land_is_resent_with_confirmation_1():
    v, ap = make()
    ap.reply = lambda m: ([ack(21, ACCEPTED), heartbeat(v, "LAND")]
                          if m.command == 21 and m.confirmation == 1 else [])
    run(v.land())
    assert [m.confirmation for m in ap.commands(21)] == [0, 1]


def test_land_refused_falls_back_to_the_land_mode():
    v, ap = make("px4")

    def reply(m):
        if m.command == 21:
            return [ack(21, DENIED)]
        return [ack(176, ACCEPTED), heartbeat(v, "AUTO.LAND")]
    ap.reply = reply
    run(v.land())
    assert [m.command for m in ap.commands()] == [21, 176]
    assert v.state.mode == "AUTO.LAND"


def test_land_whose_mode_does_not_show_falls_back_to_setting_it():
    """... and, not asked to wait, returns while the vehicle is still flying."""
    v, ap = make()
    set_fields(v, armed=True)
    ap.reply = lambda m: ([ack(21, ACCEPTED)] if m.command == 21
                          else [ack(176, ACCEPTED), heartbeat(v, "LAND")])

    async def fly():
        await v.land()
    run(fly())
    assert [m.command for m in ap.commands()] == [21, 176]


def test_land_on_a_lost_link_raises():
    v, ap = make()

    def reply(m):
        v._lost = True
        asyncio.get_running_loop().call_later(0.05, v._wake_waiters)
        return [ack(21, ACCEPTED)]
    ap.reply = reply
    with pytest.raises(VehicleLinkError, match="link lost"):
        run(v.land())
    assert [m.command for m in ap.commands()] == [21]


@pytest.mark.parametrize("yaw_enu_deg, yaw_ned_deg", [(90.0, 0.0), (0.0, 90.0), (30.0, 60.0),
                                                      (-100.0, -170.0), (150.0, -60.0)])
def test_ardupilot_hold_targets_the_current_position_at_the_current_heading(yaw_enu_deg,
                                                                            yaw_ned_deg):
    """GUIDED, then SET_POSITION_TARGET_GLOBAL_INT at the vehicle's position and height
    above home, heading as NED yaw = 90 deg - ENU yaw (nose north: ENU 90, NED 0),
    wrapped to (-180, 180]; sent three times (no ACK), altitude frame relative."""
    v, ap = make()
    set_fields(v, mode="GUIDED", lla=(47.3977, 8.5456, 500.0), rel_alt_m=12.0,
                     r_enu_flu=frames.euler_zyx_to_rot(np.radians([5.0, -3.0, yaw_enu_deg])))
    run(v.hold(resend_interval_s=0.0))
    targets = ap.of("SET_POSITION_TARGET_GLOBAL_INT")
    assert len(targets) == 3 and not ap.commands()
    t = targets[0]
    assert (t.target_system, t.target_component) == (SYS, 1)
    assert (t.lat_int, t.lon_int, t.alt) == (473977000, 85456000, 12.0)
    assert t.coordinate_frame == pk.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert math.degrees(t.yaw) == pytest.approx(yaw_ned_deg, abs=1e-4)
    assert v.events[-1][1] == "hold"
    assert v.events[-1][2] == "position target 47.3977000, 8.5456000, 12.00 m above home"


def test_hold_resends_at_least_once_and_waits_between_resends():
    v, ap = make()
    set_fields(v, mode="GUIDED", lla=(47.0, 8.0, 500.0), rel_alt_m=5.0,
                     r_enu_flu=np.eye(3))
    run(v.hold(resends=0))
    assert len(ap.of("SET_POSITION_TARGET_GLOBAL_INT")) == 1

    async def timed():
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        await v.hold(resends=2, resend_interval_s=0.2)
        return loop.time() - t0
    assert run(timed()) >= 0.2
    assert len(ap.of("SET_POSITION_TARGET_GLOBAL_INT")) == 3


@pytest.mark.parametrize("missing", ["lla", "rel_alt_m", "r_enu_flu"])
def test_ardupilot_hold_without_telemetry_refuses(missing):
    v, ap = make()
    set_fields(v, mode="GUIDED", lla=(47.0, 8.0, 500.0), rel_alt_m=5.0, r_enu_flu=np.eye(3))
    set_fields(v, **{missing: None})
    with pytest.raises(VehicleLinkError, match="^sys3: hold: no position/attitude telemetry"):
        run(v.hold())
    assert not ap.of("SET_POSITION_TARGET_GLOBAL_INT")


def test_px4_hold_is_auto_loiter_and_no_target():
    v, ap = make("px4")
    ap.reply = lambda m: [ack(176, ACCEPTED), heartbeat(v, "AUTO.LOITER")]
    run(v.hold())
    (m,) = ap.commands(176)
    assert (m.param2, m.param3) == (4, 3)            # AUTO (4), LOITER (3)
    assert not ap.of("SET_POSITION_TARGET_GLOBAL_INT")


# --- parameters --------------------------------------------------------------------------
def param(name, value, ptype=pk.PARAM_TYPE_REAL32, sysid=SYS, compid=1):
    return rx(mav.MAVLink_param_value_message(name.encode(), value, ptype, 10, 0), sysid, compid)


def test_read_params_resends_only_the_missing_and_keeps_the_asked_order():
    """First round: A answered, B from another component and C from another vehicle
    (neither counts); the second round asks for B and C only, and once every name is
    answered the read returns (it does not wait out the 0.5 s of a third round)."""
    v, ap = make()
    rounds = []

    def reply(m):
        name = m.param_id
        rounds.append(name)
        if len(rounds) <= 3:
            return {"A": [param("A", 1.5)], "B": [param("B", 2.0, compid=154)],
                    "C": [param("C", 3.0, sysid=4)]}[name]
        return [param(name, {"B": 2.5, "C": 3.5}[name])]
    ap.reply = reply
    got = run(v.read_params(["C", "A", "B", "A"], timeout_s=0.5, retries=3), timeout_s=0.95)
    assert list(got.items()) == [("C", 3.5), ("A", 1.5), ("B", 2.5)]
    assert rounds == ["C", "A", "B", "C", "B"]


def test_read_params_tries_three_times_by_default():
    v, ap = make()
    assert run(v.read_params(["B"], timeout_s=0.05)) == {}
    assert len(ap.of("PARAM_REQUEST_READ")) == 3
    assert all((m.target_system, m.target_component) == (SYS, 1)
               for m in ap.of("PARAM_REQUEST_READ"))


def test_read_params_returns_what_was_answered_after_its_retries():
    v, ap = make()
    ap.reply = lambda m: [param("A", 1.0)] if m.param_id == "A" else []
    got = run(v.read_params(["A", "B"], timeout_s=0.05, retries=2))
    assert got == {"A": 1.0}
    assert [m.param_id for m in ap.of("PARAM_REQUEST_READ")] == ["A", "B", "B"]


def test_set_param_reads_the_type_then_sets_and_is_confirmed_by_the_echo():
    """The type the autopilot reports (INT32 here) is the one PARAM_SET carries; ArduPilot
    encodes ints as a C cast (the float's value). Returns the echoed value."""
    v, ap = make()
    store = {"GUID_OPTIONS": 0}

    def reply(m):
        if m.get_type() == "PARAM_REQUEST_READ":
            return [param(m.param_id, store[m.param_id], pk.PARAM_TYPE_INT32)]
        store[m.param_id] = m.param_value
        return [param(m.param_id, m.param_value, m.param_type)]
    ap.reply = reply
    assert run(v.set_param("GUID_OPTIONS", 8)) == 8
    (s,) = ap.of("PARAM_SET")
    assert (s.param_id, s.param_value, s.param_type) == ("GUID_OPTIONS", 8.0, pk.PARAM_TYPE_INT32)
    assert (s.target_system, s.target_component) == (SYS, 1)
    assert v.events[-1][1:] == ("param_set", "GUID_OPTIONS = 8")
    run(v.set_param("GUID_OPTIONS", 0))             # the type is known now: no read
    assert len(ap.of("PARAM_REQUEST_READ")) == 1


def test_set_param_of_an_unknown_type_sends_real32():
    v, ap = make()
    ap.reply = lambda m: ([] if m.get_type() == "PARAM_REQUEST_READ"
                          else [param(m.param_id, m.param_value, m.param_type)])
    assert run(v.set_param("X", 0.25, timeout_s=0.05, retries=1)) == 0.25
    assert ap.of("PARAM_SET")[0].param_type == pk.PARAM_TYPE_REAL32
    assert len(ap.of("PARAM_REQUEST_READ")) == 1        # read with the same bounds


def test_set_param_tries_three_times_by_default():
    v, ap = make()
    with pytest.raises(VehicleLinkError, match="not confirmed after 3 tries"):
        run(v.set_param("X", 0.25, pk.PARAM_TYPE_REAL32, timeout_s=0.05))
    assert len(ap.of("PARAM_SET")) == 3


@pytest.mark.parametrize("bytewise, wire", [
    (True, float(np.frombuffer(np.int32(3).tobytes(), np.float32)[0])),   # PX4: the int's bytes
    (False, 3.0),                                                          # C cast: the value
])
def test_set_param_encodes_an_int_as_the_autopilot_said(bytewise, wire):
    """PX4 with AUTOPILOT_VERSION's PARAM_ENCODE_BYTEWISE (16): an INT32 travels as its
    four bytes in the float; with PARAM_ENCODE_C_CAST as the float of its value."""
    v, ap = make("px4")
    v.param_bytewise = bytewise
    ap.reply = lambda m: [param(m.param_id, m.param_value, m.param_type)]
    assert run(v.set_param("COM_OBL_RC_ACT", 3, pk.PARAM_TYPE_INT32)) == 3
    (s,) = ap.of("PARAM_SET")
    assert s.param_type == pk.PARAM_TYPE_INT32
    assert np.float32(s.param_value).tobytes() == np.float32(wire).tobytes()


def test_set_param_not_confirmed_by_a_differing_echo_or_another_source():
    """An echo of another value, or of the right value from another component, vehicle
    or parameter, does not confirm: VehicleLinkError after the retries."""
    v, ap = make()
    ap.reply = lambda m: [param("X", 0.5), param("X", 0.25, compid=154),
                          param("X", 0.25, sysid=4), param("Y", 0.25)]
    with pytest.raises(VehicleLinkError, match=r"^sys3: PARAM_SET X=0.25 not confirmed after "
                                               r"2 tries \(now 0.5\)$"):
        run(v.set_param("X", 0.25, pk.PARAM_TYPE_REAL32, timeout_s=0.05, retries=2))
    assert len(ap.of("PARAM_SET")) == 2


def test_set_param_confirms_within_a_millionth():
    v, ap = make()
    ap.reply = lambda m: [param("X", 0.2500002)]
    assert run(v.set_param("X", 0.25, pk.PARAM_TYPE_REAL32)) == pytest.approx(0.25, abs=1e-6)


AP_STORE = {"GUID_OPTIONS": (0, 6), "ATC_ANGLE_BOOST": (1, 2), "MOT_THST_HOVER": (0.39, 9),
            "GUID_TIMEOUT": (3.0, 9), "ATC_INPUT_TC": (0.15, 9), "ANGLE_MAX": (3000, 4),
            "FENCE_ENABLE": (0, 2), "FENCE_AUTOENABLE": (0, 2), "FENCE_TYPE": (7, 2),
            "FENCE_ALT_MAX": (100.0, 9)}


def test_check_setpoint_semantics_reads_the_flavours_params_and_sets_what_it_must():
    """ArduCopter with GUID_OPTIONS 0 (climb rate, not thrust) and ATC_ANGLE_BOOST 1:
    allowed to set, the link sets GUID_OPTIONS bit 3 (8) and the boost off, and keeps the
    semantics (hover 0.39 as the float32 it came in, no boost)."""
    v, ap = make()
    store = {"GUID_OPTIONS": (0, pk.PARAM_TYPE_INT32), "ATC_ANGLE_BOOST": (1, 2),   # INT8
             "MOT_THST_HOVER": (0.39, pk.PARAM_TYPE_REAL32), "GUID_TIMEOUT": (3.0, 9),
             "ATC_INPUT_TC": (0.15, 9), "ANGLE_MAX": (3000, 4), "FENCE_ENABLE": (0, 2),
             "FENCE_AUTOENABLE": (0, 2), "FENCE_TYPE": (7, 2), "FENCE_ALT_MAX": (100.0, 9)}

    def reply(m):
        if m.param_id not in store:
            return []
        if m.get_type() == "PARAM_SET":
            store[m.param_id] = (m.param_value, m.param_type)
        return [param(m.param_id, *store[m.param_id])]
    ap.reply = reply
    sem = run(v.check_setpoint_semantics(allow_set=True), timeout_s=30)
    assert v.semantics is sem
    assert sem.hover_thrust == pytest.approx(0.39, rel=1e-6) and not sem.angle_boost
    assert sem.tilt_max_rad == pytest.approx(math.radians(30.0))     # ANGLE_MAX 3000 cdeg
    assert [(m.param_id, m.param_value) for m in ap.of("PARAM_SET")] == [
        ("GUID_OPTIONS", 8.0), ("ATC_ANGLE_BOOST", 0.0)]
    assert store["GUID_OPTIONS"][0] == 8 and store["ATC_ANGLE_BOOST"][0] == 0
    assert v.events[-1][1:] == ("semantics", f"{sem}")


def test_check_setpoint_semantics_by_default_changes_nothing_and_names_the_param():
    v, ap = make()
    ap.reply = lambda m: ([param(m.param_id, *AP_STORE[m.param_id])]
                          if m.get_type() == "PARAM_REQUEST_READ" else [])
    with pytest.raises(VehicleConfigError, match="GUID_OPTIONS"):
        run(v.check_setpoint_semantics(), timeout_s=30)
    assert ap.of("PARAM_SET") == [] and v.semantics is None


# --- signing ---------------------------------------------------------------------------------
def _signing():
    return types.SimpleNamespace(key=bytes(range(32)), next_timestamp=lambda: 77,
                                 allow_unsigned=True, rejected={"bad_signature": 2, "replay": 0})


def test_signing_is_provisioned_when_a_signed_heartbeat_comes_back():
    """SETUP_SIGNING answered first by unsigned HEARTBEATs and a signed one from another
    component, then by a signed HEARTBEAT of the autopilot: two sends, unsigned refused
    from then on."""
    v, ap = make()
    ap.signing = _signing()
    n = [0]

    def reply(m):
        if m.get_type() != "SETUP_SIGNING":
            return []
        n[0] += 1
        if n[0] == 1:
            return [heartbeat(v), rx(mav.MAVLink_heartbeat_message(2, 3, 1, 0, 4, 3), SYS, 154,
                                      key=ap.signing.key),
                    rx(mav.MAVLink_heartbeat_message(2, 3, 1, 0, 4, 3), 4, 1, key=ap.signing.key)]
        return [rx(mav.MAVLink_heartbeat_message(2, 3, 1, 0, 4, 3), key=ap.signing.key)]
    ap.reply = reply
    run(v._provision_signing(tries=3, wait_s=0.1))
    sent = ap.of("SETUP_SIGNING")
    assert len(sent) == 2 and ap.signing.allow_unsigned is False
    assert (sent[0].target_system, sent[0].target_component) == (SYS, 1)
    assert bytes(sent[0].secret_key) == bytes(range(32)) and sent[0].initial_timestamp == 77
    assert v.events[-1][1:] == ("signing",
                                "autopilot provisioned: its frames are signed with our key")


def test_signing_is_offered_three_times_by_default():
    v, ap = make()
    ap.signing = _signing()
    with pytest.raises(VehicleLinkError, match=r"sent 3 times .* within 0.15 s"):
        run(v._provision_signing(wait_s=0.05), timeout_s=3.0)
    assert len(ap.of("SETUP_SIGNING")) == 3


def test_signing_not_taken_up_raises_after_its_tries():
    v, ap = make()
    ap.signing = _signing()
    ap.reply = lambda m: [heartbeat(v)]
    with pytest.raises(VehicleLinkError, match=r"^sys3: SETUP_SIGNING sent 2 times but no signed "
                                               r"HEARTBEAT came back within 0.1 s"):
        run(v._provision_signing(tries=2, wait_s=0.05), timeout_s=3.0)
    assert len(ap.of("SETUP_SIGNING")) == 2 and ap.signing.allow_unsigned


def test_rejected_counts_name_only_what_was_refused():
    v, ap = make()
    assert v.rejected_counts() == {}
    ap.counters.foreign_datagrams = 2
    assert v.rejected_counts() == {"foreign_datagrams": 2}
    ap.counters.spoofed_frames = 1
    ap.signing = _signing()
    assert v.rejected_counts() == {"foreign_datagrams": 2, "spoofed_frames": 1,
                                   "bad_signature": 2}


# --- attitude setpoints ----------------------------------------------------------------------
def test_an_attitude_setpoint_carries_the_flavours_mask_and_is_counted():
    v, ap = make()
    v._t0 -= 3.0                                 # time_boot_ms ~3000: in the payload too
    v._pos_seq = 7
    q = np.array([0.5, 0.5, 0.5, 0.5])
    v.send_attitude_target(q_ned_frd=q, thrust_norm=0.4)
    (m,) = ap.of("SET_ATTITUDE_TARGET")
    assert (m.target_system, m.target_component, m.type_mask) == (SYS, 1, 7)
    assert list(m.q) == pytest.approx(q) and m.thrust == pytest.approx(0.4)
    mid, extra, payload = ap.payloads[0]
    assert (mid, extra) == (82, mav.MAVLink_set_attitude_target_message.crc_extra)
    assert payload == m.pack(mav.MAVLink(None, 255, 190))[10:-2].ljust(len(payload), b"\0")
    assert v.counters.setpoints_tx == 1 and v.setpoint_position_seq == 7
    assert list(v._last_setpoint[0]) == pytest.approx(q) and v._last_setpoint[1] == 0.4
    # the swarm attitude: level, nose east (ENU yaw 0) is NED yaw +90 deg
    v.send_attitude_target(r_enu_flu=np.eye(3), thrust_norm=0.5)
    m = ap.of("SET_ATTITUDE_TARGET")[1]
    assert list(m.q) == pytest.approx([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    assert v.counters.setpoints_tx == 2


def test_setpoint_time_stamps_are_milliseconds_since_the_link_started():
    v, ap = make()
    v._t0 -= 100.0                               # the link started 100 s ago
    v.send_attitude_target(q_ned_frd=np.array([1.0, 0, 0, 0]), thrust_norm=0.5)
    assert 100000 <= ap.of("SET_ATTITUDE_TARGET")[0].time_boot_ms < 100050


def _tilted(deg):
    return frames.euler_zyx_to_rot(np.radians([deg, 0.0, 0.0]))


def test_thrust_from_force_uses_the_current_thrust_axis_then_the_commanded_then_the_force():
    """hover * (F . body_z) / (m g), m = 1 kg, hover 0.5, F = g (0, 0.6, 0.8) (|F| = m g,
    g the standard 9.80665 m/s^2):
    with no attitude at all, F's own axis: 0.5; before telemetry, the commanded axis (roll
    -30 deg: body z = (0, sin 30, cos 30)): 0.5 (0.6 * 0.5 + 0.8 cos 30) = 0.496; with
    telemetry (level), the current axis wins over the commanded one: 0.5 * 0.8 = 0.4."""
    v, ap = make()
    f = 9.80665 * np.array([0.0, 0.6, 0.8])
    with pytest.raises(VehicleConfigError, match=r"^call check_setpoint_semantics\(\) before "
                                                 r"thrust_from_force\(\)$"):
        v.thrust_from_force(f, 1.0)
    v.semantics = SetpointSemantics(hover_thrust=0.5)
    v._fields = None                                                        # no telemetry yet
    assert v.thrust_from_force(f, 1.0) == pytest.approx(0.5)
    v._fields = _initial_fields(SYS, "ardupilot")
    assert v.thrust_from_force(f, 1.0) == pytest.approx(0.5)               # F's own axis
    r_des = _tilted(-30.0)           # roll -30: body z = (0, sin30, cos30)
    want = 0.5 * (0.6 * 0.5 + 0.8 * math.cos(math.radians(30)))
    assert v.thrust_from_force(f, 1.0, r_des) == pytest.approx(want)
    set_fields(v, r_enu_flu=np.eye(3))                                      # telemetry: level
    assert v.thrust_from_force(f, 1.0, r_des) == pytest.approx(0.4)
    assert v.thrust_from_force(f, 1.0, r_des, hover_thrust=0.25) == pytest.approx(0.2)


# --- entering the attitude mode --------------------------------------------------------------
@pytest.mark.usefixtures("bounded_12s")   # a stream that stops yielding fails
def test_px4_offboard_is_entered_after_its_prestream_of_vehicle_time():
    """Every setpoint advances the stand-in's clock 100 ms (time_boot_ms): OFFBOARD is
    asked for after 1.5 s of vehicle time (15 setpoints at least), the setpoint level at
    the current heading with the hover thrust; the stream stops once the mode shows."""
    v, ap = make("px4")
    v.semantics = SetpointSemantics(hover_thrust=0.42)
    set_fields(v, r_enu_flu=frames.euler_zyx_to_rot(np.radians([10.0, 5.0, 30.0])))
    tb = [1000]

    def reply(m):
        if m.get_type() == "SET_ATTITUDE_TARGET":
            tb[0] += 100
            return [rx(mav.MAVLink_attitude_quaternion_message(tb[0], 1, 0, 0, 0, 0, 0, 0))]
        if m.get_type() == "COMMAND_LONG" and m.command == 176:
            return [ack(176, ACCEPTED), heartbeat(v, "OFFBOARD")]
        return []
    set_fields(v, time_boot_ms=tb[0])
    ap.reply = reply

    async def go():
        await v.enter_attitude_mode(rate_hz=50.0)
        n = len(ap.of("SET_ATTITUDE_TARGET"))
        await asyncio.sleep(0.1)
        return n
    n_after = run(go())
    assert len(ap.of("SET_ATTITUDE_TARGET")) == n_after            # the stream stopped
    i_mode = ap.sent.index(ap.commands(176)[0])
    before = [m for m in ap.sent[:i_mode] if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(before) >= 15
    sp = before[0]
    # level at the heading before the switch (ENU yaw 30 deg = NED yaw 60 deg)
    assert list(sp.q) == pytest.approx([math.cos(math.radians(30)), 0.0, 0.0,
                                        math.sin(math.radians(30))], abs=1e-9)
    assert sp.thrust == pytest.approx(0.42)
    assert v.state.mode == "OFFBOARD"


@pytest.mark.usefixtures("bounded_12s")   # a stream that stops yielding fails
def test_the_setpoint_stream_keeps_its_wall_rate_without_telemetry():
    """No vehicle time (nothing timed received): prestream of wall time; setpoints at
    rate_hz meanwhile, the given attitude and thrust."""
    v, ap = make("px4")
    ap.reply = lambda m: ([ack(176, ACCEPTED), heartbeat(v, "OFFBOARD")]
                          if m.get_type() == "COMMAND_LONG" else [])
    r = frames.euler_zyx_to_rot(np.radians([0.0, 0.0, 90.0]))     # nose north: NED identity
    run(v.enter_attitude_mode(r_enu_flu=r, thrust_norm=0.3, rate_hz=20.0))
    sps = ap.of("SET_ATTITUDE_TARGET")
    assert 15 <= len(sps)             # 1.5 s at 20 Hz: ~30, never fewer than half
    assert all(m.thrust == pytest.approx(0.3) for m in sps)
    assert list(sps[0].q) == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-9)


@pytest.mark.usefixtures("bounded_12s")   # a stream that stops yielding fails
def test_ardupilot_guided_needs_no_prestream_and_defaults_to_half_thrust_unchecked():
    v, ap = make()
    ap.reply = lambda m: ([ack(176, ACCEPTED), heartbeat(v, "GUIDED")]
                          if m.get_type() == "COMMAND_LONG" else [])
    run(v.enter_attitude_mode())
    assert v.state.mode == "GUIDED"
    sps = ap.of("SET_ATTITUDE_TARGET")
    assert sps and sps[0].thrust == pytest.approx(0.5)
    # no attitude telemetry: level, ENU yaw 0 (nose east) = NED yaw 90
    assert list(sps[0].q) == pytest.approx([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])


def test_a_lost_link_while_entering_is_a_link_error_not_a_task_group():
    v, ap = make()

    def reply(m):
        if m.get_type() == "COMMAND_LONG":
            v._lost = True
            asyncio.get_running_loop().call_later(0.05, v._wake_waiters)
            return [ack(176, ACCEPTED)]
        return []
    ap.reply = reply
    with pytest.raises(VehicleLinkError, match="link lost"):
        run(v.enter_attitude_mode())


def test_the_refusal_quotes_the_last_five_statustexts():
    v, ap = make()
    ap.reply = lambda m: [rx(mav.MAVLink_statustext_message(6, f"text {i}".encode()))
                          for i in range(7)] + [ack(400, FAILED)]
    with pytest.raises(VehicleCommandError) as err:
        run(v.arm(timeout_s=0.1, retry_interval_s=0.05))
    assert err.value.statustext == tuple(f"text {i}" for i in range(2, 7))


def test_entering_a_mode_that_never_shows_fails_within_its_timeout():
    v, ap = make()
    ap.reply = lambda m: [ack(176, FAILED)] if m.get_type() == "COMMAND_LONG" else []
    with pytest.raises(VehicleCommandError, match="mode GUIDED failed within 0.3 s"):
        run(v.enter_attitude_mode(timeout_s=0.3), timeout_s=5.0)


# --- the prestream, on the link's clock ------------------------------------------------------
def _prestreaming(clock=None):
    v, ap = make("px4", **({} if clock is None else {"clock": clock}))
    set_fields(v, time_boot_ms=1000)
    return v, ap


def _tick(v, tb):
    v._on_message(rx(mav.MAVLink_attitude_quaternion_message(tb, 1, 0, 0, 0, 0, 0, 0)))


@pytest.mark.parametrize("seconds, done_ms", [(1.5, 2500), (1.0, 2000)])
def test_the_prestream_ends_when_exactly_its_vehicle_time_passed(seconds, done_ms):
    """PX4 wants setpoints for more than a second before OFFBOARD: a prestream of 1.5 s
    (or 1 s) from time_boot_ms 1000 is over at 2500 (2000), not a millisecond before,
    without waiting out its bound (5 s) or sleeping its seconds of wall time."""
    v, _ = _prestreaming()

    async def go():
        task = asyncio.ensure_future(v._prestream(seconds, 5.0))
        await asyncio.sleep(0.05)
        _tick(v, done_ms - 1)
        await asyncio.sleep(0.05)
        assert not task.done()
        _tick(v, done_ms)
        await asyncio.wait_for(task, 0.5)
    run(go(), timeout_s=2.0)


def test_no_prestream_is_no_wait():
    v, ap = _prestreaming()
    run(v._prestream(0.0, 5.0), timeout_s=0.5)


def test_the_prestream_is_bounded_on_the_links_clock():
    """The link's clock passes the 3 s bound while no telemetry comes: the prestream ends
    at its next look (at most 1 s of wall time), not after 3 s of wall time."""
    clock = Clock()
    v, ap = _prestreaming(clock)

    async def go():
        task = asyncio.ensure_future(v._prestream(1.5, 3.0))
        await asyncio.sleep(0.05)
        clock.t = 3.1
        await asyncio.wait_for(task, 1.6)
    run(go(), timeout_s=2.5)


def test_the_prestream_waits_on_until_the_bound_itself():
    """0.5 s before the bound (link clock) the vehicle time has not passed: it waits on;
    exactly at the bound it ends."""
    clock = Clock()
    v, ap = _prestreaming(clock)

    async def go():
        task = asyncio.ensure_future(v._prestream(1.5, 3.0))
        await asyncio.sleep(0.05)
        clock.t = 2.5
        _tick(v, 1100)
        await asyncio.sleep(0.2)
        assert not task.done()
        clock.t = 3.0
        _tick(v, 1200)
        await asyncio.wait_for(task, 1.5)
    run(go(), timeout_s=3.0)


# --- bounds and encodings, one rule each (added for the surviving mutants) ------------------
def _record_waits(v, cap_s=None):
    """The bounds of the link's own waits (``VehicleLink._wait``), in order; each wait
    runs as before, or (``cap_s``) for at most ``cap_s`` of wall time, so a bound of
    seconds is seen to expire at once."""
    bounds = []
    wait0 = v._wait

    async def wait(pred, timeout_s):
        bounds.append(timeout_s)
        return await wait0(pred, timeout_s if cap_s is None else cap_s)
    v._wait = wait
    return bounds


def test_param_reads_and_sets_wait_1_s_each_by_default_and_the_bound_given():
    """PARAM_REQUEST_READ and PARAM_SET are each answered by PARAM_VALUE; the link waits
    1 s for it by default, else the bound given, the read before a set included."""
    v, ap = make()
    ap.reply = lambda m: [param(m.param_id, 8.0 if m.get_type() == "PARAM_SET" else 0.0,
                                pk.PARAM_TYPE_INT32)]
    waits = _record_waits(v)
    assert run(v.read_params(["A"])) == {"A": 0}
    assert run(v.set_param("B", 8)) == 8
    assert waits == [1.0, 1.0, 1.0]
    waits.clear()
    assert run(v.set_param("C", 8, timeout_s=0.05)) == 8
    assert waits == [0.05, 0.05]


def test_a_real32_parameter_travels_as_its_value_even_where_ints_go_bytewise():
    """PX4's PARAM_ENCODE_BYTEWISE concerns integer types only: a REAL32 (9) 0.25 goes
    in PARAM_SET as 0.25 and the echo 0.25 confirms it."""
    v, ap = make("px4")
    v.param_bytewise = True
    ap.reply = lambda m: [param(m.param_id, m.param_value, m.param_type)]
    assert run(v.set_param("MPC_THR_HOVER", 0.25, pk.PARAM_TYPE_REAL32, timeout_s=0.2,
                           retries=1)) == 0.25
    (s,) = ap.of("PARAM_SET")
    assert (s.param_value, s.param_type) == (0.25, pk.PARAM_TYPE_REAL32)


def test_set_param_is_confirmed_by_the_float32_echo_of_a_large_value():
    """PARAM_VALUE carries a float32: 1234.567 comes back as 1234.5670166 (1.7e-5 off, a
    relative 1.3e-8) and confirms the set (relative tolerance 1e-6)."""
    v, ap = make()
    echo = float(np.float32(1234.567))
    ap.reply = lambda m: [param(m.param_id, echo)]
    assert run(v.set_param("X", 1234.567, pk.PARAM_TYPE_REAL32, timeout_s=0.5,
                           retries=1)) == pytest.approx(1234.567, rel=1e-6)


def test_set_param_to_zero_is_confirmed_by_an_echo_within_a_millionth():
    """Near zero no relative tolerance helps: an echo within 1e-6 of 0 confirms it."""
    v, ap = make()
    ap.reply = lambda m: [param(m.param_id, 4e-7)]
    assert run(v.set_param("X", 0.0, pk.PARAM_TYPE_REAL32, timeout_s=0.5,
                           retries=1)) == pytest.approx(0.0, abs=1e-6)


def test_hold_resends_its_target_every_0_1_s_by_default(monkeypatch):
    """The ArduCopter hold target (no ACK) goes out 3 times, 0.1 s apart (the sleeps of
    actions.py recorded; no wall time)."""
    from swarmctl.link import actions as amod
    slept = []

    async def sleep(s):
        slept.append(s)
    monkeypatch.setattr(amod, "asyncio", types.SimpleNamespace(**{**vars(asyncio),
                                                                 "sleep": sleep}))
    v, ap = make()
    set_fields(v, mode="GUIDED", lla=(47.0, 8.0, 500.0), rel_alt_m=5.0, r_enu_flu=np.eye(3))
    run(v.hold())
    assert slept == [0.1, 0.1] and len(ap.of("SET_POSITION_TARGET_GLOBAL_INT")) == 3


def test_signing_waits_2_s_for_the_signed_heartbeat_and_says_how_to_provision():
    v, ap = make()
    ap.signing = _signing()
    ap.reply = lambda m: [rx(mav.MAVLink_heartbeat_message(2, 3, 1, 0, 4, 3), key=ap.signing.key)]
    waits = _record_waits(v)
    run(v._provision_signing())
    assert waits == [2.0]
    ap.reply = lambda m: []
    with pytest.raises(VehicleLinkError) as err:
        run(v._provision_signing(tries=1, wait_s=0.01))
    assert str(err.value) == ("sys3: SETUP_SIGNING sent 1 times but no signed HEARTBEAT came "
                              "back within 0.01 s (an autopilot already holding another key "
                              "refuses it unless signed with that key; provision over a "
                              "trusted link, see docs/security.md)")


async def _fails_at(clock, task, timeout_s):
    """``task`` keeps trying until ``timeout_s`` of the link's clock has passed: not
    done 0.01 s before, a VehicleCommandError at it."""
    await asyncio.sleep(0.05)
    clock.t = timeout_s - 0.01
    await asyncio.sleep(0.3)
    assert not task.done()
    clock.t = timeout_s
    with pytest.raises(VehicleCommandError) as err:
        await asyncio.wait_for(task, 5.0)
    return str(err.value)


@pytest.mark.parametrize("action, timeout_s", [("arm", 60.0), ("disarm", 10.0),
                                                ("set_mode", 15.0)])
def test_refused_commands_are_retried_for_their_default_time_of_the_links_clock(action,
                                                                                timeout_s):
    """ArduPilot refuses to arm until its EKF has a position (~40 s after boot): arm is
    retried for 60 s, disarm for 10 s, a mode change for 15 s of the link's clock."""
    clock = Clock()
    v, ap = make(clock=clock)
    set_fields(v, armed=action == "disarm")
    ap.reply = lambda m: [ack(m.command, FAILED)]
    call = {"arm": v.arm, "disarm": v.disarm, "set_mode": lambda: v.set_mode("GUIDED")}[action]

    async def go():
        return await _fails_at(clock, asyncio.ensure_future(call()), timeout_s)
    assert f"failed within {timeout_s:g} s" in run(go())


def test_takeoff_waits_for_px4_home_5_s_and_for_the_height_60_s_naming_each():
    """PX4's take-off altitude is AMSL, so the link waits (5 s) for home from
    GLOBAL_POSITION_INT first; then for 90 % of the height (60 s by default). Each
    timeout names what was awaited (the waits capped at 0.05 s of wall time)."""
    v, ap = make("px4")
    set_fields(v, armed=True)
    ap.reply = lambda m: [ack(m.command, ACCEPTED)]
    waits = _record_waits(v, cap_s=0.05)
    with pytest.raises(VehicleLinkError, match=r"timed out after 5 s waiting for "
                                               r"GLOBAL_POSITION_INT; state"):
        run(v.takeoff(10.0))
    assert waits == [5.0] and not ap.commands()
    set_fields(v, lla=(47.0, 8.0, 490.0), rel_alt_m=2.0)          # home 488 m AMSL
    waits.clear()
    with pytest.raises(VehicleLinkError, match=r"timed out after 60 s waiting for "
                                               r"altitude 9.0 m; state"):
        run(v.takeoff(10.0))
    assert waits[-1] == 60.0


def test_takeoff_arms_for_60_s_of_the_links_clock_by_default():
    """ArduPilot: GUIDED, then arm, refused until the EKF is ready: retried for 60 s."""
    clock = Clock()
    v, ap = make(clock=clock)
    ap.reply = lambda m: ([ack(176, ACCEPTED), heartbeat(v, "GUIDED")] if m.command == 176
                          else [ack(m.command, FAILED)])

    async def go():
        return await _fails_at(clock, asyncio.ensure_future(v.takeoff(10.0)), 60.0)
    assert "arm failed within 60 s" in run(go())


def test_an_unanswered_takeoff_is_resent_with_confirmation_1():
    """COMMAND_LONG resent on silence counts confirmation up: NAV_TAKEOFF 0, then 1."""
    v, ap = make()
    set_fields(v, armed=True, mode="GUIDED")
    ap.reply = lambda m: [ack(22, ACCEPTED)] if m.confirmation == 1 else []
    run(v.takeoff(10.0, wait=False))
    assert [m.confirmation for m in ap.commands(22)] == [0, 1]


def test_a_refused_takeoff_carries_the_result_and_the_autopilots_words():
    """A refused NAV_TAKEOFF: the error carries COMMAND_ACK's MAV_RESULT and the
    STATUSTEXT that explains it."""
    v, ap = make()
    set_fields(v, armed=True, mode="GUIDED")
    ap.reply = lambda m: [rx(mav.MAVLink_statustext_message(3, b"Takeoff: not in GUIDED")),
                          ack(m.command, FAILED)]
    with pytest.raises(VehicleCommandError) as err:
        run(v.takeoff(10.0))
    assert err.value.result == FAILED and err.value.statustext == ("Takeoff: not in GUIDED",)


def test_entering_the_attitude_mode_streams_at_20_hz_and_tries_15_s_by_default():
    """The setpoint stream during the switch runs at 20 Hz by default (PX4 wants > 2 Hz):
    each wait for the next telemetry is bounded by 1/20 s; a refused GUIDED is retried for
    15 s of the link's clock."""
    clock = Clock()
    v, ap = make(clock=clock)
    ap.reply = lambda m: [ack(176, FAILED)] if m.get_type() == "COMMAND_LONG" else []
    waits = _record_waits(v)

    async def go():
        return await _fails_at(clock, asyncio.ensure_future(v.enter_attitude_mode()), 15.0)
    assert "mode GUIDED failed within 15 s" in run(go())
    assert 1 / 20 in waits and 1 / 21 not in waits


def test_land_returns_at_once_by_default_while_the_vehicle_still_flies():
    """NAV_LAND accepted and LAND shown: not asked to wait, land() returns with the
    vehicle still armed (the descent takes its time)."""
    v, ap = make()
    set_fields(v, armed=True)
    ap.reply = lambda m: [ack(21, ACCEPTED), heartbeat(v, "LAND", armed=True)]
    run(v.land(), timeout_s=2.5)
    assert v.state.armed and v.state.mode == "LAND"


@pytest.mark.parametrize("landed_state, done", [(1, True), (2, False), (0, False)])
def test_land_waits_until_on_ground_or_disarmed_for_120_s(landed_state, done):
    """land(wait=True) ends when EXTENDED_SYS_STATE says MAV_LANDED_STATE_ON_GROUND (1)
    or the vehicle disarms; IN_AIR (2) or UNDEFINED (0) armed is not landed, and the wait
    is 120 s by default (the waits capped at 0.05 s of wall time)."""
    v, ap = make()
    set_fields(v, armed=True)
    ap.reply = lambda m: [ack(21, ACCEPTED), heartbeat(v, "LAND", armed=True),
                          rx(mav.MAVLink_extended_sys_state_message(0, landed_state))]
    waits = _record_waits(v, cap_s=0.05 if not done else None)
    if done:
        run(v.land(wait=True), timeout_s=2.5)
        return
    with pytest.raises(VehicleLinkError, match=r"timed out after 120 s waiting for landed; "):
        run(v.land(wait=True))
    assert waits[-1] == 120.0


def test_an_attitude_setpoint_without_a_thrust_asks_for_none():
    """SET_ATTITUDE_TARGET thrust is 0..1: left out it is 0 (no thrust), never full."""
    v, ap = make()
    v.send_attitude_target(q_ned_frd=np.array([1.0, 0, 0, 0]))
    assert ap.of("SET_ATTITUDE_TARGET")[0].thrust == 0.0


def test_an_error_other_than_the_links_while_entering_is_not_disguised():
    """A failure in the setpoint stream that is no link error (here the socket) leaves
    enter_attitude_mode as it is, in its exception group, not as a VehicleLinkError."""
    v, ap = make()
    n = [0]
    send0 = ap.send_payload

    def send_payload(*a, build=None):
        n[0] += 1
        if n[0] >= 2:
            raise RuntimeError("socket gone")
        send0(*a, build=build)
    ap.send_payload = send_payload
    with pytest.raises(ExceptionGroup) as err:
        run(v.enter_attitude_mode(timeout_s=1.0))
    assert [type(e) for e in err.value.exceptions] == [RuntimeError]


def test_a_refusal_quotes_the_texts_from_the_try_on_including_one_at_that_instant():
    """The STATUSTEXTs quoted for a refusal are those received from the try on, the one
    received at that very instant included."""
    v, _ = make()
    v.statustext.extend([(4.0, 6, "old"), (5.0, 3, "PreArm: at the try"), (6.0, 3, "later")])
    assert v._recent_text(5.0) == ("PreArm: at the try", "later")


def test_land_gives_the_land_mode_3_s_to_show_before_setting_it():
    """NAV_LAND accepted: the vehicle switches to its land mode itself; the link waits
    3 s for the HEARTBEAT to show it, then sets the mode (the waits capped at 0.05 s)."""
    v, ap = make()
    ap.reply = lambda m: ([ack(21, ACCEPTED)] if m.command == 21
                          else [ack(176, ACCEPTED), heartbeat(v, "LAND")])
    waits = _record_waits(v, cap_s=0.05)
    run(v.land())
    assert [m.command for m in ap.commands()] == [21, 176]
    assert 3.0 in waits


def test_the_prestream_still_waits_with_half_a_second_of_its_bound_left():
    """At 2.5 s of the link's clock of a 3 s bound the prestream goes on waiting past its
    1 s look (it ends at the bound, not a second before)."""
    clock = Clock()
    v, _ = _prestreaming(clock)
    waits = _record_waits(v)

    async def go():
        task = asyncio.ensure_future(v._prestream(1.5, 3.0))
        await asyncio.sleep(0.05)
        clock.t = 2.5
        await asyncio.sleep(1.5)
        assert not task.done()
        clock.t = 3.0
        await asyncio.wait_for(task, 1.5)
    run(go(), timeout_s=4.0)
    assert waits[0] == 1.0 and 0.5 in waits           # each look: at most what is left


def test_a_refused_mode_change_is_retried_after_1_s_of_the_links_clock():
    """DO_SET_MODE FAILED (ArduPilot refuses GUIDED without a position): the next try once
    1 s of the link's clock passed, not at 0.99 s."""
    clock = Clock()
    v, ap = make(clock=clock)
    n = [0]

    def reply(m):
        n[0] += 1
        return [ack(176, FAILED)] if n[0] == 1 else [ack(176, ACCEPTED), heartbeat(v, "GUIDED")]
    ap.reply = reply

    async def go():
        task = asyncio.ensure_future(v.set_mode("GUIDED"))
        await asyncio.sleep(0.05)
        clock.t = 0.99
        await asyncio.sleep(0.15)           # well inside the pause's 1 s wall-time cap
        assert len(ap.commands(176)) == 1
        clock.t = 1.0
        await asyncio.wait_for(task, 0.8)
    run(go())
    assert v.state.mode == "GUIDED"


def test_an_unanswered_mode_change_is_resent_with_confirmation_1():
    """COMMAND_LONG resent on silence counts confirmation up (0, then 1)."""
    v, ap = make()
    ap.reply = lambda m: ([ack(176, ACCEPTED), heartbeat(v, "GUIDED")]
                          if m.confirmation == 1 else [])
    run(v.set_mode("GUIDED"))
    assert [m.confirmation for m in ap.commands(176)] == [0, 1]


def test_an_accepted_command_gets_0_1_to_3_s_for_its_effect_to_show():
    """ACCEPTED is not done: the link waits for the HEARTBEAT to show the effect, at most
    3 s before it commands again, at least 0.1 s even at the end of its time (the waits
    capped at 0.05 s of wall time)."""
    clock = Clock()
    v, ap = make(clock=clock)
    ap.reply = lambda m: [ack(176, ACCEPTED)]
    waits = _record_waits(v, cap_s=0.05)

    async def go():
        task = asyncio.ensure_future(v.set_mode("GUIDED"))
        while 3.0 not in waits and not task.done():
            await asyncio.sleep(0.01)
        clock.t = 15.0
        with pytest.raises(VehicleCommandError):
            await asyncio.wait_for(task, 5.0)
    run(go())
    assert 3.0 in waits
    w, ap = make()
    ap.reply = lambda m: [ack(176, ACCEPTED)]
    waits = _record_waits(w, cap_s=0.05)
    with pytest.raises(VehicleCommandError):
        run(w.set_mode("GUIDED", timeout_s=0.05))
    assert 0.1 in waits


def test_a_command_waits_1_s_for_its_ack_and_is_sent_3_times_by_default():
    """COMMAND_LONG without COMMAND_ACK: resent after 1 s, 3 sends in all (the waits
    capped at 0.05 s of wall time)."""
    v, ap = make()
    waits = _record_waits(v, cap_s=0.05)
    with pytest.raises(VehicleCommandError, match="after 3 tries"):
        run(v.command(lambda c: pk.arm(SYS, 1, confirmation=c)))
    assert len(ap.commands(400)) == 3 and len(waits) == 3
    assert all(0.5 < w <= 1.0 for w in waits)


def test_an_unacknowledged_command_carries_the_autopilots_recent_words():
    """No COMMAND_ACK at all, but STATUSTEXT said why: the error carries the text."""
    v, ap = make()
    ap.reply = lambda m: [rx(mav.MAVLink_statustext_message(3, b"Arm: radio failsafe"))]
    with pytest.raises(VehicleCommandError) as err:
        run(v.command(lambda c: pk.arm(SYS, 1, confirmation=c), timeout_s=0.05, retries=1))
    assert err.value.result is None and err.value.statustext == ("Arm: radio failsafe",)


@pytest.mark.usefixtures("bounded_12s")
def test_the_setpoint_stream_follows_the_vehicles_samples_not_a_wall_cadence():
    """In lockstep the simulator advances one frame per setpoint: the stream sends the
    next setpoint as soon as a new vehicle-time sample is in, not only at rate_hz of
    wall time. At rate_hz 1 the 1.5 s PX4 prestream (15 samples of 100 ms) is still over
    in well under the 15 s a wall cadence would take."""
    v, ap = make("px4")
    tb = [1000]

    def reply(m):
        if m.get_type() == "SET_ATTITUDE_TARGET":
            tb[0] += 100
            return [rx(mav.MAVLink_attitude_quaternion_message(tb[0], 1, 0, 0, 0, 0, 0, 0))]
        if m.get_type() == "COMMAND_LONG" and m.command == 176:
            return [ack(176, ACCEPTED), heartbeat(v, "OFFBOARD")]
        return []
    set_fields(v, time_boot_ms=tb[0])
    ap.reply = reply
    run(v.enter_attitude_mode(rate_hz=1.0), timeout_s=6.0)
    assert v.state.mode == "OFFBOARD" and len(ap.of("SET_ATTITUDE_TARGET")) >= 15
