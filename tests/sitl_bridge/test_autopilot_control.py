"""The emulated autopilot's own controllers (sitl_bridge/autopilot_control.py), with
hand-worked numbers.

ArduCopter's angle boost (AC_AttitudeControl_Multi::get_throttle_boosted): throttle x
clip(10 cos_tilt, 0, 1) / clip(cos_tilt_target, 0.1, 1), capped at 1. The thrust-axis
attitude: body z along b3, nose at the yaw. The demand kinds: IDLE no thrust, level at
the current heading; ATT_THRUST throttle x newtons per throttle; ATT_CLIMB m (g +
clip(k (climb - v_z), -0.7 g, g)) + D v_z over clip(cos tilt, 0.5, 1); POSITION the
cascade p -> v (xy speed 5 m/s, up/down limits) -> a (tilt 35 deg, vertical -0.7 g..g)
-> force m (a + g) + D v. Thrust clipped to [0, thrust_max].
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_bridge import autopilot_control as ac
from swarmctl import frames

G = 9.81


@pytest.mark.parametrize("thr, cos_tilt, cos_target, want", [
    (0.5, 1.0, 1.0, 0.5),            # level, level target: as is
    (0.3, 1.0, 0.5, 0.6),            # target 60 deg: x 2
    (0.6, 1.0, 0.5, 1.0),            # capped at 1 (the motors)
    (0.05, 1.0, 0.05, 0.5),          # the boost is at most x 10 (cos clipped at 0.1)
    (0.05, 1.0, 0.1, 0.5),
    (0.3, 1.0, 1.5, 0.3),            # clipped at 1: no reduction
    (0.3, 0.05, 1.0, 0.15),          # nearly inverted: x 10 cos = 0.5
    (0.3, 0.1, 1.0, 0.3),            # 10 cos = 1: full
    (0.3, 0.2, 1.0, 0.3),            # 10 cos = 2, clipped at 1
    (0.3, -0.5, 1.0, 0.0),           # inverted: nothing
])
def test_angle_boost(thr, cos_tilt, cos_target, want):
    assert ac.angle_boost(thr, cos_tilt, cos_target) == pytest.approx(want)


@pytest.mark.parametrize("b3, yaw_deg, want_deg", [
    ((0.0, 0.0, 1.0), 40.0, (0.0, 0.0, 40.0)),
    ((0.5, 0.0, math.sqrt(0.75)), 0.0, (0.0, 30.0, 0.0)),       # thrust toward the nose: pitch
    ((0.0, 0.5, math.sqrt(0.75)), 90.0, (0.0, 30.0, 90.0)),     # nose north, tilted north
    ((0.0, -0.5, math.sqrt(0.75)), 0.0, (30.0, 0.0, 0.0)),      # toward the right: roll
    ((0.0, 0.5, math.sqrt(0.75)), 0.0, (-30.0, 0.0, 0.0)),
])
def test_attitude_from_thrust_axis(b3, yaw_deg, want_deg):
    e = ac.attitude_from_thrust_axis(*b3, math.radians(yaw_deg))
    assert np.degrees(e) == pytest.approx(want_deg, abs=1e-9)
    r = frames.euler_zyx_to_rot(np.array(e))
    assert r[:, 2] == pytest.approx(b3)


def test_demand_arrays_start_idle_level_with_unit_speed_limits():
    d = ac.DemandArrays.zeros(2)
    assert (d.kind == ac.IDLE).all() and d.q_target_ned_frd.tolist() == [[1, 0, 0, 0]] * 2
    # the kernel's types: integer kinds, boolean flags
    assert d.kind.dtype.kind == "i" and d.level.dtype == bool and d.boost.dtype == bool
    assert d.v_up_max_mps.tolist() == [1, 1] and d.v_dn_max_mps.tolist() == [1, 1]
    assert not d.level.any() and not d.boost.any() and d.throttle.tolist() == [0, 0]
    assert d.climb_mps.tolist() == [0, 0] and d.p_target_enu_m.shape == (2, 3)
    assert d.yaw_target_enu_rad.tolist() == [0, 0] and not d.p_target_enu_m.any()
    g = ac.HoldGains()
    assert (g.pos_p_per_s, g.vel_p_per_s, g.climb_p_per_s, g.vel_xy_max_mps) == (1, 3, 4, 5)
    assert g.tilt_max_rad == pytest.approx(math.radians(35))


def _run(d, p=None, v=None, r=None, mass=2.0, drag=(0.0, 0.0, 0.0), npt=40.0, tmax=None):
    n = d.kind.shape[0]
    p = np.zeros((n, 3)) if p is None else np.asarray(p, float).reshape(n, 3)
    v = np.zeros((n, 3)) if v is None else np.asarray(v, float).reshape(n, 3)
    r = np.broadcast_to(np.eye(3), (n, 3, 3)) if r is None else np.asarray(r, float).reshape(n, 3, 3)
    return ac.autopilot_commands(d, p, v, r, np.full(n, mass), np.tile(drag, (n, 1)),
                                 np.full(n, npt), tmax)


def _yaw(deg):
    return frames.euler_zyx_to_rot(np.radians([0.0, 0.0, deg]))


def test_idle_is_no_thrust_level_at_the_current_heading():
    d = ac.DemandArrays.zeros(1)
    r = frames.euler_zyx_to_rot(np.radians([10.0, -5.0, 70.0]))
    thrust, euler, weight = _run(d, r=r)
    assert thrust.tolist() == [0.0]
    assert np.degrees(euler[0]) == pytest.approx([0.0, 0.0, 70.0])
    assert weight.tolist() == pytest.approx([2.0 * G])


def _q_ned_frd(roll_deg, pitch_deg, yaw_ned_deg):
    """MAVLink attitude quaternion (NED/FRD, ZYX)."""
    r = frames.euler_zyx_to_rot(np.radians([roll_deg, pitch_deg, yaw_ned_deg]))
    return frames.rot_to_quat(r)


def test_att_thrust_flies_the_target_with_throttle_times_newtons_per_throttle():
    """Target NED roll 10, pitch 20 (nose up), yaw 30 (north-east): ENU/FLU roll 10,
    pitch -20, yaw 60; throttle 0.5 x 40 N."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.ATT_THRUST
    d.q_target_ned_frd[0] = _q_ned_frd(10.0, 20.0, 30.0)
    d.throttle[0] = 0.5
    thrust, euler, _ = _run(d)
    assert thrust[0] == pytest.approx(20.0)
    assert np.degrees(euler[0]) == pytest.approx([10.0, -20.0, 60.0])
    d.level[0] = True                                   # heading only
    thrust, euler, _ = _run(d)
    assert np.degrees(euler[0]) == pytest.approx([0.0, 0.0, 60.0]) and thrust[0] == 20.0


