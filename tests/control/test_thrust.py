"""(27) and the actuator envelope clip, with hand-worked numbers (fast unit tests).

F = u + m g e3 = T R e3: T = |F|; at yaw psi, roll = asin((F_x sin psi - F_y cos psi)/T)
and pitch = atan((F_x cos psi + F_y sin psi)/F_z). The clip: F_z into [T_min, T_max]
first, then the horizontal part scaled (direction kept) to the smaller of
F_z tan(tilt_max) and sqrt(T_max^2 - F_z^2). m = 0.5 kg: m g = 4.905 N.
"""
import math

import numpy as np
import pytest

from swarmctl.control.thrust import (G_MPS2, ThrustLimits, attitude_to_force, force_to_attitude,
                                     saturate, setpoint_from_force, setpoint_from_force_one)

M = 0.5
MG = M * 9.81
LIM = ThrustLimits(0.05 * MG, 2 * MG, math.radians(35))


def test_g_is_standard_gravity_to_three_figures():
    assert G_MPS2 == 9.81


def test_hover_is_the_weight_level_at_any_yaw():
    """u = 0: T = m g, roll = pitch = 0, the yaw passed through."""
    thrust, euler = force_to_attitude(np.zeros((2, 3)), M, np.array([0.0, 1.2]))
    assert np.allclose(thrust, MG, atol=1e-15)
    assert np.allclose(euler, [[0, 0, 0], [0, 0, 1.2]], atol=1e-15)


@pytest.mark.parametrize("u, yaw, roll_deg, pitch_deg", [
    ((MG, 0.0, 0.0), 0.0, 0.0, 45.0),            # push east at yaw 0: pitch 45 deg
    ((0.0, MG, 0.0), 0.0, -45.0, 0.0),           # push north at yaw 0 (nose east): roll -45
    ((MG, 0.0, 0.0), math.pi / 2, 45.0, 0.0),    # push east, nose north: roll +45
    ((0.0, MG, 0.0), math.pi / 2, 0.0, 45.0),    # push north, nose north: pitch 45
    ((MG, 0.0, MG), 0.0, 0.0, math.degrees(math.atan(0.5))),   # F = (mg, 0, 2mg)
])
def test_eq27_tilts_toward_the_horizontal_demand(u, yaw, roll_deg, pitch_deg):
    """Hand-worked (27): T = |F|, the angles of the table."""
    thrust, euler = force_to_attitude(np.array([u]), M, yaw)
    f = np.array(u) + [0, 0, MG]
    assert thrust[0] == pytest.approx(np.linalg.norm(f), rel=1e-14)
    assert euler[0] == pytest.approx([math.radians(roll_deg), math.radians(pitch_deg), yaw],
                                     abs=1e-12)


def test_eq27_inverts_to_the_demand():
    """(2): T R e3 - m g e3 = u for every demand with F_z > 0, per-vehicle mass and yaw."""
    rng = np.random.default_rng(3)
    u = rng.uniform(-3, 3, size=(50, 3))
    m = rng.uniform(0.4, 2.0, size=50)
    yaw = rng.uniform(-np.pi, np.pi, size=50)
    thrust, euler = force_to_attitude(u, m, yaw)
    assert np.allclose(euler[:, 2], yaw, atol=0)
    assert np.allclose(attitude_to_force(thrust, euler, m), u, atol=1e-12)


def test_attitude_to_force_of_a_level_hover_is_zero():
    """T = m g level: u = 0; tilted 90 deg in roll, T = m g: u = (0, -m g, -m g)."""
    assert np.allclose(attitude_to_force(MG, [0.0, 0.0, 0.3], M), 0.0, atol=1e-15)
    assert np.allclose(attitude_to_force(MG, [math.pi / 2, 0.0, 0.0], M), [0, -MG, -MG],
                       atol=1e-12)


