"""Bounded artificial potentials of Section 3.1, eqs (37) and (38), and their gradients.

All functions take pair distances ``x_m`` (any shape) and return the
potential or its slope dP/dx along the distance. The gradient with respect
to p_i is slope * (p_i - p_j)/||p_i - p_j|| (see :mod:`swarmctl.control.position`).

Two shapes of the repulsive/attractive pieces are offered:

``printed``
    Exactly (37)/(38) as printed. At x = d the one-sided slopes differ
    (P^r' = -k_r delta/(d - delta), P^a' = k_a (d/(Delta - d) - 1)), so the
    minimum is a kink; P^r's stationary point is at d + delta, not d.

``c1``
    The same barrier structure with the logarithm's coefficient equal to the
    distance to the barrier ((d - delta) and (Delta - d) instead of d), which
    makes P(d) = P'(d) = 0 on both sides: C1 at d, unique minimum at d,
    P^r -> inf at delta, P^a -> inf at Delta. For the obstacle potential it
    also makes the force vanish continuously at d_o instead of switching on
    with a step. See docs/paper-mapping.md.

The slopes (what the controller uses) are written once, as scalar numba
kernels (``_repulsive_slope1`` ... ``_obstacle_slope1``) called per pair by the
kernels of :mod:`swarmctl.control.position`; the public ``*_slope`` functions
are thin vectorised wrappers. The potential values (used by tests and
reports, e.g. for finite differences) stay numpy.
"""
from __future__ import annotations

import numba
import numpy as np

SHAPES = ("printed", "c1")


# --- scalar slope kernels: the one implementation of each slope --------------------------
# ``c1`` is a flag (True: the C1 shape). Called per pair by the position-controller kernels
# of swarmctl.control.position; the public *_slope functions below are thin wrappers.
@numba.njit(cache=True, inline="always", error_model="numpy")
def _repulsive_slope1(x, d, delta, k_r, c1):
    """dP^r/dx of (37) at one distance."""
    if c1:
        return k_r * (x - d) / (x - delta)
    return k_r * (1.0 - d / (x - delta))


@numba.njit(cache=True, inline="always", error_model="numpy")
def _attractive_slope1(x, d, big, k_a, c1):
    """dP^a/dx of (37) at one distance."""
    if c1:
        return k_a * (x - d) / (big - x)
    return k_a * (d / (big - x) - 1.0)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _desired_slope1(x, d, big, k_d):
    """dP^d/dx of (37)/(38); zero outside [d, Delta)."""
    if x >= d and x < big:
        span = big - d
        return k_d * np.pi / span * np.sin(np.pi * (x - d) / span)
    return 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def _formation_slope1(x, d, delta, big, attract, k_r, k_a, k_d, c1):
    """dP^f_ij/dx: repulsive up to d, then attractive (branch 1) or desired (branch 2)."""
    if x <= d:
        return _repulsive_slope1(x, d, delta, k_r, c1)
    if attract:
        return _attractive_slope1(x, d, big, k_a, c1)
    return _desired_slope1(x, d, big, k_d)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _obstacle_slope1(x, d_o, delta_o, k_o, c1):
    """dP^o_ik/dx: P^r-shaped inside d_o, zero beyond."""
    if x < d_o:
        return _repulsive_slope1(x, d_o, delta_o, k_o, c1)
    return 0.0


_REP, _ATT, _DES, _FORM, _OBS = 0, 1, 2, 3, 4


@numba.njit(cache=True, error_model="numpy")
def _slope_batch(kind, x, d, attract, delta, big, k_r, k_a, k_d, c1, out):
    # big (Delta) is per element: a mixed fleet's Delta_ij = min(Delta_i, Delta_j)
    for e in range(x.shape[0]):
        if kind == _REP:
            out[e] = _repulsive_slope1(x[e], d[e], delta, k_r, c1)
        elif kind == _ATT:
            out[e] = _attractive_slope1(x[e], d[e], big[e], k_a, c1)
        elif kind == _DES:
            out[e] = _desired_slope1(x[e], d[e], big[e], k_d)
        elif kind == _FORM:
            out[e] = _formation_slope1(x[e], d[e], delta, big[e], attract[e], k_r, k_a, k_d, c1)
        else:
            out[e] = _obstacle_slope1(x[e], d[e], delta, k_r, c1)


def _slope(kind, x_m, d_m, attract=False, delta=0.0, big=0.0, k_r=0.0, k_a=0.0, k_d=0.0,
           shape="printed"):
    """The slope kernels over broadcast arrays; ``big`` (Delta) may be an array too (per
    pair Delta_ij of a mixed fleet)."""
    x = np.asarray(x_m, dtype=np.float64)
    d = np.asarray(d_m, dtype=np.float64)
    a = np.asarray(attract, dtype=np.bool_)
    bg = np.asarray(big, dtype=np.float64)
    full = np.broadcast_shapes(x.shape, d.shape, a.shape, bg.shape)
    xs, ds, as_, bs = (np.array(np.broadcast_to(v, full).reshape(-1), order="C")
                       for v in (x, d, a, bg))
    out = np.empty(xs.shape[0])
    _slope_batch(kind, xs, ds, as_, float(delta), bs, float(k_r), float(k_a),
                 float(k_d), shape == "c1", out)
    return out.reshape(full)[()]


