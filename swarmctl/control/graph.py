"""Proximity graph (6), obstacle graph (7), Laplacian and algebraic connectivity.

Pairs are given as edge lists ``(pairs_i, pairs_j)`` with i < j (integer
arrays), so everything scales with the number of candidate pairs, not N^2.
"""
from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

_BRUTE_FORCE_MAX_N = 64


def in_band(dist_m, lower_m, upper_m, eps_m):
    """a_ij of (6) / b_ik of (7): 1 iff dist in (lower + eps, upper - eps)."""
    d = np.asarray(dist_m, dtype=float)
    return (d > lower_m + eps_m) & (d < upper_m - eps_m)


def all_pairs(n: int):
    """Every unordered pair i < j of n vehicles."""
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.intp), j.astype(np.intp)


def pairs_within(p_enu_m: np.ndarray, radius_m: float):
    """Unordered pairs closer than ``radius_m``: KD-tree for large N (O(N log N)).

    The candidate set for (6): edges outside the communication radius carry
    no information, so they are never formed.
    """
    p = np.asarray(p_enu_m, dtype=float)
    n = p.shape[0]
    if n <= _BRUTE_FORCE_MAX_N:
        i, j = all_pairs(n)
        keep = np.einsum("kc,kc->k", p[i] - p[j], p[i] - p[j]) < radius_m * radius_m
        return i[keep], j[keep]
    found = cKDTree(p).query_pairs(radius_m, output_type="ndarray")
    if found.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    found = np.sort(found, axis=1)
    return found[:, 0].astype(np.intp), found[:, 1].astype(np.intp)


@numba.njit(cache=True)
def _laplacian_kernel(pairs_i, pairs_j, w, lap):
    """lap[r] += the Laplacian of edge weights w[r] (repeated edges add up)."""
    for r in range(w.shape[0]):
        for e in range(pairs_i.shape[0]):
            i, j, x = pairs_i[e], pairs_j[e], w[r, e]
            lap[r, i, j] -= x
            lap[r, j, i] -= x
            lap[r, i, i] += x
            lap[r, j, j] += x


def laplacian(n: int, pairs_i, pairs_j, weight=None) -> np.ndarray:
    """Dense graph Laplacian L = D - A of an undirected edge list.

    ``weight`` (E,) or (..., E) for a stack of Laplacians (..., N, N) over the same edges.
    """
    w = np.ones(len(pairs_i)) if weight is None else np.asarray(weight, dtype=float)
    batch = w.shape[:-1]
    w2 = w.reshape(int(np.prod(batch, dtype=int)), len(pairs_i))   # E may be 0
    lap = np.zeros((w2.shape[0], n, n))
    _laplacian_kernel(np.ascontiguousarray(pairs_i, dtype=np.int64),
                      np.ascontiguousarray(pairs_j, dtype=np.int64),
                      np.ascontiguousarray(w2, dtype=np.float64), lap)
    return lap.reshape(batch + (n, n))


def algebraic_connectivity(n: int, pairs_i, pairs_j, weight=None) -> float:
    """lambda_2 (Fiedler value) of L; > 0 iff the graph is connected."""
    w = np.ones(len(pairs_i)) if weight is None else np.asarray(weight, dtype=float)
    return float(algebraic_connectivity_series(n, pairs_i, pairs_j, w[None, :])[0])


def algebraic_connectivity_series(n: int, pairs_i, pairs_j, weight) -> np.ndarray:
    """lambda_2 for each row of ``weight`` (R, E) over the same candidate edges (a 0/1
    weight selects the edges present at that instant); one batched eigvalsh."""
    w = np.asarray(weight, dtype=float)
    w = w.reshape(w.shape[0] if w.ndim > 1 else 1, len(pairs_i))   # (R, E); E may be 0
    if n < 2:
        return np.zeros(w.shape[0])
    if n > 400:
        # Dense eigvalsh is O(N^3); report connectivity only (0 or 1 sign) for large N.
        return np.array([1.0 if is_connected(n, pairs_i[r != 0], pairs_j[r != 0]) else 0.0
                         for r in w])
    eig = np.linalg.eigvalsh(laplacian(n, pairs_i, pairs_j, w))
    return np.maximum(eig[:, 1], 0.0)


def is_connected(n: int, pairs_i, pairs_j) -> bool:
    """Connectedness by union-find over the sparse edge list."""
    if n < 2:
        return True
    adj = coo_matrix((np.ones(len(pairs_i)), (pairs_i, pairs_j)), shape=(n, n))
    count, _ = connected_components(adj, directed=False)
    return bool(count == 1)
