"""Potentials of (37)/(38): analytic slopes vs finite differences, barrier limits."""
import warnings

import numpy as np
import pytest

from swarmctl.control import potentials as pot

D, DELTA, BIG = 40.0, 5.0, 50.0
KR, KA, KD = 1.0, 4.0, 0.5


def _fd(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("shape", pot.SHAPES)
@pytest.mark.parametrize("attract", [True, False])
def test_formation_slope_matches_finite_difference(shape, attract):
    rng = np.random.default_rng(3)
    hi = BIG - 0.05 if attract else 80.0
    x = rng.uniform(DELTA + 0.05, hi, size=400)
    x = x[np.abs(x - D) > 1e-3]  # the printed shape has a kink at d
    a = np.full(x.shape, attract)
    f = lambda y: pot.formation(y, D, DELTA, BIG, a, KR, KA, KD, shape)
    g = pot.formation_slope(x, D, DELTA, BIG, a, KR, KA, KD, shape)
    assert np.allclose(g, _fd(f, x), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("shape", pot.SHAPES)
def test_obstacle_slope_matches_finite_difference(shape):
    x = np.random.default_rng(4).uniform(5.01, 30.0, size=300)
    x = x[np.abs(x - 15.0) > 1e-3]
    f = lambda y: pot.obstacle(y, 15.0, 5.0, 1.0, shape)
    assert np.allclose(pot.obstacle_slope(x, 15.0, 5.0, 1.0, shape), _fd(f, x), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("shape", pot.SHAPES)
def test_barriers_blow_up_and_vanish_where_the_paper_says(shape):
    near_delta = DELTA + np.array([1e-2, 1e-4, 1e-8])
    rep = pot.repulsive(near_delta, D, DELTA, KR, shape)
    assert np.all(np.diff(rep) > 0) and rep[-1] > 50 * KR       # P^r -> inf as ||p|| -> delta+
    near_big = BIG - np.array([1e-2, 1e-4, 1e-8])
    att = pot.attractive(near_big, D, BIG, KA, shape)
    assert np.all(np.diff(att) > 0) and att[-1] > 50 * KA       # P^a -> inf as ||p|| -> Delta-
    assert pot.repulsive(D, D, DELTA, KR, shape) == pytest.approx(0, abs=1e-12)
    assert pot.attractive(D, D, BIG, KA, shape) == pytest.approx(0, abs=1e-12)
    # P^o -> 0 at d_o and is 0 beyond
    assert pot.obstacle(15.0 - 1e-9, 15.0, 5.0, 1.0, shape) == pytest.approx(0, abs=1e-6)
    assert pot.obstacle(np.array([15.0, 20.0]), 15.0, 5.0, 1.0, shape).tolist() == [0.0, 0.0]


def test_printed_kink_slopes_and_c1_continuity():
    # printed one-sided slopes at d: -k_r delta/(d - delta) and k_a (d/(Delta - d) - 1)
    assert pot.repulsive_slope(D, D, DELTA, KR) == pytest.approx(-KR * DELTA / (D - DELTA))
    assert pot.attractive_slope(D, D, BIG, KA) == pytest.approx(KA * (D / (BIG - D) - 1))
    # the C1 shape has zero slope from both sides
    assert pot.repulsive_slope(D, D, DELTA, KR, "c1") == 0.0
    assert pot.attractive_slope(D, D, BIG, KA, "c1") == 0.0


@pytest.mark.parametrize("shape", pot.SHAPES)
def test_unique_minimum_at_desired_distance(shape):
    x = np.linspace(DELTA + 0.01, BIG - 0.01, 20001)
    p = pot.formation(x, D, DELTA, BIG, np.ones_like(x, bool), KR, KA, KD, shape)
    assert np.all(p >= -1e-12)
    assert abs(x[np.argmin(p)] - D) < 0.01
    # monotone on each side of d
    assert np.all(np.diff(p[x < D]) < 0) and np.all(np.diff(p[x > D]) > 0)


def test_comparison_potential_is_flat_beyond_delta():
    x = np.array([BIG, BIG + 10, 1e4])
    p = pot.formation(x, D, DELTA, BIG, np.zeros(3, bool), KR, KA, KD)
    assert np.allclose(p, 2 * KD)  # P^d(Delta) of (38)
    assert np.allclose(pot.formation_slope(x, D, DELTA, BIG, np.zeros(3, bool), KR, KA, KD), 0)


def test_desired_slope_is_the_derivative_of_the_cosine_piece():
    """dP^d/dx of (37)/(38) = k_d pi/(Delta - d) sin(pi (x - d)/(Delta - d)) on [d, Delta):
    k_d pi/(Delta - d) halfway, half of it a sixth of the way in; exactly 0 on the constant
    piece P^d(Delta) of [Delta, inf) and below d. Per pair Delta_ij (mixed fleet): x = 45,
    d = 40 is halfway for Delta = 50 and a quarter of the way for Delta = 60."""
    span = BIG - D
    assert pot.desired_slope(D + span / 2, D, BIG, KD) == pytest.approx(KD * np.pi / span)
    assert pot.desired_slope(D + span / 6, D, BIG, KD) == pytest.approx(KD * np.pi / span / 2)
    assert pot.desired_slope(np.array([BIG, BIG + 1.0, D - 1.0]), D, BIG, KD).tolist() == [0.0] * 3
    per_pair = pot.desired_slope(45.0, D, np.array([50.0, 60.0]), KD)
    assert per_pair == pytest.approx([KD * np.pi / 10, KD * np.pi / 20 * np.sin(np.pi / 4)])


def test_desired_potential_is_flat_outside_its_interval():
    """P^d = k_d (1 - cos(pi (x - d)/(Delta - d))): 0 at d (and held there below d: the
    repulsive piece acts there), k_d halfway, 2 k_d = P^d(Delta) from Delta on (38)."""
    p = pot.desired(np.array([D - 5.0, D, 0.5 * (D + BIG), BIG, BIG + 5.0]), D, BIG, KD)
    assert p == pytest.approx([0.0, 0.0, KD, 2 * KD, 2 * KD], abs=1e-15)


def test_the_potentials_default_to_the_printed_shape():
    """delta = 1, d = 3, x = 2 (ln(x - delta) = 0): printed (37) P^r = k_r [1 + 3 ln 2 - 2]
    = 3 ln 2 - 1 (the c1 form: -1 + 2 ln 2); (38)'s P^r with Delta = 7: 1 + 3 ln 4 - 4
    = 6 ln 2 - 3 (the c1 form is (37)'s); P^a with d = 2, Delta = 5, x = 4: 1 + 2 ln 3 - 3
    = 2 ln 3 - 2 (c1: 3 ln 3 - 2). P^f (both branches below d) and P^o are P^r-shaped."""
    ln2, ln3 = np.log(2.0), np.log(3.0)
    assert pot.repulsive(2.0, 3.0, 1.0, 1.0) == pytest.approx(3 * ln2 - 1)
    assert pot.repulsive(2.0, 3.0, 1.0, 1.0, "c1") == pytest.approx(2 * ln2 - 1)
    assert pot.repulsive_comparison(2.0, 3.0, 1.0, 7.0, 1.0) == pytest.approx(6 * ln2 - 3)
    assert pot.repulsive_comparison(2.0, 3.0, 1.0, 7.0, 1.0, "printed") == pytest.approx(6 * ln2 - 3)
    assert pot.repulsive_comparison(2.0, 3.0, 1.0, 7.0, 1.0, "c1") == pytest.approx(2 * ln2 - 1)
    assert pot.attractive(4.0, 2.0, 5.0, 1.0) == pytest.approx(2 * ln3 - 2)
    assert pot.attractive(4.0, 2.0, 5.0, 1.0, "c1") == pytest.approx(3 * ln3 - 2)
    both = pot.formation(np.array([2.0, 2.0]), 3.0, 1.0, 7.0, np.array([True, False]),
                         1.0, 4.0, 0.5)
    assert both == pytest.approx([3 * ln2 - 1, 6 * ln2 - 3])
    assert pot.obstacle(2.0, 3.0, 1.0, 1.0) == pytest.approx(3 * ln2 - 1)


def test_at_d_the_formation_potential_is_its_repulsive_piece():
    """Both branches of P^f take P^r on (delta, d], d included. (38)'s printed P^r is not 0
    at d: k_r [(d - delta) - d ln(d - delta) + d ln(Delta - d) - (Delta - d)] = 2 - 3 ln 2
    + 3 ln 4 - 4 = 3 ln 2 - 2 with delta = 1, d = 3, Delta = 7 (P^d(d) = 0). The slope at d
    is P^r's, k_r (1 - d/(d - delta)) = -1/2 (P^a's would be k_a (d/(Delta - d) - 1) = -1,
    P^d's 0)."""
    args = (3.0, 1.0, 7.0, np.array([True, False]), 1.0, 4.0, 0.5)
    assert pot.formation(np.array([3.0, 3.0]), *args) == pytest.approx([0.0, 3 * np.log(2) - 2],
                                                                       abs=1e-12)
    assert pot.formation_slope(np.array([3.0, 3.0]), *args).tolist() == [-0.5, -0.5]


def test_the_obstacle_force_is_off_from_d_o_on():
    """P^o_ik is 0 on [d_o, inf) (Section 3.1): at d_o itself the printed shape has no
    slope (just inside it is P^r's, k (1 - d_o/(x - delta_o)) ~ -delta_o/(d_o - delta_o))."""
    assert pot.obstacle_slope(15.0, 15.0, 5.0, 1.0) == 0.0
    assert pot.obstacle_slope(15.0 - 1e-9, 15.0, 5.0, 1.0) == pytest.approx(-0.5)


def test_the_slopes_broadcast_d_attract_and_delta_and_keep_the_shape():
    """c1 slopes: P^r' = k_r (x - d)/(x - delta), P^a' = k_a (x - d)/(Delta - x). At x = 4,
    delta = 1, Delta = 7: d = 3 -> P^a' = 4/3, d = 5 -> P^r' = -1/3; with d = 3, Delta = 9
    -> 4/5; branch 2 with d = 3: P^d' = k_d pi/4 sin(pi/4). The result has the broadcast
    shape: a scalar for scalars, (2, 2) for (2, 2)."""
    c1 = "c1"
    per_d = pot.formation_slope(4.0, np.array([3.0, 5.0]), 1.0, 7.0, True, 1.0, 4.0, 0.5, c1)
    assert per_d == pytest.approx([4 / 3, -1 / 3])
    per_branch = pot.formation_slope(4.0, 3.0, 1.0, 7.0, np.array([True, False]), 1.0, 4.0,
                                     0.5, c1)
    assert per_branch == pytest.approx([4 / 3, 0.5 * np.pi / 4 * np.sin(np.pi / 4)])
    per_big = pot.formation_slope(4.0, 3.0, 1.0, np.array([7.0, 9.0]), True, 1.0, 4.0, 0.5, c1)
    assert per_big == pytest.approx([4 / 3, 4 / 5])
    assert pot.attractive_slope(4.0, 3.0, np.array([7.0, 9.0]), 4.0, c1) == pytest.approx([4 / 3, 4 / 5])
    grid = pot.formation_slope(np.full((2, 2), 4.0), 3.0, 1.0, 7.0, True, 1.0, 4.0, 0.5, c1)
    assert grid.shape == (2, 2) and grid == pytest.approx(np.full((2, 2), 4 / 3))
    one = pot.formation_slope(4.0, 3.0, 1.0, 7.0, True, 1.0, 4.0, 0.5, c1)
    assert np.ndim(one) == 0 and float(one) == pytest.approx(4 / 3)


@pytest.mark.parametrize("shape", pot.SHAPES)
def test_pieces_outside_their_domain_raise_no_warning(shape):
    """P^f evaluates every piece everywhere and keeps the one that applies: P^a's log at and
    past Delta (log 0, log of a negative) must not warn where the comparison branch holds
    P^d(Delta) = 2 k_d. P^o at delta_o is +inf (the barrier), past d_o 0, silently."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = pot.formation(np.array([BIG, BIG + 10.0]), D, DELTA, BIG, np.zeros(2, bool),
                          KR, KA, KD, shape)
        o = pot.obstacle(np.array([4.0, 5.0, 20.0]), 15.0, 5.0, 1.0, shape)
    assert p.tolist() == [2 * KD, 2 * KD]
    assert o[1] == np.inf and o[2] == 0.0
