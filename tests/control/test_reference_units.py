"""The virtual leader's pieces one by one (swarmctl/control/reference.py), hand-worked.

Limits: the barriers brake at alpha = f a_omni, the reference may use (1 - f) a_omni and
a speed v with v^2/(2 alpha) <= R - D_o. A route ramps at a_max/sqrt(2) along its path;
a corner of radius R caps the cruise speed at sqrt(a_lat R). The law in the moving
frame: s uses p' - r' - h_slot, u = u_(12) - grad P^c + D (v - v_k) + m r''.
"""
import math

import numpy as np
import pytest

from swarmctl.control.band import AltitudeBand, band_gradient
from swarmctl.control.position import ControlGains, Geometry
from swarmctl.control.reference import (
    Hold,
    MissionParams,
    ReferenceError,
    ReferenceLimits,
    Route,
    altitude_force,
    brake_to_rest,
    check_speed,
    moving_frame_step,
    reference_limits,
    route_from_spec,
    slot_gradient,
    slot_potential,
    velocity_route,
)

A_MAX = math.sqrt(2.0)       # along-path ramp and lateral bound a_max/sqrt 2 = 1 m/s^2
GEOM = Geometry(5.0, 50.0, 5.0, 15.0)
NO = np.zeros((0, 3))
NONE = (np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0, bool))
ZERO_REF = (np.zeros(3), np.zeros(3), np.zeros(3))
PAPER_GAINS = ControlGains()


# --- limits -------------------------------------------------------------------------------
def test_limits_take_the_weakest_airframe_and_no_share_left_means_no_acceleration():
    """min a_omni = 4; f = 1: the barriers take it all, a_max = 0; speed sqrt(2 4 45)."""
    lim = reference_limits([6.0, 4.0], 1.0, 50.0, 5.0)
    assert lim.accel_max_mps2 == 0.0
    assert lim.speed_max_mps == pytest.approx(math.sqrt(360.0))
    half = reference_limits(4.0, 0.5, 50.0, 5.0)
    assert half.accel_max_mps2 == pytest.approx(2.0)
    assert half.speed_max_mps == pytest.approx(math.sqrt(180.0))


def test_no_room_beyond_the_clearance_allows_no_speed():
    """Detection range 5 m inside a 10 m clearance: room max(5 - 10, 0) = 0 -> 0 m/s."""
    assert reference_limits(5.0, 0.7, 5.0, 10.0).speed_max_mps == 0.0


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan"), float("inf")])
def test_check_speed_refuses_a_speed_that_is_not_positive_and_finite(speed):
    with pytest.raises(ReferenceError, match="must be a positive number"):
        check_speed(speed, ReferenceLimits(10.0, 1.0))


def test_check_speed_allows_the_limit_itself_and_refuses_without_acceleration():
    check_speed(10.0, ReferenceLimits(10.0, 1.0))
    check_speed(10.0 + 5e-10, ReferenceLimits(10.0, 1.0))
    with pytest.raises(ReferenceError, match=r"speed 10.01 m/s exceeds 10.00 m/s, the most"):
        check_speed(10.01, ReferenceLimits(10.0, 1.0))
    with pytest.raises(ReferenceError, match=r"no acceleration left .*brake_fraction = 1"):
        check_speed(1.0, ReferenceLimits(10.0, 0.0))


def test_brake_to_rest_stops_at_v_squared_over_two_a():
    """At (1, 2, 3) moving (3, 4, 0) (5 m/s), braking at 2: 2.5 s, stop 6.25 m on:
    (1 + 3.75, 2 + 5, 3). At rest: the start, 0 s (a copy)."""
    stop, t = brake_to_rest((1.0, 2.0, 3.0), (3.0, 4.0, 0.0), 2.0)
    assert t == pytest.approx(2.5) and stop == pytest.approx([4.75, 7.0, 3.0])
    start = np.array([1.0, 2.0, 3.0])
    stop0, t0 = brake_to_rest(start, (0.0, 0.0, 0.0), 2.0)
    assert t0 == 0.0 and np.array_equal(stop0, start) and stop0 is not start


# --- routes -------------------------------------------------------------------------------
@pytest.mark.parametrize("speed, accel", [(0.0, 1.0), (-1.0, 1.0), (1.0, 0.0), (1.0, -2.0)])
def test_a_route_needs_positive_speed_and_acceleration(speed, accel):
    with pytest.raises(ReferenceError, match="speed and acceleration must be positive"):
        Route((0, 0, 0), ((10, 0, 0),), speed, 0.0, False, accel)


def test_a_route_refuses_a_non_finite_start_velocity_and_a_one_point_loop():
    with pytest.raises(ReferenceError, match="start velocity must be finite"):
        Route((0, 0, 0), ((10, 0, 0),), 1.0, 0.0, False, 1.0, (np.nan, 0.0, 0.0))
    with pytest.raises(ReferenceError, match="a loop needs at least two waypoints"):
        Route((0, 0, 0), ((10, 0, 0),), 1.0, 0.0, True, 1.0)
    Route((0, 0, 0), ((10, 0, 0), (10, 10, 0), (0, 10, 0)), 1.0, 0.0, True, 1.0)


def test_a_tight_corner_lowers_the_cruise_speed_to_sqrt_a_lat_r():
    """5 m/s wants R = 25 m; legs of 10 m give R = 5 m (tangent 5 m): cruise sqrt(1 * 5)."""
    r = Route((0, 0, 0), ((10, 0, 0), (10, 10, 0)), 5.0, 0.0, False, A_MAX)
    assert r.cruise_speed_mps == pytest.approx(math.sqrt(5.0))
    wide = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0)), 5.0, 0.0, False, A_MAX)
    assert wide.cruise_speed_mps == 5.0


