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
"""
from __future__ import annotations

import numpy as np

SHAPES = ("printed", "c1")


def repulsive(x_m, d_m, delta_m, k_r, shape="printed"):
    """P^r of (37): -> inf as x -> delta+, zero at d (both shapes)."""
    x = np.asarray(x_m, dtype=float)
    if shape == "printed":
        return k_r * ((x - delta_m) - d_m * np.log(x - delta_m)
                      + d_m * np.log(d_m - delta_m) - (d_m - delta_m))
    return k_r * ((x - d_m) - (d_m - delta_m) * np.log((x - delta_m) / (d_m - delta_m)))


def repulsive_slope(x_m, d_m, delta_m, k_r, shape="printed"):
    """dP^r/dx."""
    x = np.asarray(x_m, dtype=float)
    if shape == "printed":
        return k_r * (1.0 - d_m / (x - delta_m))
    return k_r * (x - d_m) / (x - delta_m)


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
    x = np.asarray(x_m, dtype=float)
    if shape == "printed":
        return k_a * (d_m / (comm_radius_m - x) - 1.0)
    return k_a * (x - d_m) / (comm_radius_m - x)


def desired(x_m, d_m, comm_radius_m, k_d):
    """P^d of (37)/(38): k_d (1 - cos(pi (x - d)/(Delta - d))) on [d, Delta), 2 k_d beyond."""
    x = np.asarray(x_m, dtype=float)
    arg = np.clip((x - d_m) / (comm_radius_m - d_m), 0.0, 1.0)
    return k_d * (1.0 - np.cos(np.pi * arg))


def desired_slope(x_m, d_m, comm_radius_m, k_d):
    """dP^d/dx; zero beyond Delta (the saturated piece P^d(Delta))."""
    x = np.asarray(x_m, dtype=float)
    span = comm_radius_m - d_m
    inside = (x >= d_m) & (x < comm_radius_m)
    return np.where(inside, k_d * np.pi / span * np.sin(np.pi * (x - d_m) / span), 0.0)


def formation(x_m, d_m, delta_m, comm_radius_m, attract, k_r, k_a, k_d, shape="printed"):
    """P^f_ij of Section 3.1.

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
    x = np.asarray(x_m, dtype=float)
    near = x <= d_m
    with np.errstate(invalid="ignore", divide="ignore"):
        rep = repulsive_slope(x, d_m, delta_m, k_r, shape)
        att = attractive_slope(x, d_m, comm_radius_m, k_a, shape)
        des = desired_slope(x, d_m, comm_radius_m, k_d)
    return np.where(near, rep, np.where(attract, att, des))


def obstacle(x_m, d_o_m, delta_o_m, k_o, shape="printed"):
    """P^o_ik: P^r-shaped on (delta_o, d_o], zero beyond d_o."""
    x = np.asarray(x_m, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = repulsive(x, d_o_m, delta_o_m, k_o, shape)
    return np.where(x < d_o_m, p, 0.0)


def obstacle_slope(x_m, d_o_m, delta_o_m, k_o, shape="printed"):
    """dP^o_ik/dx (<= 0 inside d_o, 0 beyond)."""
    x = np.asarray(x_m, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = repulsive_slope(x, d_o_m, delta_o_m, k_o, shape)
    return np.where(x < d_o_m, s, 0.0)
