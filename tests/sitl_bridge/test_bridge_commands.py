"""The emulated autopilot's command protocol (sitl_bridge/commands.py), rule by rule.

A stand-in vehicle (the state the handlers read and the calls they make, recorded) with
the real PX4 and ArduPilot flavours, and a stand-in link recording what is sent back.
Rules: COMMAND_LONG / COMMAND_INT answered by one COMMAND_ACK to the asker (its sysid and
compid as the ACK's target); a command for another system or component is dropped, not
answered; unknown commands UNSUPPORTED; refusals DENIED on PX4, FAILED on ArduPilot
(arm: the flavour's); PX4 take-off param7 AMSL (NaN: MIS_TAKEOFF_ALT), ArduPilot's metres
above home in (0, 1000) from GUIDED, armed, landed; ARM_DISARM param1 1 / 0 (21196 in
param2 forces a disarm in flight); PARAM_SET echoed to every link, a refused value
answered with the unchanged one to the asker; TIMESYNC answered tc1 = our ns; MAVLink FTP
sessions reset with ACK, anything else NAK FileNotFound (mavlink.io ftp).
"""
from __future__ import annotations

import math
import os
import types

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from sitl_bridge import commands as cm  # noqa: E402
from sitl_bridge.flavours import get_flavour  # noqa: E402

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
GCS = (255, 190)


def rx(msg, sysid=GCS[0], compid=GCS[1]):
    enc = mav.MAVLink(None, sysid, compid)
    p = mav.MAVLink(None, 0, 0)
    p.robust_parsing = True
    (m,) = p.parse_buffer(msg.pack(enc))
    return m


class Params(dict):
    """name -> value, with the wire view the handlers use."""

    def __init__(self, values, reject=()):
        super().__init__(values)
        self.reject = set(reject)
        self.set_calls = []

    def names(self):
        return list(self)

    def definition(self, name):
        return object() if name in self else None

    def wire(self, name):
        return name, float(self[name]), 9, len(self), self.names().index(name)

    def set_from_wire(self, name, value, ptype):
        self.set_calls.append((name, value, ptype))
        if name in self.reject:
            return False
        self[name] = value
        return True


class Vehicle:
    def __init__(self, flavour="px4", sysid=1, armed=False, landed=True, ready=True,
                 mode=None, params=None):
        self.flavour = get_flavour(flavour)
        self.sysid = sysid
        self.index = 0
        self.armed, self.landed, self._ready = armed, landed, ready
        self.mode = mode or ("AUTO.LOITER" if flavour == "px4" else "STABILIZE")
        self.params = Params(params or {"MIS_TAKEOFF_ALT": 2.5, "COM_OF_LOSS_T": 1.0})
        self.home_enu_m = np.array([0.0, 0.0, 10.0])
        self.takeoff_z_enu_m = None
        self.in_failsafe = True
        self.t_s = 12.5
        self.target = None
        self.drops, self.texts, self.calls, self.broadcasts = [], [], [], []
        self.details, self.text_keys = [], []
        self.replies = {}
        self.bridge = types.SimpleNamespace(
            home_lla=[(47.0, 8.0, 488.0)],
            message_for=lambda v, msg_id: self.replies.get(msg_id))

    def setpoint_age_s(self):
        return 0.1

    def for_me(self, ts, tc):
        return ts in (0, self.sysid) and tc in (0, 1)

    def drop(self, reason, detail=""):
        self.drops.append(reason)
        self.details.append(detail)

    def statustext(self, sev, text, key=None):
        self.texts.append((sev, text))
        self.text_keys.append(key)

    def ready(self):
        return self._ready

    def set_mode(self, mode):
        self.calls.append(("mode", mode))
        self.mode = mode

    def arm(self):
        self.calls.append(("arm",))
        self.armed = True

    def disarm(self, why):
        self.calls.append(("disarm", why))
        self.armed = False

    def hold_here(self):
        self.calls.append(("hold",))

    def broadcast(self, msg):
        self.broadcasts.append(msg)


