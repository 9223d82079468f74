"""Potentials of (37)/(38): analytic slopes vs finite differences, barrier limits."""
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
    f = lambda y: pot.formation(y, D, DELTA, BIG, a, KR, KA, KD, shape)  # noqa: E731
    g = pot.formation_slope(x, D, DELTA, BIG, a, KR, KA, KD, shape)
    assert np.allclose(g, _fd(f, x), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("shape", pot.SHAPES)
def test_obstacle_slope_matches_finite_difference(shape):
    x = np.random.default_rng(4).uniform(5.01, 30.0, size=300)
    x = x[np.abs(x - 15.0) > 1e-3]
    f = lambda y: pot.obstacle(y, 15.0, 5.0, 1.0, shape)  # noqa: E731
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
