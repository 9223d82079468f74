"""PX4 flavour: HEARTBEAT, offboard entry/loss rules, raw thrust, params, takeoff/land."""
import struct

import numpy as np
import pytest

from bridge_helpers import FRAME_S, make_bridge, px4_offboard, run_for

OFFBOARD_CUSTOM_MODE = 6 << 16
LOITER_CUSTOM_MODE = (4 << 16) | (3 << 24)


def test_heartbeat_identifies_a_landed_disarmed_px4_quadrotor(px4):
    bridge, (c,) = px4
    run_for(bridge, 1.1)
    hb = c.of_type("HEARTBEAT")[-1]
    assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (2, 12, 1, 1)
    assert hb.base_mode & 1 and not hb.base_mode & 128
    assert hb.custom_mode == LOITER_CUSTOM_MODE and hb.system_status == 3
    est = c.of_type("EXTENDED_SYS_STATE")[-1]
    assert est.landed_state == 1
    # PX4-like default streams flow without being asked
    assert len(c.of_type("ATTITUDE_QUATERNION")) >= 40


def test_offboard_is_available_while_the_last_setpoint_is_younger_than_com_of_loss_t(px4):
    """PX4 OffboardChecks: offboard is available while the last setpoint is younger
    than COM_OF_LOSS_T (1 s); one setpoint right before DO_SET_MODE is enough
    (MAVSDK's offboard.start() sends exactly one first)."""
    bridge, (c,) = px4
    run_for(bridge, 0.3)
    c.set_mode_px4_offboard()
    bridge.step(FRAME_S)
    assert c.last_ack(176) == 2          # no setpoint ever: DENIED
    assert any("Offboard" in m.text for m in c.of_type("STATUSTEXT"))
    c.attitude_target(thrust=0.1)
    run_for(bridge, 1.1)
    c.set_mode_px4_offboard()
    bridge.step(FRAME_S)
    assert c.last_ack(176) == 2          # the only setpoint is 1.1 s old: DENIED
    c.attitude_target(thrust=0.1)
    c.set_mode_px4_offboard()
    bridge.step(FRAME_S)
    assert c.last_ack(176) == 0 and bridge.vehicle(1).mode == "OFFBOARD"
    hb_modes = [m.custom_mode for m in c.of_type("HEARTBEAT")]
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.1))
    assert [m.custom_mode for m in c.of_type("HEARTBEAT")][len(hb_modes):][-1] == OFFBOARD_CUSTOM_MODE


def test_setpoints_do_nothing_outside_offboard(px4):
    bridge, (c,) = px4
    run_for(bridge, 0.3)
    c.arm()
    run_for(bridge, 2.0, lambda: c.attitude_target(thrust=0.95))
    t = bridge.truth()[1]
    assert t.armed and t.on_ground and t.p_enu_m[2] == pytest.approx(0.0, abs=1e-6)


def test_thrust_is_raw_and_the_airframe_hover_throttle_decides():
    from sitl_bridge import AirframeSpec
    # MPC_THR_HOVER says 0.3 but the airframe really hovers at 0.6: PX4 does not use the param
    bridge, (c,) = make_bridge("px4", airframe=AirframeSpec(hover_throttle_true=0.6),
                               params={"MPC_THR_HOVER": 0.3})
    px4_offboard(bridge, c, thrust=0.8)
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.8))
    assert bridge.truth()[1].v_enu_mps[2] > 1.0          # 0.8 > 0.6: climbs
    run_for(bridge, 0.2, lambda: c.attitude_target(thrust=0.6))   # motor lag settles
    v1 = bridge.truth()[1].v_enu_mps[2]
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.6))
    v2 = bridge.truth()[1].v_enu_mps[2]
    # thrust = weight: only drag decelerates (D_z / m = 0.35 / 1.5 per second)
    assert v2 == pytest.approx(v1 * np.exp(-0.35 / 1.5), rel=0.03)
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.3))
    assert bridge.truth()[1].v_enu_mps[2] < -1.0          # "hover param" 0.3 falls