def test_a_trapezoid_on_the_boundary_and_the_end_time():
    """100 m at 10 m/s with a = 1: the ramps alone need v^2/a = 100 m: duration
    2 v/a = 20 s (the trapezoid formula L/v + v/a = 10 + 10 agrees); end_s adds t_start."""
    r = Route((0, 0, 0), ((100, 0, 0),), 10.0, 3.0, False, A_MAX)
    assert r.duration_s == pytest.approx(20.0) and r.end_s == pytest.approx(23.0)
    assert r.state(13.0)[1] == pytest.approx([10.0, 0, 0])
    assert r.state(13.0)[0] == pytest.approx([50.0, 0, 0])


def test_the_decelerating_ramp_of_a_trapezoid():
    """100 m at 5 m/s: cruise ends at L/v = 20 s after the start, then -1 m/s^2 for 5 s:
    at 22 s the speed is 3 m/s, position 87.5 + 5*2 - 2 = 95.5 m; afterwards at rest."""
    r = Route((0, 0, 0), ((100, 0, 0),), 5.0, 0.0, False, A_MAX)
    p, v, a = r.state(22.0)
    assert p == pytest.approx([95.5, 0, 0]) and v == pytest.approx([3.0, 0, 0])
    assert a == pytest.approx([-1.0, 0, 0])
    p, v, a = r.state(25.0)
    assert p == pytest.approx([100, 0, 0]) and v == pytest.approx([0, 0, 0], abs=1e-12)
    assert a == pytest.approx([0, 0, 0])


def test_the_triangle_profile_decelerates_after_half_way():
    """4 m at a = 1: th = 2 s; at 3 s: s = 2 + 2 - 0.5 = 3.5 m, s' = 1, s'' = -1; at rest
    at 4 s and after it (no acceleration)."""
    r = Route((0, 0, 0), ((0, 4, 0),), 5.0, 0.0, False, A_MAX)
    p, v, a = r.state(3.0)
    assert p == pytest.approx([0, 3.5, 0]) and v == pytest.approx([0, 1.0, 0])
    assert a == pytest.approx([0, -1.0, 0])
    p, v, a = r.state(4.5)
    assert p == pytest.approx([0, 4.0, 0]) and np.all(v == 0) and np.all(a == 0)


def test_a_loop_ramps_up_then_cruises():
    """Loop at 3 m/s (legs long enough: no cap), a = 1: at 1 s s = 0.5, s' = 1, s'' = 1;
    from 3 s on s = 4.5 + 3 (t - 3)."""
    r = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0), (0, 100, 0)), 3.0, 0.0, True, A_MAX)
    assert r.cruise_speed_mps == 3.0
    p, v, a = r.state(1.0)
    assert p == pytest.approx([0.5, 0, 0]) and v == pytest.approx([1.0, 0, 0])
    assert a == pytest.approx([1.0, 0, 0])
    assert r.progress_m(5.0) == pytest.approx(4.5 + 6.0)
    assert r.progress_m(1000.0) == pytest.approx(4.5 + 3 * 997)
    assert r.progress_m(1000.0) > r.length_m


def test_a_loop_whose_start_is_its_first_waypoint_has_no_first_leg():
    """Start on w1: the lead-in is w1 -> middle of w1 w2 (50 m), then the closed polygon."""
    r = Route((0, 0, 0), ((0, 0, 0), (100, 0, 0), (100, 100, 0)), 3.0, 0.0, True, A_MAX)
    assert r._lead_len == pytest.approx(50.0)
    off = Route((-20, 0, 0), ((0, 0, 0), (100, 0, 0), (100, 100, 0)), 3.0, 0.0, True, A_MAX)
    assert off._lead_len == pytest.approx(70.0)


def test_progress_counts_the_arc_length_flown():
    """100 m at 5 m/s from t = 2: 0 before, 12.5 m 5 s in, 100 m at and after the goal."""
    r = Route((0, 0, 0), ((100, 0, 0),), 5.0, 2.0, False, A_MAX)
    assert r.progress_m(1.0) == 0.0 and r.progress_m(2.0) == 0.0
    assert r.progress_m(7.0) == pytest.approx(12.5)
    assert r.progress_m(100.0) == pytest.approx(100.0) == pytest.approx(r.length_m)


def test_progress_of_a_braking_route():
    """From 4 m/s braking at 2: 2 s, 4 m; at 1 s it has gone 4 - 1 = 3 m; then the waypoint
    10 m on from the stop point."""
    r = Route((0, 0, 0), ((4, 10, 0),), 2.0, 0.0, False, 2.0, (4.0, 0.0, 0.0))
    assert r.brake_m == pytest.approx(4.0) and r.brake_s == pytest.approx(2.0)
    assert r.progress_m(1.0) == pytest.approx(3.0)
    assert r.progress_m(2.0) == pytest.approx(4.0)
    assert r.progress_m(1000.0) == pytest.approx(14.0) == pytest.approx(r.length_m)
    assert r.state(-1.0)[0] == pytest.approx([-4.0, 0, 0])     # on its way to the start
    stop = Route((0, 0, 0), (), 2.0, 0.0, False, 2.0, (4.0, 0.0, 0.0))
    assert stop.progress_m(5.0) == pytest.approx(4.0)
    assert stop.duration_s == pytest.approx(2.0)


def test_a_route_from_rest_without_waypoints_holds_its_start():
    r = Route((1, 2, 3), (), 2.0, 0.0, False, 2.0)
    assert r.duration_s == 0.0 and r.length_m == 0.0 and r.brake_s == 0.0
    p, v, a = r.state(10.0)
    assert p == pytest.approx([1, 2, 3]) and np.all(v == 0) and np.all(a == 0)
    assert r.progress_m(10.0) == 0.0


