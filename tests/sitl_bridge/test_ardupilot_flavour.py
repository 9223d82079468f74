"""ArduPilot flavour: HEARTBEAT/streams, GUIDED rules, climb-rate vs thrust, boost, timeout."""
import math

import numpy as np
import pytest

from bridge_helpers import FRAME_S, ardupilot_guided_armed, make_bridge, run_for
from mavclient import mavlink
from swarmctl import frames

GUIDED = 4


def tilt_q(roll_deg):
    """MAVLink quaternion (NED/FRD) rolled right by ``roll_deg`` (heading north)."""
    return tuple(frames.rot_to_quat(frames.euler_zyx_to_rot(np.radians([roll_deg, 0.0, 0.0]))))


def test_heartbeat_only_until_streams_are_requested(ardupilot):
    bridge, (c,) = ardupilot
    run_for(bridge, 2.1)
    types = {m.get_type() for m in c.of_type("HEARTBEAT") + c.inbox}
    assert types == {"HEARTBEAT"}
    hb = c.of_type("HEARTBEAT")[-1]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 3, 0) and hb.base_mode & 1
    c.send(mavlink.MAVLink_request_data_stream_message(1, 1, 6, 10, 1))   # POSITION at 10 Hz
    c.command(511, 31.0, 20000.0)                                          # ATTITUDE_QUATERNION 50 Hz
    assert c.last_ack(511) == 0
    c.clear()
    run_for(bridge, 1.0)
    assert 9 <= len(c.of_type("GLOBAL_POSITION_INT")) <= 11
    assert 48 <= len(c.of_type("ATTITUDE_QUATERNION")) <= 51


def test_attitude_targets_rejected_outside_guided_and_by_mask_and_norm(ardupilot):
    bridge, (c,) = ardupilot
    run_for(bridge, 0.3)
    c.arm()                                            # armed in STABILIZE
    c.attitude_target(thrust=0.9)
    bridge.step(FRAME_S)
    assert bridge.vehicle(1).drops["rejected_setpoint"] == 1
    c.set_mode_ardupilot(GUIDED)
    c.attitude_target(thrust=0.9, type_mask=7 | 64)    # THROTTLE_IGNORE
    c.attitude_target(thrust=0.9, type_mask=1)         # partial body-rate mask
    c.attitude_target(thrust=0.9, q=(1.0006, 0.0, 0.0, 0.0))  # |1-|q|^2| = 1.2e-3
    run_for(bridge, 1.0)
    v = bridge.vehicle(1)
    assert v.drops["rejected_setpoint"] == 4 and v.target is None
    assert any("Rejected attitude target" in m.text for m in c.of_type("STATUSTEXT"))
    t = bridge.truth()[1]
    assert t.on_ground and np.allclose(t.p_enu_m, 0.0)
    c.attitude_target(thrust=0.9, q=(1.0004, 0.0, 0.0, 0.0), type_mask=0)   # |1-|q|^2| = 8e-4
    bridge.step(FRAME_S)
    assert v.target is not None


def test_default_thrust_is_a_climb_rate_demand():
    bridge, (c,) = make_bridge("ardupilot")
    ardupilot_guided_armed(bridge, c)
    run_for(bridge, 3.0, lambda: c.attitude_target(thrust=0.75))
    # (0.75 - 0.5) * 2 * WPNAV_SPEED_UP (250 cm/s) = 1.25 m/s
    assert bridge.truth()[1].v_enu_mps[2] == pytest.approx(1.25, abs=0.05)
    run_for(bridge, 2.0, lambda: c.attitude_target(thrust=0.5))
    assert abs(bridge.truth()[1].v_enu_mps[2]) < 0.05
    run_for(bridge, 1.5, lambda: c.attitude_target(thrust=0.25))
    # (0.25 - 0.5) * 2 * WPNAV_SPEED_DN (150 cm/s) = -0.75 m/s
    assert bridge.truth()[1].v_enu_mps[2] == pytest.approx(-0.75, abs=0.05)


def test_guid_options_8_is_thrust_through_the_true_hover_throttle():
    from sitl_bridge import AirframeSpec
    # MOT_THST_HOVER 0.39 but the airframe hovers at 0.364 (the 7 % of the notes)
    bridge, (c,) = make_bridge("ardupilot", airframe=AirframeSpec(hover_throttle_true=0.364))
    ardupilot_guided_armed(bridge, c, guid_options=8)
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.39))
    t = bridge.truth()[1]
    assert not t.on_ground and t.v_enu_mps[2] > 0.4    # the param value climbs: it is not hover
    v1 = t.v_enu_mps[2]
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.364))
    v2 = bridge.truth()[1].v_enu_mps[2]
    assert v2 == pytest.approx(v1 * np.exp(-0.35 / 1.5), rel=0.05)    # only drag acts


