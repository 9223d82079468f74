"""In-process, deterministic simulation of a scenario (`swarmctl sim`).

Runs the distributed controller for all vehicles at once (the same pure
functions the agents use) on the model of ``swarmctl.domain.model`` against the
point-mass model (3) or the full model (1)+(4)-(5) of `sitl_bridge.dynamics`, and
returns a Recording.

The point-mass model with a fixed candidate edge list (N <= 64: all pairs)
runs in a fused numba loop, ``_point_mass_loop``: many 1 ms steps per call of
controller (the same ``control_step_kernel`` that ``control_step`` wraps),
saturation and (27) (``thrust.setpoint1``) and RK4 of (3)
(``domain.airframe.point_mass_rk4_1``), against obstacle states precomputed for the
block of steps. No formula is written here. Everything else (6dof, larger N)
steps in Python around the same kernels.

Caching note (numba/numba#1833): the cached ``_point_mass_loop`` does not
notice edits to the kernels it calls in other files; after editing those,
delete ``swarmctl/__pycache__/*.nb*``.
"""
from __future__ import annotations

import time

import numba
import numpy as np

from sitl_bridge import dynamics

from .config import G_MPS2, ConfigError, ScenarioCfg
from .control import graph
from .control.position import as_kernel_arg as _as
from .control.position import control_step, control_step_kernel, kernel_params
from .control.safety import safety_kernel, safety_kernel_params
from .control.thrust import setpoint1, setpoint_from_force
from .domain.airframe import point_mass_rk4_1
from .domain.model import (ALL_PAIRS_MAX_N, FLOOR_MARGIN_MIN_M, SwarmModel,  # noqa: F401
                           build_model, pair_comm_m, pair_terms, safe_u,
                           safety_params)  # (re-exported)
from .domain.obstacles import build_obstacles, obstacle_states, obstacle_states_at
from .domain.mission import flight_plan
from .control.reference import moving_frame_step
from .disturbance_sim import DisturbanceLoop

_BLOCK_STEPS = 8192      # steps per fused-kernel call (obstacle states precomputed per block)