def test_offboard_loss_fails_safe_to_position_hold(px4):
    bridge, (c,) = px4
    px4_offboard(bridge, c, thrust=0.7)
    run_for(bridge, 1.5, lambda: c.attitude_target(thrust=0.7))
    run_for(bridge, 0.9)
    assert bridge.vehicle(1).mode == "OFFBOARD"     # within COM_OF_LOSS_T = 1 s
    run_for(bridge, 0.2)
    assert bridge.vehicle(1).mode == "POSCTL"
    assert any("offboard signal lost" in m.text for m in c.of_type("STATUSTEXT"))
    run_for(bridge, 5.0)
    t = bridge.truth()[1]
    assert t.armed and not t.on_ground and np.linalg.norm(t.v_enu_mps) < 0.2
    assert c.of_type("HEARTBEAT")[-1].system_status == 5   # CRITICAL while in failsafe


def test_offboard_loss_with_land_action_lands_and_disarms():
    bridge, (c,) = make_bridge("px4", params={"COM_OBL_RC_ACT": 4})
    px4_offboard(bridge, c, thrust=0.6)
    run_for(bridge, 0.5, lambda: c.attitude_target(thrust=0.6))
    run_for(bridge, 1.2)
    assert bridge.vehicle(1).mode == "AUTO.LAND"
    assert bridge.truth()[1].p_enu_m[2] > 1.0
    run_for(bridge, 9.0)
    t = bridge.truth()[1]
    assert t.on_ground and not t.armed


def test_params_are_bytewise_and_autopilot_version_says_so(px4):
    bridge, (c,) = px4
    from mavclient import mavlink
    c.send(mavlink.MAVLink_param_request_read_message(1, 1, b"COM_OBL_RC_ACT", -1))
    c.param_set("COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", 5))[0], 6)
    c.send(mavlink.MAVLink_param_request_list_message(1, 1))
    c.command(512, 148.0)
    bridge.step(FRAME_S)
    values = c.of_type("PARAM_VALUE")
    first = values[0]
    assert first.param_id == "COM_OBL_RC_ACT" and first.param_type == 6
    assert struct.unpack("<i", struct.pack("<f", first.param_value))[0] == 0
    assert struct.unpack("<i", struct.pack("<f", values[1].param_value))[0] == 5
    assert bridge.vehicle(1).params["COM_OBL_RC_ACT"] == 5
    listed = {m.param_id for m in values[2:]}
    assert {"MPC_THR_HOVER", "COM_OF_LOSS_T", "MAV_SYS_ID", "COM_DISARM_LAND"} <= listed
    assert all(m.param_count == len(listed) for m in values)
    ver = c.of_type("AUTOPILOT_VERSION")[-1]
    # MAVLINK2 (8192), SET_ATTITUDE_TARGET (64), PARAM_ENCODE_BYTEWISE (16) of MAV_PROTOCOL_CAPABILITY
    assert ver.capabilities & 8192 and ver.capabilities & 64 and ver.capabilities & 16
    assert not ver.capabilities & 131072
    assert c.last_ack(512) == 0


def test_takeoff_climbs_to_mis_takeoff_alt_then_land_disarms(px4):
    bridge, (c,) = px4
    run_for(bridge, 0.3)
    c.command(22, 0, 0, 0, 0, 0, 0, float("nan"))
    bridge.step(FRAME_S)
    assert c.last_ack(22) == 2                      # disarmed: DENIED
    c.arm()
    c.command(22, 0, 0, 0, 0, 0, 0, float("nan"))
    run_for(bridge, 6.0)
    assert c.last_ack(22) == 0
    t = bridge.truth()[1]
    assert t.p_enu_m[2] == pytest.approx(2.5, abs=0.2) and t.mode == "AUTO.LOITER"
    assert c.of_type("EXTENDED_SYS_STATE")[-1].landed_state == 2
    c.command(21)
    run_for(bridge, 8.0)
    assert c.last_ack(21) == 0
    t = bridge.truth()[1]
    assert t.on_ground and not t.armed


