"""Position controller (8)-(13): gradient of P vs finite differences, w_ik of (11)."""
import numpy as np
import pytest

from swarmctl.control import graph, potentials
from swarmctl.control.position import (ControlGains, Geometry, control_step, filter_step,
                                       obstacle_velocity_term, potential_field)

GEOM = Geometry(5.0, 50.0, 5.0, 15.0)


def _total_potential(p, i, j, d, attract, obs, g: ControlGains):
    rel = p[i] - p[j]
    x = np.linalg.norm(rel, axis=1)
    a = graph.in_band(x, GEOM.min_separation_m, GEOM.comm_radius_m, g.eps_m)
    pf = potentials.formation(x, d, 5.0, 50.0, attract, g.k_r, g.k_a, g.k_d, g.potential_shape)
    xo = np.linalg.norm(p[:, None] - obs[None], axis=2)
    b = graph.in_band(xo, 5.0, 50.0, g.eps_m)
    po = potentials.obstacle(xo, 15.0, 5.0, g.k_o, g.potential_shape)
    return 2 * g.alpha1 * np.sum(np.where(a, pf, 0)) + g.alpha2 * np.sum(np.where(b, po, 0))


@pytest.mark.parametrize("shape", ["printed", "c1"])
def test_gradient_of_P_matches_finite_difference(shape):
    rng = np.random.default_rng(7)
    g = ControlGains(potential_shape=shape, alpha1=1.3, alpha2=0.7)
    checked = 0
    for trial in range(40):
        p = rng.uniform(-20, 20, size=(4, 3))
        obs = rng.uniform(-25, 25, size=(2, 3))
        i, j = graph.all_pairs(4)
        x = np.linalg.norm(p[i] - p[j], axis=1)
        xo = np.linalg.norm(p[:, None] - obs[None], axis=2)
        if np.any(x < 5.5) or np.any(np.abs(x - 30) < 0.05) or np.any(x > 49) \
                or np.any(xo < 5.5) or np.any(np.abs(xo - 15) < 0.05):
            continue
        d = np.full(len(i), 30.0)
        attract = x <= 50.0
        f = potential_field(p, i, j, d, attract, obs, g, GEOM)
        num = np.zeros_like(p)
        h = 1e-6
        for a in range(4):
            for c in range(3):
                dp = np.zeros_like(p)
                dp[a, c] = h
                num[a, c] = (_total_potential(p + dp, i, j, d, attract, obs, g)
                             - _total_potential(p - dp, i, j, d, attract, obs, g)) / (2 * h)
        assert np.allclose(f.grad_n, num, rtol=1e-5, atol=1e-6)
        checked += 1
    assert checked >= 10


def test_w_ik_equals_obstacle_velocity_inside_d_o():
    g = ControlGains()
    p = np.array([[0.0, 0.0, 0.0]])
    obs = np.array([[8.0, 3.0, 0.0]])          # 8.5 m away: inside d_o = 15 m
    v_o = np.array([[1.5, -2.0, 0.7]])
    f = potential_field(p, np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0, bool),
                        obs, g, GEOM)
    w = obstacle_velocity_term(f, v_o, g)
    # gradient z-component is 0 (same altitude): w_z = 0 per the "otherwise" case of (11)
    assert np.allclose(w, [[1.5, -2.0, 0.0]])
    far = potential_field(p, np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0, bool),
                          np.array([[20.0, 0.0, 0.0]]), g, GEOM)
    assert np.allclose(obstacle_velocity_term(far, v_o, g), 0.0)


def test_faded_w_ik_matches_the_obstacle_near_delta_o_and_vanishes_toward_d_o():
    """w_form 'fade': the printed w_ik times (d_o - x)/(d_o - delta_o): a vehicle close to the
    obstacle still takes on its velocity, one at the edge of d_o is not dragged along."""
    g = ControlGains(w_form="fade", potential_shape="c1")
    p = np.array([[0.0, 0.0, 0.0]])
    v_o = np.array([[1.5, -2.0, 0.0]])
    for x, share in ((6.0, 0.9), (10.0, 0.5), (14.0, 0.1)):      # delta_o 5, d_o 15
        f = potential_field(p, np.zeros(0, int), np.zeros(0, int), np.zeros(0),
                            np.zeros(0, bool), np.array([[x, 0.0, 0.0]]), g, GEOM)
        w = obstacle_velocity_term(f, v_o, g, GEOM)
        assert np.allclose(w, [[share * 1.5, 0.0, 0.0]])   # grad_y = 0 at y = 0: w_y = 0
    printed = obstacle_velocity_term(f, v_o, ControlGains(potential_shape="c1"), GEOM)
    assert np.allclose(printed, [[1.5, 0.0, 0.0]])        # the printed form drags at 14 m too
    with pytest.raises(ValueError, match="geometry"):
        obstacle_velocity_term(f, v_o, g)


def test_printed_band_switches_obstacle_force_off_and_hold_max_keeps_it():
    p = np.array([[0.0, 0.0, 0.0]])
    obs = np.array([[5.05, 0.0, 0.0]])         # closer than delta_o + eps = 5.1
    none = (np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0, bool))
    printed = potential_field(p, *none, obs, ControlGains(), GEOM)
    held = potential_field(p, *none, obs, ControlGains(inner_band="hold_max"), GEOM)
    assert np.allclose(printed.grad_n, 0.0)
    just_outside = potential_field(p, *none, np.array([[5.1 + 1e-9, 0, 0]]),
                                   ControlGains(inner_band="hold_max"), GEOM)
    assert held.grad_n[0, 0] == pytest.approx(just_outside.grad_n[0, 0], rel=1e-5)
    assert held.grad_n[0, 0] > 100  # pushes away (-grad along -x) at its largest


def test_filter_converges_to_input_with_time_constant_lambda():
    h = np.zeros((1, 3))
    target = np.ones((1, 3))
    for _ in range(50):
        h = filter_step(h, target, 0.05, 0.001)    # 50 ms = one time constant
    assert np.allclose(h, 1 - np.exp(-1), atol=1e-12)


def test_control_step_in_equilibrium_is_zero():
    # three vehicles at rest on an equilateral triangle of side d, C1 shape:
    # grad P = 0, s = 0 -> u = 0 (the drag term is zero at rest).
    g = ControlGains(potential_shape="c1", boundary_layer_mps=0.1)
    p = np.array([[0, 0, 0], [40, 0, 0], [20, 40 * np.sqrt(3) / 2, 0]], float)
    i, j = graph.all_pairs(3)
    out = control_step(p, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                       i, j, np.full(3, 40.0), np.ones(3, bool), np.full((3, 3), 0.01), 0.001,
                       g, GEOM)
    assert np.allclose(out.u_n, 0.0, atol=1e-9)
