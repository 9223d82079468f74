"""The virtual leader r(t) and the law in its moving frame (swarmctl/control/reference.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from swarmctl.control.position import ControlGains, Geometry, control_step
from swarmctl.control.reference import (MissionParams, ReferenceError, Route, check_speed,
                                        moving_frame_step, reference_limits, slot_gradient,
                                        slot_potential, velocity_route)

A_MAX = math.sqrt(2.0)       # a_long = a_lat = a_max / sqrt 2 = 1 m/s^2


def test_straight_route_is_a_trapezoid():
    """100 m at 5 m/s with 1 m/s^2 ramps: 5 s up (12.5 m), 15 s cruise, 5 s down: 25 s."""
    r = Route((0, 0, 0), ((100, 0, 0),), 5.0, 2.0, False, A_MAX)
    assert r.duration_s == pytest.approx(25.0)
    p, v, a = r.state(2.0 + 5.0)
    assert p == pytest.approx([12.5, 0, 0]) and v == pytest.approx([5, 0, 0])
    p, v, a = r.state(2.0 + 15.0)
    assert p == pytest.approx([62.5, 0, 0]) and a == pytest.approx([0, 0, 0])
    p, v, a = r.state(30.0)
    assert p == pytest.approx([100, 0, 0]) and v == pytest.approx([0, 0, 0])
    p, v, _ = r.state(1.0)               # before the start: at rest on the start point
    assert p == pytest.approx([0, 0, 0]) and v == pytest.approx([0, 0, 0])


def test_short_route_is_a_triangle():
    """4 m at up to 5 m/s with 1 m/s^2: never reaches cruise; peak 2 m/s at 2 s, 4 s in all."""
    r = Route((0, 0, 0), ((0, 4, 0),), 5.0, 0.0, False, A_MAX)
    assert r.duration_s == pytest.approx(4.0)
    p, v, _ = r.state(2.0)
    assert p == pytest.approx([0, 2, 0]) and v == pytest.approx([0, 2, 0])


def test_corner_is_an_arc_within_the_acceleration_bound():
    """A 90 deg corner at 4 m/s with a_lat = 1 m/s^2: radius v^2/a = 16 m, tangent length
    16 tan 45 = 16 m, so the path is 200 - 32 + 8 pi m; on the arc |r''| = v^2/R = 1."""
    r = Route((0, 0, 0), ((100, 0, 0), (100, 100, 0)), 4.0, 0.0, False, A_MAX)
    assert r.length_m == pytest.approx(200 - 32 + 8 * math.pi)
    t_mid = 4.0 + (84 - 8 + 4 * math.pi) / 4.0       # ramp 8 m in 4 s, then cruise to the arc's middle
    p, v, a = r.state(t_mid)
    c = np.array([84.0, 16.0, 0.0])                  # the arc's centre
    assert np.linalg.norm(p - c) == pytest.approx(16.0)
    assert np.linalg.norm(a) == pytest.approx(1.0)
    ts = np.linspace(0, r.duration_s + 1, 4000)
    assert max(np.linalg.norm(r.state(t)[2]) for t in ts) <= A_MAX + 1e-9
    assert r.state(r.duration_s + 1)[0] == pytest.approx([100, 100, 0])


def test_velocity_and_position_are_the_derivatives():
    """Finite differences of r(t) give r'(t), of r'(t) give r''(t) (away from the profile's
    switching instants, where r'' steps)."""
    r = Route((0, 0, 10), ((60, 0, 10), (60, 50, 20), (0, 80, 10)), 6.0, 0.0, True, 1.6)
    h = 1e-4
    for t in np.linspace(0.3, 150.0, 97):
        p0, v0, a0 = r.state(t - h)
        p1, v1, a1 = r.state(t + h)
        assert (p1 - p0) / (2 * h) == pytest.approx(r.state(t)[1], abs=1e-4)
        if np.allclose(a0, a1, atol=1e-6):
            assert (v1 - v0) / (2 * h) == pytest.approx(r.state(t)[2], abs=1e-4)


def test_loop_keeps_cruising():
    """A loop never stops: after the ramp the speed stays at cruise, laps are periodic."""
    r = Route((0, 0, 0), ((50, 0, 0), (50, 50, 0), (0, 50, 0)), 3.0, 0.0, True, A_MAX)
    assert r.duration_s == math.inf
    v = r.cruise_speed_mps
    for t in (20.0, 200.0, 2000.0):
        assert np.linalg.norm(r.state(t)[1]) == pytest.approx(v)
    lap = r._cycle_len / v
    assert r.state(100.0)[0] == pytest.approx(r.state(100.0 + lap)[0], abs=1e-6)


def test_limits_from_the_envelope_and_braking_share():
    """a_omni 5 m/s^2, brake share 0.7: the barriers brake at 3.5, the reference may use 1.5;
    stopping at 3.5 within 50 - 5 m allows sqrt(2 3.5 45) = 17.75 m/s."""
    lim = reference_limits(np.array([5.0, 6.0]), 0.7, 50.0, 5.0)
    assert lim.accel_max_mps2 == pytest.approx(1.5)
    assert lim.speed_max_mps == pytest.approx(math.sqrt(315.0))
    check_speed(17.0, lim)
    with pytest.raises(ReferenceError, match="exceeds 17.75 m/s"):
        check_speed(18.0, lim)
    with pytest.raises(ReferenceError, match="sharper"):
        Route((0, 0, 0), ((10, 0, 0), (0, 0.1, 0)), 2.0, 0.0, False, 1.0)


def test_velocity_command_moves_for_its_duration():
    """velocity 2 m/s east for 10 s: 20 m, reached after 10 s + the ramps' 2/1 s."""
    r = velocity_route((5, 0, 0), (2, 0, 0), 10.0, 0.0, A_MAX)
    assert r.duration_s == pytest.approx(12.0)
    assert r.state(12.0)[0] == pytest.approx([25, 0, 0])