def test_points_sample_the_path_every_step():
    """100 m line, step 5: the start and 20 points; an arc of radius R is sampled at most
    every 0.2 R; a braking route lists its stop point after the start."""
    r = Route((0, 0, 0), ((100, 0, 0),), 5.0, 0.0, False, A_MAX)
    pts = r.points_enu_m(5.0)
    assert pts.shape == (21, 3) and pts[1] == pytest.approx([5, 0, 0])
    assert pts[-1] == pytest.approx([100, 0, 0])
    assert r.points_enu_m().shape == (21, 3)
    assert r.points_enu_m(30.0).shape == (5, 3)          # ceil(100/30) = 4 pieces
    c = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0)), 4.0, 0.0, False, A_MAX)   # R = 16
    arc_pts = c.points_enu_m(50.0)
    # line 84 m: 2 points; arc 8 pi = 25.1 m at 3.2 m: 8 points; line 84 m: 2 points
    assert arc_pts.shape == (1 + 2 + 8 + 2, 3)
    b = Route((0, 0, 0), ((4, 10, 0),), 2.0, 0.0, False, 2.0, (4.0, 0.0, 0.0))
    assert b.points_enu_m(100.0)[1] == pytest.approx([4.0, 0, 0])


def test_spec_is_plain_json_and_rebuilds_the_route():
    r = Route((0, 0, 1), ((10, 0, 1), (10, 10, 1), (0, 10, 1)), 2.0, 5.0, True, 1.5,
              (1.0, 0.0, 0.0))
    spec = r.spec()
    assert spec == {"start_enu_m": [0.0, 0.0, 1.0], "waypoints_enu_m": [[10.0, 0.0, 1.0],
                                                                         [10.0, 10.0, 1.0],
                                                                         [0.0, 10.0, 1.0]],
                    "speed_mps": 2.0, "t_start_s": 5.0, "loop": True, "accel_max_mps2": 1.5,
                    "start_velocity_enu_mps": [1.0, 0.0, 0.0]}
    again = route_from_spec(spec)
    assert again.spec() == spec and again.loop is True
    spec["start_velocity_enu_mps"] = None            # no velocity: from rest
    assert route_from_spec(spec).brake_s == 0.0


def test_hold_is_at_rest_on_its_point_for_ever():
    h = Hold((1.0, 2.0, 3.0))
    p, v, a = h.state(123.0)
    assert p == pytest.approx([1, 2, 3]) and np.all(v == 0) and np.all(a == 0)
    assert h.end_s == -math.inf and h.length_m == 0.0 and h.loop is False
    assert h.progress_m(5.0) == 0.0
    assert h.points_enu_m().shape == (1, 3)


def test_velocity_route_refuses_zero_velocity_and_bad_durations():
    with pytest.raises(ReferenceError, match="velocity must not be zero"):
        velocity_route((0, 0, 0), (0, 0, 0), 10.0, 0.0, 1.0)
    for d in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ReferenceError, match="duration must be a positive number"):
            velocity_route((0, 0, 0), (1, 0, 0), d, 0.0, 1.0)


def test_velocity_route_from_a_moving_reference_starts_at_the_brakes_end():
    """Moving at (0, 2, 0), a = 1: the brake stops 2 m on at (0, 2, 0); then 3 m/s east for
    10 s: goal (30, 2, 0); the route's speed is |v|."""
    r = velocity_route((0, 0, 0), (3, 0, 0), 10.0, 1.0, 1.0, (0.0, 2.0, 0.0))
    assert r.waypoints_enu_m == ((30.0, 2.0, 0.0),)
    assert r.speed_mps == 3.0 and r.t_start_s == 1.0 and r.brake_s == pytest.approx(2.0)
    assert r.state(1000.0)[0] == pytest.approx([30, 2, 0])


# --- slot, anchor, altitude law -----------------------------------------------------------
def test_slot_gradient_is_k_e_within_sat_and_k_sat_beyond():
    """e = (3, 4, 0) within sat 10: k e; e = (30, 40, 0) (50 m): k e 10/50; NaN target: 0;
    horizontal: the vertical error is ignored."""
    p = np.array([[3.0, 4.0, 0.0], [30.0, 40.0, 0.0], [1.0, 1.0, 1.0], [0.0, 0.0, 7.0]])
    t = np.array([[0, 0, 0], [0, 0, 0], [np.nan] * 3, [0, 0, 0]], float)
    g = slot_gradient(p, t, 0.3, 10.0, False)
    assert g == pytest.approx(np.array([[0.9, 1.2, 0], [1.8, 2.4, 0], [0, 0, 0], [0, 0, 2.1]]))
    gh = slot_gradient(p, t, 0.3, 10.0, True)
    assert gh[3] == pytest.approx([0, 0, 0]) and gh[0] == pytest.approx([0.9, 1.2, 0])


def test_slot_potential_is_huber():
    """k = 0.5, sat 10: |e| = 5 -> 0.5 * 12.5; |e| = 50 -> 0.5 * 10 (50 - 5); NaN: 0."""
    p = np.array([[3.0, 4.0, 0.0], [30.0, 40.0, 0.0], [1.0, 1.0, 1.0]])
    t = np.array([[0, 0, 0], [0, 0, 0], [np.nan] * 3], float)
    assert slot_potential(p, t, 0.5, 10.0, False) == pytest.approx(0.5 * (12.5 + 450.0))
    assert slot_potential(np.array([[0.0, 0.0, 8.0]]), np.zeros((1, 3)), 1.0, 10.0, True) == 0.0


