"""Recording -> summary dict / summary.json (schema ``swarmctl.summary/1``).

The numbers are the ones the paper reads off its figures: pair distances vs the
band (delta_ij + eps, Delta - eps) of eq (6) (Figs 6/7), UAV-obstacle distances vs
delta^o of eq (7) (Figs 10-13), and the four objectives of Theorem 1.
All pair distances are computed vectorised and chunked over time so N = 1000
(~5e5 pairs) stays within memory; separation candidates for large N come from a
KD-tree per sample, then are measured exactly.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..domain.mission import arrival_tolerance_m
from .recording import (
    Recording,
    edge_indices,
    pair_distances_m,
    pair_indices,
    pair_key,
    pair_scope,
)

SCHEMA = "swarmctl.summary/1"
MAX_ALL_PAIRS_N = 50  # `pairs` lists all i<j pairs up to this N, else initial edges only
DENSE_SEPARATION_MAX_N = 200  # above this, separation candidates via cKDTree per sample
CHUNK_ELEMS = 4_000_000  # (time x pair) elements per vectorised chunk
MAX_VIOLATIONS = 1000  # per kind; the remainder is counted in `violations_truncated`
LAMBDA2_CONNECTED_TOL = 1e-9  # lambda2 > tol  <=>  graph connected (Lemma 1 / Fiedler)
FORMATION_REL_TOL = 0.05  # Theorem 1 (4): |d_final - d_ij| <= tol * d_ij
REST_SPEED_TOL_MPS = 0.1  # Theorem 1 (4): ||v_i(t_f)|| <= tol
FLOOR_TOL_M = 0.0         # the floor is kept while every height above home stays > min_height_m
# (the ceiling likewise while every one stays < max_height_m)


# ------------------------------------------------------------------------ kernels
def pair_stats(p_enu_m: np.ndarray, ii: np.ndarray, jj: np.ndarray, lost_at_m: float | None = None,
               chunk_elems: int = CHUNK_ELEMS) -> dict[str, np.ndarray]:
    """Initial / min / max / final distance and argmin per pair, chunked over time.

    If ``lost_at_m`` is given also returns ``first_ge`` (T-index of the first sample
    with distance >= lost_at_m, -1 if never): the band edge Delta - eps of (6)."""
    T, P = p_enu_m.shape[0], ii.size
    out = {k: np.full(P, np.nan) for k in ("initial_m", "min_m", "max_m", "final_m")}
    out["argmin"] = np.zeros(P, dtype=np.intp)
    out["first_ge"] = np.full(P, -1, dtype=np.intp)
    if P == 0:
        return out
    step = max(1, chunk_elems // max(P, 1))
    mn, mx = np.full(P, np.inf), np.full(P, -np.inf)
    for t0 in range(0, T, step):
        d = pair_distances_m(p_enu_m[t0:t0 + step], ii, jj)
        dn = np.where(np.isnan(d), np.inf, d)
        k = np.argmin(dn, axis=0)
        cmin = dn[k, np.arange(P)]
        better = cmin < mn
        out["argmin"][better] = t0 + k[better]
        mn = np.minimum(mn, cmin)
        mx = np.maximum(mx, np.nanmax(np.where(np.isnan(d), -np.inf, d), axis=0))
        if lost_at_m is not None:
            hit = d >= lost_at_m
            new = (out["first_ge"] < 0) & hit.any(axis=0)
            out["first_ge"][new] = t0 + np.argmax(hit[:, new], axis=0)
    d0 = pair_distances_m(p_enu_m[:1], ii, jj)[0]
    d1 = pair_distances_m(p_enu_m[-1:], ii, jj)[0]
    out.update(initial_m=d0, final_m=d1, min_m=np.where(np.isinf(mn), np.nan, mn),
               max_m=np.where(np.isinf(mx), np.nan, mx))
    return out


def close_pair_candidates(p_enu_m: np.ndarray, radius_m: float, dense_max_n: int = DENSE_SEPARATION_MAX_N,
                          chunk_elems: int = CHUNK_ELEMS) -> tuple[np.ndarray, np.ndarray]:
    """Column pairs (i<j) whose distance is <= radius_m at some sample.

    Dense chunked min over all pairs for N <= dense_max_n, else a cKDTree
    ``query_pairs`` per sample (O(N log N) each). Exactness is restored by the
    caller measuring the returned candidates densely."""
    T, N, _ = p_enu_m.shape
    if N < 2:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    if N <= dense_max_n:
        ii, jj = pair_indices(N)
        st = pair_stats(p_enu_m, ii, jj, chunk_elems=chunk_elems)
        keep = st["min_m"] <= radius_m
        return ii[keep], jj[keep]
    r = radius_m * (1 + 1e-9) + 1e-12
    found: set[tuple[int, int]] = set()
    for t in range(T):
        pts = p_enu_m[t]
        ok = np.all(np.isfinite(pts), axis=1)
        idx = np.flatnonzero(ok)
        if idx.size < 2:
            continue
        pr = cKDTree(pts[idx]).query_pairs(r, output_type="ndarray")
        if pr.size:
            a, b = idx[pr[:, 0]], idx[pr[:, 1]]
            found.update(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))
    if not found:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    arr = np.array(sorted(found), dtype=np.intp)
    return arr[:, 0], arr[:, 1]


def obstacle_minima(rec: Recording, chunk_elems: int = CHUNK_ELEMS) -> tuple[np.ndarray, np.ndarray]:
    """Minimum over time of ||p_i - p^o_k|| (eq (7)) and its T-index, both (M,N), chunked over time."""
    T, M, N = rec.t_s.size, rec.n_obstacles, rec.n_vehicles
    mins, amin = np.full((M, N), np.inf), np.zeros((M, N), dtype=np.intp)
    step = max(1, chunk_elems // max(M * N, 1))
    for t0 in range(0, T, step):
        sl = slice(t0, t0 + step)
        d = np.linalg.norm(rec.p_enu_m[sl, None, :, :] - rec.obstacle_p_enu_m[sl, :, None, :], axis=-1)
        d = np.where(np.isnan(d), np.inf, d)
        k = np.argmin(d, axis=0)
        cmin = np.take_along_axis(d, k[None], axis=0)[0]
        better = cmin < mins
        amin[better], mins[better] = t0 + k[better], cmin[better]
    return np.where(np.isinf(mins), np.nan, mins), amin


def episodes(mask: np.ndarray) -> list[tuple[int, int, int]]:
    """Contiguous True runs of a (T,K) mask as (column, start, end_exclusive), vectorised."""
    if mask.size == 0:
        return []
    m = np.pad(mask.astype(np.int8), ((1, 1), (0, 0)))
    dm = np.diff(m, axis=0)
    st_t, st_k = np.nonzero(dm == 1)
    en_t, en_k = np.nonzero(dm == -1)
    so = np.lexsort((st_t, st_k))
    eo = np.lexsort((en_t, en_k))
    return list(zip(st_k[so].tolist(), st_t[so].tolist(), en_t[eo].tolist()))


def _violation_list(t_s: np.ndarray, d: np.ndarray, limit_m: float, label) -> list[dict]:
    """One entry per episode with d <= limit_m: onset time t_s, minimum distance_m in it."""
    out = []
    for k, a, b in episodes(d <= limit_m):
        seg = d[a:b, k]
        m = int(np.nanargmin(seg))
        out.append({**label(k), "t_s": float(t_s[a]), "t_end_s": float(t_s[b - 1]),
                    "distance_m": float(seg[m]), "t_min_s": float(t_s[a + m])})
    out.sort(key=lambda e: e["t_s"])
    return out


def _violations(t_s: np.ndarray, n_cols: int, dist_of, limit_m: float, label,
                chunk_elems: int = CHUNK_ELEMS) -> list[dict]:
    """:func:`_violation_list` over ``n_cols`` candidate series, ``dist_of(cols) -> (T, len(cols))``,
    evaluated in column chunks so memory stays bounded (episodes are per column, so exact)."""
    out: list[dict] = []
    step = max(1, chunk_elems // max(t_s.size, 1))
    for c0 in range(0, n_cols, step):
        cols = np.arange(c0, min(n_cols, c0 + step))
        out += _violation_list(t_s, dist_of(cols), limit_m, lambda k, c0=c0: label(c0 + k))
    out.sort(key=lambda e: e["t_s"])
    return out


def wrap_angle_rad(a: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi) (attitude tracking errors of Figs 16/17)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def json_safe(o):
    """Recursively convert numpy scalars/arrays and tuples; non-finite floats -> None."""
    if isinstance(o, dict):
        return {str(k): json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_safe(v) for v in o]
    if isinstance(o, np.ndarray):
        return json_safe(o.tolist())
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    return o


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


# ------------------------------------------------------------------------ summary
def summarize(rec: Recording, *, max_all_pairs_n: int = MAX_ALL_PAIRS_N,
              dense_separation_max_n: int = DENSE_SEPARATION_MAX_N,
              formation_rel_tol: float = FORMATION_REL_TOL,
              rest_speed_tol_mps: float = REST_SPEED_TOL_MPS) -> dict:
    """Summary of a run as a JSON-serialisable dict (schema ``swarmctl.summary/1``).

    * ``pairs``: initial/min/max/final/desired distance of every i<j pair (N <= 50;
      else of the initial edges only, see ``pairs_scope``) -- the data of Figs 6/7.
    * ``obstacles``: per obstacle, per vehicle minimum distance -- Figs 10-13.
    * ``connectivity.lost_edges``: an initial edge is lost at the first sample with
      ||p_ij|| >= Delta - eps (band edge of (6); a mixed fleet: Delta_ij - eps); ``lambda2_min`` from rec.lambda2;
      ``connected_throughout`` <=> lambda2 > 1e-9 at every (finite) sample.
    * ``violations``: episodes with ||p_ij|| <= delta_ij or ||p^o_ik|| <= delta^o.
    * ``theorem1``: pass/fail of the four objectives of Theorem 1.
    """
    t, ids, N = rec.t_s, rec.vehicle_ids, rec.n_vehicles
    sim_time_s = float(t[-1] - t[0])
    lost_at_m = rec.comm_radius_m - rec.eps_m   # a mixed fleet: per edge, Delta_ij - eps below

    # pairs (scoped) ------------------------------------------------------------
    scope, pairs = pair_scope(rec, max_all_pairs_n)
    ii, jj = edge_indices(rec, pairs)
    st = pair_stats(rec.p_enu_m, ii, jj)
    pairs_out = {}
    for k, (i, j) in enumerate(pairs):
        pairs_out[pair_key(i, j)] = {
            "initial_m": _f(st["initial_m"][k]), "min_m": _f(st["min_m"][k]), "t_min_s": _f(t[st["argmin"][k]]),
            "max_m": _f(st["max_m"][k]), "final_m": _f(st["final_m"][k]),
            "desired_m": _f(rec.desired_m[ii[k], jj[k]]),
        }

    # connectivity: initial edges vs Delta - eps --------------------------------
    ei, ej = edge_indices(rec)
    edge_lost_at = rec.pair_comm_m(ei, ej) - rec.eps_m
    est = pair_stats(rec.p_enu_m, ei, ej, lost_at_m=edge_lost_at)
    lost = [{"pair": pair_key(*rec.initial_edges[k]), "t_s": float(t[est["first_ge"][k]]),
             "distance_m": _f(pair_distances_m(rec.p_enu_m[est["first_ge"][k]:est["first_ge"][k] + 1],
                                               ei[k:k + 1], ej[k:k + 1])[0, 0])}
            for k in np.flatnonzero(est["first_ge"] >= 0)]
    lost.sort(key=lambda e: (e["t_s"], e["pair"]))
    lam = rec.lambda2[np.isfinite(rec.lambda2)]
    lambda2_min = float(lam.min()) if lam.size else None
    t_lam_min = float(t[np.nanargmin(rec.lambda2)]) if lam.size else None
    connected = bool(lam.size and lam.min() > LAMBDA2_CONNECTED_TOL)

    # separation violations (all pairs) -----------------------------------------
    ci, cj = close_pair_candidates(rec.p_enu_m, rec.min_separation_m, dense_separation_max_n)
    sep = _violations(t, ci.size, lambda c: pair_distances_m(rec.p_enu_m, ci[c], cj[c]), rec.min_separation_m,
                      lambda k: {"pair": pair_key(*sorted((ids[ci[k]], ids[cj[k]])))})
    # obstacles ---------------------------------------------------------------------
    obstacles_out, obs_viol = {}, []
    if rec.n_obstacles:
        mins, amin = obstacle_minima(rec)  # (M,N)
        for m, oid in enumerate(rec.obstacle_ids):
            obstacles_out[oid] = {str(v): {"min_m": _f(mins[m, n]), "t_min_s": _f(t[amin[m, n]])}
                                  for n, v in enumerate(ids)}
        cm, cn = np.nonzero(mins <= rec.obstacle_min_separation_m)  # candidates, then exact series
        obs_viol = _violations(t, cm.size, lambda c: np.linalg.norm(
            rec.p_enu_m[:, cn[c], :] - rec.obstacle_p_enu_m[:, cm[c], :], axis=-1), rec.obstacle_min_separation_m,
            lambda k: {
            "obstacle": rec.obstacle_ids[cm[k]], "vehicle": ids[cn[k]],
            "pair": f"{rec.obstacle_ids[cm[k]]}:{ids[cn[k]]}"})
    truncated = {"separation": max(0, len(sep) - MAX_VIOLATIONS), "obstacle": max(0, len(obs_viol) - MAX_VIOLATIONS)}

    # speeds, saturation ----------------------------------------------------------
    speed = np.linalg.norm(rec.v_enu_mps[-1], axis=-1)
    fr_th, fr_ti = rec.sat_thrust.mean(axis=0), rec.sat_tilt.mean(axis=0)
    fr_any = (rec.sat_thrust | rec.sat_tilt).mean(axis=0)
    saturation = {str(v): {"thrust": float(fr_th[n]), "tilt": float(fr_ti[n]), "any": float(fr_any[n])}
                  for n, v in enumerate(ids)}

    # Theorem 1 (4): initial edges converge to d_ij, vehicles come to rest ---------
    des = rec.desired_m[ei, ej]
    ok_des = np.isfinite(des) & (des > 0)
    err = np.abs(est["final_m"] - des)[ok_des]
    rel = err / des[ok_des]
    form_ok = bool(np.all(rel <= formation_rel_tol)) if ok_des.any() else None  # None: no d_ij to check
    rest_ok = bool(np.all(np.nan_to_num(speed, nan=np.inf) <= rest_speed_tol_mps))
    theorem1 = {
        "1_no_initial_edge_lost": not lost,
        "2_no_pair_within_delta": not sep,
        "3_no_obstacle_within_delta_o": not obs_viol,
        "4_formation_converged": form_ok,
        "4_at_rest": rest_ok,
        "formation_rel_tol": formation_rel_tol,
        "rest_speed_tol_mps": rest_speed_tol_mps,
        "final_abs_err_max_m": _f(err.max()) if err.size else None,
        "final_rel_err_max": _f(rel.max()) if rel.size else None,
        "final_speed_max_mps": _f(np.nanmax(speed)) if np.isfinite(speed).any() else None,
    }
    theorem1["all_passed"] = all(theorem1[k] is not False for k in (
        "1_no_initial_edge_lost", "2_no_pair_within_delta", "3_no_obstacle_within_delta_o",
        "4_formation_converged", "4_at_rest"))

    # height above home (the safety layer's floor) ------------------------------------
    height = None
    if rec.home_z_m is not None:
        above = rec.p_enu_m[:, :, 2] - np.asarray(rec.home_z_m)[None, :]
        landing = landing_t_s(rec)
        for n, v in enumerate(ids):      # after its landing began a vehicle is meant to go down
            if v in landing:
                above[t >= landing[v], n] = np.nan
        lo = np.where(np.isnan(above), np.inf, above)
        hi = np.where(np.isnan(above), -np.inf, above)
        k_min, k_max = np.argmin(lo, axis=0), np.argmax(hi, axis=0)
        height = {"min_height_m": rec.min_height_m,
                  "lowest_above_home_m": {str(v): {"min_m": _f(above[k_min[n], n]),
                                                   "t_min_s": _f(t[k_min[n]])}
                                          for n, v in enumerate(ids)},
                  "floor_kept": (None if rec.min_height_m is None
                                 else bool(np.all(lo.min(axis=0) > rec.min_height_m - FLOOR_TOL_M))),
                  "max_height_m": rec.max_height_m,
                  "highest_above_home_m": {str(v): {"max_m": _f(above[k_max[n], n]),
                                                    "t_max_s": _f(t[k_max[n]])}
                                           for n, v in enumerate(ids)},
                  "ceiling_kept": (None if rec.max_height_m is None
                                   else bool(np.all(hi.max(axis=0) < rec.max_height_m + FLOOR_TOL_M))),
                  "judged_until_landing_s": {str(v): _f(t_l) for v, t_l in sorted(landing.items())}}

    events = sorted((json_safe(e) for e in rec.events),
                    key=lambda e: (math.inf if e["t_s"] is None else float(e["t_s"]), str(e["kind"])))
    summary = {
        "schema": SCHEMA,
        "case": rec.case,
        "model": rec.model,
        "n_vehicles": N,
        "n_obstacles": rec.n_obstacles,
        "n_samples": int(t.size),
        "sim_time_s": sim_time_s,
        "wall_time_s": rec.wall_time_s,
        "real_time_factor": sim_time_s / rec.wall_time_s if rec.wall_time_s > 0 else None,
        "params": {"comm_radius_m": rec.comm_radius_m, "min_separation_m": rec.min_separation_m,
                   "obstacle_min_separation_m": rec.obstacle_min_separation_m, "eps_m": rec.eps_m,
                   # a mixed fleet's Delta_i by vehicle id (None: comm_radius_m for all)
                   "comm_radius_by_vehicle": None if rec.comm_radii_m is None else {
                       str(v): r for v, r in zip(ids, rec.comm_radii_m)}},
        "pairs_scope": scope,
        "pairs_scope_note": (f"all {len(pairs)} i<j pairs (N={N} <= {max_all_pairs_n})" if scope == "all" else
                             f"initial edges only ({len(pairs)} of {N * (N - 1) // 2} pairs; N={N} > "
                             f"{max_all_pairs_n}); violations still cover all pairs"),
        "pairs": pairs_out,
        "obstacles": obstacles_out,
        "connectivity": {
            "initial_edges": [pair_key(i, j) for i, j in rec.initial_edges],
            "lost_at_m": lost_at_m if rec.comm_radii_m is None or not len(ei)
            else float(edge_lost_at.min()),
            # mixed fleets: each initial edge's Delta_ij - eps (None: lost_at_m for all)
            "lost_at_m_by_edge": None if rec.comm_radii_m is None else {
                pair_key(*rec.initial_edges[k]): float(edge_lost_at[k]) for k in range(len(ei))},
            "lost_edges": lost,
            "lambda2_min": lambda2_min,
            "t_lambda2_min_s": t_lam_min,
            "lambda2_final": _f(rec.lambda2[-1]),
            "connected_throughout": connected,
        },
        "final_speed_mps": {str(v): _f(speed[n]) for n, v in enumerate(ids)},
        "saturation": saturation,
        "violations": {"separation": sep[:MAX_VIOLATIONS], "obstacle": obs_viol[:MAX_VIOLATIONS]},
        "violations_truncated": truncated,  # episodes beyond the first MAX_VIOLATIONS (by time) per kind
        "theorem1": theorem1,
        "height": height,   # None: the homes are not known (no ground in the config)
        "mission": mission_stats(rec),   # None: no reference (the paper's law)
        "events": events,
    }
    return json_safe(summary)


def landing_t_s(rec: Recording) -> dict[int, float]:
    """Each vehicle's first landing (its agent's lifecycle event ``vehicle N: ... -> land``,
    an operator's `land` or `stop`, or the agent's own fault policy): from then on the
    vehicle is meant to go below its floor, which the height band is not judged on."""
    out: dict[int, float] = {}
    for e in rec.events:
        text = str(e.get("text", ""))
        if e.get("kind") != "lifecycle" or not text.startswith("vehicle ") or " -> land " not in text:
            continue
        try:
            vid = int(text.split(":", 1)[0].split()[1])
        except (IndexError, ValueError):
            continue
        if e.get("t_s") is not None:
            out[vid] = min(out.get(vid, math.inf), float(e["t_s"]))
    return out


MISSION_SETTLE_S = 20.0     # tracking is judged from here on (the formation forms first)
ALTITUDE_SETTLE_S = 10.0


def mission_stats(rec: Recording) -> dict | None:
    """Tracking of the virtual leader r(t) up to the first accepted stop or land command:
    the centroid's distance to it (largest after ``MISSION_SETTLE_S``, final), the route
    flown (length of r(t)) and, in level flight, the largest |z_i - r_z| after
    ``ALTITUDE_SETTLE_S``; ``arrived``: whether the centroid, at the last sample judged, was
    within the arrival tolerance of ``domain.mission`` (max(3 m, 10 % of the route flown)) of
    r(t) at rest (None: r(t) still moving then, a loop or a route cut short)."""
    ref = rec.reference_p_enu_m
    if ref is None:
        return None
    # up to the first accepted stop or land: after it the vehicles leave the reference
    ends = [float(e["t_s"]) for e in rec.events if e.get("kind") == "command"
            and "accepted" in str(e.get("text", "")) and any(
                f": {c} " in str(e.get("text", "")) for c in ("stop", "land"))]
    keep = rec.t_s < min(ends) if ends else np.ones(rec.t_s.shape, bool)
    if not keep.any():
        return None
    t, ref, p = rec.t_s[keep], ref[keep], rec.p_enu_m[keep]
    err = np.linalg.norm(p.mean(axis=1) - ref, axis=1)
    late = t >= MISSION_SETTLE_S
    flown = float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum())
    tol = arrival_tolerance_m(flown)
    at_rest = len(ref) >= 2 and float(np.linalg.norm(ref[-1] - ref[-2])) < 1e-3
    out = {"settle_s": MISSION_SETTLE_S,
           "route_flown_m": _f(flown),
           "arrived": bool(err[-1] <= tol) if at_rest else None,
           "arrival_tolerance_m": _f(tol),
           "tracking_error_max_m": _f(err[late].max()) if late.any() else None,
           "t_tracking_error_max_s": _f(t[late][err[late].argmax()]) if late.any() else None,
           "tracking_error_final_m": _f(err[-1]),
           "until_s": _f(t[-1]),          # the last sample judged (before a stop / land)
           "altitude_error_max_m": None}
    if rec.reference_level:
        formed = t >= ALTITUDE_SETTLE_S
        if formed.any():
            out["altitude_error_max_m"] = _f(np.abs(p[formed, :, 2] - ref[formed, None, 2]).max())
        out["altitude_settle_s"] = ALTITUDE_SETTLE_S
    return out


def write_summary(rec: Recording, path: str | Path, summary: dict | None = None) -> Path:
    """Write ``summarize(rec)`` (or the given summary) as indented strict JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    summary = summarize(rec) if summary is None else summary
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return path
