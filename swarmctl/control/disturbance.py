"""Disturbance rejection added to (12) (docs/paper-mapping.md item 32): a per-vehicle
disturbance observer and the centroid anchor's pieces.

The paper's model (3) is m p'' = -D p' + u. Wind, a thrust-model error or any unmodelled
force adds m d: m p'' = -D p' + u + m d. (12) has no integral action, and in the
formation's common mode the potentials exert nothing, so a common d (a mean wind) moves
the whole formation at the speed where the sliding terms balance it.

The observer estimates d from what each agent has anyway, its own telemetry velocity and
the force it applied:

    d_raw,k = (v_k - v_{k-1}) / dt  -  (u_{k-1} - D v_{k-1}) / m

(the achieved acceleration minus the one (3) predicts for the applied, i.e. saturated and
safety-filtered, u, passed through the attitude loop's lag: :func:`actuator_lag_step`),
low-passed, d_hat_k = d_hat_{k-1} + (1 - e^{-dt/tau}) (d_raw,k -
d_hat_{k-1}), and clipped to the cap of :func:`disturbance_cap_mps2`. The compensation
-m d_hat is added to u_i before the safety layer. Anti-windup: the estimate is formed
from the force actually applied, so a saturated command does not wind it up (it keeps
estimating the true d), and the state is clipped to the cap, so it cannot grow past what
the compensation may use. Pure numpy, no I/O.
"""
from __future__ import annotations

import math

import numba
import numpy as np

G_MPS2 = 9.81


def disturbance_cap_mps2(mass_kg, thrust_min_n, thrust_max_n, tilt_max_rad, share: float):
    """(N,2) caps of the compensation: [horizontal norm, |vertical|] = share x the envelope
    at hover: g tan(tilt_max) horizontally, min(T_max/m - g, g - T_min/m) vertically."""
    m = np.asarray(mass_kg, float)
    tilt = np.broadcast_to(np.asarray(tilt_max_rad, float), m.shape)
    up = np.asarray(thrust_max_n, float) / m - G_MPS2
    down = G_MPS2 - np.asarray(thrust_min_n, float) / m
    return share * np.stack([G_MPS2 * np.tan(tilt), np.maximum(np.minimum(up, down), 0.0)],
                            axis=-1)


def clip_disturbance(d_mps2, cap_mps2) -> np.ndarray:
    """(N,3) ``d`` with its horizontal part scaled into cap[:, 0] and z clipped to cap[:, 1]."""
    d = np.array(d_mps2, float).reshape(-1, 3)
    cap = np.asarray(cap_mps2, float).reshape(-1, 2)
    h = np.linalg.norm(d[:, :2], axis=1)
    scale = np.where(h > cap[:, 0], cap[:, 0] / np.maximum(h, 1e-12), 1.0)
    d[:, :2] *= scale[:, None]
    d[:, 2] = np.clip(d[:, 2], -cap[:, 1], cap[:, 1])
    return d


def observer_step(d_hat_mps2, v_prev_enu_mps, v_enu_mps, u_applied_n, mass_kg, drag_nspm,
                  dt_s: float, tau_s: float, cap_mps2) -> np.ndarray:
    """One step of the disturbance observer (module docstring): the new (N,3) d_hat.

    ``u_applied_n`` is the virtual input of (2) that was applied over the interval from
    ``v_prev`` to ``v`` (after the safety layer and saturation), ``drag_nspm`` the D_i that
    (3)/(12) use. NaN rows of ``d_hat`` start at the raw estimate.
    """
    v0 = np.asarray(v_prev_enu_mps, float)
    v1 = np.asarray(v_enu_mps, float)
    m = np.asarray(mass_kg, float).reshape(-1, 1)
    a_model = (np.asarray(u_applied_n, float) - np.asarray(drag_nspm, float) * v0) / m
    raw = (v1 - v0) / dt_s - a_model
    d = np.asarray(d_hat_mps2, float)
    k = 1.0 - math.exp(-dt_s / tau_s)
    nxt = np.where(np.isnan(d), k * raw, d + k * (raw - d))
    return clip_disturbance(nxt, cap_mps2)