def test_altitude_force_is_the_pd_law_with_drag_cancelled():
    """m = 0.5, omega = 1, e = 1 m, z' - r'_z = 0.3, r''_z = 0.1, D_z = 0.01, z' = 0.5:
    0.5 (0.1 - 1 - 0.6) + 0.005 = -0.745; e saturates at +-3 m; omega = 2: -2.545."""
    mp = MissionParams(omega_rps=1.0, altitude_sat_m=3.0)
    assert altitude_force(31.0, 0.5, 30.0, 0.2, 0.1, 0.5, 0.01, mp) == pytest.approx(-0.745)
    assert altitude_force(40.0, 0.5, 30.0, 0.2, 0.1, 0.5, 0.01, mp) == pytest.approx(-1.745)
    assert altitude_force(20.0, 0.5, 30.0, 0.2, 0.1, 0.5, 0.01, mp) == pytest.approx(1.255)
    mp2 = MissionParams(omega_rps=2.0, altitude_sat_m=3.0)
    assert altitude_force(31.0, 0.5, 30.0, 0.2, 0.1, 0.5, 0.01, mp2) == pytest.approx(-2.545)


def test_mission_params_defaults():
    mp = MissionParams()
    assert (mp.level, mp.band, mp.omega_rps, mp.altitude_sat_m, mp.slot_gain_n_per_m,
            mp.slot_sat_m, mp.anchor_gain_n_per_m, mp.anchor_sat_m) == (
        False, None, 1.0, 3.0, 0.0, 10.0, 0.0, 3.0)


def _lone(p, v, mp, ref=ZERO_REF, h_slot=None, slots=None, centroid=None, home=None,
          obs=NO, obs_v=NO, mass=0.5, g=PAPER_GAINS):
    return moving_frame_step(np.array([p], float), np.array([v], float), None, h_slot, obs, obs_v,
                             *NONE, 0.01, mass, 0.01, g, GEOM, ref, slots, mp,
                             centroid_enu_m=centroid, home_z_m=home)


def test_the_anchor_pulls_the_centroid_toward_r():
    """One vehicle 2 m east of r, k_A = 0.5: grad P^A = (1, 0, 0). With h_slot None it starts
    at -grad: s = v - r' - h_slot = (1, 0, 0), u = -0.001 - 0.1 - 1 (drag cancels) =
    -1.101, h_slot' = (-1, 0, 0)."""
    mp = MissionParams(anchor_gain_n_per_m=0.5)
    out, h_next = _lone([2.0, 0, 0], [0, 0, 0], mp)
    assert out.s_mps[0] == pytest.approx([1.0, 0, 0])
    assert out.u_n[0] == pytest.approx([-1.101, 0, 0])
    assert h_next[0] == pytest.approx([-1.0, 0, 0])


def test_the_anchor_is_saturated_and_uses_the_given_centroid():
    """A heard centroid 5 m east (beyond anchor_sat 3 m): grad = 0.5 * 3 = 1.5; a NaN
    centroid row: no anchor."""
    mp = MissionParams(anchor_gain_n_per_m=0.5)
    out, h_next = _lone([0.0, 0, 0], [0, 0, 0], mp, h_slot=np.zeros((1, 3)),
                        centroid=[[5.0, 0, 0]])
    assert out.u_n[0] == pytest.approx([-1.5, 0, 0])           # s = 0: only -grad P^A
    k = 1 - math.exp(-0.01 / 0.05)
    assert h_next[0] == pytest.approx([-1.5 * k, 0, 0])
    nan, _ = _lone([0.0, 0, 0], [0, 0, 0], mp, h_slot=np.zeros((1, 3)),
                   centroid=[[np.nan] * 3])
    assert nan.u_n[0] == pytest.approx([0, 0, 0])


def test_slots_replace_the_anchor_and_zero_gain_slots_are_no_slots():
    """With slots and k_c > 0 the slot term acts (k_c (p - r - c) = 0.2 * 2), not the anchor;
    slots with k_c = 0 leave the anchor in place."""
    slots = np.zeros((1, 3))
    both = MissionParams(slot_gain_n_per_m=0.2, anchor_gain_n_per_m=0.5)
    out, _ = _lone([2.0, 0, 0], [0, 0, 0], both, h_slot=np.zeros((1, 3)), slots=slots)
    assert out.u_n[0] == pytest.approx([-0.4, 0, 0])
    anchor = MissionParams(slot_gain_n_per_m=0.0, anchor_gain_n_per_m=0.5)
    out2, _ = _lone([2.0, 0, 0], [0, 0, 0], anchor, h_slot=np.zeros((1, 3)), slots=slots)
    assert out2.u_n[0] == pytest.approx([-1.0, 0, 0])
    level = MissionParams(slot_gain_n_per_m=0.2, slot_sat_m=10.0, level=True)
    out3, _ = _lone([2.0, 0, 33.0], [0, 0, 0], level, ref=(np.array([0, 0, 30.0]), np.zeros(3),
                                                            np.zeros(3)),
                    h_slot=np.zeros((1, 3)), slots=slots)
    assert out3.u_n[0, 0] == pytest.approx(-0.4)      # horizontal slot error only
    assert out3.u_n[0, 2] == pytest.approx(0.5 * -3.0)   # the altitude law: -m omega^2 3


def test_a_nan_slot_filter_row_starts_at_its_input():
    mp = MissionParams(anchor_gain_n_per_m=0.5)
    out, h_next = _lone([2.0, 0, 0], [0, 0, 0], mp, h_slot=np.full((1, 3), np.nan))
    assert out.u_n[0] == pytest.approx([-1.101, 0, 0]) and h_next[0] == pytest.approx([-1, 0, 0])


def test_the_band_adds_its_gradient_outside_level_flight_with_a_home():
    """Band 10-20 m above home 100 m, at 130 m: u gains -grad P^B and h_slot' its filtered
    share; level flight or no home: no band."""
    band = AltitudeBand(10.0, 20.0)
    bg = band_gradient(np.array([130.0]), 100.0, band)
    assert np.abs(bg).max() > 0.1
    k = 1 - math.exp(-0.01 / 0.05)
    args = {"h_slot": np.zeros((1, 3))}
    plain, h0 = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(), **args)
    banded, h1 = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(band=band), home=100.0, **args)
    assert banded.u_n - plain.u_n == pytest.approx(-bg, abs=1e-12)
    assert h1 - h0 == pytest.approx(-k * bg, abs=1e-12)
    nohome, _ = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(band=band), **args)
    assert nohome.u_n == pytest.approx(plain.u_n, abs=0)
    lv = MissionParams(band=band, level=True)
    lvl, _ = _lone([0, 0, 130.0], [0, 0, 0], lv, home=100.0, **args)
    lvl0, _ = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(level=True), **args)
    assert lvl.u_n == pytest.approx(lvl0.u_n, abs=0)


