"""Distributed position controller, eqs (8)-(13).

One implementation serves the centralised simulator (all N vehicles at
once) and the per-vehicle agent (the ego vehicle at index 0 and the
neighbours it actually hears). Pure functions: no I/O, no clock.

Every equation is written once, as a numba kernel over the edge list with
explicit loops (``_potential_field_kernel``, ``_obstacle_velocity_kernel``,
``_filter_gain``/``_filter1``, ``_switch1``, ``_position_control_kernel``, and
``control_step_kernel`` chaining them); the slopes of (37)/(38) are the
scalar kernels of :mod:`swarmctl.control.potentials`. The public functions are
thin wrappers; ``swarmctl.sim`` calls ``control_step_kernel`` directly from its
fused point-mass loop. Options reach the kernels as two arrays,
``fp`` (floats, indices ``_F_*``) and ``ip`` (int flags, ``_I_*``), built by
:func:`kernel_params`.

Caching note: numba's on-disk cache of a kernel that calls these (e.g. in
``swarmctl/sim.py``) is keyed on its own file only (numba/numba#1833): after
editing a kernel here or in potentials.py, delete ``swarmctl/__pycache__/*.nb*``
and ``swarmctl/control/__pycache__/*.nb*``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .potentials import _formation_slope1, _obstacle_slope1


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
    w_form: str = "printed"               # "printed" | "proof" | "fade"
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


@dataclass(frozen=True)
class ControlOutput:
    u_n: np.ndarray        # (N,3) virtual input of (12)
    s_mps: np.ndarray      # (N,3) sliding variable (8)
    h_next_mps: np.ndarray  # (N,3) filter state after this step
    v_hat_mps: np.ndarray  # (N,3) virtual velocity (9)
    field: PotentialField


# --- kernel parameters ---------------------------------------------------------------------
(_F_ALPHA1, _F_ALPHA2, _F_ALPHA3, _F_ALPHA4, _F_BETA, _F_KR, _F_KA, _F_KD, _F_KO, _F_LAMBDA,
 _F_PHI, _F_NU, _F_EPS, _F_DELTA, _F_BIG, _F_DELTA_O, _F_D_O) = range(17)
_I_C1, _I_HOLD_MAX, _I_PROOF, _I_RAW, _I_FADE = range(5)


def kernel_params(gains: ControlGains, geom: Geometry):
    """(fp, ip): the gains, geometry and options as the kernels take them."""
    fp = np.array([gains.alpha1, gains.alpha2, gains.alpha3, gains.alpha4, gains.beta_n,
                   gains.k_r, gains.k_a, gains.k_d, gains.k_o, gains.filter_lambda_s,
                   gains.boundary_layer_mps, gains.nu, gains.eps_m, geom.min_separation_m,
                   geom.comm_radius_m, geom.obstacle_min_separation_m, geom.obstacle_active_m],
                  dtype=np.float64)
    ip = np.array([gains.potential_shape == "c1", gains.inner_band == "hold_max",
                   gains.w_form == "proof", gains.sliding_reference == "raw",
                   gains.w_form == "fade"], dtype=np.int64)
    return fp, ip


def as_kernel_arg(a, dtype, shape):
    """``a`` broadcast to ``shape`` as a writeable C-contiguous array of ``dtype``
    (one numba type per argument; copies only when needed)."""
    if (isinstance(a, np.ndarray) and a.dtype == dtype and a.shape == shape
            and a.flags.c_contiguous and a.flags.writeable):
        return a
    return np.array(np.broadcast_to(np.asarray(a, dtype=dtype), shape), order="C")


_as = as_kernel_arg   # this module's wrappers use the short name


# --- kernels: the one implementation of (6)-(13) ------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def _potential_field_kernel(p, pairs_i, pairs_j, desired, attract, comm, obs, fp, ip,
                            grad, active, grad_o, b, dist, dist_o):
    """grad_{p_i} P of (10), a_ij of (6), b_ik of (7), into the output arrays.

    ``comm`` (E,) is each pair's Delta_ij = min(Delta_i, Delta_j) of a mixed fleet, or
    empty: every pair uses the one Delta of ``fp`` (docs/paper-mapping.md, mixed fleets).
    """
    n, m_obs = p.shape[0], obs.shape[0]
    alpha1, alpha2, eps = fp[_F_ALPHA1], fp[_F_ALPHA2], fp[_F_EPS]
    delta, big0 = fp[_F_DELTA], fp[_F_BIG]
    per_pair = comm.shape[0] > 0
    delta_o, d_o = fp[_F_DELTA_O], fp[_F_D_O]
    c1, hold_max = ip[_I_C1] != 0, ip[_I_HOLD_MAX] != 0
    for a in range(n):
        grad[a, 0] = grad[a, 1] = grad[a, 2] = 0.0
    for e in range(pairs_i.shape[0]):
        i, j = pairs_i[e], pairs_j[e]
        r0, r1, r2 = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
        x = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        dist[e] = x
        big = comm[e] if per_pair else big0
        if hold_max:
            on = x < big - eps
            x_eval = min(max(x, delta + eps), big - eps)
        else:
            on = x > delta + eps and x < big - eps        # in_band of (6)
            x_eval = x
        active[e] = on
        if not on:
            continue
        slope = _formation_slope1(x_eval, desired[e], delta, big, attract[e],
                                  fp[_F_KR], fp[_F_KA], fp[_F_KD], c1)
        # P sums over ordered pairs (i, j) and (j, i): grad_{p_i} gets both terms.
        c = 2.0 * alpha1 * slope
        un = max(x, 1e-9)
        f0, f1, f2 = c * (r0 / un), c * (r1 / un), c * (r2 / un)
        grad[i, 0] += f0
        grad[i, 1] += f1
        grad[i, 2] += f2
        grad[j, 0] -= f0
        grad[j, 1] -= f1
        grad[j, 2] -= f2
    for a in range(n):
        s0 = s1 = s2 = 0.0
        for k in range(m_obs):
            r0, r1, r2 = p[a, 0] - obs[k, 0], p[a, 1] - obs[k, 1], p[a, 2] - obs[k, 2]
            x = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            dist_o[a, k] = x
            if hold_max:
                on = x < big0 - eps
                x_eval = max(x, delta_o + eps)
            else:
                on = x > delta_o + eps and x < big0 - eps  # in_band of (7)
                x_eval = x
            b[a, k] = on
            slope = _obstacle_slope1(x_eval, d_o, delta_o, fp[_F_KO], c1) if on else 0.0
            un = max(x, 1e-9)
            g0, g1, g2 = slope * (r0 / un), slope * (r1 / un), slope * (r2 / un)
            grad_o[a, k, 0], grad_o[a, k, 1], grad_o[a, k, 2] = g0, g1, g2
            s0 += g0
            s1 += g1
            s2 += g2
        grad[a, 0] += alpha2 * s0
        grad[a, 1] += alpha2 * s1
        grad[a, 2] += alpha2 * s2


@numba.njit(cache=True, error_model="numpy")
def _obstacle_velocity_kernel(grad, grad_o, b, obs_v, dist_o, fp, ip, out):
    """sum_k b_ik w_ik of (9) with w_ik of (11) (see :func:`obstacle_velocity_term`)."""
    nu, proof, fade = fp[_F_NU], ip[_I_PROOF] != 0, ip[_I_FADE] != 0
    delta_o, d_o = fp[_F_DELTA_O], fp[_F_D_O]
    for a in range(grad.shape[0]):
        for c in range(3):
            acc = 0.0
            for k in range(obs_v.shape[0]):
                if not b[a, k]:
                    continue
                g = grad_o[a, k, c]
                if proof:
                    den = grad[a, c]
                    if abs(den) < nu:
                        den = -nu if den < 0 else nu
                    acc += g * obs_v[k, c] / den
                elif abs(g) > nu:
                    share = 1.0
                    if fade:
                        share = min(max((d_o - dist_o[a, k]) / (d_o - delta_o), 0.0), 1.0)
                    acc += share * obs_v[k, c]
            out[a, c] = acc


@numba.njit(cache=True, inline="always")
def _virtual_velocity1(grad, w_sum, alpha2):
    """v_hat_i of (9), one component: -grad_{p_i} P + alpha2 sum_k b_ik w_ik."""
    return -grad + alpha2 * w_sum


@numba.njit(cache=True, inline="always")
def _sliding1(v, ref):
    """s_i of (8), one component: p_dot_i minus the reference velocity."""
    return v - ref


@numba.njit(cache=True, inline="always")
def _filter_gain(lambda_s, dt_s):
    """ZOH gain of the low-pass filter (13): 1 - exp(-dt/lambda)."""
    return 1.0 - np.exp(-dt_s / lambda_s)


@numba.njit(cache=True, inline="always")
def _filter1(h, v_hat, k):
    """One exact zero-order-hold step of (13): lambda h' = -h + v_hat."""
    return h + k * (v_hat - h)