def run(cfg: ScenarioCfg, model_name: str | None = None, duration_s: float | None = None,
        progress: bool = False, record_hz: float | None = None):
    """Simulate and return a :class:`swarmctl.report.Recording`."""
    from .report import Recording

    model_name = model_name or cfg.sim.model
    duration_s = duration_s if duration_s is not None else cfg.sim.duration_s
    dt = cfg.sim.dt_s
    sw = build_model(cfg, ground_z_m=cfg.sim.ground_z_m if model_name == "6dof" else None)
    obstacles = build_obstacles(cfg)
    n, af = sw.n, sw.airframe
    steps = int(round(duration_s / dt))
    control_every = 1 if model_name == "point-mass" else max(1, int(round(1.0 / (cfg.controller.rate_hz * dt))))
    record_every = max(1, int(round(1.0 / ((record_hz or cfg.sim.record_hz) * dt))))

    hover_n = af.mass_kg * G_MPS2
    rb = dynamics.initial_state(sw.initial_p, sw.initial_v, yaw_rad=sw.yaw_rad,
                                hover_thrust_n=hover_n)
    p, v = rb.p_enu_m, rb.v_enu_mps
    h = None   # control_step starts the filter (13) at its input
    thrust = hover_n.copy()
    euler_des = np.zeros((n, 3))
    euler_des[:, 2] = sw.yaw_rad
    u = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    sat_t = np.zeros(n, bool)
    sat_a = np.zeros(n, bool)

    # wind on the airframes and the observer + centroid anchor of item 32 (None: neither)
    dob = DisturbanceLoop.of(cfg, sw, model_name, dt * control_every)
    # the moving-frame law (None: the paper's law); with the observer on, the anchor's Hold
    mission = flight_plan(cfg, dob is not None and dob.observer_on)
    if mission is not None and mission.params.band is not None and cfg.sim.ground_z_m is None:
        raise ConfigError("formation.altitude_band_m: heights above home, which `swarmctl sim` "
                          "takes from sim.ground_z_m: set it (the ground plane in the swarm frame)")
    h_slot = None
    ref_rows = []

    bar = _progress(progress, steps)
    wall0 = time.perf_counter()
    fused = (model_name == "point-mass" and n <= ALL_PAIRS_MAX_N and mission is None
             and dob is None)
    if fused:
        rec = _run_point_mass_fused(cfg, sw, obstacles, p, v, steps, record_every, dt, bar)
    else:
        rec = {k: [] for k in ("t", "p", "v", "o", "eul", "euld", "thr", "tau", "u", "st",
                               "sa", "l2")}
    k = 0
    while not fused:
        t = k * dt
        obs_p, obs_v = obstacle_states(obstacles, t)
        if k % control_every == 0:
            i, j, desired, attract = pair_terms(cfg, sw, p)
            comm = pair_comm_m(sw, i, j)        # Delta_ij (None: the one Delta)
            if mission is None:
                out = control_step(p, v, h, obs_p, obs_v, i, j, desired, attract, af.drag_nspm,
                                   dt * control_every, sw.gains, sw.geom, comm_radius_m=comm)
            else:
                ref = mission.reference(t)
                out, h_slot = moving_frame_step(p, v, h, h_slot, obs_p, obs_v, i, j, desired,
                                                attract, af.drag_nspm, af.mass_kg,
                                                dt * control_every, sw.gains, sw.geom, ref,
                                                mission.slots_enu_m, mission.params,
                                                comm_radius_m=comm,
                                                centroid_enu_m=dob.centroids(p)
                                                if dob is not None else None,
                                                home_z_m=cfg.sim.ground_z_m)
            h = out.h_next_mps
            level = mission is not None and mission.params.level
            u_nom = out.u_n if dob is None else dob.compensate(v, out.u_n)
            f_dist = None if dob is None else dob.force_n()
            thrust, euler_des, sat = setpoint_from_force(safe_u(sw, p, v, u_nom, i, j, attract,
                                                                obs_p, obs_v, level, f_dist),
                                                         af.mass_kg, sw.yaw_rad, sw.limits)
            u, sat_t, sat_a = sat.u_n, sat.thrust_saturated, sat.tilt_saturated
            if dob is not None:
                dob.applied(v, u)
            field = out.field
        if k % record_every == 0:
            act = field.pair_active & (field.pair_dist_m > 0)
            rec["t"].append(t)
            if mission is not None:
                ref_rows.append(mission.reference(t)[0])
            rec["p"].append(p.copy())
            rec["v"].append(v.copy())
            rec["o"].append(obs_p.copy())
            rec["eul"].append(rb.euler_rad if model_name == "6dof" else euler_des.copy())
            rec["euld"].append(euler_des.copy())
            rec["thr"].append(rb.thrust_n.copy() if model_name == "6dof" else thrust.copy())
            rec["tau"].append(torque.copy())
            rec["u"].append(u.copy())
            rec["st"].append(sat_t.copy())
            rec["sa"].append(sat_a.copy())
            rec["l2"].append(graph.algebraic_connectivity(n, i[act], j[act]) if n <= 400
                             else float(graph.is_connected(n, i[act], j[act])))
        if k == steps:
            break
        if model_name == "6dof":
            # setpoint held up to the next control or record event: one kernel call
            n_sub = min(steps, (k // control_every + 1) * control_every,
                        (k // record_every + 1) * record_every) - k
            a_wind = None if dob is None else dob.wind_accel(v, n_sub * dt)
            rb, torque = dynamics.step_rigid_body_n(rb, thrust, euler_des, af, dt, n_sub,
                                                    accel_ext_enu_mps2=a_wind)
            p, v = rb.p_enu_m, rb.v_enu_mps
        else:
            n_sub = 1
            f_wind = 0.0 if dob is None else dob.wind_accel(v, dt) * af.mass_kg[:, None]
            p, v = dynamics.step_point_mass(p, v, u + f_wind, af, dt)
        if bar is not None and (k + n_sub) // 1000 > k // 1000:
            bar[0].update(bar[1], completed=k)
        k += n_sub
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise FloatingPointError(f"state diverged at t = {t:.3f} s")
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar[0].update(bar[1], completed=steps)
        bar[0].stop()

    ai, aj = graph.all_pairs(n) if n <= 64 else (np.zeros(0, np.intp), np.zeros(0, np.intp))
    desired_full = np.full((n, n), sw.desired_uniform_m)
    if len(ai):
        d = cfg.desired_pair_m(ai, aj)
        desired_full[ai, aj] = d
        desired_full[aj, ai] = d
    ids = cfg.vehicle_ids
    e_i, e_j = sw.initial_edge_keys // n, sw.initial_edge_keys % n
    if not cfg.controller.connectivity_preservation:
        e_i, e_j = graph.pairs_within(sw.initial_p, sw.comm_max_m)
        if sw.comm_radii_m is not None:      # within each pair's own Delta_ij
            near = (np.linalg.norm(sw.initial_p[e_i] - sw.initial_p[e_j], axis=1)
                    < pair_comm_m(sw, e_i, e_j))
            e_i, e_j = e_i[near], e_j[near]
    return Recording(
        case=cfg.case or "default", model=model_name,
        vehicle_ids=ids, obstacle_ids=[o.id for o in cfg.obstacles],
        t_s=np.array(rec["t"]), p_enu_m=np.array(rec["p"]), v_enu_mps=np.array(rec["v"]),
        obstacle_p_enu_m=np.array(rec["o"]).reshape(len(rec["t"]), len(obstacles), 3),
        euler_rad=np.array(rec["eul"]), euler_des_rad=np.array(rec["euld"]),
        thrust_n=np.array(rec["thr"]), torque_nm=np.array(rec["tau"]), u_n=np.array(rec["u"]),
        sat_thrust=np.array(rec["st"]), sat_tilt=np.array(rec["sa"]), lambda2=np.array(rec["l2"]),
        comm_radius_m=sw.geom.comm_radius_m, min_separation_m=sw.geom.min_separation_m,
        obstacle_min_separation_m=sw.geom.obstacle_min_separation_m, eps_m=sw.gains.eps_m,
        desired_m=desired_full,
        initial_edges=[(ids[a], ids[b]) for a, b in zip(e_i, e_j)],
        wall_time_s=wall, events=[],
        home_z_m=None if cfg.sim.ground_z_m is None else [cfg.sim.ground_z_m] * n,
        min_height_m=cfg.mission.min_height_m,
        reference_p_enu_m=np.array(ref_rows) if mission is not None else None,
        reference_level=mission is not None and mission.params.level,
        comm_radii_m=None if sw.comm_radii_m is None else sw.comm_radii_m.tolist(),
    )


@numba.njit(cache=True, error_model="numpy")
def _point_mass_loop(k0, k1, steps, record_every, dt, p, v, h, obs_p, obs_v,
                     pairs_i, pairs_j, desired, attract, comm, drag, mass, fp, ip,
                     has_limits, t_min, t_max, tilt_max, yaw, no_override,
                     has_safety, env_min, env_max, env_tilt, alpha, alpha_up, floor_z, ceiling_z,
                     sp,
                     u_raw, s, h_next, v_hat, grad, active, grad_o, b, dist, dist_o,
                     u, thrust, euler_des, sat_t, sat_a,
                     rec_p, rec_v, rec_eul, rec_thr, rec_u, rec_st, rec_sa, rec_act):
    """Steps k0 <= k < k1 of the point-mass simulation, in place.

    At each step: controller (9)-(13) at p, v (``control_step_kernel``), the safety
    layer (``safety.safety_kernel``) if ``has_safety``, saturation and (27), record if ``k % record_every == 0``, then (unless
    k == steps) one RK4 step of (3) with u held. ``comm``: each pair's Delta_ij of a mixed
    fleet, or empty (the one Delta of ``fp``). ``obs_p``/``obs_v`` hold the
    obstacle states of steps k0..k1-1. Returns the step at which the state
    became non-finite, or -1.
    """
    n = p.shape[0]
    no_look = np.zeros(0)       # the one lookahead of sp for every vehicle
    safe_active, safe_infeasible = np.zeros(n, np.bool_), np.zeros(n, np.int64)
    floor_margin, ceiling_margin = np.empty(n), np.empty(n)
    no_dist = np.zeros((0, 3))
    for k in range(k0, k1):
        o = k - k0
        control_step_kernel(p, v, h, obs_p[o], obs_v[o], pairs_i, pairs_j, desired, attract,
                            comm, drag, dt, fp, ip, False, no_override,
                            u_raw, s, h_next, v_hat, grad, active, grad_o, b, dist, dist_o)
        if has_safety:
            safety_kernel(n, p, v, u_raw, mass, drag, env_min, env_max, env_tilt, alpha, alpha_up,
                          pairs_i, pairs_j, attract, comm, obs_p[o], obs_v[o], floor_z, ceiling_z,
                          sp, u_raw, safe_active, safe_infeasible, floor_margin, ceiling_margin,
                          no_dist, no_look)
        for a in range(n):
            h[a, 0], h[a, 1], h[a, 2] = h_next[a, 0], h_next[a, 1], h_next[a, 2]
            (u[a, 0], u[a, 1], u[a, 2], thrust[a], euler_des[a, 0], euler_des[a, 1],
             sat_t[a], sat_a[a]) = setpoint1(u_raw[a, 0], u_raw[a, 1], u_raw[a, 2], mass[a],
                                             yaw, has_limits, t_min[a], t_max[a], tilt_max[a])
            euler_des[a, 2] = yaw
        if k % record_every == 0:
            r = k // record_every
            for a in range(n):
                for c in range(3):
                    rec_p[r, a, c] = p[a, c]
                    rec_v[r, a, c] = v[a, c]
                    rec_eul[r, a, c] = euler_des[a, c]
                    rec_u[r, a, c] = u[a, c]
                rec_thr[r, a] = thrust[a]
                rec_st[r, a] = sat_t[a]
                rec_sa[r, a] = sat_a[a]
            for e in range(pairs_i.shape[0]):
                rec_act[r, e] = active[e] and dist[e] > 0
        if k == steps:
            break
        finite = True
        for a in range(n):
            for c in range(3):
                pc, vc = point_mass_rk4_1(p[a, c], v[a, c], u[a, c], mass[a], drag[a, c], dt)
                p[a, c], v[a, c] = pc, vc
                finite = finite and np.isfinite(pc) and np.isfinite(vc)
        if not finite:
            return k
    return -1


def _run_point_mass_fused(cfg, sw: SwarmModel, obstacles, p, v, steps, record_every, dt, bar):
    """The point-mass loop of :func:`run` in blocks of ``_BLOCK_STEPS`` fused-kernel steps."""
    n, af = sw.n, sw.airframe
    i, j, desired, attract = pair_terms(cfg, sw, p)
    comm = pair_comm_m(sw, i, j)
    pairs = (_as(i, np.int64, (len(i),)), _as(j, np.int64, (len(i),)),
             _as(desired, np.float64, (len(i),)), _as(attract, np.bool_, (len(i),)),
             np.zeros(0) if comm is None else _as(comm, np.float64, (len(i),)))
    p, v = _as(p, np.float64, (n, 3)).copy(), _as(v, np.float64, (n, 3)).copy()
    drag, mass = _as(af.drag_nspm, np.float64, (n, 3)), _as(af.mass_kg, np.float64, (n,))
    fp, ip = kernel_params(sw.gains, sw.geom)
    lim = sw.limits
    t_min, t_max, tilt = ((_as(x, np.float64, (n,)) for x in
                           (lim.thrust_min_n, lim.thrust_max_n, lim.tilt_max_rad))
                          if lim is not None else (np.zeros(n),) * 3)
    h = np.full((n, 3), np.nan)   # the filter (13) starts at its input
    env = sw.envelope
    safety_args = (sw.safety is not None,
                   *(_as(x, np.float64, (n,)) for x in (env.thrust_min_n, env.thrust_max_n,
                                                        env.tilt_max_rad, *sw.brake_mps2,
                                                        sw.floor_z_m, sw.ceiling_or_nan_m)),
                   safety_kernel_params(sw.safety) if sw.safety is not None
                   else np.zeros(12))
    m, e = len(obstacles), len(i)
    work = [np.empty((n, 3)) for _ in range(4)] + [
        np.empty((n, 3)), np.empty(e, np.bool_), np.empty((n, m, 3)), np.empty((n, m), np.bool_),
        np.empty(e), np.empty((n, m))]
    u, thrust, euler_des = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
    sat_t, sat_a = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    n_rec = steps // record_every + 1
    rec_p, rec_v, rec_eul, rec_u = (np.empty((n_rec, n, 3)) for _ in range(4))
    rec_thr = np.empty((n_rec, n))
    rec_st, rec_sa = np.empty((n_rec, n), np.bool_), np.empty((n_rec, n), np.bool_)
    rec_act = np.empty((n_rec, e), np.bool_)
    rec_o = np.empty((n_rec, m, 3))
    for k0 in range(0, steps + 1, _BLOCK_STEPS):
        k1 = min(k0 + _BLOCK_STEPS, steps + 1)
        ks = np.arange(k0, k1)
        obs_p, obs_v = obstacle_states_at(obstacles, ks * dt)
        obs_p, obs_v = (np.ascontiguousarray(x) for x in (obs_p, obs_v))
        rows = ks % record_every == 0
        rec_o[ks[rows] // record_every] = obs_p[rows]
        bad = _point_mass_loop(k0, k1, steps, record_every, dt, p, v, h, obs_p, obs_v, *pairs,
                               drag, mass, fp, ip, lim is not None, t_min, t_max, tilt,
                               float(sw.yaw_rad), np.zeros((n, 3)), *safety_args, *work,
                               u, thrust, euler_des, sat_t, sat_a,
                               rec_p, rec_v, rec_eul, rec_thr, rec_u, rec_st, rec_sa, rec_act)
        if bad >= 0:
            raise FloatingPointError(f"state diverged at t = {bad * dt:.3f} s")
        if bar is not None:
            bar[0].update(bar[1], completed=min(k1, steps))
    l2 = graph.algebraic_connectivity_series(n, pairs[0], pairs[1], rec_act)
    return {"t": list(np.arange(n_rec) * record_every * dt), "p": rec_p, "v": rec_v, "o": rec_o,
            "eul": rec_eul, "euld": rec_eul.copy(), "thr": rec_thr, "tau": np.zeros((n_rec, n, 3)),
            "u": rec_u, "st": rec_st, "sa": rec_sa, "l2": l2}


def _progress(enabled: bool, total: int):
    if not enabled:
        return None
    from rich.progress import Progress
    prog = Progress(transient=False)
    prog.start()
    return prog, prog.add_task("simulating", total=total)