class Streams:
    def __init__(self, ok=True):
        self.ok, self.calls = ok, []

    def set_interval(self, msg_id, interval_us, t_s):
        self.calls.append(("interval", msg_id, interval_us, t_s))
        return self.ok

    def set_group(self, stream_id, rate, on, t_s):
        self.calls.append(("group", stream_id, rate, on, t_s))
        return self.ok


class Link:
    def __init__(self, ok=True):
        self.sent = []
        self.streams = Streams(ok)

    def send(self, msg):
        self.sent.append(msg)


def long(command, *params, target=(1, 1)):
    p = list(params) + [0.0] * (7 - len(params))
    return rx(mav.MAVLink_command_long_message(*target, command, 0, *p))


def command(v, command, *params, target=(1, 1), link=None):
    """COMMAND_LONG ``command`` to ``v``: the result of its one COMMAND_ACK."""
    link = link or Link()
    cm.on_command_long(v, link, long(command, *params, target=target))
    acks = [m for m in link.sent if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1
    a = acks[0]
    assert a.command == command and (a.target_system, a.target_component) == GCS
    return a.result


# --- addressing ------------------------------------------------------------------------------
@pytest.mark.parametrize("target, answered", [((1, 1), True), ((0, 0), True), ((1, 0), True),
                                              ((0, 1), True), ((2, 1), False), ((1, 154), False)])
def test_commands_for_another_system_or_component_are_dropped_unanswered(target, answered):
    for on, msg in ((cm.on_command_long, long(cm.CMD_REQUEST_MESSAGE, 9999, target=target)),
                    (cm.on_command_int, rx(mav.MAVLink_command_int_message(
                        *target, 0, cm.CMD_REQUEST_MESSAGE, 0, 0, 9999, 0, 0, 0, 0, 0, 0)))):
        v, link = Vehicle(), Link()
        on(v, link, msg)
        assert bool(link.sent) is answered
        assert v.drops == ([] if answered else ["wrong_target"])


def test_command_int_set_message_interval_asks_the_asking_links_streams():
    v, link = Vehicle(), Link()
    cm.on_command_int(v, link, rx(mav.MAVLink_command_int_message(
        1, 1, 0, cm.CMD_SET_MESSAGE_INTERVAL, 0, 0, 33, 1e5, 0, 0, 0, 0, 0)))
    assert link.streams.calls == [("interval", 33, 1e5, 12.5)]
    assert link.sent[0].result == ACCEPTED


def test_unknown_commands_are_unsupported_and_counted():
    v = Vehicle()
    assert command(v, 31000) == UNSUPPORTED
    assert v.drops == ["unsupported_command"] and v.details == ["31000"]


def test_command_int_carries_x_y_as_params_5_6_and_z_as_7():
    """A PX4 take-off as COMMAND_INT: z (param7) is AMSL: 498 m = home 488 m + 10 m."""
    v, link = Vehicle(armed=True), Link()
    cm.on_command_int(v, link, rx(mav.MAVLink_command_int_message(
        1, 1, 0, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0, 498.0)))
    (a,) = link.sent
    assert (a.command, a.result) == (cm.CMD_NAV_TAKEOFF, ACCEPTED)
    assert v.takeoff_z_enu_m == pytest.approx(10.0 + 10.0)


# --- arm / disarm --------------------------------------------------------------------------
@pytest.mark.parametrize("flavour, refused", [("px4", DENIED), ("ardupilot", FAILED)])
def test_arming_refusals_say_why_with_the_flavours_result(flavour, refused):
    f = get_flavour(flavour)
    v = Vehicle(flavour, ready=False)
    assert command(v, cm.CMD_ARM_DISARM, 1.0) == refused
    assert v.texts == [(cm.SEV_WARNING, f.not_ready_text)] and not v.armed
    assert v.text_keys == ["arm"]            # arm refusals share one rate-limit key
    v = Vehicle(flavour, mode="AUTO.LAND" if flavour == "px4" else "LAND")
    assert command(v, cm.CMD_ARM_DISARM, 1.0) == refused
    assert v.texts == [(cm.SEV_WARNING, f.mode_not_armable_text)] and not v.armed
    assert v.text_keys == ["arm"]


def test_px4_refuses_to_arm_in_offboard_without_the_signal():
    v = Vehicle("px4", mode="OFFBOARD")
    assert command(v, cm.CMD_ARM_DISARM, 1.0) == DENIED
    assert v.texts == [(cm.SEV_WARNING, "Arming denied: offboard signal lost")]
    assert v.text_keys == ["arm"]


def test_arm_when_ready_and_armed_again_is_accepted_once():
    v = Vehicle("ardupilot")
    assert command(v, cm.CMD_ARM_DISARM, 1.0) == ACCEPTED
    assert v.armed and v.calls == [("arm",)]
    assert command(v, cm.CMD_ARM_DISARM, 1.0) == ACCEPTED
    assert v.calls == [("arm",)]                       # already armed: nothing more


@pytest.mark.parametrize("flavour, refused", [("px4", DENIED), ("ardupilot", FAILED)])
def test_disarm_in_flight_is_refused_unless_forced(flavour, refused):
    v = Vehicle(flavour, armed=True, landed=False)
    assert command(v, cm.CMD_ARM_DISARM, 0.0) == refused
    assert v.armed and v.texts == [(cm.SEV_WARNING, get_flavour(flavour).in_air_disarm_text)]
    assert v.text_keys == ["disarm"]         # shared with the vehicle's "Disarmed: ..." text
    assert command(v, cm.CMD_ARM_DISARM, 0.0, 21195.0) == refused
    assert command(v, cm.CMD_ARM_DISARM, 0.0, 21196.0) == ACCEPTED
    assert not v.armed and v.calls == [("disarm", "command")]


def test_disarm_landed_or_disarmed_is_accepted():
    v = Vehicle(armed=True, landed=True)
    assert command(v, cm.CMD_ARM_DISARM, 0.0) == ACCEPTED and not v.armed
    v = Vehicle(armed=False, landed=False)
    assert command(v, cm.CMD_ARM_DISARM, 0.0) == ACCEPTED


@pytest.mark.parametrize("p1", [0.5, 2.0, -1.0, math.nan])
def test_arm_disarm_param1_other_than_0_or_1_is_denied(p1):
    v = Vehicle("ardupilot")
    assert command(v, cm.CMD_ARM_DISARM, p1) == DENIED
    assert v.drops == ["invalid_field"] and v.calls == []
    assert v.details == [f"ARM_DISARM param1={p1}"]


# --- modes -----------------------------------------------------------------------------------
def test_do_set_mode_with_the_flavours_numbers():
    v = Vehicle("ardupilot")
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 4.0) == ACCEPTED      # custom, GUIDED (4)
    assert v.mode == "GUIDED" and v.in_failsafe is False
    v = Vehicle("ardupilot")                 # params 4..7 are not DO_SET_MODE's: not checked
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 4.0, 0.0, math.nan, math.nan) == ACCEPTED
    v = Vehicle("px4")
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 4.0, 3.0) == ACCEPTED  # AUTO.LOITER
    assert v.calls == [("mode", "AUTO.LOITER")]


