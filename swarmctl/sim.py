"""In-process, deterministic simulation of a scenario (`swarmctl sim`).

Runs the distributed controller for all vehicles at once (the same pure
functions the agents use) against the point-mass model (3) or the full model
(1)+(4)-(5) of `sitl_bridge.dynamics`, and returns a Recording.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from sitl_bridge import dynamics
from sitl_bridge.obstacles import obstacle_states

from .config import G_MPS2, ScenarioCfg
from .control import graph
from .control.position import ControlGains, Geometry, control_step
from .control.thrust import ThrustLimits, setpoint_from_force
from .scenario import build_obstacles


@dataclass(frozen=True)
class SwarmModel:
    """Arrays derived once from a config."""

    gains: ControlGains
    geom: Geometry
    airframe: dynamics.AirframeParams
    limits: ThrustLimits | None
    initial_p: np.ndarray
    initial_v: np.ndarray
    initial_edge_keys: np.ndarray   # sorted i*N+j of pairs with initial distance <= Delta
    desired_uniform_m: float
    yaw_rad: float

    @property
    def n(self) -> int:
        return self.initial_p.shape[0]


def build_model(cfg: ScenarioCfg, ground_z_m=None) -> SwarmModel:
    geo = cfg.geometry
    gains = cfg.controller.to_gains(geo.eps_m)
    afs = [cfg.airframe_of(v) for v in cfg.vehicles]
    mass = np.array([a.mass_kg for a in afs])
    airframe = dynamics.AirframeParams(
        mass_kg=mass,
        inertia_kgm2=np.array([a.inertia_kgm2 for a in afs]),
        drag_nspm=np.array([a.drag_nspm for a in afs]),
        att_kp=np.array([a.att_kp for a in afs]),
        att_kd=np.array([a.att_kd for a in afs]),
        att_law=afs[0].att_law,
        att_zeta1=afs[0].att_zeta1,
        thrust_max_n=np.array([a.thrust_max_mg for a in afs]) * mass * G_MPS2,
        thrust_tau_s=(np.array([a.motor_tau_s for a in afs])
                      if all(a.motor_tau_s > 0 for a in afs) else None),
        torque_max_nm=(np.array([a.torque_max_nm for a in afs])
                       if all(a.torque_max_nm for a in afs) else None),
        ground_z_m=ground_z_m,
    )
    limits = None
    if cfg.controller.saturate:
        limits = ThrustLimits(
            thrust_min_n=np.array([a.thrust_min_mg for a in afs]) * mass * G_MPS2,
            thrust_max_n=airframe.thrust_max_n,
            tilt_max_rad=np.radians([a.tilt_max_deg for a in afs]))
    p0 = cfg.start_positions()
    n = len(p0)
    i, j = graph.pairs_within(p0, geo.comm_radius_m)
    if cfg.controller.connectivity_preservation:
        keys = np.sort(i.astype(np.int64) * n + j)
    else:
        keys = np.zeros(0, np.int64)
    return SwarmModel(gains, geo.to_geometry(), airframe, limits, p0,
                      np.array([v.velocity_enu_mps for v in cfg.vehicles], float), keys,
                      cfg.formation.desired_m, cfg.controller.yaw_enu_rad)


def pair_terms(cfg: ScenarioCfg, model: SwarmModel, p_enu_m):
    """Candidate pairs within Delta, their d_ij and their branch of P^f."""
    n = model.n
    if n <= 64:
        i, j = graph.all_pairs(n)
    else:
        i, j = graph.pairs_within(p_enu_m, model.geom.comm_radius_m)
    keys = i.astype(np.int64) * n + j
    pos = np.searchsorted(model.initial_edge_keys, keys)
    pos = np.minimum(pos, max(len(model.initial_edge_keys) - 1, 0))
    attract = (model.initial_edge_keys[pos] == keys) if len(model.initial_edge_keys) else \
        np.zeros(len(keys), bool)
    if cfg.formation.pairs:
        desired = cfg.desired_pair_m(i, j)
    else:
        desired = np.full(len(i), model.desired_uniform_m)
    return i, j, desired, attract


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
    h = None
    thrust = hover_n.copy()
    euler_des = np.zeros((n, 3))
    euler_des[:, 2] = sw.yaw_rad
    u = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    sat_t = np.zeros(n, bool)
    sat_a = np.zeros(n, bool)

    rec = {k: [] for k in ("t", "p", "v", "o", "eul", "euld", "thr", "tau", "u", "st", "sa", "l2")}
    bar = _progress(progress, steps)
    wall0 = time.perf_counter()
    k = 0
    while True:
        t = k * dt
        obs_p, obs_v = obstacle_states(obstacles, t)
        if k % control_every == 0:
            i, j, desired, attract = pair_terms(cfg, sw, p)
            if h is None:
                h = np.zeros((n, 3))
                first = control_step(p, v, h, obs_p, obs_v, i, j, desired, attract,
                                     af.drag_nspm, dt * control_every, sw.gains, sw.geom)
                h = first.v_hat_mps.copy()  # filter (13) starts at its input
            out = control_step(p, v, h, obs_p, obs_v, i, j, desired, attract, af.drag_nspm,
                               dt * control_every, sw.gains, sw.geom)
            h = out.h_next_mps
            thrust, euler_des, sat = setpoint_from_force(out.u_n, af.mass_kg, sw.yaw_rad, sw.limits)
            u, sat_t, sat_a = sat.u_n, sat.thrust_saturated, sat.tilt_saturated
            field = out.field
        if k % record_every == 0:
            act = field.pair_active & (field.pair_dist_m > 0)
            rec["t"].append(t)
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
            rb, torque = dynamics.step_rigid_body_n(rb, thrust, euler_des, af, dt, n_sub)
            p, v = rb.p_enu_m, rb.v_enu_mps
        else:
            n_sub = 1
            p, v = dynamics.step_point_mass(p, v, u, af, dt)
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
        e_i, e_j = graph.pairs_within(sw.initial_p, sw.geom.comm_radius_m)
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
    )


def _progress(enabled: bool, total: int):
    if not enabled:
        return None
    from rich.progress import Progress
    prog = Progress(transient=False)
    prog.start()
    return prog, prog.add_task("simulating", total=total)