def actuator_lag_step(u_model_n, u_cmd_n, dt_s: float, tau_s: float):
    """The force the airframe produced over one control interval, for a first-order lag
    ``tau_s`` of the attitude loop and motors (exact for ``u_cmd`` held over the interval):
    returns (mean force over the interval, force at its end). ``tau_s`` 0: no lag. NaN rows
    of ``u_model`` start at ``u_cmd``. Without this the observer reads the loop's lag as a
    disturbance, which feeds back as negative damping (u = u_12 + tau u')."""
    u_cmd = np.asarray(u_cmd_n, float)
    um = np.where(np.isnan(u_model_n), u_cmd, u_model_n)
    if tau_s <= 0:
        return u_cmd.copy(), u_cmd.copy()
    e = math.exp(-dt_s / tau_s)
    end = u_cmd + (um - u_cmd) * e
    mean = u_cmd + (um - u_cmd) * (tau_s / dt_s) * (1.0 - e)
    return mean, end


@numba.njit(cache=True)
def disturbance_step1(d_hat, u_model, v0, v1, u_cmd, mass, drag, dt_s, act_tau_s, tau_s,
                      cap_h, cap_z):
    """:func:`actuator_lag_step` and :func:`observer_step` for one vehicle, in place on the
    (3,) ``d_hat`` and ``u_model`` (NaN: start there): the agent's step, without the
    allocations of the (N,3) forms (the same numbers: tests/control/test_wind_disturbance)."""
    e = math.exp(-dt_s / act_tau_s) if act_tau_s > 0.0 else 0.0
    k = 1.0 - math.exp(-dt_s / tau_s)
    nxt = np.empty(3)
    for j in range(3):
        um = u_cmd[j] if np.isnan(u_model[j]) else u_model[j]
        if act_tau_s > 0.0:
            mean = u_cmd[j] + (um - u_cmd[j]) * (act_tau_s / dt_s) * (1.0 - e)
            u_model[j] = u_cmd[j] + (um - u_cmd[j]) * e
        else:
            mean = u_cmd[j]
            u_model[j] = u_cmd[j]
        raw = (v1[j] - v0[j]) / dt_s - (mean - drag[j] * v0[j]) / mass
        nxt[j] = k * raw if np.isnan(d_hat[j]) else d_hat[j] + k * (raw - d_hat[j])
    h = math.sqrt(nxt[0] * nxt[0] + nxt[1] * nxt[1])
    scale = cap_h / max(h, 1e-12) if h > cap_h else 1.0
    d_hat[0], d_hat[1] = nxt[0] * scale, nxt[1] * scale
    d_hat[2] = min(max(nxt[2], -cap_z), cap_z)


def heard_centroid(p_rows_enu_m, n_swarm: int) -> np.ndarray:
    """(k,3) the centroid an agent knows: the mean of its rows (itself and every heard
    neighbour) if it hears the whole swarm, else NaN (no anchor: a partial mean is not the
    formation's centre, and pulling it toward r would not vanish at the formation)."""
    p = np.asarray(p_rows_enu_m, float).reshape(-1, 3)
    if p.shape[0] != n_swarm:
        return np.full(p.shape, np.nan)
    out = np.empty_like(p)
    out[:] = p.sum(axis=0) / p.shape[0]
    return out


def local_centroids(p_enu_m, hear_m: float) -> np.ndarray:
    """(N,3) :func:`heard_centroid` of every vehicle, each hearing those within ``hear_m``:
    what the agents compute, for the simulator."""
    p = np.asarray(p_enu_m, float)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    all_heard = (d < hear_m).all(axis=1)
    return np.where(all_heard[:, None], p.mean(axis=0), np.nan)


__all__ = ["actuator_lag_step", "clip_disturbance", "disturbance_cap_mps2", "disturbance_step1",
           "heard_centroid",
           "local_centroids", "observer_step"]