@pytest.mark.parametrize("boost", [1, 0])
def test_angle_boost_keeps_height_when_tilted_unless_disabled(boost):
    """From a hover at rest (vertical speed held at 0 first), 1 s at the hover throttle
    (MOT_THST_HOVER = the airframe's true 0.39) tilted 20 deg. Newton, with t_r the
    measured time the tilt takes to reach 19.5 deg and k = drag/m = 0.35/1.5 per s:
    without boost the vertical thrust is short by (1 - cos 20) m g once tilted, so
    -(1 - cos 20) g * 1 s <= vz <= -(1 - cos 20) g (1 s - t_r) e^(-k 1 s) (~ -0.32 m/s);
    with boost (throttle / cos of the *target* tilt) it is short of nothing once tilted
    and ahead while the tilt rises, so 0 <= vz <= (1/cos 20 - 1) g t_r (~ +0.2 m/s)."""
    bridge, (c,) = make_bridge("ardupilot", params={"ATC_ANGLE_BOOST": boost,
                                                     "GUID_OPTIONS": 8})
    ardupilot_guided_armed(bridge, c)
    run_for(bridge, 0.6, lambda: c.attitude_target(thrust=0.6))

    def vz():
        return float(bridge.truth()[1].v_enu_mps[2])
    run_for(bridge, 4.0, lambda: c.attitude_target(thrust=min(max(0.39 - 0.2 * vz(), 0.1), 0.9)))
    assert abs(vz()) < 0.01                                   # at rest vertically
    t0, tilt = bridge.t_s, []
    run_for(bridge, 1.0, lambda: (c.attitude_target(thrust=0.39, q=tilt_q(20.0)), tilt.append(
        (bridge.t_s - t0, math.degrees(math.acos(bridge.truth()[1].r_enu_flu[2, 2]))))))
    t_r = next(t for t, deg in tilt if deg >= 19.5)
    assert t_r < 0.5      # (30) at 12 rad/s, damping 0.8: settled in 4/(0.8 * 12) = 0.42 s
    g, c20, k = 9.80665, math.cos(math.radians(20.0)), 0.35 / 1.5
    v = vz()
    if boost:
        assert 0.0 <= v <= (1.0 / c20 - 1.0) * g * t_r, (v, t_r)
    else:
        assert -(1.0 - c20) * g <= v <= -(1.0 - c20) * g * (1.0 - t_r) * math.exp(-k), (v, t_r)


def test_guid_timeout_levels_and_holds_height_still_guided():
    bridge, (c,) = make_bridge("ardupilot")
    ardupilot_guided_armed(bridge, c)
    run_for(bridge, 2.0, lambda: c.attitude_target(thrust=0.75, q=tilt_q(10.0)))
    run_for(bridge, 2.8)
    roll = frames.rot_to_euler_zyx(bridge.truth()[1].r_enu_flu)[0]
    assert abs(np.degrees(roll)) == pytest.approx(10.0, abs=1.0)   # last target still applied
    run_for(bridge, 1.0)
    t = bridge.truth()[1]
    roll = frames.rot_to_euler_zyx(t.r_enu_flu)[0]
    assert abs(np.degrees(roll)) < 1.0 and abs(t.v_enu_mps[2]) < 0.1 and t.mode == "GUIDED"
    assert any("timeout" in m.text for m in c.of_type("STATUSTEXT"))


def test_params_are_float_encoded_and_capabilities_say_c_cast(ardupilot):
    bridge, (c,) = ardupilot
    c.param_set("GUID_OPTIONS", 8.0, 6)
    c.param_set("GUID_TIMEOUT", float("nan"), 9)        # rejected, value unchanged
    c.send(mavlink.MAVLink_param_request_list_message(1, 1))
    c.command(512, 148.0)
    bridge.step(FRAME_S)
    vals = c.of_type("PARAM_VALUE")
    assert vals[0].param_id == "GUID_OPTIONS" and vals[0].param_value == 8.0
    assert vals[1].param_id == "GUID_TIMEOUT" and vals[1].param_value == 3.0
    names = {m.param_id for m in vals}
    assert {"MOT_THST_HOVER", "GUID_OPTIONS", "GUID_TIMEOUT", "ATC_ANGLE_BOOST",
            "WPNAV_SPEED_UP", "DISARM_DELAY", "MAV_SYSID"} <= names
    ver = c.of_type("AUTOPILOT_VERSION")[-1]
    assert ver.capabilities & 131072 and not ver.capabilities & 16   # C_CAST, not BYTEWISE


def test_arming_refused_until_ready_with_statustext():
    bridge, (c,) = make_bridge("ardupilot", ready_after_s=3.0)
    c.set_mode_ardupilot(GUIDED)
    c.arm()
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 4      # MAV_RESULT_FAILED
    assert any("PreArm" in m.text for m in c.of_type("STATUSTEXT"))
    run_for(bridge, 3.0)
    c.arm()
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 0


def test_takeoff_in_guided_then_land_mode_disarms(ardupilot):
    bridge, (c,) = ardupilot
    ardupilot_guided_armed(bridge, c)
    c.command(22, 0, 0, 0, 0, 0, 0, 5.0)
    run_for(bridge, 5.0)
    assert c.last_ack(22) == 0
    t = bridge.truth()[1]
    assert t.p_enu_m[2] == pytest.approx(5.0, abs=0.2)
    c.set_mode_ardupilot(9)          # LAND at LAND_SPEED 0.5 m/s
    run_for(bridge, 13.0)
    t = bridge.truth()[1]
    assert t.on_ground and not t.armed


def test_guided_nogps_accepts_targets_too(ardupilot):
    bridge, (c,) = ardupilot
    run_for(bridge, 0.3)
    c.set_mode_ardupilot(20)
    c.arm()
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.75))
    assert c.of_type("HEARTBEAT")[-1].custom_mode == 20
    assert bridge.truth()[1].v_enu_mps[2] > 1.0
