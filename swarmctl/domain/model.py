"""The swarm model a config defines, shared by `swarmctl sim`, every agent and the fleet.

``build_model`` derives once from a validated config the gains and geometry of
(6)-(13), the airframes (``AirframeParams``), the thrust envelope of (27), the
safety layer's barrier radii and braking accelerations, the initial graph
(the pairs within Delta at the start, a mixed fleet's within each pair's
Delta_ij = min(Delta_i, Delta_j): the attractive branch of P^f, (37)) and
each vehicle's floor. ``pair_terms`` lists a step's candidate pairs with their
d_ij and branch; ``safe_u`` puts u of (12) through the safety layer.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import G_MPS2, ScenarioCfg
from ..control import graph
from ..control.position import ControlGains, Geometry
from ..control.safety import SafetyParams, envelope_accel_mps2, safety_filter
from ..control.thrust import ThrustLimits
from .airframe import AirframeParams

# the floor barrier sits at least this far above home + min_height_m: reaching the floor is
# a breach, and a vehicle pressed down by an obstacle overshoots the barrier by the attitude
# loop's lag over MAVLink
FLOOR_MARGIN_MIN_M = 1.0
ALL_PAIRS_MAX_N = 64     # up to here the candidate pairs are all pairs (fixed edge list)


@dataclass(frozen=True)
class SwarmModel:
    """Arrays derived once from a config."""

    gains: ControlGains
    geom: Geometry
    airframe: AirframeParams
    limits: ThrustLimits | None
    initial_p: np.ndarray
    initial_v: np.ndarray
    initial_edge_keys: np.ndarray   # sorted i*N+j of pairs with initial distance <= Delta
    desired_uniform_m: float
    yaw_rad: float
    envelope: ThrustLimits          # the airframes' thrust and tilt limits (safety layer)
    safety: SafetyParams | None     # None: the paper's law without the barrier layer
    brake_mps2: tuple               # (alpha (N,), alpha_up (N,)) the barriers assume
    floor_z_m: np.ndarray           # (N,) floor of each vehicle in the swarm frame (NaN: none)
    # mixed fleets: (N,) Delta_i, a pair links within Delta_ij = min(Delta_i, Delta_j);
    # None: every pair uses geom.comm_radius_m (the kernels' scalar path)
    comm_radii_m: np.ndarray | None = None
    # (N,) ceiling of each vehicle in the swarm frame, home + mission.max_height_m (NaN: none)
    ceiling_z_m: np.ndarray | None = None

    @property
    def ceiling_or_nan_m(self) -> np.ndarray:
        """``ceiling_z_m`` with None as NaN rows (no ceiling)."""
        return np.full(self.n, np.nan) if self.ceiling_z_m is None else self.ceiling_z_m

    @property
    def n(self) -> int:
        return self.initial_p.shape[0]

    @property
    def comm_max_m(self) -> float:
        """The largest Delta_i: the radius candidate pairs are searched within."""
        return self.geom.comm_radius_m if self.comm_radii_m is None else float(
            max(self.comm_radii_m.max(), self.geom.comm_radius_m))


def initial_edge_ids(cfg: ScenarioCfg) -> list[tuple[int, int]]:
    """The initial graph's edges of (6) as (smaller id, larger id): the pairs in the band
    (delta + eps, Delta_ij - eps) at the config's start positions (the links the law keeps;
    Delta_ij = min(Delta_i, Delta_j), the one Delta unless the fleet is mixed)."""
    p = cfg.start_positions()
    ids = cfg.vehicle_ids
    i, j = graph.all_pairs(len(ids))
    d = np.linalg.norm(p[i] - p[j], axis=1)
    geo = cfg.geometry
    keep = graph.in_band(d, geo.min_separation_m, cfg.pair_comm_m(i, j), geo.eps_m)
    return [(min(ids[a], ids[b]), max(ids[a], ids[b])) for a, b in zip(i[keep], j[keep])]


def build_model(cfg: ScenarioCfg, ground_z_m=None) -> SwarmModel:
    """The arrays of ``cfg`` (``ground_z_m`` overrides ``sim.ground_z_m`` as the floor's base)."""
    geo = cfg.geometry
    gains = cfg.controller.to_gains(geo.eps_m)
    afs = [cfg.airframe_of(v) for v in cfg.vehicles]
    mass = np.array([a.mass_kg for a in afs])
    airframe = AirframeParams(
        mass_kg=mass,
        inertia_kgm2=np.array([a.inertia_kgm2 for a in afs]),
        drag_nspm=np.array([a.drag_nspm for a in afs]),
        att_kp=np.array([a.att_kp for a in afs]),
        att_kd=np.array([a.att_kd for a in afs]),
        att_law=_laws(afs),
        inner_gains=_inner_gains(afs),
        att_zeta1=_paper_zeta1(afs),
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
    radii = cfg.comm_radii_m() if cfg.mixed_comm else None
    i, j = graph.pairs_within(p0, cfg.comm_max_m)
    if radii is not None:       # a pair is an initial edge within its own Delta_ij
        near = np.linalg.norm(p0[i] - p0[j], axis=1) < np.minimum(radii[i], radii[j])
        i, j = i[near], j[near]
    if cfg.controller.connectivity_preservation:
        keys = np.sort(i.astype(np.int64) * n + j)
    else:
        keys = np.zeros(0, np.int64)
    envelope = ThrustLimits(
        thrust_min_n=np.array([a.thrust_min_mg for a in afs]) * mass * G_MPS2,
        thrust_max_n=airframe.thrust_max_n, tilt_max_rad=np.radians([a.tilt_max_deg for a in afs]))
    safety, brake = safety_params(cfg, mass, envelope)
    ground = cfg.sim.ground_z_m if ground_z_m is None else ground_z_m
    floor = np.full(n, np.nan if ground is None else ground + cfg.mission.min_height_m)
    top = cfg.mission.max_height_m
    ceiling = np.full(n, np.nan if ground is None or top is None else ground + top)
    return SwarmModel(gains, geo.to_geometry(), airframe, limits, p0,
                      np.array([v.velocity_enu_mps for v in cfg.vehicles], float), keys,
                      cfg.formation.desired_m, cfg.controller.yaw_enu_rad, envelope, safety,
                      brake, floor, radii, ceiling)


def _laws(afs):
    """One attitude law name for the swarm, or a tuple of one per vehicle when they differ."""
    laws = tuple(a.att_law for a in afs)
    return laws[0] if len(set(laws)) == 1 else laws


def _paper_zeta1(afs) -> float:
    """The swarm's one zeta_1 of the paper's finite-time law: the airframes flying a paper
    law agree on it (the config checks); an autopilot law's airframe has no say."""
    paper = [a.att_zeta1 for a in afs if a.att_law in ("pd", "finite_time")]
    return (paper or [afs[0].att_zeta1])[0]


def _inner_gains(afs):
    """Per-vehicle gains of the px4 / ardupilot laws, None when no vehicle flies one."""
    gains = tuple(a.inner_gains() for a in afs)
    return gains if any(g is not None for g in gains) else None


def safety_params(cfg: ScenarioCfg, mass_kg, envelope: ThrustLimits, mode: str | None = None):
    """The barrier radii of the safety layer (None when ``controller.safety.mode`` is paper)
    and the braking accelerations it assumes, from the config and the airframes.
    ``mode``: instead of the config's (the hold's layer is "cbf" in either mode)."""
    geo, sc = cfg.geometry, cfg.controller.safety
    omni, up = envelope_accel_mps2(mass_kg, envelope.thrust_min_n, envelope.thrust_max_n,
                                   envelope.tilt_max_rad)
    brake = (sc.brake_fraction * omni, sc.brake_fraction * up)
    if (sc.mode if mode is None else mode) == "paper":
        return None, brake
    fence = cfg.mission.fence
    return SafetyParams(
        comm_limit_m=geo.comm_radius_m - geo.eps_m - sc.margin_m,
        separation_m=geo.min_separation_m + geo.eps_m + sc.margin_m,
        obstacle_clearance_m=geo.obstacle_min_separation_m + geo.eps_m + sc.margin_m,
        gamma_ps=sc.gamma_ps, brake_fraction=sc.brake_fraction, lookahead_s=sc.lookahead_s,
        obstacle_range_m=geo.obstacle_detection_m or geo.comm_radius_m,
        hear_range_m=geo.comm_radius_m, floor_margin_m=max(sc.margin_m, FLOOR_MARGIN_MIN_M),
        fence_centre_m=(0.0, 0.0) if fence is None else tuple(fence.centre_enu_m),
        fence_radius_m=np.inf if fence is None else fence.radius_m), brake


def safe_u(model: SwarmModel, p_enu_m, v_enu_mps, u_n, pairs_i, pairs_j, attract, obs_p_enu_m,
           obs_v_enu_mps, horizontal_obstacles: bool = False, disturbance_n=None):
    """u of (12) through the safety layer (unchanged when it is off); ``horizontal_obstacles``:
    level flight, the obstacle barriers in the plane (docs/paper-mapping.md item 27);
    ``disturbance_n`` (N,3): the observer's m d_hat, in the barriers' model (item 32)."""
    if model.safety is None:
        return u_n
    params = replace(model.safety, horizontal_obstacles=True) if horizontal_obstacles \
        else model.safety
    env, af = model.envelope, model.airframe
    return safety_filter(p_enu_m, v_enu_mps, u_n, pairs_i, pairs_j, attract, obs_p_enu_m,
                         obs_v_enu_mps, model.floor_z_m, af.mass_kg, af.drag_nspm,
                         env.thrust_min_n, env.thrust_max_n, env.tilt_max_rad, params,
                         brake_mps2=model.brake_mps2,
                         comm_radius_m=pair_comm_m(model, pairs_i, pairs_j),
                         disturbance_n=disturbance_n, ceiling_z_m=model.ceiling_z_m).u_n


def pair_comm_m(model: SwarmModel, pairs_i, pairs_j):
    """Delta_ij = min(Delta_i, Delta_j) of the listed pairs (vehicle indices), or None when
    every pair has the one Delta (the kernels then take their scalar path)."""
    r = model.comm_radii_m
    if r is None:
        return None
    return np.minimum(r[np.asarray(pairs_i, np.intp)], r[np.asarray(pairs_j, np.intp)])


def pair_terms(cfg: ScenarioCfg, model: SwarmModel, p_enu_m):
    """Candidate pairs within Delta (a mixed fleet: the largest Delta_i), their d_ij and
    their branch of P^f (each pair's Delta_ij: :func:`pair_comm_m`)."""
    n = model.n
    if n <= ALL_PAIRS_MAX_N:
        i, j = graph.all_pairs(n)
    else:
        i, j = graph.pairs_within(p_enu_m, model.comm_max_m)
    keys = i.astype(np.int64) * n + j
    pos = np.searchsorted(model.initial_edge_keys, keys)
    pos = np.minimum(pos, max(len(model.initial_edge_keys) - 1, 0))
    attract = (model.initial_edge_keys[pos] == keys) if len(model.initial_edge_keys) else \
        np.zeros(len(keys), bool)
    if cfg.formation.pairs or cfg.formation.shape is not None:
        desired = cfg.desired_pair_m(i, j)
    else:
        desired = np.full(len(i), model.desired_uniform_m)
    return i, j, desired, attract