def test_an_in_envelope_demand_is_untouched_and_unflagged():
    u = np.array([[0.3, -0.2, 0.5]])
    sat = saturate(u, M, LIM)
    assert np.array_equal(sat.u_n, u)
    assert not sat.thrust_saturated[0] and not sat.tilt_saturated[0]


def test_a_falling_demand_becomes_the_minimum_thrust():
    """u_z + m g <= 0 has no attitude: F_z = T_min = 0.24525 N, and the horizontal part
    is cut to T_min tan 35 deg = 0.171726 N (direction kept)."""
    sat = saturate(np.array([[3.0, 4.0, -10.0]]), M, LIM)
    cap = 0.05 * MG * math.tan(math.radians(35))
    assert sat.u_n[0] == pytest.approx([0.6 * cap, 0.8 * cap, 0.05 * MG - MG], abs=1e-12)
    assert sat.thrust_saturated[0] and sat.tilt_saturated[0]


def test_a_climb_beyond_t_max_leaves_no_thrust_for_tilt():
    """F_z = 3 m g clipped to T_max = 2 m g: sqrt(T_max^2 - F_z^2) = 0, so no horizontal part."""
    sat = saturate(np.array([[1.0, 0.0, 2 * MG]]), M, LIM)
    assert sat.u_n[0] == pytest.approx([0.0, 0.0, MG], abs=1e-12)
    assert sat.thrust_saturated[0] and sat.tilt_saturated[0]


def test_the_tilt_limit_caps_the_horizontal_part_at_fz_tan_tilt():
    """At hover F_z = m g: |F_xy| <= 4.905 tan 35 deg = 3.43452 N (< sqrt(T_max^2 - F_z^2)
    = 8.49571 N); the vertical demand is kept."""
    sat = saturate(np.array([[-10.0, 0.0, 0.0]]), M, LIM)
    assert sat.u_n[0] == pytest.approx([-MG * math.tan(math.radians(35)), 0.0, 0.0], abs=1e-12)
    assert not sat.thrust_saturated[0] and sat.tilt_saturated[0]


def test_the_thrust_left_caps_the_horizontal_part_when_the_tilt_allows_more():
    """Tilt limit 80 deg: F_z tan 80 deg = 27.8 N > sqrt((2 m g)^2 - (m g)^2) = sqrt(3) m g,
    which is the cap: |F| = T_max exactly."""
    lim = ThrustLimits(0.05 * MG, 2 * MG, math.radians(80))
    sat = saturate(np.array([[0.0, 30.0, 0.0]]), M, lim)
    assert sat.u_n[0] == pytest.approx([0.0, math.sqrt(3) * MG, 0.0], abs=1e-12)
    assert np.linalg.norm(sat.u_n[0] + [0, 0, MG]) == pytest.approx(2 * MG, rel=1e-14)
    assert sat.tilt_saturated[0] and not sat.thrust_saturated[0]


def test_a_demand_on_the_tilt_limit_is_not_flagged_and_one_beyond_it_is():
    """|F_xy| = F_z tan(tilt_max) exactly is inside the envelope; 1e-9 beyond is clipped."""
    cap = MG * math.tan(math.radians(35))
    on = saturate(np.array([[cap, 0.0, 0.0]]), M, LIM)
    assert on.u_n[0, 0] == cap and not on.tilt_saturated[0]
    out = saturate(np.array([[cap * (1 + 1e-9), 0.0, 0.0]]), M, LIM)
    assert out.u_n[0, 0] == pytest.approx(cap, rel=1e-15) and out.tilt_saturated[0]


def test_the_vertical_bounds_are_inclusive():
    """F_z = T_max or T_min exactly is not a saturation."""
    for fz in (2 * MG, 0.05 * MG):
        sat = saturate(np.array([[0.0, 0.0, fz - MG]]), M, LIM)
        assert not sat.thrust_saturated[0]
        assert sat.u_n[0, 2] == pytest.approx(fz - MG, abs=1e-15)