def test_the_moving_frame_feeds_forward_m_r_dd_and_sees_obstacles_relative_to_r_dot():
    """Lone vehicle moving with r' = (1, 0, 0.5), r'' = (0.2, 0, 0), m = 0.5: s = 0 (h_slot
    0), u = D v + m r'' = (0.01 + 0.1, 0, 0.005). An obstacle 8 m east moving at (3, 0, 2):
    printed grad (4, 0, 0), w = v^o - r' on x: v_hat = (-4 + 2, 0, 0)."""
    ref = (np.zeros(3), np.array([1.0, 0, 0.5]), np.array([0.2, 0, 0]))
    out, _ = _lone([0, 0, 0], [1.0, 0, 0.5], MissionParams(), ref=ref, h_slot=np.zeros((1, 3)))
    assert out.u_n[0] == pytest.approx([0.11, 0, 0.005])
    o, _ = _lone([0, 0, 0], [1.0, 0, 0.5], MissionParams(), ref=ref, h_slot=np.zeros((1, 3)),
                 obs=np.array([[8.0, 0, 0]]), obs_v=np.array([[3.0, 0, 2.0]]))
    assert o.v_hat_mps[0] == pytest.approx([-2.0, 0, 0])


def test_level_flight_sees_obstacles_at_the_reference_height():
    """level: an obstacle 8 m east and 5 m above is 8 m away (P o Pi), its vertical
    velocity is dropped: v_hat = (-4 + (3 - 1), 0, 0); in 3-D it is sqrt(89) m away."""
    ref = (np.array([0, 0, 30.0]), np.array([1.0, 0, 0]), np.zeros(3))
    args = {"ref": ref, "h_slot": np.zeros((1, 3)), "obs": np.array([[8.0, 0, 35.0]]),
            "obs_v": np.array([[3.0, 0, 2.0]])}
    o, _ = _lone([0, 0, 30.0], [1.0, 0, 0], MissionParams(level=True), **args)
    assert o.field.obstacle_dist_m[0, 0] == pytest.approx(8.0)
    assert o.v_hat_mps[0] == pytest.approx([-2.0, 0, 0])
    free, _ = _lone([0, 0, 30.0], [1.0, 0, 0], MissionParams(), **args)
    assert free.field.obstacle_dist_m[0, 0] == pytest.approx(math.sqrt(89.0))


# --- written after the (partial) measurement: each pins a survivor of it ----------------------
def test_a_brake_fraction_above_one_leaves_no_acceleration():
    assert reference_limits(4.0, 1.2, 50.0, 5.0).accel_max_mps2 == 0.0


def test_the_speed_tolerance_is_inclusive_and_the_messages_are_exact():
    check_speed(10.0 + 1e-9, ReferenceLimits(10.0, 1.0))
    with pytest.raises(ReferenceError, match=r"^no acceleration left for the reference "
                                             r"\(safety.brake_fraction = 1\)$"):
        check_speed(1.0, ReferenceLimits(10.0, 0.0))
    with pytest.raises(ReferenceError, match=r"^velocity must not be zero$"):
        velocity_route((0, 0, 0), (0, 0, 0), 10.0, 0.0, 1.0)
    with pytest.raises(ReferenceError, match=r"^duration must be a positive number of seconds$"):
        velocity_route((0, 0, 0), (1, 0, 0), 0.0, 0.0, 1.0)


def test_a_half_second_velocity_command_is_a_route_and_not_a_loop():
    r = velocity_route((0, 0, 0), (2, 0, 0), 0.5, 0.0, 1.0)
    assert r.waypoints_enu_m == ((1.0, 0.0, 0.0),) and r.loop is False


def test_profiles_with_a_ramp_of_2_m_s2():
    """a_max = 2 sqrt 2: ramp a = 2. Loop at 3 m/s: at 1 s s = 1, s' = 2 (t1 = 1.5 s).
    30 m at 5 m/s: v^2/a = 12.5 <= 30: a trapezoid, t1 = 2.5 s, t2 = 6 s: at 4 s
    s = 6.25 + 7.5 = 13.75 m at 5 m/s."""
    a_max = 2 * math.sqrt(2)
    loop = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0), (0, 100, 0)), 3.0, 0.0, True, a_max)
    p, v, _ = loop.state(1.0)
    assert p == pytest.approx([1.0, 0, 0]) and v == pytest.approx([2.0, 0, 0])
    trap = Route((0, 0, 0), ((30, 0, 0),), 5.0, 0.0, False, a_max)
    p, v, _ = trap.state(4.0)
    assert p == pytest.approx([13.75, 0, 0]) and v == pytest.approx([5.0, 0, 0])


def test_shapes_of_the_rest_states():
    """r, r', r'' are 3-vectors before a braking route's start and on a hold."""
    r = Route((0, 0, 0), ((4, 10, 0),), 2.0, 0.0, False, 2.0, (4.0, 0.0, 0.0))
    assert [x.shape for x in r.state(-1.0)] == [(3,), (3,), (3,)]
    assert [x.shape for x in Hold((1.0, 2.0, 3.0)).state(0.0)] == [(3,), (3,), (3,)]


