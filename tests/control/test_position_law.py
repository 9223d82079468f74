"""The position law (8)-(13) term by term, with hand-worked numbers.

Geometry delta = 5, Delta = 50, delta_o = 5, d_o = 15 m, eps = 0.1 m: a pair is in the
band of (6) for 5.1 < x < 49.9, an obstacle in that of (7) for 5.1 < x < 49.9 (Delta).
Paper gains: alpha3 = 0.1, alpha4 = 0.001, beta = 0.1, lambda = 0.05 s. Slopes of (37)
/(38): printed repulsive k_r (1 - d/(x - delta)), attractive k_a (d/(Delta - x) - 1),
desired k_d pi/(Delta - d) sin(pi (x - d)/(Delta - d)); c1 repulsive k_r (x - d)/(x - delta).
grad_{p_i} P of a pair = 2 alpha1 slope (p_i - p_j)/|p_i - p_j| (P counts (i,j) and (j,i)).
"""
import math

import numpy as np
import pytest

from swarmctl.control.position import (ControlGains, Geometry, PotentialField, as_kernel_arg,
                                       control_step, filter_step, kernel_params,
                                       obstacle_velocity_term, position_control, potential_field,
                                       sliding_variable, switching_term, virtual_velocity)

GEOM = Geometry(5.0, 50.0, 5.0, 15.0)
NONE = (np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0, bool))
NO_OBS = np.zeros((0, 3))


def _pair(x, desired=30.0, attract=True, gains=ControlGains(), comm=None):
    p = np.array([[0.0, 0.0, 0.0], [x, 0.0, 0.0]])
    return potential_field(p, [0], [1], [desired], [attract], NO_OBS, gains, GEOM,
                           comm_radius_m=comm)


@pytest.mark.parametrize("x, attract, gains, g0", [
    (20.0, True, ControlGains(), 2.0),                               # printed P^r: 1 - 30/15 = -1
    (40.0, True, ControlGains(), -16.0),                             # P^a: 4 (30/10 - 1) = 8
    (40.0, False, ControlGains(), -math.pi / 20),                    # P^d: 0.5 pi/20 sin(pi/2)
    (20.0, True, ControlGains(potential_shape="c1"), 4.0 / 3.0),     # c1 P^r: -10/15
    (20.0, True, ControlGains(alpha1=2.5), 5.0),                     # alpha1 scales it
])
def test_pair_gradient_is_twice_alpha1_times_the_slope_along_the_pair(x, attract, gains, g0):
    """Vehicle 1 on the x axis at x: grad_0 = 2 alpha1 slope (-1, 0, 0), grad_1 = -grad_0."""
    f = _pair(x, attract=attract, gains=gains)
    assert f.grad_n[0] == pytest.approx([g0, 0.0, 0.0], abs=1e-12)
    assert f.grad_n[1] == pytest.approx([-g0, 0.0, 0.0], abs=1e-12)
    assert f.pair_active[0] and f.pair_dist_m[0] == pytest.approx(x)


def test_pair_gradient_points_along_an_oblique_pair():
    """p_1 - p_0 = (12, 16, 0): x = 20, unit vector (0.6, 0.8, 0); printed slope -1:
    grad_0 = 2 (-1) (-0.6, -0.8, 0) = (1.2, 1.6, 0)."""
    p = np.array([[1.0, 2.0, 3.0], [13.0, 18.0, 3.0]])
    f = potential_field(p, [0], [1], [30.0], [True], NO_OBS, ControlGains(), GEOM)
    assert f.grad_n == pytest.approx(np.array([[1.2, 1.6, 0.0], [-1.2, -1.6, 0.0]]), abs=1e-12)
    assert f.pair_dist_m[0] == pytest.approx(20.0, abs=1e-12)


@pytest.mark.parametrize("x, on", [(5.1, False), (5.1 + 1e-9, True), (49.9, False),
                                   (49.9 - 1e-9, True), (3.0, False), (60.0, False)])
def test_printed_pair_band_is_open_at_both_ends(x, on):
    """(6): a_ij = 1 only for delta + eps < x < Delta - eps; outside, no force."""
    f = _pair(x)
    assert bool(f.pair_active[0]) is on
    assert f.pair_dist_m[0] == x
    if not on:
        assert np.all(f.grad_n == 0.0)


@pytest.mark.parametrize("x, on", [(3.0, True), (5.1, True), (49.9, False),
                                   (49.9 - 1e-9, True), (0.5, True)])
