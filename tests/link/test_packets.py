"""Pure MAVLink packet builders: fields, masks, quaternion meaning, wire format."""
import math
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl import frames  # noqa: E402
from swarmctl.link import packets as pk  # noqa: E402


def _wire_roundtrip(msg):
    enc = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    buf = msg.pack(enc)
    assert buf[0] == 0xFD  # MAVLink 2
    out = mav.MAVLink(None).parse_buffer(buf)
    assert len(out) == 1
    return out[0]


def test_heartbeat_gcs_and_onboard():
    hb = _wire_roundtrip(pk.heartbeat())
    assert (hb.type, hb.autopilot, hb.system_status) == (6, 8, 4)
    assert hb.get_srcSystem() == 255 and hb.get_srcComponent() == 190
    assert pk.heartbeat(onboard=True).type == 18


def tilt_north_10deg_nose_north():
    # ENU/FLU: nose north = ENU yaw 90 deg; +10 deg about body y (left) tips
    # the nose down and the thrust axis forward, i.e. toward +North.
    return frames.euler_zyx_to_rot(np.radians([0.0, 10.0, 90.0]))


def test_quaternion_of_10deg_tilt_toward_north_is_ned_pitch_minus_10():
    r = tilt_north_10deg_nose_north()
    assert np.allclose(r[:, 2], [0.0, math.sin(math.radians(10)), math.cos(math.radians(10))])
    q = pk.quat_ned_frd(r_enu_flu=r)
    e_ned = np.degrees(frames.rot_to_euler_zyx(frames.quat_to_rot(q)))
    assert np.allclose(e_ned, [0.0, -10.0, 0.0], atol=1e-9)   # roll, pitch, yaw (0 = north)
    m = _wire_roundtrip(pk.set_attitude_target(1, 1, q, 0.5))
    assert np.allclose(m.q, q, atol=1e-6)
    assert abs(np.linalg.norm(m.q) - 1) < 1e-6


def test_set_attitude_target_fields_and_type_mask():
    q = pk.quat_ned_frd(q_ned_frd=[2.0, 0, 0, 0])     # renormalised
    m = _wire_roundtrip(pk.set_attitude_target(3, 1, q, 0.62, time_boot_ms=1234))
    assert (m.target_system, m.target_component, m.time_boot_ms) == (3, 1, 1234)
    assert m.type_mask == 7 == pk.TYPEMASK_IGNORE_BODY_RATES
    assert not m.type_mask & pk.TYPEMASK_THROTTLE_IGNORE
    assert m.thrust == pytest.approx(0.62) and list(m.q) == [1.0, 0.0, 0.0, 0.0]
    assert pk.set_attitude_target(1, 1, q, 1.7).thrust == 1.0
    assert pk.set_attitude_target(1, 1, q, -0.2).thrust == 0.0
    for bad in (7 | 64, 7 | 128, 3, 1):
        with pytest.raises(ValueError):
            pk.set_attitude_target(1, 1, q, 0.5, type_mask=bad)
    assert pk.set_attitude_target(1, 1, q, 0.5, type_mask=0).type_mask == 0  # rates used
    with pytest.raises(ValueError):
        pk.set_attitude_target(1, 1, q, float("nan"))
    with pytest.raises(ValueError):
        pk.quat_ned_frd()


def test_command_long_builders():
    a = _wire_roundtrip(pk.arm(2))
    assert (a.command, a.param1, a.param2, a.target_system, a.target_component) == (400, 1, 0, 2, 1)
    d = pk.disarm(2, force=True, confirmation=1)
    assert (d.param1, d.param2, d.confirmation) == (0, 21196, 1)
    m = pk.do_set_mode(1, 1, 6, 0)
    assert (m.command, m.param1, m.param2, m.param3) == (176, 1, 6, 0)
    i = pk.set_message_interval(1, 1, 33, 50.0)
    assert (i.command, i.param1, i.param2) == (511, 33, pytest.approx(20000.0))
    assert pk.set_message_interval(1, 1, 31, 0).param2 == -1
    r = pk.request_message(1, 1, 148)
    assert (r.command, r.param1) == (512, 148)
    t = _wire_roundtrip(pk.nav_takeoff(1, 1, 10.0))
    assert t.command == 22 and t.param7 == 10.0 and math.isnan(t.param4)
    n = pk.nav_land(1, 1)
    assert n.command == 21 and all(math.isnan(x) for x in (n.param5, n.param6, n.param7))
    with pytest.raises(ValueError):
        pk.command_long(1, 1, 400, tuple(range(8)))


def test_param_and_timesync_builders():
    r = _wire_roundtrip(pk.param_request_read(1, 1, "GUID_OPTIONS"))
    assert (r.param_id, r.param_index) == ("GUID_OPTIONS", -1)
    lst = pk.param_request_list(4, 1)
    assert (lst.target_system, lst.target_component) == (4, 1)
    s = _wire_roundtrip(pk.param_set(1, 1, "MPC_THR_HOVER", 0.45, 9))
    assert s.param_id == "MPC_THR_HOVER" and s.param_value == pytest.approx(0.45) and s.param_type == 9
    with pytest.raises(ValueError):
        pk.param_request_read(1, 1, "A_NAME_LONGER_THAN_16")
    ts = _wire_roundtrip(pk.timesync(0, 123456789))
    assert (ts.tc1, ts.ts1) == (0, 123456789)


def test_position_target_is_position_and_yaw_only_above_home():
    m = pk.set_position_target_global_int(3, 1, 47.3977421, 8.5455941, 12.5, 0.25)
    assert (m.target_system, m.target_component, m.coordinate_frame) == (3, 1, 6)
    assert (m.lat_int, m.lon_int, m.alt, m.yaw) == (473977421, 85455941, 12.5, 0.25)
    # velocity (8|16|32), acceleration (64|128|256) and yaw rate (2048) ignored; position, yaw used
    assert m.type_mask == 2552 and not m.type_mask & (7 | 1024 | 512)
    with pytest.raises(ValueError):
        pk.set_position_target_global_int(3, 1, float("nan"), 8.5, 10.0, 0.0)
    with pytest.raises(ValueError):
        pk.set_position_target_global_int(3, 1, 91.0, 8.5, 10.0, 0.0)