def test_slot_gradient_matches_finite_differences():
    """grad of the Huber slot potential, quadratic (|e| < sat) and linear (beyond) regimes."""
    rng = np.random.default_rng(3)
    tgt = rng.normal(size=(4, 3)) * 2
    for horizontal in (False, True):
        for scale in (0.5, 8.0):
            p = tgt + rng.normal(size=(4, 3)) * scale
            g = slot_gradient(p, tgt, 0.3, 3.0, horizontal)
            fd = np.zeros_like(p)
            for a in range(4):
                for c in range(3):
                    dp = np.zeros_like(p)
                    dp[a, c] = 1e-6
                    fd[a, c] = (slot_potential(p + dp, tgt, 0.3, 3.0, horizontal)
                                - slot_potential(p - dp, tgt, 0.3, 3.0, horizontal)) / 2e-6
            assert g == pytest.approx(fd, abs=1e-6)


GAINS = ControlGains(potential_shape="c1", inner_band="hold_max", boundary_layer_mps=0.05)
GEOM = Geometry(5.0, 50.0, 5.0, 15.0)
TRI = np.array([[0.0, 0.0, 30.0], [30.0, 0.0, 30.0], [15.0, 15.0 * math.sqrt(3), 30.0]])
PI_, PJ = np.array([0, 0, 1]), np.array([1, 2, 2])
DES = np.full(3, 30.0)
ATT = np.ones(3, bool)
DRAG = np.full((3, 3), 0.01)
MASS = np.full(3, 0.5)


def _step(p, v, ref, slots, mp):
    out, _ = moving_frame_step(p, v, None, None, np.zeros((0, 3)), np.zeros((0, 3)), PI_, PJ, DES,
                               ATT, DRAG, MASS, 0.02, GAINS, GEOM, ref, slots, mp)
    return out.u_n


def test_a_formed_formation_moving_with_the_reference_needs_only_drag_and_feed_forward():
    """In the moving frame a formation on d_ij moving at r' is at rest: (12) gives zero there,
    so u = D r' + m r'' (drag cancelled, the reference's acceleration fed forward). The
    paper's law in the fixed frame brakes it instead (beta sgn(s) against the motion)."""
    v_ref, a_ref = np.array([4.0, -2.0, 0.0]), np.array([0.5, 0.0, 0.0])
    c = TRI.mean(axis=0)
    v = np.tile(v_ref, (3, 1))
    u = _step(TRI, v, (c, v_ref, a_ref), TRI - c, MissionParams(slot_gain_n_per_m=0.3))
    assert u == pytest.approx(DRAG * v_ref + MASS[:, None] * a_ref, abs=1e-9)
    fixed = control_step(TRI, v, None, np.zeros((0, 3)), np.zeros((0, 3)), PI_, PJ, DES, ATT,
                         DRAG, 0.02, GAINS, GEOM).u_n
    assert np.all(fixed[:, 0] < DRAG[:, 0] * v_ref[0] - 0.05)


def test_without_reference_motion_or_slots_the_law_is_the_papers():
    """r' = r'' = 0, no slots, free plane: moving_frame_step is (8)-(13) unchanged."""
    rng = np.random.default_rng(1)
    p = TRI + rng.normal(size=(3, 3))
    v = rng.normal(size=(3, 3))
    u = _step(p, v, (np.zeros(3), np.zeros(3), np.zeros(3)), None, MissionParams())
    ref = control_step(p, v, None, np.zeros((0, 3)), np.zeros((0, 3)), PI_, PJ, DES, ATT, DRAG,
                       0.02, GAINS, GEOM).u_n
    assert u == pytest.approx(ref, abs=1e-12)


