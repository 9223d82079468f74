"""The actuation a vehicle really has, as the safety layer needs it: the lag from an
attitude setpoint to the tilt (hence the acceleration) it gets, fitted from telemetry,
and the obstacle speed the barriers can then guarantee.

The barriers of :mod:`swarmctl.control.safety` plan a side-step or a brake at alpha,
evaluated at p + v * lookahead. A vehicle whose tilt follows its setpoint with lag tau
starts accelerating tau late; the barriers make up for it by looking ahead by the lag
plus the link's latency (docs/paper-mapping.md item 31). What is left is the head-on
limit: an obstacle detected at range R closing at w leaves R / w seconds; the vehicle
gets a side-step of alpha (t - L)^2 / 2 after a lag L, so delta_o is kept while

    alpha (R / w - L)^2 / 2 >= D_o,   i.e.   w <= R / (L + sqrt(2 D_o / alpha)).   (G)

Against linear drag c = D / m (1/s; PX4 SIH's SIH_KDV makes it 1/s) a push at alpha from
rest gets x(t) = alpha (c t - 1 + exp(-c t)) / c^2 (-> alpha t^2 / 2 as c -> 0), so

    w <= R / (L + t*),   x(t*) = D_o.                                                 (G')

Pure functions over numpy arrays, no I/O.
"""
from __future__ import annotations

import math

import numpy as np


def side_step_m(alpha_mps2: float, t_s: float, drag_per_s: float = 0.0) -> float:
    """How far a push at ``alpha_mps2`` from rest moves a vehicle in ``t_s`` against
    linear drag ``drag_per_s`` (c = D / m)."""
    ct = drag_per_s * t_s
    if ct < 1e-4:
        return 0.5 * alpha_mps2 * t_s * t_s
    return alpha_mps2 * (ct - 1.0 + math.exp(-ct)) / (drag_per_s * drag_per_s)


def guaranteed_obstacle_speed_mps(detection_range_m: float, clearance_m: float,
                                  alpha_mps2: float, lag_s: float,
                                  drag_per_s: float = 0.0) -> float:
    """(G'): the fastest head-on obstacle a vehicle keeps ``clearance_m`` (D_o) from when
    it detects it at ``detection_range_m`` (R), side-steps at ``alpha_mps2`` against
    linear drag ``drag_per_s`` and starts ``lag_s`` (L: actuation lag + latency, the
    barriers' lookahead) late. Without drag it is (G)."""
    if not (alpha_mps2 > 0.0 and clearance_m > 0.0 and detection_range_m > 0.0):
        return 0.0
    if not math.isfinite(detection_range_m):
        return math.inf
    lo, hi = 0.0, math.sqrt(2.0 * clearance_m / alpha_mps2)
    while side_step_m(alpha_mps2, hi, drag_per_s) < clearance_m:
        lo, hi = hi, 2.0 * hi
    for _ in range(60):             # x(t) is increasing: bisect for x(t*) = D_o
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if side_step_m(alpha_mps2, mid, drag_per_s) < clearance_m \
            else (lo, mid)
    return float(detection_range_m / (max(lag_s, 0.0) + hi))


def first_order_lag_s(dt_s: float, commanded, measured, min_rate: float = 0.05):
    """Least-squares time constant tau of ``measured' = (commanded - measured) / tau``
    over a window of samples ``dt_s`` apart (arrays (T, k): e.g. the horizontal
    components of the commanded and measured thrust axis). Only samples where the
    measurement moves faster than ``min_rate`` per second count (at rest a lag cannot
    be seen). Returns (tau_s, samples used), tau None when fewer than 10 samples moved
    or the fit is not positive."""
    c = np.asarray(commanded, float)
    m = np.asarray(measured, float)
    if c.shape != m.shape or c.shape[0] < 3:
        return None, 0
    rate = np.gradient(m, dt_s, axis=0)
    err = c - m
    use = np.linalg.norm(rate.reshape(len(rate), -1), axis=1) > min_rate
    n = int(use.sum())
    if n < 10:
        return None, n
    den = float(np.sum(rate[use] ** 2))
    tau = float(np.sum(err[use] * rate[use])) / den if den > 0.0 else math.nan
    return (tau if math.isfinite(tau) and tau > 0.0 else None), n


def linear_drag_per_s(dt_s: float, accel_cmd_mps2, v_mps, lag_steps: int = 0,
                      min_speed_mps: float = 0.5):
    """Least-squares linear drag rate c (1/s) of ``a = a_cmd(t - lag) - c v`` over a
    window (arrays (T, k), e.g. horizontal components): the achieved acceleration from
    the velocity's central differences, the commanded one ``lag_steps`` earlier. Only
    samples faster than ``min_speed_mps`` count. Returns (c, samples used), c None when
    fewer than 20 samples moved."""
    cmd = np.asarray(accel_cmd_mps2, float)
    v = np.asarray(v_mps, float)
    if cmd.shape != v.shape or v.shape[0] < lag_steps + 5:
        return None, 0
    i = np.arange(max(1, lag_steps), len(v) - 1)     # samples with a central difference
    acc = (v[i + 1] - v[i - 1]) / (2.0 * dt_s)       # and a command lag_steps before
    vv, lagged = v[i], cmd[i - lag_steps]
    use = np.linalg.norm(vv, axis=1) > min_speed_mps
    n = int(use.sum())
    if n < 20:
        return None, n
    den = float(np.sum(vv[use] ** 2))
    c = -float(np.sum((acc[use] - lagged[use]) * vv[use])) / den
    return (c if math.isfinite(c) else None), n


__all__ = ["first_order_lag_s", "linear_drag_per_s", "guaranteed_obstacle_speed_mps", "side_step_m"]