@numba.njit(cache=True, inline="always")
def _switch1(s, phi):
    """sgn(s) of (12), or the saturation s/phi inside a boundary layer phi > 0."""
    if phi > 0.0:
        return min(max(s / phi, -1.0), 1.0)
    return np.sign(s)


@numba.njit(cache=True, error_model="numpy")
def _position_control_kernel(s, v, grad, active, pairs_i, pairs_j, drag, fp, out):
    """u_i of (12): -alpha3 sum_j a_ij (s_i - s_j) - alpha4 s_i - beta sgn(s_i)
    - grad_{p_i} P + D_i p_dot_i."""
    n = s.shape[0]
    for a in range(n):
        out[a, 0] = out[a, 1] = out[a, 2] = 0.0      # the consensus sum first
    for e in range(pairs_i.shape[0]):
        if active[e]:
            i, j = pairs_i[e], pairs_j[e]
            for c in range(3):
                ds = s[i, c] - s[j, c]
                out[i, c] += ds
                out[j, c] -= ds
    a3, a4, beta, phi = fp[_F_ALPHA3], fp[_F_ALPHA4], fp[_F_BETA], fp[_F_PHI]
    for a in range(n):
        for c in range(3):
            out[a, c] = (-a3 * out[a, c] - a4 * s[a, c] - beta * _switch1(s[a, c], phi)
                         - grad[a, c] + drag[a, c] * v[a, c])


