"""Proximity graph (6)/(7): band edges, Laplacian, lambda2, KD-tree pairs."""
import numpy as np
import pytest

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


def test_pairs_within_a_small_fleet_are_those_strictly_closer_than_the_radius():
    """The brute-force path (N <= 64): a pair exactly at the radius is not an edge, one a
    millimetre inside is, i < j, and the arrays are index arrays."""
    p = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [0.0, 49.999, 0.0], [0.0, 0.0, 120.0]])
    i, j = graph.pairs_within(p, 50.0)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 2)]
    assert i.dtype == np.intp and j.dtype == np.intp
    i, j = graph.pairs_within(p, 200.0)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]


def test_pairs_within_a_large_sparse_fleet_can_be_empty():
    """The KD-tree path (N > 64) with every vehicle 1 km from the next: no pair."""
    p = np.arange(70)[:, None] * np.array([1000.0, 0.0, 0.0])
    i, j = graph.pairs_within(p, 50.0)
    assert i.shape == (0,) and j.shape == (0,) and i.dtype == np.intp and j.dtype == np.intp
    p[1] = [30.0, 0.0, 0.0]
    i, j = graph.pairs_within(p, 50.0)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1)]
    assert i.dtype == np.intp and j.dtype == np.intp


def test_weighted_laplacian_and_a_stack_of_them():
    """L = D - A with weights: a path 0-1 (w 2), 1-2 (w 3) gives [[2,-2,0],[-2,5,-3],[0,-3,3]];
    a repeated edge adds up; a (2, E) weight gives two Laplacians over the same edges."""
    i, j = np.array([0, 1]), np.array([1, 2])
    assert np.array_equal(graph.laplacian(3, i, j, [2.0, 3.0]),
                          [[2, -2, 0], [-2, 5, -3], [0, -3, 3]])
    assert np.array_equal(graph.laplacian(2, np.array([0, 0]), np.array([1, 1])),
                          [[2, -2], [-2, 2]])
    stack = graph.laplacian(3, i, j, [[1.0, 0.0], [0.0, 1.0]])
    assert stack.shape == (2, 3, 3)
    assert np.array_equal(stack[0], [[1, -1, 0], [-1, 1, 0], [0, 0, 0]])
    assert np.array_equal(stack[1], [[0, 0, 0], [0, 1, -1], [0, -1, 1]])


def test_lambda2_series_and_weights():
    """lambda_2 of the path 0-1-2 is 1 (eigenvalues 0, 1, 3), of the weighted path (w 2 on
    both edges) 2; a row that removes an edge disconnects it (0); a single vehicle or none:
    0 for every row."""
    i, j = np.array([0, 1]), np.array([1, 2])
    s = graph.algebraic_connectivity_series(3, i, j, np.array([[1.0, 1.0], [2.0, 2.0],
                                                               [1.0, 0.0]]))
    assert s == pytest.approx([1.0, 2.0, 0.0], abs=1e-12)
    assert graph.algebraic_connectivity(3, i, j, [2.0, 2.0]) == pytest.approx(2.0)
    assert graph.algebraic_connectivity_series(1, i[:0], j[:0], np.zeros((2, 0))).tolist() \
        == [0.0, 0.0]
    assert graph.algebraic_connectivity(1, i[:0], j[:0]) == 0.0
    assert graph.is_connected(1, i[:0], j[:0]) and graph.is_connected(0, i[:0], j[:0])


def test_large_fleets_report_connectivity_as_zero_or_one():
    """N > 400: no dense eigvalsh; lambda_2 is reported as 1 (connected) or 0 per row, from
    the edges whose weight is non-zero in that row."""
    n = 401
    i, j = np.arange(n - 1), np.arange(1, n)
    w = np.ones((2, n - 1))
    w[1, 200] = 0.0
    assert graph.algebraic_connectivity_series(n, i, j, w).tolist() == [1.0, 0.0]
    assert graph.algebraic_connectivity(n, i, j) == 1.0
    small = graph.algebraic_connectivity(400, i[:399], j[:399])
    assert 0.0 < small < 1e-3                     # a 400-path: the true lambda_2, tiny


def test_sixty_four_vehicles_still_take_the_strict_brute_force_path():
    """N = 64 (the last brute-force size): a pair exactly at the radius is not an edge."""
    p = np.arange(64)[:, None] * np.array([1000.0, 0.0, 0.0])
    p[1] = [50.0, 0.0, 0.0]
    p[2] = [0.0, 49.0, 0.0]
    i, j = graph.pairs_within(p, 50.0)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 2)]


def test_two_vehicles_are_a_graph_too():
    """N = 2: one edge gives L = [[1,-1],[-1,1]], lambda_2 = 2, connected; no edge: 0 and
    not connected. A 1-D weight is one row of the series."""
    one, none = (np.array([0]), np.array([1])), (np.zeros(0, int), np.zeros(0, int))
    assert graph.algebraic_connectivity_series(2, *one, np.array([[1.0]])).tolist() == [2.0]
    assert graph.algebraic_connectivity(2, *one) == pytest.approx(2.0)
    assert graph.is_connected(2, *one)
    assert not graph.is_connected(2, *none)
    assert graph.algebraic_connectivity(2, *none) == 0.0
    i, j = np.array([0, 1]), np.array([1, 2])
    assert graph.algebraic_connectivity_series(3, i, j, np.array([1.0, 1.0])) == \
        pytest.approx([1.0])