@pytest.mark.parametrize("flavour, result", [("px4", UNSUPPORTED), ("ardupilot", FAILED)])
def test_an_unknown_mode_is_refused_per_flavour(flavour, result):
    v = Vehicle(flavour)
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 77.0) == result
    assert command(v, cm.CMD_DO_SET_MODE, 0.0, 4.0) == result        # no custom-mode flag
    assert v.calls == [] and v.in_failsafe


@pytest.mark.parametrize("bad", [0, 1, 2])
def test_do_set_mode_with_a_non_finite_param_is_denied(bad):
    p = [1.0, 4.0, 0.0]
    p[bad] = math.nan
    v = Vehicle("ardupilot")
    assert command(v, cm.CMD_DO_SET_MODE, *p) == DENIED
    assert v.drops == ["invalid_field"] and v.details == ["DO_SET_MODE params"]


def test_px4_offboard_needs_the_setpoint_signal():
    v = Vehicle("px4")
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 6.0) == DENIED
    assert v.texts == [(cm.SEV_WARNING, "Switching to Offboard is currently not available")]
    assert v.text_keys == ["offb"]
    v.target = object()
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 6.0) == ACCEPTED and v.mode == "OFFBOARD"


def test_px4_auto_takeoff_mode_is_a_takeoff_to_mis_takeoff_alt():
    v = Vehicle("px4", armed=True)
    assert command(v, cm.CMD_DO_SET_MODE, 1.0, 4.0, 2.0) == ACCEPTED  # AUTO.TAKEOFF
    assert v.mode == "AUTO.TAKEOFF" and v.takeoff_z_enu_m == pytest.approx(10.0 + 2.5)