def test_hold_max_pair_band_keeps_the_force_of_delta_plus_eps_inside(x, on):
    """inner_band hold_max: on for x < Delta - eps; closer than 5.1 m the force is the one
    at 5.1 m: printed slope 1 - 30/0.1 = -299, grad_0 = 598 along -x."""
    f = _pair(x, gains=ControlGains(inner_band="hold_max"))
    assert bool(f.pair_active[0]) is on
    if x <= 5.1:
        assert f.grad_n[0] == pytest.approx([598.0, 0.0, 0.0], rel=1e-9)


def test_hold_max_evaluates_beyond_the_band_at_its_edge_only_while_active():
    """hold_max clips the evaluation distance into [delta + eps, Delta - eps]: at 49.85 m
    (active) the attractive slope is that at 49.85 m itself: 4 (30/0.15 - 1) = 796."""
    f = _pair(49.85, gains=ControlGains(inner_band="hold_max"))
    assert f.grad_n[0, 0] == pytest.approx(-2 * 796.0, rel=1e-6)


def test_per_pair_delta_sets_the_outer_edge_of_the_band():
    """comm_radius_m (E,): the pair's Delta_ij = 30 m puts the outer edge at 29.9 m."""
    assert not _pair(29.95, desired=20.0, comm=[30.0]).pair_active[0]
    f = _pair(25.0, desired=20.0, comm=[30.0])
    # printed attractive slope with Delta_ij = 30: 4 (20/5 - 1) = 12
    assert f.pair_active[0] and f.grad_n[0, 0] == pytest.approx(-24.0, rel=1e-12)


def _obstacle(x, gains=ControlGains(), y=0.0):
    p = np.array([[0.0, 0.0, 0.0]])
    return potential_field(p, *NONE, np.array([[x, y, 0.0]]), gains, GEOM)


@pytest.mark.parametrize("x, on, g", [(8.0, True, 4.0), (5.1, False, 0.0),
                                      (5.1 + 1e-9, True, None), (20.0, True, 0.0),
                                      (49.9, False, 0.0), (49.9 - 1e-9, True, 0.0)])
def test_obstacle_band_and_gradient(x, on, g):
    """(7): b_ik = 1 for delta_o + eps < x < Delta - eps; the force is P^r-shaped inside
    d_o = 15 m and zero beyond: at 8 m, k_o (1 - 15/3) = -4, gradient +4 along x (toward the
    obstacle: -grad pushes away)."""
    f = _obstacle(x)
    assert bool(f.obstacle_active[0, 0]) is on
    assert f.obstacle_dist_m[0, 0] == x
    if g is not None:
        assert f.obstacle_grad_n[0, 0] == pytest.approx([g, 0.0, 0.0], abs=1e-12)
        assert f.grad_n[0] == pytest.approx([g, 0.0, 0.0], abs=1e-12)


def test_obstacle_gradient_enters_grad_p_times_alpha2_and_sums_over_obstacles():
    """Two obstacles at 8 m on +x and -x: their pushes cancel in grad P; one scaled by
    alpha2 = 0.5 alone gives 2."""
    p = np.array([[0.0, 0.0, 0.0]])
    f = potential_field(p, *NONE, np.array([[8.0, 0, 0], [-8.0, 0, 0]]), ControlGains(), GEOM)
    assert f.grad_n == pytest.approx(np.zeros((1, 3)), abs=1e-12)
    assert f.obstacle_grad_n[0] == pytest.approx(np.array([[4.0, 0, 0], [-4.0, 0, 0]]))
    half = _obstacle(8.0, ControlGains(alpha2=0.5))
    assert half.grad_n[0] == pytest.approx([2.0, 0.0, 0.0])
    assert half.obstacle_grad_n[0, 0] == pytest.approx([4.0, 0.0, 0.0])   # without alpha2


def test_obstacle_and_pair_gradients_add_per_vehicle():
    """A pair at 20 m (grad_0 = (2, 0, 0)) and an obstacle 8 m along +y of vehicle 0
    (printed: (0, 4, 0)), 21.5 m from vehicle 1 (beyond d_o: no push): the sums."""
    p = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    f = potential_field(p, [0], [1], [30.0], [True], np.array([[0.0, 8.0, 0.0]]),
                        ControlGains(), GEOM)
    assert f.grad_n[0] == pytest.approx([2.0, 4.0, 0.0], abs=1e-12)
    assert f.grad_n[1, 0] == pytest.approx(-2.0, abs=1e-12)
    assert f.obstacle_dist_m[1, 0] == pytest.approx(math.hypot(20, 8))


