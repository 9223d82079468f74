"""What a ground station asks on connect: missions, parameters, SYS_STATUS bits.

Facts (autopilot sources): PX4 mavlink_mission.cpp answers MISSION_REQUEST_LIST
with MISSION_COUNT of that mission_type, 0 when nothing is stored (any type);
ArduPilot's mission always holds home as item 0 (count 1), fence and rally 0,
other types MISSION_ACK UNSUPPORTED. PX4 sends integer parameters as INT32
bytewise. ArduPilot sets SYS_STATUS's GEOFENCE health bit unless the fence
failed (MAVProxy reads a cleared bit as "fence breach").
"""
import struct

import pytest

from bridge_helpers import FRAME_S, make_bridge
from mavclient import mavlink

MISSION, FENCE, RALLY, ALL = 0, 1, 2, 255


def ask(c, bridge, *msgs):
    c.clear()
    for m in msgs:
        c.send(m)
    bridge.step(FRAME_S)


@pytest.mark.parametrize("flavour, counts", [
    ("px4", {MISSION: 0, FENCE: 0, RALLY: 0, ALL: 0}),
    ("ardupilot", {MISSION: 1, FENCE: 0, RALLY: 0, ALL: None}),
])
def test_mission_request_list_is_answered_per_mission_type(flavour, counts):
    bridge, (c,) = make_bridge(flavour)
    for mission_type, want in counts.items():
        ask(c, bridge, mavlink.MAVLink_mission_request_list_message(1, 1, mission_type))
        got = c.of_type("MISSION_COUNT")
        if want is None:
            ack = c.of_type("MISSION_ACK")[-1]
            assert not got and (ack.type, ack.mission_type) == (3, mission_type)   # UNSUPPORTED
        else:
            assert [(m.count, m.mission_type) for m in got] == [(want, mission_type)]
            assert (got[0].target_system, got[0].target_component) == (245, 190)


def test_ardupilot_mission_item_0_is_home_and_beyond_is_an_invalid_sequence():
    bridge, (c,) = make_bridge("ardupilot", home_lla=(47.3980, 8.5460, 500.0))
    ask(c, bridge, mavlink.MAVLink_mission_request_int_message(1, 1, 0, MISSION),
        mavlink.MAVLink_mission_request_message(1, 1, 0, MISSION),
        mavlink.MAVLink_mission_request_int_message(1, 1, 1, MISSION))
    item = c.of_type("MISSION_ITEM_INT")[-1]
    assert (item.seq, item.command, item.frame) == (0, 16, 0)        # NAV_WAYPOINT, GLOBAL
    assert (item.x, item.y) == (473980000, 85460000) and item.z == pytest.approx(500.0)
    legacy = c.of_type("MISSION_ITEM")[-1]
    assert legacy.x == pytest.approx(47.398) and legacy.y == pytest.approx(8.546)
    assert c.of_type("MISSION_ACK")[-1].type == 13                    # INVALID_SEQUENCE


def test_px4_has_no_mission_item_and_uploads_are_denied_clear_all_accepted():
    bridge, (c,) = make_bridge("px4")
    ask(c, bridge, mavlink.MAVLink_mission_request_int_message(1, 1, 0, MISSION))
    assert not c.of_type("MISSION_ITEM_INT") and c.of_type("MISSION_ACK")[-1].type == 13
    ask(c, bridge, mavlink.MAVLink_mission_count_message(1, 1, 3, MISSION))
    assert c.of_type("MISSION_ACK")[-1].type == 14                    # DENIED: not emulated
    assert any("Mission upload denied" in m.text for m in c.of_type("STATUSTEXT"))
    ask(c, bridge, mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION))
    assert c.of_type("MISSION_ACK")[-1].type == 0
    ask(c, bridge, mavlink.MAVLink_mission_ack_message(1, 1, 0, MISSION))   # GCS's ACK: silent
    assert not c.of_type("MISSION_ACK")
    v = bridge.vehicle(1)
    assert sum(v.drops.values()) == 0 and not v.ignored


# the parameters ground stations' PX4 setup pages read on connect (PX4 v1.14 names)
PX4_GCS_INT32 = {"SYS_AUTOSTART": 10040, "SYS_AUTOCONFIG": 0, "MAV_SYS_ID": 1, "MAV_COMP_ID": 1,
                 "CAL_ACC0_ID": 1310988, "CAL_GYRO0_ID": 1310988, "CAL_MAG0_ID": 197388,
                 "RC_MAP_THROTTLE": 0, "RC_MAP_FLTMODE": 0, "COM_FLTMODE1": -1,
                 "COM_RC_IN_MODE": 3, "BAT1_N_CELLS": 3, "NAV_RCL_ACT": 2, "NAV_DLL_ACT": 0,
                 "GF_ACTION": 2, "COM_LOW_BAT_ACT": 0, "SYS_HITL": 0}
PX4_GCS_REAL32 = {"RTL_RETURN_ALT": 60.0, "RTL_DESCEND_ALT": 30.0, "MIS_TAKEOFF_ALT": 2.5,
                  "BAT1_V_CHARGED": 4.05, "BAT1_V_EMPTY": 3.6, "MPC_XY_VEL_MAX": 12.0,
                  "COM_RC_LOSS_T": 0.5, "NAV_ACC_RAD": 10.0}


def test_px4_parameter_list_has_the_ground_station_set_int32_bytewise():
    bridge, (c,) = make_bridge("px4")
    ask(c, bridge, mavlink.MAVLink_param_request_list_message(1, 1))
    vals = {m.param_id: m for m in c.of_type("PARAM_VALUE")}
    n = len(vals)
    assert n >= 45 and all(m.param_count == n for m in vals.values())
    assert sorted(m.param_index for m in vals.values()) == list(range(n))
    assert list(vals) == sorted(vals)                                # PX4 lists by name
    for name, want in PX4_GCS_INT32.items():
        m = vals[name]
        assert m.param_type == 6, name                              # MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == want, name
    for name, want in PX4_GCS_REAL32.items():
        assert vals[name].param_type == 9 and vals[name].param_value == pytest.approx(want), name


def test_ardupilot_sys_status_geofence_healthy_and_prearm_bits():
    bridge, (c,) = make_bridge("ardupilot", ready_after_s=1.0)
    c.send(mavlink.MAVLink_request_data_stream_message(1, 1, 2, 2, 1))   # EXTENDED_STATUS
    bridge.step(FRAME_S)
    early = c.of_type("SYS_STATUS")[-1]
    geofence, prearm = 1 << 20, 1 << 28
    assert early.onboard_control_sensors_health & geofence           # no fence: not breached
    assert not (early.onboard_control_sensors_present | early.onboard_control_sensors_enabled) \
        & geofence
    assert early.onboard_control_sensors_present & prearm and not \
        early.onboard_control_sensors_health & prearm               # EKF not ready yet
    for _ in range(60):
        bridge.step(FRAME_S)
    assert c.of_type("SYS_STATUS")[-1].onboard_control_sensors_health & prearm