def test_per_vehicle_limits_and_masses():
    """Each vehicle is clipped in its own envelope: (N,) limits and masses."""
    lim = ThrustLimits(np.array([0.0, 1.0]), np.array([20.0, 2.0]), np.array([0.5, 0.5]))
    sat = saturate(np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 5.0]]), np.array([1.0, 0.1]), lim)
    # vehicle 0: F_z = 14.81 in [0, 20]; vehicle 1: F_z = 5.981 clipped to 2
    assert sat.u_n[:, 2] == pytest.approx([5.0, 2.0 - 0.981], abs=1e-12)
    assert list(sat.thrust_saturated) == [False, True]


def test_setpoint_from_force_saturates_only_with_limits():
    """With limits: the clip, then (27) of the clipped demand; without: (27) of the raw one."""
    u = np.array([[-10.0, 0.0, 0.0], [0.1, 0.2, 0.3]])
    thrust, euler, sat = setpoint_from_force(u, M, 0.4, LIM)
    want = saturate(u, M, LIM)
    assert np.array_equal(sat.u_n, want.u_n)
    assert list(sat.tilt_saturated) == [True, False]
    t2, e2 = force_to_attitude(want.u_n, M, 0.4)
    assert np.allclose(thrust, t2, atol=0) and np.allclose(euler, e2, atol=0)
    # at the tilt limit the commanded tilt is 35 deg: pitch (nose east at yaw 0)
    _, e3, _ = setpoint_from_force(u[:1], M, 0.0, LIM)
    assert e3[0, 1] == pytest.approx(-math.radians(35), abs=1e-12)
    raw_t, raw_e, raw = setpoint_from_force(u, M, 0.4, None)
    assert np.array_equal(raw.u_n, u)
    assert not raw.thrust_saturated.any() and not raw.tilt_saturated.any()
    assert raw_t[0] == pytest.approx(math.hypot(10.0, MG), rel=1e-14)
    assert np.allclose(raw_e[:, 2], 0.4, atol=0)


def test_the_one_vehicle_path_is_the_batch_path():
    """setpoint_from_force_one (an agent's per-step call) equals the batch for one row,
    with and without limits, and returns plain floats and bools."""
    u = np.array([-10.0, 2.0, 1.0])
    for lim, tup in ((LIM, (LIM.thrust_min_n, LIM.thrust_max_n, LIM.tilt_max_rad)),
                     (None, None)):
        u_s, t, e, st, sa = setpoint_from_force_one(u, M, 0.7, tup)
        bt, be, bs = setpoint_from_force(u[None], M, 0.7, lim)
        assert np.array_equal(u_s, bs.u_n[0]) and t == bt[0] and np.array_equal(e, be[0])
        assert (st, sa) == (bool(bs.thrust_saturated[0]), bool(bs.tilt_saturated[0]))
        assert type(t) is float and type(st) is bool and type(sa) is bool
        assert e[2] == 0.7
    assert setpoint_from_force_one(u, M, 0.7, None)[1] == pytest.approx(
        math.sqrt(100 + 4 + (1 + MG) ** 2), rel=1e-14)


def test_batches_of_any_shape_broadcast_the_mass_and_yaw():
    """(2, 2, 3) demands with a (2, 2) yaw and a scalar mass, or a (2, 1) mass broadcast:
    each entry is its own (27)."""
    rng = np.random.default_rng(5)
    u = rng.uniform(-2, 2, size=(2, 2, 3))
    yaw = rng.uniform(-3, 3, size=(2, 2))
    mass = np.array([[0.5], [1.5]])
    thrust, euler = force_to_attitude(u, mass, yaw)
    assert thrust.shape == (2, 2) and euler.shape == (2, 2, 3)
    for a in range(2):
        for b in range(2):
            t1, e1 = force_to_attitude(u[a, b][None], mass[a, 0], yaw[a, b])
            assert thrust[a, b] == t1[0] and np.array_equal(euler[a, b], e1[0])
    # a read-only or strided yaw array is taken as well
    ro = np.broadcast_to(0.3, (2, 2))
    t_ro, e_ro = force_to_attitude(u, 0.5, ro)
    assert np.allclose(e_ro[..., 2], 0.3, atol=0)
    strided = np.zeros((2, 4))[:, ::2]
    assert force_to_attitude(u, 0.5, strided)[1].shape == (2, 2, 3)
    # a transposed (non-contiguous) demand gives the same answer as its copy
    ut = np.ascontiguousarray(u.reshape(4, 3).T).T
    assert np.array_equal(force_to_attitude(ut, 0.5, 0.0)[0],
                          force_to_attitude(u.reshape(4, 3), 0.5, 0.0)[0])