@numba.njit(cache=True, error_model="numpy")
def control_step_kernel(p, v, h, obs_p, obs_v, pairs_i, pairs_j, desired, attract, comm, drag,
                        dt_s, fp, ip, has_override, s_override,
                        u, s, h_next, v_hat, grad, active, grad_o, b, dist, dist_o):
    """(9) -> (13) -> (8) -> (12) for every listed vehicle, into the output arrays
    (``comm``: each pair's Delta_ij, or empty for the one Delta; see the field kernel)."""
    _potential_field_kernel(p, pairs_i, pairs_j, desired, attract, comm, obs_p, fp, ip,
                            grad, active, grad_o, b, dist, dist_o)
    _obstacle_velocity_kernel(grad, grad_o, b, obs_v, dist_o, fp, ip, v_hat)
    alpha2, raw = fp[_F_ALPHA2], ip[_I_RAW] != 0
    k = _filter_gain(fp[_F_LAMBDA], dt_s)
    for a in range(p.shape[0]):
        for c in range(3):
            vh = _virtual_velocity1(grad[a, c], v_hat[a, c], alpha2)
            v_hat[a, c] = vh
            if raw:
                ref = vh
                h_next[a, c] = vh
            else:
                ref = h[a, c]
                if np.isnan(ref):       # a NaN filter state starts (13) at its input
                    ref = vh
                h_next[a, c] = _filter1(ref, vh, k)            # (13)
            sv = _sliding1(v[a, c], ref)
            if has_override and not np.isnan(s_override[a, c]):
                sv = s_override[a, c]
            s[a, c] = sv
    _position_control_kernel(s, v, grad, active, pairs_i, pairs_j, drag, fp, u)


# --- public wrappers ----------------------------------------------------------------------------
def _field_arrays(n, e, m):
    return (np.empty((n, 3)), np.empty(e, np.bool_), np.empty((n, m, 3)), np.empty((n, m), np.bool_),
            np.empty(e), np.empty((n, m)))


_NO_COMM = np.zeros(0)     # the kernels' "one Delta for every pair"


def _edge_args(pairs_i, pairs_j, desired_m, attract, comm_radius_m=None):
    e = len(pairs_i)
    comm = _NO_COMM if comm_radius_m is None else _as(comm_radius_m, np.float64, (e,))
    return (_as(pairs_i, np.int64, (e,)), _as(pairs_j, np.int64, (e,)),
            _as(desired_m, np.float64, (e,)), _as(attract, np.bool_, (e,)), comm)