def test_armed_but_never_flying_disarms_after_com_disarm_prflt(px4):
    bridge, (c,) = px4
    run_for(bridge, 0.3)
    c.arm()
    run_for(bridge, 9.5)
    assert bridge.vehicle(1).armed
    run_for(bridge, 1.0)
    assert not bridge.vehicle(1).armed


def test_in_air_disarm_needs_force(px4):
    bridge, (c,) = px4
    px4_offboard(bridge, c)
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.7))
    c.command(400, 0.0)
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 2 and bridge.vehicle(1).armed
    c.command(400, 0.0, 21196.0)
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 0 and not bridge.vehicle(1).armed


def test_rate_only_and_throttle_ignored_targets_are_rejected_and_counted(px4):
    bridge, (c,) = px4
    px4_offboard(bridge, c, thrust=0.3)
    c.attitude_target(thrust=0.9, type_mask=128)      # ATTITUDE_IGNORE: rate-only target
    c.attitude_target(thrust=0.9, type_mask=7 | 64)   # THROTTLE_IGNORE
    bridge.step(FRAME_S)
    v = bridge.vehicle(1)
    assert v.drops["rejected_setpoint"] == 2 and v.target.throttle == pytest.approx(0.3)


def test_arming_before_the_ekf_is_ready_is_denied_and_sys_status_says_not_armable():
    """PX4 refuses arming until its health checks pass and clears SYS_STATUS's
    PREARM_CHECK health bit meanwhile (MAVSDK health.is_armable); once ready the
    same command is accepted."""
    bridge, (c,) = make_bridge("px4", ready_after_s=2.0)
    bridge.step(FRAME_S)
    c.arm()
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 2 and not bridge.vehicle(1).armed
    assert any("Arming denied" in m.text for m in c.of_type("STATUSTEXT"))
    early = c.of_type("SYS_STATUS")[-1]
    assert not early.onboard_control_sensors_health & (1 << 28)
    assert not early.onboard_control_sensors_health & 32           # GPS not yet healthy
    run_for(bridge, 2.0)
    late = c.of_type("SYS_STATUS")[-1]
    assert late.onboard_control_sensors_health & (1 << 28) and late.onboard_control_sensors_health & 32
    # PX4's SYS_STATUS has no geofence bit at all (SYS_STATUS.hpp fills none)
    assert not (late.onboard_control_sensors_present | late.onboard_control_sensors_enabled
                | late.onboard_control_sensors_health) & (1 << 20)
    c.arm()
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 0 and bridge.vehicle(1).armed


def test_offboard_while_disarmed_then_arm_needs_the_setpoints_to_keep_coming(px4):
    """The other MAVSDK order: start offboard disarmed, then arm. PX4 checks the
    offboard signal as OFFBOARD's mode requirement, for arming too."""
    bridge, (c,) = px4
    run_for(bridge, 0.3)
    c.attitude_target(thrust=0.7)
    c.set_mode_px4_offboard()
    bridge.step(FRAME_S)
    assert c.last_ack(176) == 0 and bridge.vehicle(1).mode == "OFFBOARD"
    run_for(bridge, 1.2)                       # setpoints stopped: signal lost
    c.arm()
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 2 and not bridge.vehicle(1).armed
    assert any("offboard signal lost" in m.text for m in c.of_type("STATUSTEXT"))
    run_for(bridge, 0.1, lambda: c.attitude_target(thrust=0.7))
    c.arm()
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.7))
    t = bridge.truth()[1]
    assert t.armed and t.mode == "OFFBOARD" and t.v_enu_mps[2] > 1.0