def test_progress_early_on_and_during_a_brake_away_from_the_origin():
    """From rest, a = 1: 0.125 m after 0.5 s. Braking from (10, 0, 0) at 4 m/s, a = 2:
    3 m after 1 s (measured from the start, not the origin)."""
    r = Route((0, 0, 0), ((100, 0, 0),), 5.0, 0.0, False, A_MAX)
    assert r.progress_m(0.5) == pytest.approx(0.125)
    b = Route((10, 0, 0), ((14, 10, 0),), 2.0, 0.0, False, 2.0, (4.0, 0.0, 0.0))
    assert b.progress_m(1.0) == pytest.approx(3.0)


def test_points_of_a_short_line_and_of_a_short_brake():
    """A 3 m route sampled every 5 m: start and goal only; a 0.5 s brake still lists its
    stop point."""
    assert Route((0, 0, 0), ((3, 0, 0),), 1.0, 0.0, False, 1.0).points_enu_m(5.0).shape == (2, 3)
    b = Route((0, 0, 0), ((0.25, 10, 0),), 2.0, 0.0, False, 2.0, (1.0, 0.0, 0.0))
    assert b.brake_s == pytest.approx(0.5)
    assert b.points_enu_m(100.0)[1] == pytest.approx([0.25, 0, 0])


def test_a_two_waypoint_loop_is_refused_as_a_reversal():
    """Two waypoints close into a 180 deg turn: refused by the path, naming the turn."""
    with pytest.raises(ReferenceError, match="turn of 180 deg"):
        Route((0, 0, 0), ((10, 0, 0), (10, 10, 0)), 1.0, 0.0, True, 1.0)


def test_a_loop_closes_its_polygon_and_corners_have_r_v2_over_a_lat():
    """Square loop at 3 m/s, a_lat = 2 (a_max 2 sqrt 2): R = 9/2 = 4.5 m; one lap is
    400 - 8 R + 2 pi R; the closing leg (x = 0) is part of the path."""
    r = Route((50, 0, 0), ((100, 0, 0), (100, 100, 0), (0, 100, 0), (0, 0, 0)), 3.0, 0.0, True,
              2 * math.sqrt(2))
    assert r._cycle_len == pytest.approx(400 - 8 * 4.5 + 2 * math.pi * 4.5)
    pts = r.points_enu_m(5.0)
    assert np.any((np.abs(pts[:, 0]) < 1e-9) & (pts[:, 1] > 10) & (pts[:, 1] < 90))


def test_on_a_corner_arc_r_dd_points_to_the_centre():
    """90 deg corner at 4 m/s, a_lat = 1: R = 16 m, centre (84, 16, 0); in the middle of the
    arc r'' = v^2/R toward the centre (the curvature term's sign)."""
    r = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0)), 4.0, 0.0, False, A_MAX)
    t_mid = 4.0 + (84 - 8 + 4 * math.pi) / 4.0
    p, _, a = r.state(t_mid)
    toward = (np.array([84.0, 16.0, 0.0]) - p) / 16.0
    assert a == pytest.approx(1.0 * toward, abs=1e-9)


def test_a_triangle_profile_with_a_ramp_of_2_m_s2():
    """4 m at a = 2 (a_max 2 sqrt 2), 5 m/s asked: th = sqrt(L/a) = sqrt 2 s; at 1 s
    s = 1 m, s' = 2 m/s; at 2 s: s = 2 + 2 sqrt2 (2 - sqrt2) - (2 - sqrt2)^2, s' = 2 (2 sqrt2 - 2)."""
    r = Route((0, 0, 0), ((4, 0, 0),), 5.0, 0.0, False, 2 * math.sqrt(2))
    p, v, a = r.state(1.0)
    assert p == pytest.approx([1.0, 0, 0]) and v == pytest.approx([2.0, 0, 0])
    assert a == pytest.approx([2.0, 0, 0])
    th, tt = math.sqrt(2), 2 - math.sqrt(2)
    p, v, a = r.state(2.0)
    assert p[0] == pytest.approx(0.5 * 2 * th * th + 2 * th * tt - 0.5 * 2 * tt * tt)
    assert v[0] == pytest.approx(2 * (th - tt)) and a[0] == pytest.approx(-2.0)


def test_a_loop_may_start_on_its_first_waypoint_away_from_the_origin():
    """Start on w1 = (10, 10, 5): the lead-in is w1 -> middle of w1 w2 (50 m), not a leg of
    zero length."""
    r = Route((10, 10, 5), ((10, 10, 5), (110, 10, 5), (110, 110, 5)), 3.0, 0.0, True, A_MAX)
    assert r._lead_len == pytest.approx(50.0)


# --- written after the full measurement (1036 mutants): each pins a survivor of it ------------
def test_the_route_refusals_are_worded_exactly():
    """The whole message, not a part of it: what the operator reads."""
    with pytest.raises(ReferenceError, match=r"^speed and acceleration must be positive$"):
        Route((0, 0, 0), ((10, 0, 0),), 0.0, 0.0, False, 1.0)
    with pytest.raises(ReferenceError, match=r"^the start velocity must be finite$"):
        Route((0, 0, 0), ((10, 0, 0),), 1.0, 0.0, False, 1.0, (np.inf, 0.0, 0.0))
    with pytest.raises(ReferenceError, match=r"^a loop needs at least two waypoints$"):
        Route((0, 0, 0), ((10, 0, 0),), 1.0, 0.0, True, 1.0)


def test_a_loop_with_a_ramp_of_2_cruises_after_v_over_a():
    """Loop at 3 m/s, a = 2 (a_max 2 sqrt 2): the ramp ends at t1 = v/a = 1.5 s, s(t1) =
    2.25 m; at 3 s s = 2.25 + 3 * 1.5 = 6.75 m (still on the first 100 m leg: the corner's
    tangent is R = 4.5 m), s' = 3, s'' = 0."""
    loop = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0), (0, 100, 0)), 3.0, 0.0, True,
                 2 * math.sqrt(2))
    p, v, a = loop.state(3.0)
    assert p == pytest.approx([6.75, 0, 0]) and v == pytest.approx([3.0, 0, 0])
    assert a == pytest.approx([0, 0, 0], abs=1e-12)