def test_set_mode_message_px4_packs_main_and_sub_in_the_custom_mode():
    v, link = Vehicle("px4"), Link()
    cm.on_set_mode(v, link, rx(mav.MAVLink_set_mode_message(1, 1, (4 << 16) | (3 << 24))))
    (a,) = link.sent
    assert (a.command, a.result, a.target_system, a.target_component) == (11, ACCEPTED, *GCS)
    assert v.mode == "AUTO.LOITER"


def test_set_mode_message_px4_sub_mode_is_the_top_byte():
    v, link = Vehicle("px4", armed=True, landed=False), Link()
    cm.on_set_mode(v, link, rx(mav.MAVLink_set_mode_message(1, 1, (4 << 16) | (6 << 24))))
    assert v.mode == "AUTO.LAND" and link.sent[0].result == ACCEPTED


def test_set_mode_message_ardupilot_custom_mode_is_the_mode_number():
    v, link = Vehicle("ardupilot"), Link()
    cm.on_set_mode(v, link, rx(mav.MAVLink_set_mode_message(1, 1, 9)))
    assert v.mode == "LAND" and link.sent[0].result == ACCEPTED
    v, link = Vehicle("ardupilot", sysid=2), Link()
    cm.on_set_mode(v, link, rx(mav.MAVLink_set_mode_message(1, 1, 9)))
    assert link.sent == [] and v.drops == ["wrong_target"]


# --- take-off and land -------------------------------------------------------------------------
def test_px4_takeoff_param7_amsl_or_nan_for_mis_takeoff_alt_at_least_half_a_metre():
    v = Vehicle("px4", armed=True)
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 500.0) == ACCEPTED
    assert v.mode == "AUTO.TAKEOFF" and v.takeoff_z_enu_m == pytest.approx(10.0 + 12.0)
    v = Vehicle("px4", armed=True)
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan) == ACCEPTED
    assert v.takeoff_z_enu_m == pytest.approx(10.0 + 2.5)
    v = Vehicle("px4", armed=True)
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 488.2) == ACCEPTED
    assert v.takeoff_z_enu_m == pytest.approx(10.0 + 0.5)             # at least 0.5 m


def test_px4_takeoff_disarmed_is_denied():
    v = Vehicle("px4", armed=False)
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 500.0) == DENIED
    assert v.texts == [(cm.SEV_WARNING, "Takeoff denied: disarmed")]
    assert v.takeoff_z_enu_m is None


def test_ardupilot_takeoff_from_guided_armed_landed_in_metres_above_home():
    v = Vehicle("ardupilot", armed=True, mode="GUIDED")
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15.0) == ACCEPTED
    assert v.takeoff_z_enu_m == 25.0 and v.calls == [("hold",)]
    v = Vehicle("ardupilot", armed=True, mode="GUIDED_NOGPS")
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15.0) == ACCEPTED