def test_level_flight_acts_on_horizontal_distances_and_holds_the_altitude():
    """plane horizontal: a pair at horizontal distance d_ij but 10 m apart in height feels no
    formation force (the potentials see horizontal distances), and u_z is the PD altitude
    law: at rest 1 m above r_z, u_z = -m omega^2 1 m = -0.5 N (omega = 1 rad/s)."""
    p = TRI.copy()
    p[1, 2] += 10.0
    p[2, 2] += 1.0
    mp = MissionParams(level=True, omega_rps=1.0, altitude_sat_m=3.0)
    u = _step(p, np.zeros((3, 3)), (np.array([15.0, 8.66, 30.0]), np.zeros(3), np.zeros(3)), None, mp)
    assert u[:, :2] == pytest.approx(np.zeros((3, 2)), abs=1e-9)
    assert u[2, 2] == pytest.approx(-0.5)
    assert u[1, 2] == pytest.approx(-0.5 * 3.0)          # saturated at altitude_sat_m
    free = _step(p, np.zeros((3, 3)), (np.zeros(3), np.zeros(3), np.zeros(3)), None, MissionParams())
    assert np.abs(free[:, :2]).max() > 0.1                 # in 3-D the 10 m stretch pulls


def test_a_route_that_replaces_a_moving_one_brakes_to_rest_without_a_step():
    """Replacing a reference at 5 m/s east: from the start r' is the old velocity, it
    brakes in a straight line at a_max (|r''| <= a_max, r and r' continuous: finite
    differences match) to rest at start + v |v| / (2 a_max), then flies the new waypoint
    from there; the brake counts in the length and the duration."""
    a_max = 1.6
    v0 = np.array([5.0, 0.0, 0.0])
    r = Route((10.0, 0.0, 30.0), ((10.0, 60.0, 30.0),), 4.0, 100.0, False, a_max, tuple(v0))
    t_b = 5.0 / a_max
    stop = np.array([10.0 + 25.0 / (2 * a_max), 0.0, 30.0])
    assert r.brake_s == pytest.approx(t_b) and r.stop_enu_m == pytest.approx(stop)
    p, v, a = r.state(100.0)
    assert p == pytest.approx([10.0, 0.0, 30.0]) and v == pytest.approx(v0)
    assert r.state(100.0 + t_b)[0] == pytest.approx(stop) and r.state(100.0 + t_b)[1] == \
        pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    ts = np.linspace(99.0, r.end_s + 2.0, 6000)
    states = [r.state(t) for t in ts]
    assert max(np.linalg.norm(s[2]) for s in states) <= a_max + 1e-9
    h = 1e-5
    for t in ts[::50]:
        assert (r.state(t + h)[0] - r.state(t - h)[0]) / (2 * h) == pytest.approx(
            r.state(t)[1], abs=1e-3)
    assert max(np.linalg.norm(r.state(t + h)[1] - r.state(t - h)[1]) for t in ts) < 1e-3
    assert r.state(r.end_s + 1.0)[0] == pytest.approx([10.0, 60.0, 30.0])
    path = Route(tuple(stop), ((10.0, 60.0, 30.0),), 4.0, 0.0, False, a_max)
    assert r.duration_s == pytest.approx(t_b + path.duration_s)
    assert r.length_m == pytest.approx(25.0 / (2 * a_max) + path.length_m)


def test_a_stop_is_a_brake_alone_and_its_spec_rebuilds_it():
    """No waypoints: the route is the brake, then rest at its end for good; the spec
    (what the agents publish for the monitor) carries the start velocity."""
    from swarmctl.control.reference import route_from_spec
    r = Route((0.0, 0.0, 20.0), (), 5.0, 10.0, False, 2.0, (0.0, -3.0, 0.0))
    assert r.end_s == pytest.approx(11.5)
    assert r.state(1000.0)[0] == pytest.approx([0.0, -2.25, 20.0])
    assert r.progress_m(1000.0) == pytest.approx(r.length_m) == pytest.approx(2.25)
    again = route_from_spec(r.spec())
    for t in (9.0, 10.5, 11.4, 30.0):
        assert again.state(t)[0] == pytest.approx(r.state(t)[0])
    old = r.spec()
    old.pop("start_velocity_enu_mps")            # a spec from rest, as before
    assert route_from_spec(old).state(30.0)[0] == pytest.approx([0.0, 0.0, 20.0])