def test_the_triangle_ramp_half_a_second_in():
    """4 m at a = 2: th = sqrt 2 s; at 0.5 s s = 0.5 a t^2 = 0.25 m, s' = a t = 1 m/s,
    s'' = 2 m/s^2."""
    r = Route((0, 0, 0), ((4, 0, 0),), 5.0, 0.0, False, 2 * math.sqrt(2))
    p, v, a = r.state(0.5)
    assert p == pytest.approx([0.25, 0, 0]) and v == pytest.approx([1.0, 0, 0])
    assert a == pytest.approx([2.0, 0, 0])


def test_a_loop_continues_from_the_lead_ins_end_lap_after_lap():
    """Square loop of side 100 starting on w1 = (0, 0, 0), 5 m/s, a = 1: R = 25 m, the
    lead-in is w1 -> (50, 0, 0) and the lap goes on from there toward w2; one lap is
    4 (100 - 50) + 4 (pi/2) 25 = 200 + 50 pi. s = 60 m (t = 5 + (60 - 12.5)/5 = 14.5 s) is
    (60, 0, 0) at (5, 0, 0), and so again one lap (40 + 10 pi s) later."""
    r = Route((0, 0, 0), ((0, 0, 0), (100, 0, 0), (100, 100, 0), (0, 100, 0)), 5.0, 0.0, True,
              A_MAX)
    lap_s = (200 + 50 * math.pi) / 5.0
    for t in (14.5, 14.5 + lap_s, 14.5 + 3 * lap_s):
        p, v, _ = r.state(t)
        assert p == pytest.approx([60.0, 0, 0], abs=1e-9) and v == pytest.approx([5.0, 0, 0])


def test_after_its_end_a_route_rests_on_its_last_waypoint():
    """Open routes of 2-4 random waypoints (corners rounded): once r(t) has arrived it is on
    the last waypoint at rest, whatever the rounding of the summed piece lengths."""
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(60):
        wps = tuple(tuple(rng.uniform(-100, 100, 3).round(1)) for _ in range(rng.integers(2, 5)))
        try:
            r = Route((0.0, 0.0, 0.0), wps, 3.0, 0.0, False, 1.5)
        except ReferenceError:
            continue                      # a reversal the path refuses
        p, v, a = r.state(r.end_s + 1.0)
        assert p == pytest.approx(np.array(wps[-1]), abs=1e-9)
        assert v == pytest.approx(np.zeros(3), abs=1e-12) and np.all(a == 0)
        checked += 1
    assert checked > 40


def test_points_every_half_metre():
    """A 3 m line sampled every 0.5 m: the start and 6 points, 0.5 m apart."""
    pts = Route((0, 0, 0), ((3, 0, 0),), 1.0, 0.0, False, 1.0).points_enu_m(0.5)
    assert pts.shape == (7, 3) and pts[:, 0] == pytest.approx(np.arange(7) * 0.5)


def test_a_brake_shorter_than_a_second():
    """From 1 m/s braking at 2 m/s^2: 0.5 s, 0.25 m. At 0.25 s: r = 0.25 - 0.0625 = 0.1875 m,
    r' = 0.5 m/s, r'' = -2 m/s^2; the progress is the same 0.1875 m."""
    b = Route((0, 0, 0), ((0.25, 10, 0),), 2.0, 0.0, False, 2.0, (1.0, 0.0, 0.0))
    p, v, a = b.state(0.25)
    assert p == pytest.approx([0.1875, 0, 0]) and v == pytest.approx([0.5, 0, 0])
    assert a == pytest.approx([-2.0, 0, 0])
    assert b.progress_m(0.25) == pytest.approx(0.1875)


def test_shapes_of_a_route_from_rest_before_and_after_it():
    """r, r', r'' are 3-vectors before the start and after the end of a route from rest."""
    r = Route((0, 0, 0), ((10, 0, 0),), 2.0, 5.0, False, 2.0)
    assert [x.shape for x in r.state(0.0)] == [(3,), (3,), (3,)]
    assert [x.shape for x in r.state(1000.0)] == [(3,), (3,), (3,)]


def test_slot_gradient_saturates_a_small_error_too():
    """e = (0.3, 0.4, 0) (0.5 m) beyond sat 0.1 m: k sat e/|e| = 2 * 0.1 * (0.6, 0.8, 0)."""
    g = slot_gradient(np.array([[0.3, 0.4, 0.0]]), np.zeros((1, 3)), 2.0, 0.1, False)
    assert g == pytest.approx(np.array([[0.12, 0.16, 0.0]]))


def test_each_vehicle_is_anchored_by_its_own_heard_centroid():
    """Two vehicles, no pairs, k_A = 0.5, h_slot 0: vehicle 0 hears a centroid 2 m east of r
    (grad P^A = (1, 0, 0): h_slot' = -k (1, 0, 0), k = 1 - e^(-dt/lambda)); vehicle 1 does
    not hear the whole swarm (NaN row): no anchor, h_slot' = 0."""
    mp = MissionParams(anchor_gain_n_per_m=0.5)
    _, h_next = moving_frame_step(np.zeros((2, 3)), np.zeros((2, 3)), None, np.zeros((2, 3)), NO,
                                  NO, *NONE, 0.01, 0.5, 0.01, ControlGains(), GEOM, ZERO_REF,
                                  None, mp, centroid_enu_m=[[2.0, 0, 0], [np.nan] * 3])
    k = 1 - math.exp(-0.01 / 0.05)
    assert h_next == pytest.approx(np.array([[-k, 0, 0], [0, 0, 0]]))


