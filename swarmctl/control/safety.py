"""Safety layer between (12) and (27): barrier constraints with braking built in.

Theorem 1 needs unbounded force: with thrust and tilt limits the potentials of
(10) can demand more than the airframe gives, the vehicles overshoot and an
initial edge stretches past Delta or a fast obstacle gets through. This layer
keeps, whenever it is physically possible with the airframe's envelope and the
current velocities,

* every initial edge shorter than R_c = Delta - eps - margin (objective 1),
* every pair farther apart than D_s = delta + eps + margin (objective 2),
* every obstacle farther than D_o = delta_o + eps + margin (objective 3),
* every vehicle above its floor (home + mission.min_height_m, + margin),
* every vehicle below its ceiling (home + mission.max_height_m, - margin), if set,
* every vehicle inside the geofence (mission.fence: a vertical cylinder, - margin), if set,

by editing u_i of (12) as little as possible: per vehicle,

    min |u - u_nom|^2  s.t.  g_k . u <= c_k  (barriers),  u in the envelope,

a 3-variable QP solved by Hildreth's dual coordinate ascent. The barriers are
those of Wang, Ames and Egerstedt (safety barrier certificates under
acceleration bounds, arXiv 1609.00651; with connectivity, arXiv 1608.06887):
for a pair braking at alpha_i + alpha_j along their line,

    separation    h = sqrt(2 A (d - D_s)) + d'        (brake before D_s)
    connectivity  h = sqrt(2 A (R_c - d)) - d'        (brake before R_c)

and dh/dt >= -gamma h, split between the two vehicles in proportion to their
braking capacity (each uses only what it hears: the other's position and
velocity). An obstacle cannot be braked, so for it the layer takes the better
of two escapes: braking along the line (A = alpha_i) or side-stepping: with the
relative velocity w = v_i - v_o held, the straight line passes at miss distance
m after tau = -r.w/|w|^2, and a side push at k alpha_i adds k alpha_i tau^2 / 2:

    side-step     h = m + k alpha_i tau^2 / 2 - D_o     (k = SIDE_STEP_SHARE)

A push at the full alpha_i does not lower it while |w|^2 >= alpha_i m k/(1 - k),
so the vehicle can hold it with authority to spare. Near the floor an obstacle
above cannot be braked away from (that means descending), and the side-step is
judged as if the vehicle's descent had stopped; under a ceiling, mirrored: braking
away from an obstacle below is not an option, the side-step is judged as if the
climb had stopped and a dead-ahead escape goes sideways, not up. The floor itself uses
h = sqrt(2 alpha_up (z - z_floor - margin)) + v_z, the ceiling its mirror
h = sqrt(2 alpha (z_ceil - margin - z)) - v_z (alpha: the vehicle's braking, which
the envelope gives downward too). The geofence is the connectivity barrier to a fixed
point, the cylinder's axis, on horizontal distance: h = sqrt(2 alpha (R - margin - rho))
- rho'.

The envelope is the one :func:`swarmctl.control.thrust.saturate` clips to,
inscribed by a polyhedron (F_z in [T_min, T_max cos(tilt_max)], a 12-gon inside
the tilt cone), so a solution passes the later saturation unchanged. alpha_i is
``brake_fraction`` of the largest acceleration the envelope gives in every
direction, so each barrier alone stays feasible. Where the constraints together
are infeasible the connectivity rows are dropped first (a lost link is
recoverable, a collision is not), then the ceiling and fence rows (a climb above the
ceiling or a step out of the fence is recoverable, the ground and a collision are not);
see docs/paper-mapping.md for the argument
and its limits.

Pure: numba kernels over the edge list like :mod:`swarmctl.control.position`;
``safety_filter`` is the one entry point for ``swarmctl sim`` and every agent.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .safety_obstacle import (SIDE_STEP_SHARE, SLOW_BAND_M, _obstacle_row,  # noqa: F401
                              _side_step1, _side_step_h)
from .thrust import G_MPS2

_POLY = 12                      # sides of the polygon inscribed in the tilt cone
_ENV_ROWS = _POLY + 2
_SWEEPS = 400
_TOL_N = 1e-7                   # constraint tolerance of the QP (newtons)


@dataclass(frozen=True)
class SafetyParams:
    """Radii and gains of the barriers (metres, 1/s, seconds)."""

    comm_limit_m: float          # R_c: initial edges stay shorter
    separation_m: float          # D_s: pairs stay farther
    obstacle_clearance_m: float  # D_o: obstacles stay farther
    gamma_ps: float = 1.0        # class-K gain of dh/dt >= -gamma h
    brake_fraction: float = 0.7  # share of the envelope's omnidirectional acceleration assumed
    lookahead_s: float = 0.1     # barriers evaluated at p + v * lookahead (attitude lag, bus delay)
    obstacle_range_m: float = np.inf   # obstacles beyond are not heard
    hear_range_m: float = np.inf       # listed pairs farther apart are not heard (Delta)
    floor_margin_m: float = 0.0        # the floor barrier sits this far above the floor
    # level flight (formation.plane: horizontal): the obstacle barriers on horizontal distance
    # and velocity, never moving a vehicle vertically (the altitude law holds z); a horizontal
    # clearance > D_o implies the 3-D one (docs/paper-mapping.md item 27)
    horizontal_obstacles: bool = False
    # mission.fence: the vertical cylinder every vehicle stays inside (swarm frame, E, N;
    # radius inf: none), its barrier floor_margin_m inside the radius
    fence_centre_m: tuple = (0.0, 0.0)
    fence_radius_m: float = np.inf


@dataclass(frozen=True)
class SafetyResult:
    u_n: np.ndarray            # (n, 3) filtered virtual input
    active: np.ndarray         # (n,) bool: the filter changed u
    infeasible: np.ndarray     # (n,) int: 0 ok, 1 connectivity rows dropped, 2 still infeasible
    floor_margin_m: np.ndarray  # (n,) height above the floor (inf without one)
    ceiling_margin_m: np.ndarray | None = None  # (n,) height below the ceiling (inf: none)


def envelope_accel_mps2(mass_kg, thrust_min_n, thrust_max_n, tilt_max_rad):
    """Largest acceleration (m/s^2) the inscribed envelope allows in every direction
    from hover, and the largest upward one. Arrays or scalars."""
    m = np.asarray(mass_kg, float)
    w = m * G_MPS2
    tilt = np.asarray(tilt_max_rad, float)
    side = w * np.sin(tilt) * np.cos(np.pi / _POLY)
    up = np.asarray(thrust_max_n, float) * np.cos(tilt) - w
    down = w - np.asarray(thrust_min_n, float)
    return np.minimum(np.minimum(side, up), down) / m, up / m


# --- scalar pieces ----------------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _push_row(g, c, k, gx, gy, gz, cv):
    g[k, 0], g[k, 1], g[k, 2] = gx, gy, gz
    c[k] = cv
    return k + 1


@numba.njit(cache=True, error_model="numpy")
def _hildreth(u0, g, c, k, lam, out):
    """min |u - u0|^2 s.t. g[:k] u <= c[:k], by dual coordinate ascent; returns the worst
    remaining violation (<= tolerance: solved). It stops once u is feasible *and* every row
    with a multiplier is tight (complementary slackness): feasible alone can be a sweep
    early, with a row that a later one already satisfied still pushing u (not the closest)."""
    out[0], out[1], out[2] = u0[0], u0[1], u0[2]
    for r in range(k):
        lam[r] = 0.0
    worst = 0.0
    for sweep in range(_SWEEPS):
        worst = 0.0
        for r in range(k):
            gg = g[r, 0] * g[r, 0] + g[r, 1] * g[r, 1] + g[r, 2] * g[r, 2]
            if gg <= 0.0:
                continue
            viol = g[r, 0] * out[0] + g[r, 1] * out[1] + g[r, 2] * out[2] - c[r]
            new = max(0.0, lam[r] + viol / gg)
            dl = new - lam[r]
            if dl != 0.0:
                out[0] -= g[r, 0] * dl
                out[1] -= g[r, 1] * dl
                out[2] -= g[r, 2] * dl
                lam[r] = new
        slack = 0.0
        for r in range(k):
            viol = g[r, 0] * out[0] + g[r, 1] * out[1] + g[r, 2] * out[2] - c[r]
            if viol > worst:
                worst = viol
            if lam[r] > 0.0 and -viol > slack:
                slack = -viol
        if worst <= _TOL_N and slack <= _TOL_N:
            break
    return worst


@numba.njit(cache=True, error_model="numpy")
def _pair_row(rp0, rp1, rp2, dv0, dv1, dv2, limit, a_sum, share, alpha, gamma, mass, drag,
              v, connect):
    """One vehicle's share of a pair barrier as g . u <= c (see module doc).

    ``connect``: connectivity (stay below ``limit``), else separation (stay above).
    """
    d = max(np.sqrt(rp0 * rp0 + rp1 * rp1 + rp2 * rp2), 1e-9)
    n0, n1, n2 = rp0 / d, rp1 / d, rp2 / d
    dd = n0 * dv0 + n1 * dv1 + n2 * dv2                       # d'
    q = max(dv0 * dv0 + dv1 * dv1 + dv2 * dv2 - dd * dd, 0.0) / d   # d'' without accelerations
    gap = (limit - d) if connect else (d - limit)
    root = np.sqrt(2.0 * a_sum * max(gap, 1e-4))
    drag_n = n0 * drag[0] * v[0] + n1 * drag[1] * v[1] + n2 * drag[2] * v[2]
    if connect:
        h = root - dd
        # n . (a_i - a_j) <= gamma h - A d'/root - q; vehicle i's share, never below its brake
        need = max(share * (gamma * h - a_sum * dd / root - q), -alpha)
        return n0, n1, n2, mass * need + drag_n
    h = root + dd
    need = min(share * (-gamma * h - a_sum * dd / root - q), alpha)
    return -n0, -n1, -n2, -(mass * need + drag_n)


@numba.njit(cache=True, error_model="numpy")
def safety_kernel(n_solve, p, v, u_nom, mass, drag, t_min, t_max, tilt, alpha, alpha_up,
                  pairs_i, pairs_j, attract, comm, obs_p, obs_v, floor_z, ceiling_z, sp,
                  u_out, active, infeasible, floor_margin, ceiling_margin, f_dist, look_rows):
    """The filtered u for the first ``n_solve`` rows (vehicles) of ``p``.

    ``floor_z`` / ``ceiling_z`` (n,): each vehicle's floor and ceiling in the swarm frame
    (NaN: none); ``infeasible`` 0 solved, 1 connectivity rows dropped, 3 the ceiling row
    dropped too, 2 still infeasible.

    ``f_dist`` (n,3) or (0,3): a known disturbance force m d_hat on each vehicle (item 32);
    the barriers then judge the acceleration (u - D v + f)/m, the envelope still u.
    ``look_rows`` (n_solve,): each solved vehicle's lookahead (its actuation lag plus the
    link's latency, docs/paper-mapping.md item 31), or empty (``sp``'s one lookahead).

    ``comm`` (E,): each pair's Delta_ij = min(Delta_i, Delta_j) of a mixed fleet, or empty
    (the one Delta). Per pair, the pair is heard within Delta_ij and its connectivity
    barrier sits the same slack (eps + margin = hear_range - comm_limit) below Delta_ij.
    """
    r_c, d_s, d_o, gamma, look0, o_range, hear = sp[0], sp[1], sp[2], sp[3], sp[4], sp[5], sp[6]
    floor_gap = sp[7]
    flat = sp[8] > 0.5      # level flight: obstacle rows in the horizontal plane (item 27)
    fence_x, fence_y, fence_r = sp[9], sp[10], sp[11]
    n, m_obs, e_n = p.shape[0], obs_p.shape[0], pairs_i.shape[0]
    per_pair = comm.shape[0] > 0
    slack = hear - r_c
    deg = np.zeros(n, np.int64)
    heard = np.zeros(e_n, np.bool_)
    for e in range(e_n):
        i, j = pairs_i[e], pairs_j[e]
        r0, r1, r2 = p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], p[i, 2] - p[j, 2]
        hear_e = comm[e] if per_pair else hear
        heard[e] = r0 * r0 + r1 * r1 + r2 * r2 < hear_e * hear_e
        if heard[e]:
            deg[i] += 2
            deg[j] += 2
    max_rows = 0
    for a in range(n_solve):
        max_rows = max(max_rows, deg[a])
    max_rows += m_obs + 3 + _ENV_ROWS
    g = np.empty((max_rows, 3))
    c = np.empty(max_rows)
    lam = np.empty(max_rows)
    sol = np.empty(3)
    u0 = np.empty(3)
    for a in range(n_solve):
        mass_a = mass[a]
        dr = drag[a]
        look = look_rows[a] if look_rows.shape[0] > 0 else look0
        pa0, pa1, pa2 = p[a, 0] + look * v[a, 0], p[a, 1] + look * v[a, 1], p[a, 2] + look * v[a, 2]
        k = 0
        # connectivity rows first (they are the ones dropped when infeasible), then separation
        n_connect = 0
        n_ceiling = 0
        for stage in range(2):
            connect = stage == 0
            for e in range(e_n):
                i, j = pairs_i[e], pairs_j[e]
                if (i != a and j != a) or not heard[e] or (connect and not attract[e]):
                    continue
                o = j if i == a else i
                rp0 = pa0 - (p[o, 0] + look * v[o, 0])
                rp1 = pa1 - (p[o, 1] + look * v[o, 1])
                rp2 = pa2 - (p[o, 2] + look * v[o, 2])
                a_sum = alpha[a] + alpha[o]
                limit = d_s
                if connect:
                    limit = comm[e] - slack if per_pair else r_c
                gx, gy, gz, cv = _pair_row(rp0, rp1, rp2, v[a, 0] - v[o, 0], v[a, 1] - v[o, 1],
                                           v[a, 2] - v[o, 2], limit, a_sum,
                                           alpha[a] / a_sum, alpha[a], gamma, mass_a, dr, v[a],
                                           connect)
                k = _push_row(g, c, k, gx, gy, gz, cv)
            if connect:
                n_connect = k
                # the ceiling row, mirror of the floor's: h = sqrt(2 alpha x) - v_z,
                # x = z_ceil - margin - z, dh/dt >= -gamma h  <=>
                # a_z <= gamma h - alpha v_z / sqrt(2 alpha x), never below -alpha
                cz = ceiling_z[a]
                ceiling_margin[a] = np.inf
                if np.isfinite(cz):
                    ceiling_margin[a] = cz - p[a, 2]
                    ad = alpha[a]
                    root = np.sqrt(2.0 * ad * max(cz - floor_gap - pa2, 1e-4))
                    need = max(gamma * (root - v[a, 2]) - ad * v[a, 2] / root, -ad)
                    k = _push_row(g, c, k, 0.0, 0.0, 1.0, mass_a * need + dr[2] * v[a, 2])
                if np.isfinite(fence_r):
                    # the fence row: the connectivity barrier of a pair whose other end is
                    # the fixed centre, in the horizontal plane (item 35)
                    gx, gy, gz, cv = _pair_row(pa0 - fence_x, pa1 - fence_y, 0.0, v[a, 0],
                                               v[a, 1], 0.0, fence_r - floor_gap, alpha[a],
                                               1.0, alpha[a], gamma, mass_a, dr, v[a], True)
                    k = _push_row(g, c, k, gx, gy, gz, cv)
                n_ceiling = k
        room = pa2 - floor_z[a] - floor_gap if np.isfinite(floor_z[a]) else np.inf
        room_up = ceiling_z[a] - floor_gap - pa2 if np.isfinite(ceiling_z[a]) else np.inf
        for ob in range(m_obs):
            r0 = pa0 - (obs_p[ob, 0] + look * obs_v[ob, 0])
            r1 = pa1 - (obs_p[ob, 1] + look * obs_v[ob, 1])
            r2 = pa2 - (obs_p[ob, 2] + look * obs_v[ob, 2])
            if r0 * r0 + r1 * r1 + r2 * r2 > o_range * o_range:
                continue
            w2 = v[a, 2] - obs_v[ob, 2]
            room_o, room_up_o = room, room_up
            if flat:        # horizontal distance <= 3-D distance: D_o kept in the plane
                r2, w2, room_o, room_up_o = 0.0, 0.0, np.inf, np.inf   # holds it in 3-D;
            gx, gy, gz, cv = _obstacle_row(r0, r1, r2, v[a, 0] - obs_v[ob, 0],  # z: altitude law
                                           v[a, 1] - obs_v[ob, 1], w2,
                                           d_o, alpha[a], gamma, mass_a, dr, v[a], room_o, flat,
                                           room_up_o)
            k = _push_row(g, c, k, gx, gy, gz, cv)
        fz = floor_z[a]
        floor_margin[a] = np.inf
        if np.isfinite(fz):
            floor_margin[a] = p[a, 2] - fz
            x = pa2 - fz - floor_gap
            au = alpha_up[a]
            root = np.sqrt(2.0 * au * max(x, 1e-4))
            need = min(-gamma * (root + v[a, 2]) - au * v[a, 2] / root, au)
            k = _push_row(g, c, k, 0.0, 0.0, -1.0, -(mass_a * need + dr[2] * v[a, 2]))
        n_barrier = k
        if f_dist.shape[0] > 0:     # g . (u + f) <= c  <=>  g . u <= c - g . f
            for r in range(n_barrier):
                c[r] -= g[r, 0] * f_dist[a, 0] + g[r, 1] * f_dist[a, 1] + g[r, 2] * f_dist[a, 2]
        u0[0], u0[1], u0[2] = u_nom[a, 0], u_nom[a, 1], u_nom[a, 2]
        ok = True
        for r in range(n_barrier):
            if g[r, 0] * u0[0] + g[r, 1] * u0[1] + g[r, 2] * u0[2] > c[r] + _TOL_N:
                ok = False
                break
        infeasible[a] = 0
        active[a] = not ok
        if ok:
            u_out[a, 0], u_out[a, 1], u_out[a, 2] = u0[0], u0[1], u0[2]
            continue
        # the envelope as half-spaces in u (F = u + m g e3)
        w = mass_a * G_MPS2
        tt = np.tan(tilt[a]) * np.cos(np.pi / _POLY)
        k = _push_row(g, c, k, 0.0, 0.0, -1.0, w - t_min[a])
        k = _push_row(g, c, k, 0.0, 0.0, 1.0, t_max[a] * np.cos(tilt[a]) - w)
        for s in range(_POLY):
            th = 2.0 * np.pi * s / _POLY
            k = _push_row(g, c, k, np.cos(th), np.sin(th), -tt, tt * w)
        worst = _hildreth(u0, g, c, k, lam, sol)
        if worst > 1e-4 and n_connect > 0:
            infeasible[a] = 1
            worst = _hildreth(u0, g[n_connect:k], c[n_connect:k], k - n_connect, lam, sol)
        if worst > 1e-4 and n_ceiling > n_connect:
            infeasible[a] = 3       # the ceiling and fence give way before floor and obstacles
            worst = _hildreth(u0, g[n_ceiling:k], c[n_ceiling:k], k - n_ceiling, lam, sol)
        if worst > 1e-4:
            infeasible[a] = 2
        u_out[a, 0], u_out[a, 1], u_out[a, 2] = sol[0], sol[1], sol[2]


def safety_kernel_params(params: SafetyParams) -> np.ndarray:
    """The parameters as ``safety_kernel`` takes them."""
    return np.array([params.comm_limit_m, params.separation_m, params.obstacle_clearance_m,
                     params.gamma_ps, params.lookahead_s, params.obstacle_range_m,
                     params.hear_range_m, params.floor_margin_m,
                     1.0 if params.horizontal_obstacles else 0.0, float(params.fence_centre_m[0]),
                     float(params.fence_centre_m[1]), float(params.fence_radius_m)], np.float64)


def safety_filter(p_enu_m, v_enu_mps, u_nom_n, pairs_i, pairs_j, attract, obs_p_enu_m,
                  obs_v_enu_mps, floor_z_m, mass_kg, drag_nspm, thrust_min_n, thrust_max_n,
                  tilt_max_rad, params: SafetyParams, n_solve: int | None = None,
                  brake_mps2=None, comm_radius_m=None, disturbance_n=None,
                  lookahead_s=None, ceiling_z_m=None) -> SafetyResult:
    """Filter u of (12) for the first ``n_solve`` vehicles (all by default).

    ``pairs_i/j`` list the pairs each vehicle hears (an agent: ego 0 with each
    heard neighbour); ``attract`` marks the initial edges (connectivity rows).
    ``floor_z_m`` (n,) is each vehicle's floor in the swarm frame (NaN: none).
    Per-vehicle arrays: ``mass_kg``, ``thrust_*_n``, ``tilt_max_rad`` (n,), ``drag_nspm`` (n,3).
    ``brake_mps2``: (alpha (n,), alpha_up (n,)) if already known.
    ``comm_radius_m`` (E,): each pair's Delta_ij of a mixed fleet (None: the one Delta,
    ``params.hear_range_m``, which must then be finite).
    ``disturbance_n`` (n,3): the disturbance observer's force m d_hat on each vehicle (None:
    none), which the barriers' acceleration model then includes.
    ``lookahead_s`` (n_solve,) or scalar: each solved vehicle's lookahead (None:
    ``params.lookahead_s``), its identified actuation lag plus latency.
    ``ceiling_z_m`` (n,) or scalar: each vehicle's ceiling in the swarm frame (None or NaN:
    none), kept ``params.floor_margin_m`` below like the floor above.
    """
    p = np.ascontiguousarray(p_enu_m, dtype=np.float64)
    n = p.shape[0]
    n_solve = n if n_solve is None else int(n_solve)

    def vec(x):
        if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,) \
                and x.flags.c_contiguous:
            return x
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, np.float64), (n,)))
    mass, t_min, t_max, tilt = vec(mass_kg), vec(thrust_min_n), vec(thrust_max_n), vec(tilt_max_rad)
    if brake_mps2 is None:
        omni, up = envelope_accel_mps2(mass, t_min, t_max, tilt)
        alpha, alpha_up = params.brake_fraction * omni, params.brake_fraction * up
    else:
        alpha, alpha_up = (vec(x) for x in brake_mps2)
    obs_p = np.ascontiguousarray(np.asarray(obs_p_enu_m, np.float64).reshape(-1, 3))
    obs_v = np.ascontiguousarray(np.asarray(obs_v_enu_mps, np.float64).reshape(-1, 3))
    sp = safety_kernel_params(params)
    e = len(pairs_i)
    if comm_radius_m is None:
        comm = np.zeros(0)
    else:
        if not np.isfinite(params.hear_range_m):
            raise ValueError("per-pair comm_radius_m needs a finite hear_range_m (Delta)")
        comm = np.ascontiguousarray(np.broadcast_to(np.asarray(comm_radius_m, np.float64), (e,)))
    u_out = np.empty((n_solve, 3))
    active = np.zeros(n_solve, np.bool_)
    infeasible = np.zeros(n_solve, np.int64)
    floor_margin = np.empty(n_solve)
    ceiling_margin = np.empty(n_solve)
    safety_kernel(n_solve, p, np.ascontiguousarray(v_enu_mps, dtype=np.float64),
                  np.ascontiguousarray(u_nom_n, dtype=np.float64), mass,
                  np.ascontiguousarray(np.broadcast_to(np.asarray(drag_nspm, np.float64), (n, 3))),
                  t_min, t_max, tilt, alpha, alpha_up,
                  np.ascontiguousarray(pairs_i, dtype=np.int64),
                  np.ascontiguousarray(pairs_j, dtype=np.int64),
                  np.ascontiguousarray(attract, dtype=np.bool_), comm, obs_p, obs_v,
                  vec(floor_z_m), vec(np.nan if ceiling_z_m is None else ceiling_z_m), sp,
                  u_out, active, infeasible, floor_margin, ceiling_margin,
                  np.zeros((0, 3)) if disturbance_n is None else
                  np.ascontiguousarray(np.broadcast_to(np.asarray(disturbance_n, np.float64),
                                                       (n, 3))),
                  np.zeros(0) if lookahead_s is None else np.ascontiguousarray(
                      np.broadcast_to(np.asarray(lookahead_s, np.float64), (n_solve,))))
    return SafetyResult(u_out, active, infeasible, floor_margin, ceiling_margin)


_NO_PAIRS = np.zeros(0, np.int64)
_NO_OBSTACLES = np.zeros((0, 3))


def floor_ceiling_filter(p_enu_m, v_enu_mps, u_nom_n, floor_z_m, mass_kg, drag_nspm,
                         thrust_min_n, thrust_max_n, tilt_max_rad, params: SafetyParams,
                         brake_mps2, lookahead_s=None, ceiling_z_m=None) -> SafetyResult:
    """The floor and ceiling rows of the layer alone, for every row (vehicle) on its own:
    no pair, connectivity or obstacle row (docs/paper-mapping.md item 38: the paper's
    law flown by an agent, ``controller.safety.mode: paper``, still keeps its height band).
    ``params``: the layer's gains, margin and lookahead (its radii are not used)."""
    p = np.ascontiguousarray(p_enu_m, dtype=np.float64)
    return safety_filter(p, v_enu_mps, u_nom_n, _NO_PAIRS, _NO_PAIRS, np.zeros(0, np.bool_),
                         _NO_OBSTACLES, _NO_OBSTACLES, floor_z_m, mass_kg, drag_nspm,
                         thrust_min_n, thrust_max_n, tilt_max_rad, params,
                         brake_mps2=brake_mps2, lookahead_s=lookahead_s,
                         ceiling_z_m=ceiling_z_m)
