"""Mixed fleets: each pair's own Delta_ij = min(Delta_i, Delta_j) in the potentials (37)/(38),
the field kernel of (10) with the graph (6), and the safety layer's connectivity rows."""
from __future__ import annotations

import numpy as np
import pytest

from swarmctl.control import potentials as pot
from swarmctl.control.position import ControlGains, Geometry, control_step, potential_field
from swarmctl.control.safety import SafetyParams, safety_filter

GEOM = Geometry(min_separation_m=5.0, comm_radius_m=50.0, obstacle_min_separation_m=5.0,
                obstacle_active_m=15.0)
GAINS = ControlGains(potential_shape="c1", inner_band="printed")
NO_OBS = np.zeros((0, 3))


@pytest.mark.parametrize("shape", ["printed", "c1"])
def test_slope_is_the_derivative_with_per_pair_delta(shape):
    """dP^f/dx of both branches matches a central difference of P^f when each element has its
    own Delta (35 m and 50 m side by side): the slope kernel takes the per-pair Delta."""
    x = np.array([10.0, 20.0, 30.0, 33.0, 34.5, 10.0, 20.0, 30.0, 40.0, 48.0, 30.0, 40.0])
    d = np.array([28.0, 28.0, 28.0, 28.0, 28.0, 42.0, 42.0, 28.0, 42.0, 42.0, 28.0, 28.0])
    big = np.array([35.0] * 5 + [50.0] * 5 + [35.0, 50.0])
    attract = np.array([True] * 10 + [False, False])
    h = 1e-6
    args = (5.0, big, attract, 1.0, 4.0, 0.5, shape)
    fd = (pot.formation(x + h, d, *args) - pot.formation(x - h, d, *args)) / (2 * h)
    slope = pot.formation_slope(x, d, *args)
    np.testing.assert_allclose(slope, fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("shape", ["printed", "c1"])
def test_attractive_barrier_rises_at_the_pairs_delta_not_at_the_fleets(shape):
    """P^a of (37) -> inf as ||p_ij|| -> Delta_ij: with Delta_ij = 35 m it is unbounded just
    below 35 m, where the same pair with the one Delta = 50 m is still mild."""
    x = np.array([34.0, 34.9, 34.99, 34.999])
    short = pot.formation(x, 28.0, 5.0, 35.0, True, 1.0, 4.0, 0.5, shape)
    long_ = pot.formation(x, 28.0, 5.0, 50.0, True, 1.0, 4.0, 0.5, shape)
    assert np.all(np.diff(short) > 0) and short[-1] > 20 * long_[-1]
    assert np.all(long_ < 20.0)
    s_short = pot.formation_slope(34.999, 28.0, 5.0, 35.0, True, 1.0, 4.0, 0.5, shape)
    s_long = pot.formation_slope(34.999, 28.0, 5.0, 50.0, True, 1.0, 4.0, 0.5, shape)
    assert s_short > 1e3 and s_long < 5.0


def _pairs():
    # 0-1 short (35 m), 0-2 and 1-2 long (50 m), all inside their bands
    p = np.array([[0.0, 0.0, 0.0], [31.0, 3.0, -1.0], [10.0, 40.0, 2.0]])
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    d = np.array([28.0, 42.0, 42.0])
    return p, i, j, d


def test_field_kernel_is_the_gradient_of_the_per_pair_potential():
    """grad_{p_i} P of (10) from the kernel equals the finite-difference gradient of
    alpha1 sum over ordered pairs P^f_ij(||p_ij||; Delta_ij) (item 2: twice the i<j sum)."""
    p, i, j, d = _pairs()
    comm = np.array([35.0, 50.0, 50.0])
    attract = np.array([True, True, True])

    def energy(q):
        x = np.linalg.norm(q[i] - q[j], axis=1)
        return 2.0 * GAINS.alpha1 * pot.formation(x, d, GEOM.min_separation_m, comm, attract,
                                                  GAINS.k_r, GAINS.k_a, GAINS.k_d, "c1").sum()
    f = potential_field(p, i, j, d, attract, NO_OBS, GAINS, GEOM, comm_radius_m=comm)
    num = np.zeros_like(p)
    h = 1e-6
    for a in range(3):
        for c in range(3):
            dp = np.zeros_like(p)
            dp[a, c] = h
            num[a, c] = (energy(p + dp) - energy(p - dp)) / (2 * h)
    np.testing.assert_allclose(f.grad_n, num, rtol=1e-5, atol=1e-6)
    # with the one Delta the short pair pulls much less: the per-pair array is what is used
    one = potential_field(p, i, j, d, attract, NO_OBS, GAINS, GEOM)
    assert np.linalg.norm(f.grad_n[0]) > 1.5 * np.linalg.norm(one.grad_n[0])


def test_graph_6_ends_at_each_pairs_delta_and_the_scalar_path_is_unchanged():
    """a_ij of (6) is 1 only in (delta + eps, Delta_ij - eps): a pair 40 m apart is linked at
    Delta_ij = 50 m and not at 35 m; an all-50 m array gives the scalar path bit for bit."""
    p = np.array([[0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [0.0, 40.0, 0.0]])
    i, j = np.array([0, 0, 1]), np.array([1, 2, 2])
    d = np.full(3, 30.0)
    attract = np.zeros(3, bool)
    f = potential_field(p, i, j, d, attract, NO_OBS, GAINS, GEOM,
                        comm_radius_m=np.array([35.0, 50.0, 50.0]))
    assert f.pair_active.tolist() == [False, True, False]      # 1-2 is 56.6 m: beyond both
    v = np.zeros((3, 3))
    same = control_step(p, v, None, NO_OBS, NO_OBS, i, j, d, attract, 0.0, 0.01, GAINS, GEOM,
                        comm_radius_m=np.full(3, 50.0))
    scalar = control_step(p, v, None, NO_OBS, NO_OBS, i, j, d, attract, 0.0, 0.01, GAINS, GEOM)
    assert np.array_equal(same.u_n, scalar.u_n)


def test_safety_connectivity_row_per_pair():
    """The safety layer keeps an initial edge below Delta_ij - eps - margin: two vehicles
    33 m apart flying apart at 4 m/s must brake when their Delta_ij is 35 m, and need not
    when it is 50 m (the one Delta)."""
    sp = SafetyParams(comm_limit_m=50.0 - 0.1 - 0.3, separation_m=5.4, obstacle_clearance_m=5.4,
                      hear_range_m=50.0)
    p = np.array([[0.0, 0.0, 10.0], [33.0, 0.0, 10.0]])
    v = np.array([[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    u = np.zeros((2, 3))
    args = (p, v, u, np.array([0]), np.array([1]), np.array([True]), NO_OBS, NO_OBS,
            np.full(2, np.nan), 0.5, 0.005, 0.5 * 9.81 * 0.05, 0.5 * 9.81 * 2.0, np.radians(35.0), sp)
    short = safety_filter(*args, comm_radius_m=np.array([35.0]))
    scalar = safety_filter(*args)
    assert short.active.all() and not scalar.active.any()
    assert short.u_n[0, 0] > 0.1 and short.u_n[1, 0] < -0.1     # each brakes toward the other
    with pytest.raises(ValueError, match="hear_range_m"):
        safety_filter(*args[:-1], SafetyParams(49.6, 5.4, 5.4), comm_radius_m=np.array([35.0]))