def test_att_thrust_with_boost_divides_by_the_targets_tilt_cosine():
    """Target roll 60 deg: cos 0.5, throttle 0.3 -> 0.6 -> 24 N; boost is ignored with
    ``boost`` off, and taken from the current tilt's cosine (10 cos, clipped)."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.ATT_THRUST
    d.q_target_ned_frd[0] = _q_ned_frd(60.0, 0.0, 0.0)
    d.throttle[0] = 0.3
    assert _run(d)[0][0] == pytest.approx(12.0)
    d.boost[0] = True
    assert _run(d)[0][0] == pytest.approx(24.0)
    r = frames.euler_zyx_to_rot(np.radians([87.1, 0.0, 0.0]))      # cos = 0.0506: x 0.506
    assert _run(d, r=r)[0][0] == pytest.approx(24.0 * 10 * math.cos(math.radians(87.1)),
                                               rel=1e-6)


def test_att_climb_closes_a_vertical_speed_loop():
    """m = 2 kg, k = 4/s: climb 1 m/s at rest -> a 4 -> 2 (9.81 + 4) = 27.62 N; drag
    D_z = 0.5 at v_z = -1: + (-0.5) and a = 4 (1 + 1) = 8; limits g and -0.7 g."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.ATT_CLIMB
    d.climb_mps[0] = 1.0
    d.q_target_ned_frd[0] = _q_ned_frd(0.0, 0.0, 90.0)              # nose east: ENU yaw 0
    thrust, euler, _ = _run(d)
    assert thrust[0] == pytest.approx(2.0 * (G + 4.0))
    assert np.degrees(euler[0]) == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    thrust, _, _ = _run(d, v=[0.0, 0.0, -1.0], drag=(0.0, 0.0, 0.5))
    assert thrust[0] == pytest.approx(2.0 * (G + 8.0) - 0.5)
    d.climb_mps[0] = 10.0
    assert _run(d)[0][0] == pytest.approx(2.0 * 2 * G)                # a capped at g
    d.climb_mps[0] = -10.0
    assert _run(d)[0][0] == pytest.approx(2.0 * 0.3 * G)              # at -0.7 g


