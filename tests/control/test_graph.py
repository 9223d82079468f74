"""Proximity graph (6)/(7): band edges, Laplacian, lambda2, KD-tree pairs."""
import numpy as np

from swarmctl.control import graph


def test_band_edges_are_open_intervals():
    eps, lo, hi = 0.1, 5.0, 50.0
    d = np.array([5.0, 5.1, 5.1 + 1e-9, 25.0, 49.9 - 1e-9, 49.9, 50.0, 60.0])
    assert graph.in_band(d, lo, hi, eps).tolist() == [False, False, True, True, True, False, False, False]


def test_laplacian_of_triangle_matches_eq_36():
    i, j = graph.all_pairs(3)
    lap = graph.laplacian(3, i, j)
    assert np.array_equal(lap, [[2, -1, -1], [-1, 2, -1], [-1, -1, 2]])
    assert graph.algebraic_connectivity(3, i, j) == 3.0


def test_lambda2_is_zero_iff_disconnected():
    i, j = np.array([0, 2]), np.array([1, 3])
    assert graph.algebraic_connectivity(4, i, j) < 1e-12
    assert not graph.is_connected(4, i, j)
    i, j = np.array([0, 1, 2]), np.array([1, 2, 3])
    assert graph.algebraic_connectivity(4, i, j) > 0.1 and graph.is_connected(4, i, j)


def test_kdtree_pairs_equal_brute_force():
    p = np.random.default_rng(5).uniform(-200, 200, size=(300, 3))
    i, j = graph.pairs_within(p, 50.0)
    ai, aj = graph.all_pairs(300)
    keep = np.linalg.norm(p[ai] - p[aj], axis=1) < 50.0
    assert set(zip(i.tolist(), j.tolist())) == set(zip(ai[keep].tolist(), aj[keep].tolist()))
    assert np.all(i < j)


def test_lambda2_of_a_graph_without_edges_is_zero():
    none = np.zeros(0, int)
    assert graph.algebraic_connectivity(3, none, none) == 0.0
    assert graph.algebraic_connectivity_series(3, none, none, np.zeros((4, 0))).tolist() == [0.0] * 4
