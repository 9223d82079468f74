"""Distributed position controller, eqs (8)-(13).

One vectorised implementation serves the centralised simulator (all N
vehicles at once) and the per-vehicle agent (the ego vehicle at index 0 and
the neighbours it actually hears). Pure functions: no I/O, no clock.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import graph, potentials


@dataclass(frozen=True)
class ControlGains:
    """Gains and options of (9)-(13) and the potentials of (37)/(38).

    Paper values (Section 4): alpha1 = alpha2 = 1, alpha3 = 0.1,
    alpha4 = 0.001, beta = 0.1, k_r = 1, k_a = 4, k_d = 0.5.
    """

    alpha1: float = 1.0
    alpha2: float = 1.0
    alpha3: float = 0.1
    alpha4: float = 0.001
    beta_n: float = 0.1
    k_r: float = 1.0
    k_a: float = 4.0
    k_d: float = 0.5
    k_o: float = 1.0
    filter_lambda_s: float = 0.05
    boundary_layer_mps: float = 0.0
    potential_shape: str = "printed"      # "printed" | "c1"
    inner_band: str = "printed"           # "printed" | "hold_max"
    w_form: str = "printed"               # "printed" | "proof"
    sliding_reference: str = "filtered"   # "filtered" (h_i of (13)) | "raw" (v_hat of (8))
    nu: float = 1e-6                      # Remark 4 guard
    eps_m: float = 0.1                    # epsilon of (6)/(7)


@dataclass(frozen=True)
class Geometry:
    """Radii of Sections 2.2 and 4 (metres)."""

    min_separation_m: float        # delta_ij
    comm_radius_m: float           # Delta
    obstacle_min_separation_m: float  # delta^o_ik
    obstacle_active_m: float       # d^o_ik


@dataclass(frozen=True)
class PotentialField:
    """Gradient of P of (10) at one instant, and the graphs it used."""

    grad_n: np.ndarray           # (N,3) grad_{p_i} P
    pair_active: np.ndarray      # (E,) a_ij of (6) for each listed pair
    obstacle_grad_n: np.ndarray  # (N,M,3) grad_{p_i} P^o_ik (without alpha2)
    obstacle_active: np.ndarray  # (N,M) b_ik of (7)
    pair_dist_m: np.ndarray      # (E,)
    obstacle_dist_m: np.ndarray  # (N,M)


def _unit(vec, dist):
    return vec / np.maximum(dist, 1e-9)[..., None]


def potential_field(p_enu_m, pairs_i, pairs_j, desired_m, attract, obs_p_enu_m,
                    gains: ControlGains, geom: Geometry) -> PotentialField:
    """grad_{p_i} P of (10) with a_ij from (6) and b_ik from (7).

    ``desired_m`` and ``attract`` are per listed pair: d_ij and the branch of
    P^f_ij fixed by the initial distance (True: (37) repulsive/attractive).
    With ``inner_band == "hold_max"`` a pair or obstacle closer than
    delta + eps keeps the force it had at delta + eps instead of switching
    off as (6)/(7) print (see docs/paper-mapping.md).
    """
    p = np.asarray(p_enu_m, dtype=float)
    n = p.shape[0]
    eps = gains.eps_m
    delta, big = geom.min_separation_m, geom.comm_radius_m

    rel = p[pairs_i] - p[pairs_j]
    dist = np.sqrt(np.einsum("ec,ec->e", rel, rel))
    if gains.inner_band == "hold_max":
        active = dist < big - eps
        x_eval = np.clip(dist, delta + eps, big - eps)
    else:
        active = graph.in_band(dist, delta, big, eps)
        x_eval = dist
    slope = potentials.formation_slope(x_eval, desired_m, delta, big, attract,
                                       gains.k_r, gains.k_a, gains.k_d, gains.potential_shape)
    slope = np.where(active, slope, 0.0)
    # P sums over ordered pairs (i, j) and (j, i): grad_{p_i} gets both terms.
    f = (2.0 * gains.alpha1 * slope)[:, None] * _unit(rel, dist)
    grad = np.zeros((n, 3))
    for c in range(3):
        grad[:, c] += np.bincount(pairs_i, weights=f[:, c], minlength=n)
        grad[:, c] -= np.bincount(pairs_j, weights=f[:, c], minlength=n)

    obs = np.asarray(obs_p_enu_m, dtype=float).reshape(-1, 3)
    rel_o = p[:, None, :] - obs[None, :, :]
    dist_o = np.sqrt(np.einsum("nmc,nmc->nm", rel_o, rel_o))
    delta_o = geom.obstacle_min_separation_m
    if gains.inner_band == "hold_max":
        b = dist_o < big - eps
        xo = np.maximum(dist_o, delta_o + eps)
    else:
        b = graph.in_band(dist_o, delta_o, big, eps)
        xo = dist_o
    slope_o = potentials.obstacle_slope(xo, geom.obstacle_active_m, delta_o, gains.k_o,
                                        gains.potential_shape)
    slope_o = np.where(b, slope_o, 0.0)
    grad_o = slope_o[..., None] * _unit(rel_o, dist_o)
    grad += gains.alpha2 * grad_o.sum(axis=1)
    return PotentialField(grad, active, grad_o, b, dist, dist_o)


def obstacle_velocity_term(field: PotentialField, obs_v_enu_mps, gains: ControlGains):
    """sum_k b_ik w_ik of (9) with w_ik of (11).

    ``printed``: w_ik,q = (grad P^o_ik)_q v^o_q / (grad P^o_ik)_q, i.e. the
    obstacle's velocity in every axis where the obstacle gradient is non-zero
    (beyond the Remark 4 guard nu).
    ``proof``: the denominator is (grad_{p_i} P)_q, the form that makes (23)
    hold; guarded by nu as Remark 4 suggests.
    """
    v_o = np.asarray(obs_v_enu_mps, dtype=float).reshape(1, -1, 3)
    g_o = field.obstacle_grad_n
    if gains.w_form == "proof":
        den = field.grad_n[:, None, :]
        den = np.where(np.abs(den) < gains.nu, np.where(den < 0, -gains.nu, gains.nu), den)
        w = g_o * v_o / den
    else:
        w = np.where(np.abs(g_o) > gains.nu, np.broadcast_to(v_o, g_o.shape), 0.0)
    return (field.obstacle_active[..., None] * w).sum(axis=1)


def virtual_velocity(field: PotentialField, obs_v_enu_mps, gains: ControlGains):
    """v_hat_i of (9): -grad_{p_i} P + alpha2 sum_k b_ik w_ik."""
    return -field.grad_n + gains.alpha2 * obstacle_velocity_term(field, obs_v_enu_mps, gains)


def filter_step(h, v_hat, lambda_s: float, dt_s: float):
    """One exact zero-order-hold step of the low-pass filter (13): lambda h' = -h + v_hat."""
    k = 1.0 - np.exp(-dt_s / lambda_s)
    return h + k * (v_hat - h)