def test_att_climb_divides_by_the_tilt_cosine_clipped_at_one_half():
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.ATT_CLIMB
    r40 = frames.euler_zyx_to_rot(np.radians([40.0, 0.0, 0.0]))
    assert _run(d, r=r40)[0][0] == pytest.approx(2.0 * G / math.cos(math.radians(40)))
    r70 = frames.euler_zyx_to_rot(np.radians([70.0, 0.0, 0.0]))
    assert _run(d, r=r70)[0][0] == pytest.approx(2.0 * G / 0.5)


def test_position_hold_climbs_within_its_up_limit_level_at_the_yaw_target():
    """1 m below the target at rest: v_d = 1 m/s (pos_p 1) limited to v_up 0.5 ->
    a_z = 3 (0.5) = 1.5 -> 2 (9.81 + 1.5) N, level at the yaw target."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.POSITION
    d.p_target_enu_m[0] = [0.0, 0.0, 11.0]
    d.v_up_max_mps[0] = 0.5
    d.yaw_target_enu_rad[0] = math.radians(-45.0)
    thrust, euler, _ = _run(d, p=[0.0, 0.0, 10.0])
    assert thrust[0] == pytest.approx(2.0 * (G + 1.5))
    assert np.degrees(euler[0]) == pytest.approx([0.0, 0.0, -45.0], abs=1e-9)
    d.p_target_enu_m[0] = [0.0, 0.0, 5.0]                             # 5 m above: down
    d.v_dn_max_mps[0] = 2.0
    thrust, _, _ = _run(d, p=[0.0, 0.0, 10.0])
    assert thrust[0] == pytest.approx(2.0 * (G - 6.0))                 # v_d -2: a = -6
    d.v_dn_max_mps[0] = 3.0
    thrust, _, _ = _run(d, p=[0.0, 0.0, 10.0])
    assert thrust[0] == pytest.approx(2.0 * (G - 0.7 * G))             # a = -9 -> -0.7 g
    d.v_dn_max_mps[0] = 1.0
    thrust, _, _ = _run(d, p=[0.0, 0.0, 10.0], v=[0.0, 0.0, -0.5])
    assert thrust[0] == pytest.approx(2.0 * (G + 3 * (-1.0 + 0.5)))


def test_position_hold_far_away_tilts_at_most_35_degrees():
    """10 m east: v_d 10 -> 5 m/s (xy limit) -> a 15 -> g tan 35 (tilt limit): the
    force m (g tan 35, 0, g) tilts the thrust axis 35 deg toward east: pitch 35 deg at
    yaw 0, thrust m g / cos 35."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.POSITION
    d.p_target_enu_m[0] = [10.0, 0.0, 0.0]
    thrust, euler, _ = _run(d)
    assert thrust[0] == pytest.approx(2.0 * G / math.cos(math.radians(35)))
    assert np.degrees(euler[0]) == pytest.approx([0.0, 35.0, 0.0], abs=1e-9)