@pytest.mark.parametrize("kw", [dict(armed=True, mode="STABILIZE"), dict(armed=False, mode="GUIDED"),
                                dict(armed=True, mode="GUIDED", landed=False)])
def test_ardupilot_takeoff_fails_outside_guided_disarmed_or_flying(kw):
    v = Vehicle("ardupilot", **kw)
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15.0) == FAILED
    assert v.takeoff_z_enu_m is None and v.drops == []


@pytest.mark.parametrize("alt", [0.0, -1.0, 1000.0, math.nan, math.inf])
def test_ardupilot_takeoff_altitude_outside_0_1000_fails(alt):
    v = Vehicle("ardupilot", armed=True, mode="GUIDED")
    assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == FAILED
    assert v.drops == ["invalid_field"] and v.takeoff_z_enu_m is None
    assert v.details == ["takeoff altitude"]


def test_ardupilot_takeoff_just_inside_the_bounds():
    for alt in (0.01, 999.9):
        v = Vehicle("ardupilot", armed=True, mode="GUIDED")
        assert command(v, cm.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == ACCEPTED


@pytest.mark.parametrize("flavour, mode, refused", [("px4", "AUTO.LAND", DENIED),
                                                    ("ardupilot", "LAND", FAILED)])
def test_land_when_flying_is_the_land_mode_else_refused(flavour, mode, refused):
    v = Vehicle(flavour, armed=True, landed=False)
    assert command(v, cm.CMD_NAV_LAND) == ACCEPTED and v.mode == mode
    assert command(Vehicle(flavour, armed=False, landed=False), cm.CMD_NAV_LAND) == refused
    assert command(Vehicle(flavour, armed=True, landed=True), cm.CMD_NAV_LAND) == refused


# --- streams and requested messages ----------------------------------------------------------
def test_set_message_interval_asks_the_links_streams():
    v, link = Vehicle(), Link()
    assert command(v, cm.CMD_SET_MESSAGE_INTERVAL, 33, 20000.0, link=link) == ACCEPTED
    assert link.streams.calls == [("interval", 33, 20000.0, 12.5)]
    link = Link(ok=False)
    assert command(v, cm.CMD_SET_MESSAGE_INTERVAL, 33, 20000.0, link=link) == DENIED


@pytest.mark.parametrize("p", [(math.nan, 1.0), (33, math.inf)])
def test_set_message_interval_non_finite_is_denied(p):
    v, link = Vehicle(), Link()
    assert command(v, cm.CMD_SET_MESSAGE_INTERVAL, *p, link=link) == DENIED
    assert v.drops == ["invalid_field"] and link.streams.calls == []
    assert v.details == ["SET_MESSAGE_INTERVAL params"]


def test_requested_messages_are_sent_then_accepted():
    v, link = Vehicle(), Link()
    version, home, att = (mav.MAVLink_statustext_message(6, t) for t in (b"v", b"h", b"a"))
    v.replies = {148: version, 242: home, 30: att}
    assert command(v, cm.CMD_REQUEST_MESSAGE, 30, link=link) == ACCEPTED
    assert link.sent[0] is att
    link = Link()
    assert command(v, cm.CMD_REQUEST_CAPABILITIES, 1, link=link) == ACCEPTED   # AUTOPILOT_VERSION
    assert link.sent[0] is version
    link = Link()
    assert command(v, cm.CMD_GET_HOME_POSITION, link=link) == ACCEPTED          # HOME_POSITION
    assert link.sent[0] is home


def test_a_message_not_there_yet_fails_an_unknown_one_is_unsupported():
    v = Vehicle()
    assert command(v, cm.CMD_REQUEST_MESSAGE, 242) == FAILED       # HOME_POSITION, not set
    assert command(v, cm.CMD_REQUEST_MESSAGE, 49) == FAILED        # GPS_GLOBAL_ORIGIN
    assert command(v, cm.CMD_GET_HOME_POSITION) == FAILED
    assert command(v, cm.CMD_REQUEST_MESSAGE, 1234) == UNSUPPORTED
    assert command(v, cm.CMD_REQUEST_MESSAGE, math.inf) == DENIED
    assert v.drops == ["invalid_field"] and v.details == ["REQUEST_MESSAGE id"]


# --- parameters --------------------------------------------------------------------------------
def test_param_request_list_sends_every_param():
    v, link = Vehicle(params={"A": 1.0, "B": 2.0}), Link()
    cm.on_param_request_list(v, link, rx(mav.MAVLink_param_request_list_message(1, 1)))
    assert [(m.param_id, m.param_value, m.param_index) for m in link.sent] == [
        ("A", 1.0, 0), ("B", 2.0, 1)]
    link = Link()
    cm.on_param_request_list(v, link, rx(mav.MAVLink_param_request_list_message(2, 1)))
    assert link.sent == [] and v.drops == ["wrong_target"]


def test_param_request_read_by_index_or_name():
    v = Vehicle(params={"A": 1.0, "B": 2.0})
    for pid, idx, want in ((b"", 1, "B"), (b"", 0, "A"), (b"A", -1, "A"), (b"B", -1, "B")):
        link = Link()
        cm.on_param_request_read(v, link, rx(mav.MAVLink_param_request_read_message(1, 1, pid, idx)))
        assert [m.param_id for m in link.sent] == [want]
    for pid, idx in ((b"", 2), (b"C", -1)):
        link = Link()
        cm.on_param_request_read(v, link, rx(mav.MAVLink_param_request_read_message(1, 1, pid, idx)))
        assert link.sent == []
    assert v.drops == ["unknown_param", "unknown_param"] and v.details == ["2", "C"]
    link = Link()
    cm.on_param_request_read(v, link, rx(mav.MAVLink_param_request_read_message(1, 2, b"A", -1)))
    assert link.sent == [] and v.drops[-1] == "wrong_target"


def test_param_name_of_bytes_or_text_without_its_nul_padding():
    assert cm._param_name(b"MPC_THR_HOVER\x00\x00\x00") == "MPC_THR_HOVER"
    assert cm._param_name("COM_OF_LOSS_T\x00") == "COM_OF_LOSS_T"
    assert cm._param_name(b"ANGLE_MAX\x00") == "ANGLE_MAX"
    assert cm._param_name(b"A\xff\x00") == "A\ufffd"


def test_param_set_is_echoed_to_every_link_a_refused_one_to_the_asker():
    v = Vehicle(params={"A": 1.0}, )
    v.params.reject = {"B"}
    v.params["B"] = 5.0
    link = Link()
    cm.on_param_set(v, link, rx(mav.MAVLink_param_set_message(1, 1, b"A", 3.0, 9)))
    assert v.params["A"] == 3.0 and link.sent == []
    assert [(m.param_id, m.param_value) for m in v.broadcasts] == [("A", 3.0)]
    cm.on_param_set(v, link, rx(mav.MAVLink_param_set_message(1, 1, b"B", 7.0, 9)))
    assert [(m.param_id, m.param_value) for m in link.sent] == [("B", 5.0)]
    assert v.texts == [(cm.SEV_WARNING, "Param B: value rejected")]
    assert v.text_keys == ["param"]          # one rate-limit key for every rejected param
    assert v.params.set_calls[-1] == ("B", 7.0, 9)                    # the sent type
    assert v.drops == ["invalid_field"] and len(v.broadcasts) == 1
    cm.on_param_set(v, link, rx(mav.MAVLink_param_set_message(1, 1, b"Z", 7.0, 9)))
    assert v.drops[-1] == "unknown_param" and v.params.set_calls[-1][0] == "B"
    assert v.details[-1] == "Z"
    cm.on_param_set(v, link, rx(mav.MAVLink_param_set_message(3, 1, b"A", 7.0, 9)))
    assert v.drops[-1] == "wrong_target" and v.params["A"] == 3.0


def test_request_data_stream_sets_the_group_or_drops_an_unknown_one():
    v, link = Vehicle(), Link()
    cm.on_request_data_stream(v, link, rx(mav.MAVLink_request_data_stream_message(1, 1, 6, 10, 1)))
    assert link.streams.calls == [("group", 6, 10.0, True, 12.5)] and v.drops == []
    link = Link(ok=False)
    cm.on_request_data_stream(v, link, rx(mav.MAVLink_request_data_stream_message(1, 1, 99, 4, 0)))
    assert link.streams.calls == [("group", 99, 4.0, False, 12.5)]
    assert v.drops == ["unsupported_stream"] and v.details == ["99"]
    link = Link()
    cm.on_request_data_stream(v, link, rx(mav.MAVLink_request_data_stream_message(5, 1, 6, 10, 1)))
    assert link.streams.calls == [] and v.drops[-1] == "wrong_target"


def test_timesync_request_is_answered_with_our_boot_time_in_ns():
    v, link = Vehicle(), Link()
    cm.on_timesync(v, link, rx(mav.MAVLink_timesync_message(0, 777)))
    (m,) = link.sent
    assert (m.tc1, m.ts1) == (12_500_000_000, 777)
    cm.on_timesync(v, link, rx(mav.MAVLink_timesync_message(5, 777)))
    assert len(link.sent) == 1


# --- MAVLink FTP -------------------------------------------------------------------------------
def _ftp(v, target, seq, session, opcode):
    payload = [0] * 251
    payload[0], payload[1], payload[2], payload[3] = seq & 0xFF, seq >> 8, session, opcode
    link = Link()
    cm.on_file_transfer_protocol(v, link, rx(mav.MAVLink_file_transfer_protocol_message(
        0, *target, payload)))
    return link.sent


@pytest.mark.parametrize("opcode", [1, 2])
@pytest.mark.parametrize("seq, want", [(0x01FF, (0x00, 0x02)), (0x0102, (0x03, 0x01)),
                                       (0x01FE, (0xFF, 0x01))])
def test_ftp_session_reset_and_terminate_are_acked(opcode, seq, want):
    """The reply's sequence number is the request's + 1, little-endian in bytes 0..1."""
    (m,) = _ftp(Vehicle(), (1, 1), seq, 7, opcode)
    p = bytes(m.payload)
    assert (m.target_system, m.target_component, m.target_network) == (*GCS, 0)
    assert (p[0], p[1], p[2], p[3], p[5]) == (*want, 7, cm.FTP_ACK, opcode)


@pytest.mark.parametrize("opcode", [3, 4, 5, 0])
def test_ftp_anything_else_is_nak_file_not_found(opcode):
    (m,) = _ftp(Vehicle(), (0, 0), 0xFFFF, 2, opcode)
    p = bytes(m.payload)
    assert (p[0], p[1], p[2], p[3], p[4], p[5], p[12]) == (0, 0, 2, cm.FTP_NAK, 1, opcode,
                                                           cm.FTP_ERR_FILE_NOT_FOUND)
    assert len(p) == 251


@pytest.mark.parametrize("target", [(2, 1), (1, 2), (1, 154)])
def test_ftp_for_another_system_or_component_is_dropped(target):
    v = Vehicle()
    assert _ftp(v, target, 0, 0, 1) == [] and v.drops == ["wrong_target"]


def test_the_handlers_by_message_id():
    assert cm.HANDLERS == {110: cm.on_file_transfer_protocol, 76: cm.on_command_long,
                           75: cm.on_command_int, 11: cm.on_set_mode,
                           21: cm.on_param_request_list, 20: cm.on_param_request_read,
                           23: cm.on_param_set, 66: cm.on_request_data_stream,
                           111: cm.on_timesync}