def test_hold_max_obstacle_keeps_the_force_at_delta_o_plus_eps():
    """hold_max: an obstacle at 2 m pushes as one at 5.1 m: 1 - 15/0.1 = -149 -> 149."""
    f = _obstacle(2.0, ControlGains(inner_band="hold_max"))
    assert f.obstacle_active[0, 0]
    assert f.obstacle_grad_n[0, 0] == pytest.approx([149.0, 0.0, 0.0], rel=1e-9)
    assert not _obstacle(49.9, ControlGains(inner_band="hold_max")).obstacle_active[0, 0]


def _field(grad, g_o, active=True, dist=8.0):
    return PotentialField(np.array([grad], float), np.zeros(0, bool), np.array([[g_o]], float),
                          np.array([[active]]), np.zeros(0), np.array([[dist]], float))


def test_printed_w_ik_is_the_obstacle_velocity_where_its_gradient_exceeds_nu():
    """(11) printed: w_q = v^o_q where |(grad P^o)_q| > nu = 1e-6, else 0; an obstacle
    with b_ik = 0 contributes nothing."""
    v_o = np.array([[1.5, -2.0, 0.7]])
    w = obstacle_velocity_term(_field([1, 1, 1], [2e-6, 1e-6, -3.0]), v_o, ControlGains())
    assert w == pytest.approx(np.array([[1.5, 0.0, 0.7]]))
    off = obstacle_velocity_term(_field([1, 1, 1], [2e-6, 1e-6, -3.0], active=False), v_o,
                                 ControlGains())
    assert np.array_equal(off, np.zeros((1, 3)))


def test_proof_w_ik_divides_by_the_total_gradient_guarded_by_nu():
    """(11) proof: w_q = (grad P^o)_q v^o_q / (grad P)_q; |den| < nu is replaced by nu with
    den's sign (Remark 4): 1e-3 * 1 / 1e-6 = 1000, -1000; 1 * 1 / 2 = 0.5; den 0 -> +nu."""
    g = ControlGains(w_form="proof")
    v_o = np.array([[1.0, 1.0, 1.0]])
    w = obstacle_velocity_term(_field([1e-9, -1e-9, 2.0], [1e-3, 1e-3, 1.0]), v_o, g)
    assert w == pytest.approx(np.array([[1000.0, -1000.0, 0.5]]))
    w0 = obstacle_velocity_term(_field([0.0, 1e-6, -1e-6], [1e-3, 1e-3, 1e-3]), v_o, g)
    assert w0 == pytest.approx(np.array([[1000.0, 1000.0, -1000.0]]))
    nu = obstacle_velocity_term(_field([0.0, 0.0, 0.0], [1e-3, 0, 0]), v_o,
                                ControlGains(w_form="proof", nu=1e-4))
    assert nu == pytest.approx(np.array([[10.0, 0.0, 0.0]]))


@pytest.mark.parametrize("dist, share", [(5.0, 1.0), (4.0, 1.0), (10.0, 0.5), (15.0, 0.0),
                                         (20.0, 0.0)])
def test_faded_w_ik_share_is_clipped_to_zero_one(dist, share):
    """fade: share (d_o - x)/(d_o - delta_o) clipped to [0, 1]."""
    w = obstacle_velocity_term(_field([1, 1, 1], [1.0, 0, 0], dist=dist), [[2.0, 0, 0]],
                               ControlGains(w_form="fade"), GEOM)
    assert w == pytest.approx(np.array([[2.0 * share, 0.0, 0.0]]))


def test_virtual_velocity_is_minus_grad_plus_alpha2_w():
    """(9): an obstacle 8 m east (grad (4, 0, 0) with alpha2 = 0.5 -> 2) moving at (1.5, -2, 0):
    v_hat = -(2, 0, 0) + 0.5 (1.5, 0, 0) = (-1.25, 0, 0)."""
    g = ControlGains(alpha2=0.5)
    f = _obstacle(8.0, g)
    assert virtual_velocity(f, [[1.5, -2.0, 0.0]], g) == pytest.approx(
        np.array([[-1.25, 0.0, 0.0]]))


