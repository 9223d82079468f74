"""ArduCopter modes without a pilot, and GUIDED position targets.

ArduPilot SITL's RC input when nobody flies: sticks centred, throttle at its
minimum. LOITER / ALT_HOLD take their climb rate from the throttle stick
(Copter::get_pilot_desired_climb_rate: full low = -PILOT_SPEED_DN, 0 meaning
PILOT_SPEED_UP = 2.5 m/s), STABILIZE passes it to the motors. A companion
that wants the vehicle to stay must use GUIDED with a position target
(ModeGuided::set_destination, held without a timeout).
"""
import numpy as np
import pytest

from bridge_helpers import FRAME_S, ardupilot_guided_armed, make_bridge, run_for
from mavclient import position_target_global_int, position_target_local_ned

GUIDED, LOITER, ALT_HOLD, STABILIZE = 4, 5, 2, 0


def airborne(bridge, c, alt_m=10.0):
    ardupilot_guided_armed(bridge, c)
    c.command(22, 0, 0, 0, 0, 0, 0, alt_m)
    run_for(bridge, alt_m / 2.5 + 3.0)
    assert bridge.truth()[1].p_enu_m[2] == pytest.approx(alt_m, abs=0.3)


def test_loiter_without_rc_descends_at_pilot_speed_lands_and_disarms(ardupilot):
    bridge, (c,) = ardupilot
    airborne(bridge, c, 10.0)
    xy0 = bridge.truth()[1].p_enu_m[:2].copy()
    c.set_mode_ardupilot(LOITER)
    run_for(bridge, 2.0)
    t = bridge.truth()[1]
    assert t.mode == "LOITER" and t.v_enu_mps[2] == pytest.approx(-2.5, abs=0.1)
    assert np.allclose(t.p_enu_m[:2], xy0, atol=0.1)       # x/y still held
    run_for(bridge, 4.0)
    t = bridge.truth()[1]
    assert t.on_ground and t.armed                          # landed; DISARM_DELAY 10 s
    run_for(bridge, 10.5)
    assert not bridge.truth()[1].armed


def test_pilot_speed_dn_sets_the_loiter_descent():
    bridge, (c,) = make_bridge("ardupilot", params={"PILOT_SPEED_DN": 100})
    airborne(bridge, c, 10.0)
    c.set_mode_ardupilot(LOITER)
    run_for(bridge, 2.0)
    assert bridge.truth()[1].v_enu_mps[2] == pytest.approx(-1.0, abs=0.05)


def test_alt_hold_descends_and_stabilize_with_throttle_low_falls(ardupilot):
    bridge, (c,) = ardupilot
    airborne(bridge, c, 20.0)
    c.set_mode_ardupilot(ALT_HOLD)
    run_for(bridge, 2.0)
    assert bridge.truth()[1].v_enu_mps[2] == pytest.approx(-2.5, abs=0.1)
    c.set_mode_ardupilot(STABILIZE)
    run_for(bridge, 1.0)
    assert bridge.truth()[1].v_enu_mps[2] < -6.0             # motors at zero: about g


def test_guided_position_target_at_the_current_position_holds_without_a_timeout(ardupilot):
    bridge, (c,) = ardupilot
    airborne(bridge, c, 10.0)
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.6, q=(0.9962, 0.0872, 0.0, 0.0)))
    t = bridge.truth()[1]                                  # moving: rolled 10 deg, climbing
    assert np.linalg.norm(t.v_enu_mps) > 1.0
    c.clear()
    c.command(511, 33.0, 100000.0)                         # GLOBAL_POSITION_INT at 10 Hz
    bridge.step(FRAME_S)
    gpi = c.of_type("GLOBAL_POSITION_INT")[-1]
    p_hold = bridge.truth()[1].p_enu_m.copy()
    c.send(position_target_global_int(1, gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.relative_alt * 1e-3))
    run_for(bridge, 30.0)                                  # 10x GUID_TIMEOUT, nothing else sent
    t = bridge.truth()[1]
    assert t.mode == "GUIDED" and t.armed and not t.on_ground
    assert np.allclose(t.p_enu_m, p_hold, atol=0.15) and np.linalg.norm(t.v_enu_mps) < 0.05
    v = bridge.vehicle(1)
    assert v.drops["rejected_setpoint"] == 0 and not v.guided_timed_out


def test_local_ned_target_is_from_home_and_an_attitude_target_takes_over_again(ardupilot):
    bridge, (c,) = ardupilot
    airborne(bridge, c, 10.0)
    c.send(position_target_local_ned(1, 4.0, -3.0, -12.0))     # 4 m N, 3 m W, 12 m up
    run_for(bridge, 12.0)
    assert np.allclose(bridge.truth()[1].p_enu_m, [-3.0, 4.0, 12.0], atol=0.15)
    run_for(bridge, 2.0, lambda: c.attitude_target(thrust=0.75))   # climb-rate 1.25 m/s
    assert bridge.truth()[1].v_enu_mps[2] == pytest.approx(1.25, abs=0.05)


def test_position_targets_outside_guided_or_with_velocities_do_not_act(ardupilot):
    bridge, (c,) = ardupilot
    airborne(bridge, c, 10.0)
    c.set_mode_ardupilot(9)                                 # LAND
    c.send(position_target_local_ned(1, 0.0, 0.0, -20.0))
    c.set_mode_ardupilot(GUIDED)
    c.send(position_target_local_ned(1, 0.0, 0.0, -20.0, type_mask=0))   # velocity too
    c.send(position_target_local_ned(1, 0.0, 0.0, -20.0, frame=11))      # terrain frame
    run_for(bridge, 2.0)
    v = bridge.vehicle(1)
    assert v.drops["rejected_setpoint"] == 2 and v.position_target is None
    assert sum(n for k, n in v.ignored.items() if "SET_POSITION_TARGET" in k) == 1
    assert bridge.truth()[1].p_enu_m[2] < 10.5


def test_px4_position_targets_are_not_emulated(px4):
    bridge, (c,) = px4
    c.send(position_target_local_ned(1, 0.0, 0.0, -5.0))
    bridge.step(FRAME_S)
    assert bridge.vehicle(1).drops["rejected_setpoint"] == 1


def test_offset_frames_are_from_the_current_position_body_ones_rotated_by_the_heading():
    bridge, (c,) = make_bridge("ardupilot", start_yaw_enu_rad=0.0)     # facing east
    airborne(bridge, c, 10.0)
    p0 = bridge.truth()[1].p_enu_m.copy()
    c.send(position_target_local_ned(1, 5.0, 0.0, 0.0, frame=9))      # BODY_OFFSET_NED: 5 m ahead
    run_for(bridge, 8.0)
    p1 = bridge.truth()[1].p_enu_m.copy()
    assert np.allclose(p1 - p0, [5.0, 0.0, 0.0], atol=0.1)            # ahead = east
    c.send(position_target_local_ned(1, 5.0, 0.0, -2.0, frame=7))     # LOCAL_OFFSET_NED: north, up
    run_for(bridge, 8.0)
    assert np.allclose(bridge.truth()[1].p_enu_m - p1, [0.0, 5.0, 2.0], atol=0.1)
