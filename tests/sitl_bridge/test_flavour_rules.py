"""The emulated autopilots' rules, one by one (sitl_bridge/flavours.py), each at its
edges: what PX4 and ArduCopter answer to a mode request, an attitude target, a
position target, a mission download; their landing and climb speeds; the HEARTBEAT
state and SYS_STATUS bits. Pure: a stand-in vehicle with just the fields a rule reads."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sitl_bridge import flavours as fl
from sitl_bridge import packets

PX4, AP = fl.FLAVOURS["px4"], fl.FLAVOURS["ardupilot"]
CUSTOM = fl.MODE_FLAG_CUSTOM


def vehicle(**kw):
    base = dict(mode="GUIDED", params={}, ready=lambda: True, target=None,
                setpoint_age_s=lambda: 0.0, has_flown=False,
                p_enu_m=np.zeros(3), home_enu_m=np.zeros(3))
    base.update(kw)
    return SimpleNamespace(**base)


def test_px4_do_set_mode_main_and_sub_modes():
    assert PX4.mode_from_do_set_mode(0, 4, 3) is None              # no custom-mode flag
    assert PX4.mode_from_do_set_mode(CUSTOM | 128, 6, 0) == "OFFBOARD"
    assert PX4.mode_from_do_set_mode(CUSTOM, 4, 0) == "AUTO.LOITER"  # AUTO alone = LOITER
    assert PX4.mode_from_do_set_mode(CUSTOM, 4, 2) == "AUTO.TAKEOFF"
    assert PX4.mode_from_do_set_mode(CUSTOM, 4, 6) == "AUTO.LAND"
    assert PX4.mode_from_do_set_mode(CUSTOM, 6, 3) == "OFFBOARD"    # sub ignored off AUTO
    assert PX4.mode_from_do_set_mode(CUSTOM, 3.0, 0.0) == "POSCTL"
    assert PX4.mode_from_do_set_mode(CUSTOM, 9, 0) is None
    assert PX4.mode_from_do_set_mode(CUSTOM, 4, 9) is None
    assert AP.mode_from_do_set_mode(CUSTOM, 4, 7) == "GUIDED" and AP.mode_from_do_set_mode(0, 4, 0) is None
    assert AP.mode_from_do_set_mode(CUSTOM, 99, 0) is None


def _msg(mask):
    return SimpleNamespace(type_mask=mask)


def test_attitude_target_rules():
    v = vehicle(mode="OFFBOARD")
    assert PX4.attitude_target_rule(v, _msg(7), 1.0) is None
    assert PX4.attitude_target_rule(v, _msg(7 | 128), 1.0) == \
        "attitude ignored (rate-only targets unsupported)"
    assert PX4.attitude_target_rule(v, _msg(64), 1.0) == "throttle ignored (unsupported)"
    g = vehicle(mode="GUIDED")
    assert AP.attitude_target_rule(g, _msg(7), 1.0) is None
    assert AP.attitude_target_rule(vehicle(mode="GUIDED_NOGPS"), _msg(0), 1.0) is None
    assert AP.attitude_target_rule(vehicle(mode="LOITER"), _msg(7), 1.0) == \
        "not in GUIDED (mode LOITER)"
    assert AP.attitude_target_rule(g, _msg(64 | 7), 1.0) == "THROTTLE_IGNORE set"
    assert AP.attitude_target_rule(g, _msg(3), 1.0) == "partial body-rate mask"
    assert AP.attitude_target_rule(g, _msg(1), 1.0) == "partial body-rate mask"
    assert AP.attitude_target_rule(g, _msg(7 | 128), 1.0) == \
        "attitude ignored (rate-only targets unsupported)"
    # AP_Math is_unit_length: |1 - |q|^2| < 1e-3
    assert AP.attitude_target_rule(g, _msg(7), math.sqrt(1 - 0.00099)) is None
    assert AP.attitude_target_rule(g, _msg(7), math.sqrt(1 + 0.00099)) is None
    assert AP.attitude_target_rule(g, _msg(7), math.sqrt(1 - 0.0011)) == "non-unit quaternion"
    assert AP.attitude_target_rule(g, _msg(7), math.sqrt(1 + 0.0011)) == "non-unit quaternion"


def test_position_targets_missions_and_disarm_delays():
    assert AP.position_target_rule(vehicle(mode="GUIDED")) is None
    assert AP.position_target_rule(vehicle(mode="GUIDED_NOGPS")) == \
        "not in GUIDED (mode GUIDED_NOGPS)"
    assert PX4.position_target_rule(vehicle()) == \
        "position targets are not emulated for this autopilot"
    assert [AP.mission_count(t) for t in (0, 1, 2, 255)] == [1, 0, 0, None]
    assert [PX4.mission_count(t) for t in (0, 1, 2, 255)] == [0, 0, 0, 0]
    p = {"COM_DISARM_LAND": 2.0, "COM_DISARM_PRFLT": 10.0, "DISARM_DELAY": 7}
    assert PX4.disarm_delay_s(vehicle(params=p, has_flown=True)) == 2.0
    assert PX4.disarm_delay_s(vehicle(params=p, has_flown=False)) == 10.0
    assert AP.disarm_delay_s(vehicle(mode="LAND", params=p)) == 1.0
    d = AP.disarm_delay_s(vehicle(mode="GUIDED", params=p))
    assert d == 7.0 and isinstance(d, float)


def test_px4_offboard_signal_and_arming_in_offboard():
    p = {"COM_OF_LOSS_T": 1.0}
    assert not PX4.offboard_available(vehicle(params=p, target=None))
    assert PX4.offboard_available(vehicle(params=p, target=1, setpoint_age_s=lambda: 0.99))
    assert not PX4.offboard_available(vehicle(params=p, target=1, setpoint_age_s=lambda: 1.0))
    assert not fl.Flavour().offboard_available(vehicle())
    lost = vehicle(mode="OFFBOARD", params=p, target=None)
    assert PX4.arm_refusal(lost) == "Arming denied: offboard signal lost"
    assert PX4.arm_refusal(vehicle(mode="POSCTL", params=p)) is None
    assert PX4.arm_refusal(vehicle(mode="OFFBOARD", params=p, target=1)) is None
    assert fl.Flavour().arm_refusal(lost) is None


def test_px4_land_speed_is_gradual_between_the_two_altitudes():
    p = {"MPC_LAND_ALT2": 5.0, "MPC_LAND_ALT1": 10.0, "MPC_LAND_SPEED": 0.7,
         "MPC_Z_V_AUTO_DN": 1.5}

    def at(h, params=p):
        return PX4.land_speed_mps(vehicle(params=params, p_enu_m=np.array([0, 0, h - 30.0]),
                                          home_enu_m=np.array([0, 0, -30.0])))
    assert at(0.0) == 0.7 and at(5.0) == 0.7 and at(10.0) == 1.5 and at(40.0) == 1.5
    assert at(7.5) == pytest.approx(1.1) and at(6.0) == pytest.approx(0.86)
    # ALT1 below ALT2: no band, the land speed up to ALT2 and the auto speed above
    q = {**p, "MPC_LAND_ALT1": 3.0}
    assert at(5.0, q) == 0.7 and at(5.01, q) == 1.5


def test_arducopter_climb_rates_from_the_thrust_field_and_the_idle_stick():
    p = {"WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0}
    assert AP.climb_rate_mps(0.5, p) == 0.0
    assert AP.climb_rate_mps(1.0, p) == pytest.approx(2.5)
    assert AP.climb_rate_mps(0.75, p) == pytest.approx(1.25)
    assert AP.climb_rate_mps(0.0, p) == pytest.approx(-1.5)
    assert AP.climb_rate_mps(0.25, p) == pytest.approx(-0.75)
    ap = fl.ArduPilotFlavour()
    q = {"PILOT_SPEED_UP": 250.0, "PILOT_SPEED_DN": 0.0}
    for thr, want in ((0.0, -2.5), (200.0, -1.25), (400.0, 0.0), (500.0, 0.0), (600.0, 0.0),
                      (800.0, 1.25), (1000.0, 2.5)):
        ap.rc_throttle_control = thr
        assert ap.pilot_climb_rate_mps(q) == pytest.approx(want), thr
    ap.rc_throttle_control = 0.0
    assert ap.pilot_climb_rate_mps({**q, "PILOT_SPEED_DN": 150.0}) == pytest.approx(-1.5)
    assert fl.ArduPilotFlavour.rc_throttle_control == 0.0      # SITL's idle throttle stick


def test_heartbeat_state_and_sys_status_bits():
    base, custom, status = PX4.heartbeat_modes("OFFBOARD", armed=True, failsafe=False)
    assert custom == 6 << 16 and base & CUSTOM and base & fl.MODE_FLAG_ARMED
    assert status == fl.MAV_STATE_ACTIVE
    base, _, status = PX4.heartbeat_modes("OFFBOARD", armed=False, failsafe=False)
    assert not base & fl.MODE_FLAG_ARMED and status == fl.MAV_STATE_STANDBY
    assert PX4.heartbeat_modes("OFFBOARD", armed=True, failsafe=True)[2] == fl.MAV_STATE_CRITICAL
    assert base == CUSTOM | PX4.modes["OFFBOARD"].base_flags
    present = packets.SENSORS_PRESENT
    p = {"ARMING_CHECK": 1, "COM_OF_LOSS_T": 1.0}
    ready = vehicle(mode="POSCTL", params=p)
    assert PX4.sys_status_bits(ready) == (present, present, present | packets.SENSOR_PREARM_CHECK)
    unready = vehicle(mode="POSCTL", params=p, ready=lambda: False)
    assert PX4.sys_status_bits(unready) == (present, present, present & ~packets.SENSOR_GPS)
    lost = vehicle(mode="OFFBOARD", params=p, target=None)      # arming would be refused
    assert PX4.sys_status_bits(lost)[2] == present
    pre, fence = packets.SENSOR_PREARM_CHECK, packets.SENSOR_GEOFENCE
    assert AP.sys_status_bits(vehicle(params=p)) == (present | pre, present | pre,
                                                     present | fence | pre)
    assert AP.sys_status_bits(vehicle(params={"ARMING_CHECK": 0}, ready=lambda: False)) == (
        present | pre, present, (present & ~packets.SENSOR_GPS) | fence)


def test_versions_and_the_registry():
    assert fl._version(1, 14, 0) == (1 << 24) | (14 << 16) | 255
    assert fl._version(4, 5, 7) == 0x040507FF
    assert fl.get_flavour("px4") is PX4
    with pytest.raises(ValueError, match=r"^unknown autopilot flavour 'inav'; known: "
                                         r"\['ardupilot', 'px4'\]$"):
        fl.get_flavour("inav")


def _pilot_vehicle(mode, landed=False):
    from sitl_bridge import autopilot_control as ac
    calls = []
    v = SimpleNamespace(demand=ac.DemandArrays.zeros(1), index=0, landed=landed, mode=mode,
                        params={"PILOT_SPEED_UP": 250.0, "PILOT_SPEED_DN": 150.0},
                        hold_p_enu_m=np.array([3.0, 4.0, -10.0]), p_enu_m=np.array([1.0, 2.0, -9.0]),
                        hold_yaw_enu_rad=0.3)
    v.demand_position = lambda p, up, dn: calls.append((tuple(float(x) for x in p), up, dn))
    return v, calls


def test_arducopter_pilot_modes_with_the_idle_rc():
    """SITL's RC with the throttle stick at the bottom: LOITER holds x/y and descends at
    the stick's rate (a target 100 m below, down at PILOT_SPEED_DN, up limit
    PILOT_SPEED_UP); ALT_HOLD levels at the held heading and descends the same way;
    STABILIZE passes the stick to the motors. Mid stick: LOITER holds its height."""
    from sitl_bridge import autopilot_control as ac
    ap = fl.ArduPilotFlavour()
    v, calls = _pilot_vehicle("LOITER")
    ap._pilot_without_rc(v)
    assert calls == [((3.0, 4.0, -109.0), 2.5, 1.5)]
    ap.rc_throttle_control = 500.0                      # in the dead band: hold the height
    v, calls = _pilot_vehicle("LOITER")
    ap._pilot_without_rc(v)
    assert calls == [((3.0, 4.0, -10.0), 2.5, 2.5)]
    ap.rc_throttle_control = 800.0                      # stick up: a target 100 m above
    v, calls = _pilot_vehicle("LOITER")
    ap._pilot_without_rc(v)
    assert calls == [((3.0, 4.0, 91.0), pytest.approx(1.25), 2.5)]
    ap.rc_throttle_control = 700.0                      # a slow climb: its own rate limits
    v, calls = _pilot_vehicle("LOITER")
    ap._pilot_without_rc(v)
    assert calls == [((3.0, 4.0, 91.0), pytest.approx(0.625), 2.5)]
    ap = fl.ArduPilotFlavour()
    v, calls = _pilot_vehicle("ALT_HOLD")
    ap._pilot_without_rc(v)
    d = v.demand
    psi = math.pi / 2 - 0.3                             # NED yaw of ENU heading 0.3 rad
    assert not calls and d.kind[0] == ac.ATT_CLIMB and d.climb_mps[0] == pytest.approx(-1.5)
    assert d.level[0] and d.q_target_ned_frd[0] == pytest.approx(
        [math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
    ap.rc_throttle_control = 250.0
    v, calls = _pilot_vehicle("STABILIZE")
    ap._pilot_without_rc(v)
    assert v.demand.kind[0] == ac.ATT_THRUST and v.demand.throttle[0] == 0.25
    assert v.demand.level[0]
    v, calls = _pilot_vehicle("LOITER", landed=True)    # on the ground: motors idle
    v.demand.kind[0] = ac.POSITION
    ap._pilot_without_rc(v)
    assert v.demand.kind[0] == ac.IDLE and not calls


def test_ardupilot_flies_attitude_targets_within_angle_max():
    """ModeGuided::angle_control_run: a 40 deg roll target is flown at ANGLE_MAX (30 deg)
    with its yaw kept; one inside it as sent; the roll/pitch split kept when scaled."""
    import math
    from sitl_bridge.flavours import lean_limited
    from sitl_bridge.inner_loops import euler_to_quat as q_of
    lim = math.radians(30.0)
    got = lean_limited(q_of(math.radians(40), 0.0, 0.5), lim)
    assert got == pytest.approx(q_of(lim, 0.0, 0.5), abs=1e-9)
    inside = q_of(math.radians(20), math.radians(10), -1.0)
    assert lean_limited(inside, lim) == inside
    k = lim / math.hypot(math.radians(30), math.radians(40))
    assert lean_limited(q_of(math.radians(30), math.radians(40), 0.2), lim) == pytest.approx(
        q_of(math.radians(30) * k, math.radians(40) * k, 0.2), abs=1e-9)