def test_filter_sliding_and_switch_elementwise():
    """(13) one ZOH step: h + (1 - exp(-dt/lambda)) (v_hat - h); (8): v - ref; sgn(s) or
    the saturation s/phi within phi."""
    assert filter_step(0.0, 1.0, 0.05, 0.05) == pytest.approx(1 - math.exp(-1))
    assert filter_step(np.array([2.0]), np.array([1.0]), 0.1, 0.05)[0] == pytest.approx(
        2.0 - (1 - math.exp(-0.5)))
    assert sliding_variable([1.0, -2.0], [0.5, 0.5]) == pytest.approx([0.5, -2.5])
    assert np.array_equal(switching_term([2.0, -0.3, 0.0], 0.0), [1.0, -1.0, 0.0])
    assert switching_term([0.25, -0.25, 1.0, -1.0, 0.5], 0.5) == pytest.approx(
        [0.5, -0.5, 1.0, -1.0, 1.0])
    assert switching_term(np.array([[3.0, -3.0]]), 0.5).shape == (1, 2)


def test_position_control_term_by_term():
    """(12) for two vehicles, pair active, grad P = 0, s_0 = (1, 0, -1), s_1 = 0, v_0 = (2, 0, 0),
    D = 0.01: u_0 = -0.1 (s_0 - s_1) - 0.001 s_0 - 0.1 sgn(s_0) + D v_0 = (-0.181, 0, 0.201);
    u_1 = -0.1 (s_1 - s_0) = (0.1, 0, -0.1). An inactive pair has no consensus term."""
    s = np.array([[1.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    v = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    f = PotentialField(np.zeros((2, 3)), np.array([True]), np.zeros((2, 0, 3)),
                       np.zeros((2, 0), bool), np.array([20.0]), np.zeros((2, 0)))
    u = position_control(s, v, f, [0], [1], 0.01, ControlGains())
    assert u == pytest.approx(np.array([[-0.181, 0.0, 0.201], [0.1, 0.0, -0.1]]), abs=1e-15)
    off = PotentialField(np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.array([False]),
                         np.zeros((2, 0, 3)), np.zeros((2, 0), bool), np.array([60.0]),
                         np.zeros((2, 0)))
    u2 = position_control(s, v, off, [0], [1], 0.01,
                          ControlGains(alpha3=0.3, alpha4=0.02, beta_n=0.2,
                                       boundary_layer_mps=2.0))
    # -0.02 s_0 - 0.2 s_0/2 - grad + D v: x: -0.02 - 0.1 - 0.5 + 0.02; z: 0.02 + 0.1
    assert u2 == pytest.approx(np.array([[-0.6, 0.0, 0.12], [0.0, 0.0, 0.0]]), abs=1e-15)


def test_control_step_of_a_lone_vehicle_filtered_and_raw():
    """No pairs, no obstacles: grad P = 0, v_hat = 0. Filtered: ref = h = (0.5, 0, 0),
    s = v - h = (0.5, -2, 0), h' = 0.5 exp(-0.01/0.05); u = -0.001 s - 0.1 sgn(s) + 0.01 v =
    (-0.0905, 0.082, 0). Raw: ref = v_hat = 0, s = v, h' = v_hat = 0, u = (-0.091, 0.082, 0)."""
    args = (np.zeros((1, 3)), [[1.0, -2.0, 0.0]], [[0.5, 0.0, 0.0]], NO_OBS, NO_OBS, *NONE,
            0.01, 0.01)
    out = control_step(*args, ControlGains(), GEOM)
    assert out.s_mps == pytest.approx(np.array([[0.5, -2.0, 0.0]]))
    assert out.h_next_mps == pytest.approx(np.array([[0.5 * math.exp(-0.2), 0.0, 0.0]]))
    assert out.u_n == pytest.approx(np.array([[-0.0905, 0.082, 0.0]]), abs=1e-15)
    assert np.array_equal(out.v_hat_mps, np.zeros((1, 3)))
    raw = control_step(*args, ControlGains(sliding_reference="raw"), GEOM)
    assert raw.s_mps == pytest.approx(np.array([[1.0, -2.0, 0.0]]))
    assert np.array_equal(raw.h_next_mps, np.zeros((1, 3)))
    assert raw.u_n == pytest.approx(np.array([[-0.091, 0.082, 0.0]]), abs=1e-15)


def test_control_step_nan_filter_state_starts_at_its_input():
    """h None or NaN rows: (13) starts at h = v_hat, so s = v - v_hat and h' = v_hat.
    An obstacle 8 m east (grad (4, 0, 0)) at rest: v_hat = (-4, 0, 0)."""
    p = np.zeros((2, 3))
    p[1] = [0.0, 100.0, 0.0]                 # vehicle 1 far from the obstacle: v_hat = 0
    obs, obs_v = np.array([[8.0, 0.0, 0.0]]), np.zeros((1, 3))
    h = np.array([[np.nan] * 3, [0.3, 0.0, 0.0]])
    for hh in (None, h):
        out = control_step(p, np.zeros((2, 3)), hh, obs, obs_v, *NONE, 0.0, 0.01,
                           ControlGains(), GEOM)
        assert out.v_hat_mps[0] == pytest.approx([-4.0, 0.0, 0.0])
        assert out.s_mps[0] == pytest.approx([4.0, 0.0, 0.0])
        assert out.h_next_mps[0] == pytest.approx([-4.0, 0.0, 0.0])
    assert out.s_mps[1] == pytest.approx([-0.3, 0.0, 0.0])      # its own h
    assert out.h_next_mps[1] == pytest.approx([0.3 * math.exp(-0.2), 0.0, 0.0])


def test_control_step_takes_reported_sliding_variables_for_the_consensus():
    """c1 pair at its desired 30 m (grad 0), at rest (s = 0): u = 0. A reported s_1 = (1, 0, 0)
    (s_override row; NaN rows keep the local value) enters -alpha3 (s_0 - s_1) = 0.1 for
    vehicle 0 and u_1 = -0.1 - 0.001 - 0.1 = -0.201; the pair out of the band: none."""
    g = ControlGains(potential_shape="c1")
    args = (np.zeros((2, 3)), np.zeros((2, 3)), NO_OBS, NO_OBS, [0], [1], [30.0], [True],
            0.0, 0.01, g, GEOM)
    p = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0]])
    assert control_step(p, *args).u_n == pytest.approx(np.zeros((2, 3)), abs=1e-12)
    ov = np.array([[np.nan] * 3, [1.0, 0.0, 0.0]])
    out = control_step(p, *args, s_override=ov)
    assert out.s_mps == pytest.approx(np.array([[0, 0, 0], [1.0, 0, 0]]), abs=1e-12)
    assert out.u_n == pytest.approx(np.array([[0.1, 0, 0], [-0.201, 0, 0]]), abs=1e-12)
    far = np.array([[0.0, 0.0, 0.0], [49.95, 0.0, 0.0]])
    out_far = control_step(far, *args, s_override=ov)
    assert not out_far.field.pair_active[0]
    assert out_far.u_n[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_control_step_uses_the_per_pair_delta():
    """comm_radius_m: the c1 pair at 30 m with Delta_ij = 30 is out of its band: no force,
    no consensus (the fleet's Delta = 50 would keep it)."""
    p = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0]])
    ov = np.array([[np.nan] * 3, [1.0, 0.0, 0.0]])
    out = control_step(p, np.zeros((2, 3)), np.zeros((2, 3)), NO_OBS, NO_OBS, [0], [1], [30.0],
                       [True], 0.0, 0.01, ControlGains(potential_shape="c1"), GEOM,
                       s_override=ov, comm_radius_m=[30.0])
    assert not out.field.pair_active[0]
    assert out.u_n[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_control_step_obstacle_velocity_in_v_hat_printed_proof_and_fade():
    """An obstacle 10 m east moving at (1, 0, 0), no pairs: printed grad 1 - 15/5 = -2 ->
    (2, 0, 0); printed w = (1, 0, 0): v_hat = (-1, 0, 0); proof: w = 2*1/2 = 1: the same;
    fade (c1: grad (10-15)/5 = -1 -> 1): share 0.5, v_hat = (-1 + 0.5, 0, 0)."""
    p, obs, ov = np.zeros((1, 3)), np.array([[10.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    for g, want in ((ControlGains(), -1.0), (ControlGains(w_form="proof"), -1.0),
                    (ControlGains(w_form="fade", potential_shape="c1"), -0.5),
                    (ControlGains(alpha2=0.5), -0.5)):
        out = control_step(p, np.zeros((1, 3)), None, obs, ov, *NONE, 0.0, 0.01, g, GEOM)
        assert out.v_hat_mps[0] == pytest.approx([want, 0.0, 0.0])


def test_kernel_params_maps_each_option():
    """The option strings become the kernels' flags: c1, hold_max, proof, raw, fade."""
    fp, ip = kernel_params(ControlGains(), GEOM)
    assert list(ip) == [0, 0, 0, 0, 0]
    assert fp.dtype == np.float64 and ip.dtype == np.int64
    assert list(kernel_params(ControlGains(potential_shape="c1", inner_band="hold_max",
                                           w_form="proof", sliding_reference="raw"), GEOM)[1]) \
        == [1, 1, 1, 1, 0]
    assert list(kernel_params(ControlGains(w_form="fade"), GEOM)[1]) == [0, 0, 0, 0, 1]
    assert list(fp[-4:]) == [5.0, 50.0, 5.0, 15.0]


def test_as_kernel_arg_passes_a_fitting_array_and_copies_otherwise():
    a = np.zeros((2, 3))
    assert as_kernel_arg(a, np.float64, (2, 3)) is a
    assert as_kernel_arg(a, np.int64, (2, 3)).dtype == np.int64
    assert as_kernel_arg(a[:, :2], np.float64, (2, 2)).flags.c_contiguous
    ro = np.zeros((2, 3))
    ro.flags.writeable = False
    out = as_kernel_arg(ro, np.float64, (2, 3))
    assert out is not ro and out.flags.writeable
    assert as_kernel_arg(np.zeros(3), np.float64, (2, 3)).shape == (2, 3)
    assert as_kernel_arg(a.T, np.float64, (3, 2)).flags.c_contiguous


def test_the_graphs_are_boolean_arrays():
    """a_ij of (6) and b_ik of (7) come back as booleans (they are graphs, not weights)."""
    p = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    f = potential_field(p, [0], [1], [30.0], [True], np.array([[0.0, 8.0, 0.0]]),
                        ControlGains(), GEOM)
    assert f.pair_active.dtype == np.bool_ and f.obstacle_active.dtype == np.bool_
    out = control_step(p, np.zeros((2, 3)), None, np.array([[0.0, 8.0, 0.0]]), np.zeros((1, 3)),
                       [0], [1], [30.0], [True], 0.0, 0.01, ControlGains(), GEOM)
    assert out.field.pair_active.dtype == np.bool_
    assert out.field.obstacle_active.dtype == np.bool_
    assert out.field.obstacle_active.tolist() == [[True], [True]]


def test_w_ik_for_two_vehicles_and_two_obstacles():
    """Vehicle 0 has obstacle 0 within its band (b = 1) with a gradient along x, vehicle 1
    obstacle 1 along y: each takes on only its own obstacle's velocity in that axis."""
    g_o = np.zeros((2, 2, 3))
    g_o[0, 0, 0] = 1.0
    g_o[1, 1, 1] = -2.0
    f = PotentialField(np.ones((2, 3)), np.zeros(0, bool), g_o,
                       np.array([[True, False], [False, True]]), np.zeros(0),
                       np.full((2, 2), 8.0))
    w = obstacle_velocity_term(f, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], ControlGains())
    assert w == pytest.approx(np.array([[1.0, 0.0, 0.0], [0.0, 5.0, 0.0]]))
    flat = obstacle_velocity_term(f, np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), ControlGains())
    assert flat == pytest.approx(w)                      # velocities given flat: 3 per obstacle


def test_fade_without_geometry_is_refused_in_one_sentence():
    f = _field([1, 1, 1], [1.0, 0, 0])
    with pytest.raises(ValueError, match=r"^w_form 'fade' needs the geometry \(delta_o, d_o\)$"):
        obstacle_velocity_term(f, [[1.0, 0, 0]], ControlGains(w_form="fade"))
    v = virtual_velocity(_field([1, 1, 1], [1.0, 0, 0], dist=10.0), [[2.0, 0, 0]],
                         ControlGains(w_form="fade"), GEOM)
    assert v == pytest.approx(np.array([[-1.0 + 0.5 * 2.0, -1.0, -1.0]]))


def test_elementwise_forms_broadcast_both_arguments():
    """A scalar state against a (3,) input gives (3,): the shape of the broadcast."""
    assert filter_step(0.0, np.ones(3), 0.05, 0.05) == pytest.approx(np.full(3, 1 - math.exp(-1)))
    assert sliding_variable(1.0, [0.5, 1.5]) == pytest.approx([0.5, -0.5])


def test_position_control_takes_per_vehicle_drag():
    """D per vehicle and axis (2, 3): each vehicle's D_i p_dot_i."""
    f = PotentialField(np.zeros((2, 3)), np.array([False]), np.zeros((2, 0, 3)),
                       np.zeros((2, 0), bool), np.array([60.0]), np.zeros((2, 0)))
    drag = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    u = position_control(np.zeros((2, 3)), np.ones((2, 3)), f, [0], [1], drag, ControlGains())
    assert u == pytest.approx(drag)


def test_w_ik_sums_over_the_active_obstacles_in_every_form():
    """Two active obstacles with gradients along x on one vehicle: proof sums g v / grad
    (1*1/2 + 1*3/2 = 2), fade sums share v (0.5*1 + 0.5*3 = 2 at 10 m), printed sums the
    velocities (1 + 3 = 4)."""
    g_o = np.zeros((1, 2, 3))
    g_o[0, :, 0] = 1.0
    f = PotentialField(np.array([[2.0, 1.0, 1.0]]), np.zeros(0, bool), g_o,
                       np.array([[True, True]]), np.zeros(0), np.full((1, 2), 10.0))
    v_o = [[1.0, 0, 0], [3.0, 0, 0]]
    assert obstacle_velocity_term(f, v_o, ControlGains(w_form="proof"))[0, 0] == pytest.approx(2.0)
    assert obstacle_velocity_term(f, v_o, ControlGains(w_form="fade"), GEOM)[0, 0] == \
        pytest.approx(2.0)
    assert obstacle_velocity_term(f, v_o, ControlGains())[0, 0] == pytest.approx(4.0)


def test_the_consensus_sums_over_every_active_pair_of_a_vehicle():
    """Pairs (0,1) and (0,2) active, s_0 = 0, s_1 = (1, 0, 0), s_2 = (2, 0, 0), grad 0, at rest:
    u_0 = -0.1 ((0 - 1) + (0 - 2)) = 0.3 along x."""
    s = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    f = PotentialField(np.zeros((3, 3)), np.array([True, True]), np.zeros((3, 0, 3)),
                       np.zeros((3, 0), bool), np.array([20.0, 20.0]), np.zeros((3, 0)))
    u = position_control(s, np.zeros((3, 3)), f, [0, 0], [1, 2], 0.0, ControlGains())
    assert u[0] == pytest.approx([0.3, 0.0, 0.0])
    assert u[2, 0] == pytest.approx(-0.1 * 2 - 0.001 * 2 - 0.1)


def test_hold_max_obstacle_closer_than_a_metre_pushes_along_the_unit_direction():
    """An obstacle 0.5 m away under hold_max: the force of 5.1 m, 149, along the unit
    vector (the distance only normalises the direction)."""
    f = _obstacle(0.5, ControlGains(inner_band="hold_max"))
    assert f.obstacle_grad_n[0, 0] == pytest.approx([149.0, 0.0, 0.0], rel=1e-9)


def test_control_step_keeps_each_pairs_branch_of_p_f():
    """A pair at 40 m with d = 30: attract True is P^a (grad_0 = -16), False is P^d
    (grad_0 = -pi/20), as in potential_field."""
    p = np.array([[0.0, 0.0, 0.0], [40.0, 0.0, 0.0]])
    for attract, g0 in ((True, -16.0), (False, -math.pi / 20)):
        out = control_step(p, np.zeros((2, 3)), None, NO_OBS, NO_OBS, [0], [1], [30.0],
                           [attract], 0.0, 0.01, ControlGains(), GEOM)
        assert out.field.grad_n[0, 0] == pytest.approx(g0)
        assert out.v_hat_mps[0, 0] == pytest.approx(-g0)


def test_w_ik_for_three_vehicles_and_one_obstacle():
    """N = 3 vehicles, M = 1 obstacle (N != M): each vehicle its own row."""
    g_o = np.zeros((3, 1, 3))
    g_o[:, 0, 0] = 1.0
    f = PotentialField(np.ones((3, 3)), np.zeros(0, bool), g_o,
                       np.array([[True], [False], [True]]), np.zeros(0), np.full((3, 1), 8.0))
    w = obstacle_velocity_term(f, [[2.0, 0.0, 0.0]], ControlGains())
    assert w == pytest.approx(np.array([[2.0, 0, 0], [0, 0, 0], [2.0, 0, 0]]))