def sliding_variable(v_enu_mps, reference_mps):
    """s_i of (8): p_dot_i minus the reference velocity (v_hat_i or its filtered h_i)."""
    return np.asarray(v_enu_mps, dtype=float) - reference_mps


def switching_term(s, boundary_layer_mps: float):
    """sgn(s_i) of (12), or the saturation s/phi inside a boundary layer phi > 0."""
    if boundary_layer_mps > 0.0:
        return np.clip(s / boundary_layer_mps, -1.0, 1.0)
    return np.sign(s)


def position_control(s, v_enu_mps, field: PotentialField, pairs_i, pairs_j,
                     drag_nspm, gains: ControlGains):
    """Virtual input u_i of (12).

    u_i = -alpha3 sum_j a_ij (s_i - s_j) - alpha4 s_i - beta sgn(s_i)
          - grad_{p_i} P + D_i p_dot_i
    """
    s = np.asarray(s, dtype=float)
    n = s.shape[0]
    ds = (s[pairs_i] - s[pairs_j]) * field.pair_active[:, None]
    consensus = np.zeros((n, 3))
    for c in range(3):
        consensus[:, c] = (np.bincount(pairs_i, weights=ds[:, c], minlength=n)
                           - np.bincount(pairs_j, weights=ds[:, c], minlength=n))
    return (-gains.alpha3 * consensus - gains.alpha4 * s
            - gains.beta_n * switching_term(s, gains.boundary_layer_mps)
            - field.grad_n + np.asarray(drag_nspm, dtype=float) * v_enu_mps)


@dataclass(frozen=True)
class ControlOutput:
    u_n: np.ndarray        # (N,3) virtual input of (12)
    s_mps: np.ndarray      # (N,3) sliding variable (8)
    h_next_mps: np.ndarray  # (N,3) filter state after this step
    v_hat_mps: np.ndarray  # (N,3) virtual velocity (9)
    field: PotentialField


def control_step(p_enu_m, v_enu_mps, h_mps, obs_p_enu_m, obs_v_enu_mps, pairs_i, pairs_j,
                 desired_m, attract, drag_nspm, dt_s, gains: ControlGains, geom: Geometry,
                 s_override=None) -> ControlOutput:
    """(9) -> (13) -> (8) -> (12) for every listed vehicle.

    ``s_override`` (N,3) with NaN rows where the local value is to be used:
    an agent passes its neighbours' reported s_j there.
    """
    field = potential_field(p_enu_m, pairs_i, pairs_j, desired_m, attract, obs_p_enu_m,
                            gains, geom)
    v_hat = virtual_velocity(field, obs_v_enu_mps, gains)
    if gains.sliding_reference == "raw":
        ref, h_next = v_hat, v_hat
    else:
        ref, h_next = h_mps, filter_step(h_mps, v_hat, gains.filter_lambda_s, dt_s)
    s = sliding_variable(v_enu_mps, ref)
    if s_override is not None:
        s = np.where(np.isnan(s_override), s, s_override)
    u = position_control(s, v_enu_mps, field, pairs_i, pairs_j, drag_nspm, gains)
    return ControlOutput(u, s, h_next, v_hat, field)