def test_a_sub_newton_demand_beyond_a_sub_newton_cap_is_scaled_to_the_cap():
    """Tilt limit 5 deg at hover: cap 4.905 tan 5 deg = 0.42913 N; a 0.8 N push (both below
    1 N) ends on the cap, direction kept."""
    lim = ThrustLimits(0.05 * MG, 2 * MG, math.radians(5))
    sat = saturate(np.array([[0.48, -0.64, 0.0]]), M, lim)
    cap = MG * math.tan(math.radians(5))
    assert sat.u_n[0] == pytest.approx([0.6 * cap, -0.8 * cap, 0.0], rel=1e-12)


def test_the_tilt_flag_has_a_relative_rounding_tolerance_of_1e_12():
    """|F_xy| = cap (1 + 1e-12) exactly is not flagged as a tilt saturation (the tolerance
    only absorbs rounding); (1 + 1e-9) is."""
    cap = float(MG * np.tan(math.radians(35)))
    edge = saturate(np.array([[cap * (1 + 1e-12), 0.0, 0.0]]), M, LIM)
    assert not edge.tilt_saturated[0]
    assert saturate(np.array([[cap * (1 + 1e-9), 0.0, 0.0]]), M, LIM).tilt_saturated[0]


def test_batches_of_any_shape_keep_their_shape_through_the_clip():
    """A (2, 2, 3) batch: the clipped demand (2, 2, 3) and the flags (2, 2), boolean;
    without limits the flags are boolean False too."""
    u = np.zeros((2, 2, 3))
    u[1, 0] = [-10.0, 0.0, 0.0]
    u[0, 1] = [0.0, 0.0, 10.0]
    sat = saturate(u, M, LIM)
    assert sat.u_n.shape == (2, 2, 3)
    assert sat.thrust_saturated.shape == sat.tilt_saturated.shape == (2, 2)
    assert sat.thrust_saturated.tolist() == [[False, True], [False, False]]
    assert sat.tilt_saturated.tolist() == [[False, False], [True, False]]
    assert sat.u_n[1, 0, 0] == pytest.approx(-MG * math.tan(math.radians(35)))
    thrust, euler, s2 = setpoint_from_force(u, M, 0.0, LIM)
    assert s2.u_n.shape == euler.shape == (2, 2, 3) and thrust.shape == (2, 2)
    _, _, none = setpoint_from_force(u, M, 0.0, None)
    assert none.thrust_saturated.dtype == np.bool_ and none.tilt_saturated.dtype == np.bool_
    assert sat.thrust_saturated.dtype == np.bool_ and sat.tilt_saturated.dtype == np.bool_


def test_the_one_vehicle_path_reports_a_thrust_saturation():
    """A climb demand beyond T_max: thrust_saturated True, the thrust T_max = 2 m g."""
    u_s, t, e, st, sa = setpoint_from_force_one(np.array([0.0, 0.0, 10.0]), M, 0.0,
                                                (LIM.thrust_min_n, LIM.thrust_max_n,
                                                 LIM.tilt_max_rad))
    assert st is True and sa is False
    assert t == pytest.approx(2 * MG) and u_s == pytest.approx([0.0, 0.0, MG])