def potential_field(p_enu_m, pairs_i, pairs_j, desired_m, attract, obs_p_enu_m,
                    gains: ControlGains, geom: Geometry, comm_radius_m=None) -> PotentialField:
    """grad_{p_i} P of (10) with a_ij from (6) and b_ik from (7).

    ``desired_m`` and ``attract`` are per listed pair: d_ij and the branch of
    P^f_ij fixed by the initial distance (True: (37) repulsive/attractive).
    ``comm_radius_m`` (E,) is each pair's Delta_ij = min(Delta_i, Delta_j) of a mixed
    fleet (None: ``geom.comm_radius_m`` for every pair).
    With ``inner_band == "hold_max"`` a pair or obstacle closer than
    delta + eps keeps the force it had at delta + eps instead of switching
    off as (6)/(7) print (see docs/paper-mapping.md).
    """
    p = np.asarray(p_enu_m, dtype=np.float64)
    n = p.shape[0]
    obs = np.asarray(obs_p_enu_m, dtype=np.float64).reshape(-1, 3)
    fp, ip = kernel_params(gains, geom)
    out = _field_arrays(n, len(pairs_i), obs.shape[0])
    _potential_field_kernel(_as(p, np.float64, (n, 3)),
                            *_edge_args(pairs_i, pairs_j, desired_m, attract, comm_radius_m),
                            _as(obs, np.float64, obs.shape), fp, ip, *out)
    return PotentialField(*out)


def obstacle_velocity_term(field: PotentialField, obs_v_enu_mps, gains: ControlGains,
                           geom: Geometry | None = None):
    """sum_k b_ik w_ik of (9) with w_ik of (11).

    ``printed``: w_ik,q = (grad P^o_ik)_q v^o_q / (grad P^o_ik)_q, i.e. the
    obstacle's velocity in every axis where the obstacle gradient is non-zero
    (beyond the Remark 4 guard nu).
    ``proof``: the denominator is (grad_{p_i} P)_q, the form that makes (23)
    hold; guarded by nu as Remark 4 suggests.
    ``fade``: the printed form scaled by (d_o - x)/(d_o - delta_o) in [0, 1], so it
    fades out toward d_o as the c1 force does (needs ``geom``; docs/paper-mapping.md).
    """
    if gains.w_form == "fade" and geom is None:
        raise ValueError("w_form 'fade' needs the geometry (delta_o, d_o)")
    g_o = field.obstacle_grad_n
    n, m = g_o.shape[0], g_o.shape[1]
    v_o = _as(np.asarray(obs_v_enu_mps, dtype=np.float64).reshape(-1, 3), np.float64, (m, 3))
    fp = np.zeros(_F_D_O + 1)
    fp[_F_NU] = gains.nu
    if geom is not None:
        fp[_F_DELTA_O], fp[_F_D_O] = geom.obstacle_min_separation_m, geom.obstacle_active_m
    ip = np.zeros(_I_FADE + 1, np.int64)
    ip[_I_PROOF] = gains.w_form == "proof"
    ip[_I_FADE] = gains.w_form == "fade"
    out = np.empty((n, 3))
    _obstacle_velocity_kernel(_as(field.grad_n, np.float64, (n, 3)), _as(g_o, np.float64, (n, m, 3)),
                              _as(field.obstacle_active, np.bool_, (n, m)), v_o,
                              _as(field.obstacle_dist_m, np.float64, (n, m)), fp, ip, out)
    return out


@numba.njit(cache=True)
def _elementwise_batch(which, x, y, c, out):
    for e in range(x.shape[0]):
        if which == 0:
            out[e] = _virtual_velocity1(x[e], y[e], c)
        elif which == 1:
            out[e] = _sliding1(x[e], y[e])
        elif which == 2:
            out[e] = _filter1(x[e], y[e], c)
        else:
            out[e] = _switch1(x[e], c)


def _elementwise(which, x, y, c):
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    shape = np.broadcast_shapes(x.shape, y.shape)
    m = int(np.prod(shape, dtype=np.int64))
    out = np.empty(m)
    _elementwise_batch(which, _as(np.broadcast_to(x, shape).reshape(m), np.float64, (m,)),
                       _as(np.broadcast_to(y, shape).reshape(m), np.float64, (m,)), float(c), out)
    return out.reshape(shape)