def repulsive(x_m, d_m, delta_m, k_r, shape="printed"):
    """P^r of (37): -> inf as x -> delta+, zero at d (both shapes)."""
    x = np.asarray(x_m, dtype=float)
    if shape == "printed":
        return k_r * ((x - delta_m) - d_m * np.log(x - delta_m)
                      + d_m * np.log(d_m - delta_m) - (d_m - delta_m))
    return k_r * ((x - d_m) - (d_m - delta_m) * np.log((x - delta_m) / (d_m - delta_m)))


def repulsive_slope(x_m, d_m, delta_m, k_r, shape="printed"):
    """dP^r/dx."""
    return _slope(_REP, x_m, d_m, delta=delta_m, k_r=k_r, shape=shape)


def repulsive_comparison(x_m, d_m, delta_m, comm_radius_m, k_r, shape="printed"):
    """P^r of (38). Printed: the constant terms use Delta instead of delta, so
    P^r(d) != 0; the slope is the same as (37)'s. ``c1`` uses the C1 form."""
    x = np.asarray(x_m, dtype=float)
    if shape == "printed":
        return k_r * ((x - delta_m) - d_m * np.log(x - delta_m)
                      + d_m * np.log(comm_radius_m - d_m) - (comm_radius_m - d_m))
    return repulsive(x, d_m, delta_m, k_r, shape)


def attractive(x_m, d_m, comm_radius_m, k_a, shape="printed"):
    """P^a of (37): zero at d, -> inf as x -> Delta-."""
    x = np.asarray(x_m, dtype=float)
    big = comm_radius_m
    if shape == "printed":
        return k_a * ((big - x) - d_m * np.log(big - x)
                      + d_m * np.log(big - d_m) - (big - d_m))
    return k_a * ((big - d_m) * np.log((big - d_m) / (big - x)) - (x - d_m))


def attractive_slope(x_m, d_m, comm_radius_m, k_a, shape="printed"):
    """dP^a/dx."""
    return _slope(_ATT, x_m, d_m, big=comm_radius_m, k_a=k_a, shape=shape)


def desired(x_m, d_m, comm_radius_m, k_d):
    """P^d of (37)/(38): k_d (1 - cos(pi (x - d)/(Delta - d))) on [d, Delta), 2 k_d beyond."""
    x = np.asarray(x_m, dtype=float)
    arg = np.clip((x - d_m) / (comm_radius_m - d_m), 0.0, 1.0)
    return k_d * (1.0 - np.cos(np.pi * arg))


def desired_slope(x_m, d_m, comm_radius_m, k_d):
    """dP^d/dx; zero beyond Delta (the saturated piece P^d(Delta))."""
    return _slope(_DES, x_m, d_m, big=comm_radius_m, k_d=k_d)


def formation(x_m, d_m, delta_m, comm_radius_m, attract, k_r, k_a, k_d, shape="printed"):
    """P^f_ij of Section 3.1.

    ``comm_radius_m`` is Delta, or per pair Delta_ij = min(Delta_i, Delta_j) (an array
    broadcast against ``x_m``) for a mixed fleet: P^a then blows up at each pair's own
    Delta_ij.

    ``attract`` (bool array) selects branch (1) (initial distance <= Delta and
    connectivity preservation on: repulsive / attractive) or branch (2)
    (repulsive / desired-formation / saturated), which is also the
    comparison potential (38).
    """
    x = np.asarray(x_m, dtype=float)
    near = x <= d_m
    with np.errstate(invalid="ignore", divide="ignore"):
        rep_a = repulsive(x, d_m, delta_m, k_r, shape)
        rep_b = repulsive_comparison(x, d_m, delta_m, comm_radius_m, k_r, shape)
        att = attractive(x, d_m, comm_radius_m, k_a, shape)
        des = desired(x, d_m, comm_radius_m, k_d)
    branch1 = np.where(near, rep_a, att)
    branch2 = np.where(near, rep_b, des)
    return np.where(attract, branch1, branch2)


def formation_slope(x_m, d_m, delta_m, comm_radius_m, attract, k_r, k_a, k_d, shape="printed"):
    """dP^f_ij/dx for both branches (see :func:`formation`)."""
    return _slope(_FORM, x_m, d_m, attract, delta_m, comm_radius_m, k_r, k_a, k_d, shape)


def obstacle(x_m, d_o_m, delta_o_m, k_o, shape="printed"):
    """P^o_ik: P^r-shaped on (delta_o, d_o], zero beyond d_o."""
    x = np.asarray(x_m, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = repulsive(x, d_o_m, delta_o_m, k_o, shape)
    return np.where(x < d_o_m, p, 0.0)


def obstacle_slope(x_m, d_o_m, delta_o_m, k_o, shape="printed"):
    """dP^o_ik/dx (<= 0 inside d_o, 0 beyond)."""
    return _slope(_OBS, x_m, d_o_m, delta=delta_o_m, k_r=k_o, shape=shape)