def test_position_hold_near_the_target_is_proportional_and_compensates_drag():
    """1 m north, moving north at 1 m/s with D = 0.4 N s/m: v_d = 1, a = 3 (1 - 1) = 0;
    the force is the drag's 0.4 N north plus the weight."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.POSITION
    d.p_target_enu_m[0] = [0.0, 1.0, 0.0]
    thrust, euler, _ = _run(d, v=[0.0, 1.0, 0.0], drag=(0.4, 0.4, 0.0))
    assert thrust[0] == pytest.approx(math.hypot(0.4, 2.0 * G))
    assert np.degrees(euler[0][0]) == pytest.approx(-math.degrees(math.atan2(0.4, 2 * G)))
    d.p_target_enu_m[0] = [0.3, -0.4, 0.0]                            # 0.5 m away, at rest
    thrust, _, _ = _run(d, drag=(0.0, 0.0, 0.0))
    assert thrust[0] == pytest.approx(math.hypot(2.0 * 3 * 0.5, 2.0 * G))


def test_thrust_is_clipped_to_the_airframes_maximum():
    d = ac.DemandArrays.zeros(2)
    d.kind[:] = ac.ATT_THRUST
    d.throttle[:] = 1.0
    thrust, _, _ = _run(d, tmax=np.array([30.0, 50.0]))
    assert thrust.tolist() == [30.0, 40.0]
    thrust, _, _ = _run(d)
    assert thrust.tolist() == [40.0, 40.0]


def test_each_vehicle_gets_its_own_demand():
    d = ac.DemandArrays.zeros(3)
    d.kind[:] = [ac.IDLE, ac.ATT_THRUST, ac.ATT_CLIMB]
    d.throttle[1] = 0.25
    thrust, euler, weight = _run(d)
    assert thrust.tolist() == pytest.approx([0.0, 10.0, 2.0 * G])
    assert weight.shape == (3,)


def test_small_speeds_accelerations_and_forces_are_not_floored():
    """The limits divide by the length of a vector guarded only against zero (1e-9), so
    lengths below 1 are what they are: xy speed limit 0.5 m/s and 0.3 m off: v_d = 0.3,
    not scaled; tilt limit 3 deg (a <= g tan 3 = 0.514) with a = 3 * 0.3 = 0.9: a limited
    to 0.514 exactly; a 0.1 kg vehicle descending hard, 10 m off: the force 0.1 (g tan 35,
    0, 0.3 g) is 0.747 N, its axis 66.8 deg from vertical."""
    d = ac.DemandArrays.zeros(1)
    d.kind[0] = ac.POSITION
    d.p_target_enu_m[0] = [0.3, 0.0, 0.0]
    gains = ac.HoldGains(vel_xy_max_mps=0.5)
    thrust, euler, _ = ac.autopilot_commands(d, np.zeros((1, 3)), np.zeros((1, 3)),
                                             np.eye(3)[None], np.array([2.0]), np.zeros((1, 3)),
                                             np.array([40.0]), None, gains)
    assert thrust[0] == pytest.approx(math.hypot(2.0 * 3 * 0.3, 2.0 * G))
    gains = ac.HoldGains(tilt_max_rad=math.radians(3.0))
    thrust, euler, _ = ac.autopilot_commands(d, np.zeros((1, 3)), np.zeros((1, 3)),
                                             np.eye(3)[None], np.array([2.0]), np.zeros((1, 3)),
                                             np.array([40.0]), None, gains)
    a = G * math.tan(math.radians(3.0))
    assert thrust[0] == pytest.approx(math.hypot(2.0 * a, 2.0 * G))
    assert math.degrees(euler[0][1]) == pytest.approx(3.0)
    d.p_target_enu_m[0] = [10.0, 0.0, -20.0]
    d.v_dn_max_mps[0] = 5.0
    thrust, euler, _ = _run(d, mass=0.1)
    fx, fz = 0.1 * G * math.tan(math.radians(35.0)), 0.1 * 0.3 * G
    assert thrust[0] == pytest.approx(math.hypot(fx, fz))
    assert math.degrees(euler[0][1]) == pytest.approx(math.degrees(math.atan2(fx, fz)))
    assert euler[0][0] == pytest.approx(0.0, abs=1e-12)