def virtual_velocity(field: PotentialField, obs_v_enu_mps, gains: ControlGains,
                     geom: Geometry | None = None):
    """v_hat_i of (9): -grad_{p_i} P + alpha2 sum_k b_ik w_ik."""
    return _elementwise(0, field.grad_n, obstacle_velocity_term(field, obs_v_enu_mps, gains, geom),
                        gains.alpha2)


def filter_step(h, v_hat, lambda_s: float, dt_s: float):
    """One exact zero-order-hold step of the low-pass filter (13): lambda h' = -h + v_hat."""
    return _elementwise(2, h, v_hat, _filter_gain(float(lambda_s), float(dt_s)))


def sliding_variable(v_enu_mps, reference_mps):
    """s_i of (8): p_dot_i minus the reference velocity (v_hat_i or its filtered h_i)."""
    return _elementwise(1, v_enu_mps, reference_mps, 0.0)


def switching_term(s, boundary_layer_mps: float):
    """sgn(s_i) of (12), or the saturation s/phi inside a boundary layer phi > 0."""
    return _elementwise(3, s, 0.0, boundary_layer_mps)


def position_control(s, v_enu_mps, field: PotentialField, pairs_i, pairs_j,
                     drag_nspm, gains: ControlGains):
    """Virtual input u_i of (12).

    u_i = -alpha3 sum_j a_ij (s_i - s_j) - alpha4 s_i - beta sgn(s_i)
          - grad_{p_i} P + D_i p_dot_i
    """
    s = np.asarray(s, dtype=np.float64)
    n, e = s.shape[0], len(pairs_i)
    fp = np.zeros(_F_D_O + 1)
    fp[[_F_ALPHA3, _F_ALPHA4, _F_BETA, _F_PHI]] = (gains.alpha3, gains.alpha4, gains.beta_n,
                                                   gains.boundary_layer_mps)
    out = np.empty((n, 3))
    _position_control_kernel(_as(s, np.float64, (n, 3)), _as(v_enu_mps, np.float64, (n, 3)),
                             _as(field.grad_n, np.float64, (n, 3)),
                             _as(field.pair_active, np.bool_, (e,)),
                             _as(pairs_i, np.int64, (e,)), _as(pairs_j, np.int64, (e,)),
                             _as(drag_nspm, np.float64, (n, 3)), fp, out)
    return out


def control_step(p_enu_m, v_enu_mps, h_mps, obs_p_enu_m, obs_v_enu_mps, pairs_i, pairs_j,
                 desired_m, attract, drag_nspm, dt_s, gains: ControlGains, geom: Geometry,
                 s_override=None, comm_radius_m=None) -> ControlOutput:
    """(9) -> (13) -> (8) -> (12) for every listed vehicle.

    ``h_mps`` is the filter state of (13); ``None`` (or NaN rows) starts the
    filter at its input, h = v_hat. ``s_override`` (N,3) with NaN rows where
    the local value is to be used: an agent passes its neighbours' reported
    s_j there. ``comm_radius_m`` (E,): each pair's Delta_ij (None: the one Delta).
    """
    p = np.asarray(p_enu_m, dtype=np.float64)
    n = p.shape[0]
    obs_p = np.asarray(obs_p_enu_m, dtype=np.float64).reshape(-1, 3)
    m = obs_p.shape[0]
    obs_v = np.asarray(obs_v_enu_mps, dtype=np.float64).reshape(-1, 3)
    fp, ip = kernel_params(gains, geom)
    if h_mps is None:
        h_mps = np.full((n, 3), np.nan)
    has_override = s_override is not None
    s_given = _as(s_override if has_override else 0.0, np.float64, (n, 3))
    u, s, h_next, v_hat = (np.empty((n, 3)) for _ in range(4))
    field = _field_arrays(n, len(pairs_i), m)
    control_step_kernel(_as(p, np.float64, (n, 3)), _as(v_enu_mps, np.float64, (n, 3)),
                        _as(h_mps, np.float64, (n, 3)), _as(obs_p, np.float64, (m, 3)),
                        _as(obs_v, np.float64, (m, 3)),
                        *_edge_args(pairs_i, pairs_j, desired_m, attract, comm_radius_m),
                        _as(drag_nspm, np.float64, (n, 3)), float(dt_s), fp, ip,
                        has_override, s_given, u, s, h_next, v_hat, *field)
    return ControlOutput(u, s, h_next, v_hat, PotentialField(*field))