def test_in_level_flight_the_slot_and_anchor_terms_are_horizontal():
    """level (P o Pi): a slot error or a centroid error of (2, 0, 2) m pulls only
    horizontally, so the filtered share h_slot' = -k grad has no vertical part:
    -k (0.4, 0, 0) for k_c = 0.2, -k (1, 0, 0) for k_A = 0.5."""
    ref = (np.array([0, 0, 30.0]), np.zeros(3), np.zeros(3))
    k = 1 - math.exp(-0.01 / 0.05)
    slot = MissionParams(slot_gain_n_per_m=0.2, level=True)
    _, h1 = _lone([2.0, 0, 32.0], [0, 0, 0], slot, ref=ref, h_slot=np.zeros((1, 3)),
                  slots=np.zeros((1, 3)))
    assert h1[0] == pytest.approx([-0.4 * k, 0, 0])
    anchor = MissionParams(anchor_gain_n_per_m=0.5, level=True)
    _, h2 = _lone([0.0, 0, 30.0], [0, 0, 0], anchor, ref=ref, h_slot=np.zeros((1, 3)),
                  centroid=[[2.0, 0, 32.0]])
    assert h2[0] == pytest.approx([-1.0 * k, 0, 0])


def test_a_home_without_a_band_and_a_band_in_level_flight_add_nothing():
    """The band potential needs a band, a home and 3-D flight: a home alone, or a band in
    level flight (where the PD law holds the height), leaves u and h_slot' as without."""
    band = AltitudeBand(10.0, 20.0)
    args = {"h_slot": np.zeros((1, 3))}
    plain, h0 = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(), **args)
    home, h1 = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(), home=100.0, **args)
    assert home.u_n == pytest.approx(plain.u_n, abs=0) and h1 == pytest.approx(h0, abs=0)
    lvl0, h2 = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(level=True), **args)
    lvl, h3 = _lone([0, 0, 130.0], [0, 0, 0], MissionParams(band=band, level=True), home=100.0,
                    **args)
    assert lvl.u_n == pytest.approx(lvl0.u_n, abs=0) and h3 == pytest.approx(h2, abs=0)


def test_level_flight_drops_the_obstacles_vertical_velocity_under_the_proofs_w():
    """level, w_ik as in the proof (g^o v^o / g): an obstacle 8 m east at another height,
    climbing, is seen at the reference height moving with r' vertically, so the z part of
    sum b w is 0 (not a 0 x unknown)."""
    ref = (np.array([0, 0, 30.0]), np.array([1.0, 0, 0]), np.zeros(3))
    o, _ = _lone([0, 0, 30.0], [1.0, 0, 0], MissionParams(level=True), ref=ref,
                 h_slot=np.zeros((1, 3)), obs=np.array([[8.0, 0, 35.0]]),
                 obs_v=np.array([[3.0, 0, 2.0]]), g=ControlGains(w_form="proof"))
    assert np.all(np.isfinite(o.v_hat_mps)) and o.v_hat_mps[0, 2] == 0.0
    assert np.all(np.isfinite(o.u_n))


def test_level_flight_with_whole_metre_positions_sees_obstacles_at_the_reference_height():
    """Integer coordinates are coordinates: a vehicle at (0, 0, 30) and an obstacle at
    (8, 0, 35) (lists of ints), the reference at 30.5 m: both are seen at 30.5 m, 8 m
    apart."""
    ref = (np.array([0, 0, 30.5]), np.zeros(3), np.zeros(3))
    o, _ = moving_frame_step([[0, 0, 30]], [[0, 0, 0]], None, np.zeros((1, 3)), [[8, 0, 35]],
                             [[0, 0, 0]], *NONE, 0.01, 0.5, 0.01, ControlGains(), GEOM, ref,
                             None, MissionParams(level=True))
    assert o.field.obstacle_dist_m[0, 0] == pytest.approx(8.0, abs=1e-12)


def test_with_the_reference_at_rest_every_argument_reaches_the_papers_law():
    """r = r' = r'' = 0, no slot, anchor or band: moving_frame_step is control_step (8)-(13)
    with the same filter state h, per-pair attract flags, per-pair Delta_ij, s override, and
    returns its s, h', v_hat and u."""
    from swarmctl.control.position import control_step
    rng = np.random.default_rng(5)
    p = np.array([[0.0, 0, 30], [36.0, 0, 30], [18.0, 31.0, 30]]) + rng.normal(size=(3, 3))
    v = rng.normal(size=(3, 3))
    h = rng.normal(size=(3, 3))
    pi, pj = np.array([0, 0, 1]), np.array([1, 2, 2])
    des, att = np.full(3, 30.0), np.array([True, False, True])
    comm = np.array([45.0, 40.0, 50.0])
    s_ov = np.full((3, 3), np.nan)
    s_ov[2] = [0.3, -0.2, 0.1]
    drag, mass, g = np.full((3, 3), 0.01), np.full(3, 0.5), ControlGains()
    out, _ = moving_frame_step(p, v, h, None, NO, NO, pi, pj, des, att, drag, mass, 0.02, g,
                               GEOM, ZERO_REF, None, MissionParams(), s_override=s_ov,
                               comm_radius_m=comm)
    ref = control_step(p, v, h, NO, NO, pi, pj, des, att, drag, 0.02, g, GEOM,
                       s_override=s_ov, comm_radius_m=comm)
    assert out.s_mps == pytest.approx(ref.s_mps, abs=1e-12)
    assert out.s_mps[2] == pytest.approx([0.3, -0.2, 0.1])
    assert out.h_next_mps == pytest.approx(ref.h_next_mps, abs=1e-12)
    assert out.v_hat_mps == pytest.approx(ref.v_hat_mps, abs=1e-12)
    assert out.u_n == pytest.approx(ref.u_n, abs=1e-12)
