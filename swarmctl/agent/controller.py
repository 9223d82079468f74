"""One vehicle's share of the distributed controller, from what it actually hears.

Pure: given the ego state, the neighbour states that arrived over the bus
(position, velocity, sliding variable) and the obstacles detected, it builds
the local problem (ego at index 0, heard neighbours after it) and runs the
same `control_step` the simulator runs for the whole swarm. Only the ego row
is used. The graph (6)-(7) is therefore formed from what arrives.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..config import ScenarioCfg
from ..config.disturbance import observer_on
from ..control.lag import guaranteed_obstacle_speed_mps
from ..control.position import control_step
from ..control.reference import MissionParams, moving_frame_step
from ..control.rejoin import rejoin_force, rejoin_stop_m
from ..control.safety import envelope_accel_mps2, floor_ceiling_filter, safety_filter
from ..control.thrust import G_MPS2, setpoint_from_force_one
from ..frames import euler_zyx_to_rot
from ..domain.model import build_model, safety_params
from ..domain.mission import flight_plan
from .missions import ReferenceSchedule
from ..control.disturbance import disturbance_cap_mps2, disturbance_step1, heard_centroid


STALE_CLOCK_S = 0.1        # a mission clock this far behind vehicle time is not stepping


@dataclass(frozen=True)
class HeardNeighbour:
    """A neighbour's state as heard; vectors are (3,) arrays or 3-tuples."""
    vehicle_id: int
    p_enu_m: np.ndarray | tuple
    v_enu_mps: np.ndarray | tuple
    s_mps: np.ndarray | tuple


@dataclass(frozen=True)
class HeardObstacle:
    """A detected obstacle; vectors are (3,) arrays or 3-tuples."""
    obstacle_id: str
    p_enu_m: np.ndarray | tuple
    v_enu_mps: np.ndarray | tuple


@dataclass(frozen=True)
class AgentSetpoint:
    u_n: np.ndarray            # (3,) saturated virtual input
    s_mps: np.ndarray          # (3,) own sliding variable, published to neighbours
    thrust_n: float
    euler_des_rad: np.ndarray  # (3,) ENU/FLU ZYX
    r_des_enu_flu: np.ndarray  # (3,3)
    thrust_saturated: bool
    tilt_saturated: bool
    linked_ids: tuple          # neighbours with a_ij = 1 this step
    obstacle_ids: tuple        # obstacles with b_ik = 1 and a non-zero force
    safety_active: bool = False         # the safety layer changed u of (12)
    safety_infeasible: int = 0          # 1: connectivity rows dropped, 3: ceiling too, 2: still
    floor_margin_m: float = float("inf")  # height above the floor (inf: no floor known)
    ceiling_margin_m: float = float("inf")  # height below the ceiling (inf: none)


def _ego_only(k: int, z: float) -> np.ndarray:
    """(k+1,) NaN but for the ego row 0: a floor or ceiling only the ego's is known."""
    out = np.full(k + 1, np.nan)
    out[0] = z
    return out


@dataclass
class AgentController:
    """The controller state of one vehicle (the filter h_i of (13))."""

    cfg: ScenarioCfg
    vehicle_id: int
    desired_override_m: dict = field(default_factory=dict)  # {neighbour id: d_ij}
    _h: np.ndarray | None = None
    # the virtual leader (docs/paper-mapping.md items 22-24): the Routes operator commands
    # installed (in force now: ``reference``; None: the config's) and the mission clock they
    # run on (seconds of flight since the controller was reset at engagement)
    references: ReferenceSchedule = field(default_factory=ReferenceSchedule)
    mission_time_s: float = 0.0
    # `stop` levels the formation first: every vehicle to this altitude (swarm frame) with
    # the level-flight law before it lands (None: as configured)
    level_z_m: float | None = None

    def __post_init__(self):
        self._model = build_model(self.cfg)
        self._config_desired_m: dict | None = None
        ids = self.cfg.vehicle_ids
        if self.vehicle_id not in ids:
            raise ValueError(f"vehicle {self.vehicle_id} is not in the config (ids {ids})")
        self._index = ids.index(self.vehicle_id)
        n = len(ids)
        # mixed fleets: Delta_ij = min(own Delta_i, the neighbour's Delta_j) by neighbour id
        # (None: every pair the one Delta, the kernels' scalar path)
        radii = self.cfg.comm_radius_by_id()
        self._comm = ({vid: min(r, radii[self.vehicle_id]) for vid, r in radii.items()}
                      if self.cfg.mixed_comm else None)
        keys = set(self._model.initial_edge_keys.tolist())
        self._attract = {}
        for k, other in enumerate(ids):
            if other == self.vehicle_id:
                continue
            a, b = min(k, self._index), max(k, self._index)
            self._attract[other] = (a * n + b) in keys
        af = self.cfg.airframe_of(self.cfg.vehicles[self._index])
        self.mass_kg = af.mass_kg
        self.drag_nspm = np.asarray(af.drag_nspm, float)
        lim = self._model.limits
        self._limits = None if lim is None else tuple(
            float(np.atleast_1d(x)[self._index])
            for x in (lim.thrust_min_n, lim.thrust_max_n, lim.tilt_max_rad))
        self._shape_cache: dict = {}
        self._terms_cache: dict = {}
        # None: the paper's law alone; with the disturbance observer on (item 32) the
        # centroid anchor's Hold at the take-off centroid when nothing else is configured
        self.observer_on = observer_on(self.cfg)
        self.mission = flight_plan(self.cfg, self.observer_on)
        dc = self.cfg.controller.disturbance
        self._dob = dc
        self._dob_cap = disturbance_cap_mps2(np.array([self.mass_kg]),
                                             *(np.array([x]) for x in self._model_envelope()),
                                             dc.max_share)
        self.d_hat_enu_mps2 = np.full(3, np.nan)    # the observer's estimate (NaN: none yet)
        self._dob_prev = None                       # (t_s, v, u applied) of the last step
        self._u_model = np.full((1, 3), np.nan)
        self._slots = {}
        if self.mission is not None and self.mission.slots_enu_m is not None:
            self._slots = {vid: self.mission.slots_enu_m[k] for k, vid in enumerate(ids)}
        self._h_slot = None
        self._t0_s = None
        self._yaw_rad = self._model.yaw_rad       # psi_d of (27) now (see reset)
        alpha, alpha_up = self._model.brake_mps2
        self._brake = {vid: (float(alpha[k]), float(alpha_up[k])) for k, vid in enumerate(ids)}
        env = self._model.envelope
        self._envelope = self._envelope_cfg = tuple(
            float(np.atleast_1d(x)[self._index])
            for x in (env.thrust_min_n, env.thrust_max_n, env.tilt_max_rad))
        # the barriers' lookahead: the config's (latency) until set_actuation adds the lag (the
        # floor and ceiling rows of the paper's law alone and its hold use the same)
        self.lookahead_s = self.cfg.controller.safety.lookahead_s
        self.actuation_lag_s = 0.0
        self.drag_seen_per_s: float | None = None   # set_actuation: drag seen in flight

    def set_actuation(self, lag_s: float, thrust_max_n: float | None = None,
                      drag_per_s: float | None = None, tilt_max_rad: float | None = None) -> None:
        """The vehicle's identified actuation (docs/paper-mapping.md item 31): the barriers
        look ahead by the config's lookahead (the link's latency) plus ``lag_s`` (setpoint
        to tilt), and plan with at most ``thrust_max_n`` (the thrust a full throttle gives,
        from the hover estimate) and tilt (the autopilot's angle limit), never more than the
        config's envelope. ``drag_per_s``: the linear drag seen in flight, for the
        guaranteed obstacle speed only."""
        lag = min(max(float(lag_s), 0.0), 1.0) if math.isfinite(lag_s) else 1.0
        self.actuation_lag_s = lag
        self.lookahead_s = self.cfg.controller.safety.lookahead_s + lag
        t_min, t_max, tilt = self._envelope_cfg
        if drag_per_s is not None and math.isfinite(drag_per_s):
            self.drag_seen_per_s = max(float(drag_per_s), 0.0)
        if tilt_max_rad is not None and math.isfinite(tilt_max_rad) and tilt_max_rad > 0.0:
            tilt = min(tilt, float(tilt_max_rad))
            if self._limits is not None:
                self._limits = (self._limits[0], self._limits[1], min(self._limits[2], tilt))
        if thrust_max_n is not None and math.isfinite(thrust_max_n):
            # never below 1.05 m g: a wrong estimate must not take away all climb authority
            t_max = min(t_max, max(float(thrust_max_n), 1.05 * self.mass_kg * G_MPS2, t_min))
        if (t_min, t_max, tilt) != self._envelope:
            self._envelope = (t_min, t_max, tilt)
            omni, up = envelope_accel_mps2(self.mass_kg, t_min, t_max, tilt)
            bf = self.cfg.controller.safety.brake_fraction
            self._brake[self.vehicle_id] = (float(bf * omni), float(bf * up))
            self._terms_cache.clear()

    @property
    def guaranteed_obstacle_mps(self) -> float | None:
        """The head-on obstacle speed the safety layer guarantees delta_o against with the
        actuation identified (control/lag.py (G)); None without the layer."""
        sp = self._model.safety
        if sp is None:
            return None
        drag = float(max(self.drag_nspm[0], self.drag_nspm[1])) / self.mass_kg
        if self.drag_seen_per_s is not None:
            drag = max(drag, self.drag_seen_per_s)
        return guaranteed_obstacle_speed_mps(sp.obstacle_range_m, sp.obstacle_clearance_m,
                                             self._brake[self.vehicle_id][0], self.lookahead_s,
                                             drag)

    def _model_envelope(self):
        env, k = self._model.envelope, self._index
        return tuple(float(np.atleast_1d(x)[k])
                     for x in (env.thrust_min_n, env.thrust_max_n, env.tilt_max_rad))

    def _observe(self, v_enu_mps, t_s, dt_s: float) -> np.ndarray:
        """Update d_hat from the velocity change since the last step and the force applied
        over it (item 32); returns the compensation -m d_hat (zeros while off or unknown)."""
        if not self.observer_on:
            return np.zeros(3)
        v = np.asarray(v_enu_mps, float)
        prev = self._dob_prev
        if prev is not None:
            gap = dt_s if (t_s is None or prev[0] is None) else float(t_s) - prev[0]
            if 0.0 < gap <= self._dob.max_gap_s:
                disturbance_step1(self.d_hat_enu_mps2, self._u_model[0], prev[1], v, prev[2],
                                  self.mass_kg, self.drag_nspm, gap, self._dob.actuator_tau_s,
                                  self._dob.tau_s, float(self._dob_cap[0, 0]),
                                  float(self._dob_cap[0, 1]))
        d = self.d_hat_enu_mps2
        if d[0] != d[0] or d[1] != d[1] or d[2] != d[2]:     # NaN: no estimate yet
            d = np.nan_to_num(d)
        return -self.mass_kg * d

    @property
    def gains(self):
        return self._model.gains

    @property
    def geometry(self):
        return self._model.geom

    @property
    def safety(self):
        """The safety layer's parameters (None: the paper's law alone)."""
        return self._model.safety

    def comm_radius_to(self, other_id: int) -> float:
        """Delta_ij to ``other_id``: min(own Delta_i, its Delta_j) (the one Delta unless the
        fleet is mixed)."""
        if self._comm is None:
            return self._model.geom.comm_radius_m
        return self._comm.get(other_id, self._comm[self.vehicle_id])

    def desired_m(self, other_id: int) -> float:
        if other_id in self.desired_override_m:
            return float(self.desired_override_m[other_id])
        got = self._config_desired().get(other_id)
        if got is not None:
            return got
        key = f"{min(other_id, self.vehicle_id)}-{max(other_id, self.vehicle_id)}"
        return float(self.cfg.formation.pairs.get(key, self.cfg.formation.desired_m))

    def _config_desired(self) -> dict:
        """The config's d_ij to every other vehicle (its shape, pairs or one d), once."""
        if self._config_desired_m is None:
            ids = self.cfg.vehicle_ids
            if self.cfg.formation.shape is not None:
                me = ids.index(self.vehicle_id)
                d = self.cfg.desired_pair_m([me] * len(ids), list(range(len(ids))))
                self._config_desired_m = {vid: float(d[k]) for k, vid in enumerate(ids)}
            else:
                pairs, d = self.cfg.formation.pairs, self.cfg.formation.desired_m
                me = self.vehicle_id
                self._config_desired_m = {
                    vid: float(pairs.get(f"{min(vid, me)}-{max(vid, me)}", d)) for vid in ids}
        return self._config_desired_m

    def neighbour_terms(self, ids: tuple) -> tuple:
        """(desired (k,), attract (k,), comm (k,) | None, brake (2, k+1)) for the heard
        neighbours ``ids`` (k of them; brake's column 0 is the ego's): the per-pair terms
        of (9)-(10), (37)/(38) and the safety layer, as ``step`` builds them, cached by the
        heard set while ``desired_override_m`` is unchanged (shared arrays, not to be
        written to; read-only ones would be another type for the numba kernels)."""
        over = self.desired_override_m
        token = tuple(over.items()) if over else ()
        got = self._terms_cache.get(ids)
        if got is not None and got[0] == token:
            return got[1]
        desired = np.array([self.desired_m(i) for i in ids], float)
        attract = np.array([self._attract.get(i, False) for i in ids], bool)
        comm = None if self._comm is None else np.array(
            [self._comm.get(i, self._comm[self.vehicle_id]) for i in ids], float)
        own = self._brake[self.vehicle_id]
        brake = np.array([own] + [self._brake.get(i, own) for i in ids], float).reshape(-1, 2).T
        terms = (desired, attract, comm, brake)    # shared by the steps: never written to
        if len(self._terms_cache) >= 256:      # heard sets churn at the edge of range
            self._terms_cache.clear()
        self._terms_cache[ids] = (token, terms)
        return terms

    @property
    def slots(self) -> dict:
        """vehicle id -> slot offset c_i in force (empty: no slot term)."""
        return dict(self._slots)

    def set_slots(self, slots_by_id: dict | None) -> None:
        """New slot offsets c_i (vehicle id -> (3,)), e.g. of a ``formation set --preset``."""
        self._slots = {} if not slots_by_id else {int(k): np.asarray(v, float)
                                                  for k, v in slots_by_id.items()}

    @property
    def limits(self) -> tuple[float, float, float] | None:
        """(thrust_min_n, thrust_max_n, tilt_max_rad) the setpoints are saturated to, or None."""
        return self._limits

    def reset(self, yaw_enu_rad: float | None = None) -> None:
        """Forget the filter state (the next step starts it at its input); start psi_d of
        (27) at ``yaw_enu_rad`` (the vehicle's heading when it engages; None: at
        ``controller.yaw_enu_rad``), from where each step turns it toward the configured
        psi_d at ``controller.yaw_rate_dps`` instead of commanding a step in yaw."""
        self._h = None
        self._h_slot = None     # the mission clock runs on: a held vehicle resumes on r(t) of now
        self._dob_prev = None   # no velocity difference across a hand-over (d_hat is kept)
        self._yaw_rad = self._model.yaw_rad if yaw_enu_rad is None else float(yaw_enu_rad)

    def sync_mission_clock(self, t_s: float) -> None:
        """Move the mission clock to vehicle time ``t_s`` (it runs on the steps; on hold
        or in a hand-over there are none, and a route planned on a stale clock would
        start in the past: r(t) jumps ahead)."""
        if self._t0_s is not None and t_s is not None and math.isfinite(t_s):
            behind = float(t_s) - self._t0_s - self.mission_time_s
            # in formation the clock is at most a step behind, the same for every agent of a
            # lockstep frame: left alone, every agent plans the same r(t) from it
            if behind > STALE_CLOCK_S:
                self.mission_time_s += behind

    @property
    def mission_origin_s(self) -> float | None:
        """Vehicle time at which the mission clock read 0 (None: no step on vehicle time yet):
        mission time = vehicle time - this."""
        return self._t0_s

    @property
    def hold_safety(self):
        """The safety layer's parameters on hold (paper-mapping item 30): the formation's,
        and with the paper's law alone (``controller.safety.mode: paper``) the same
        barriers as in the default mode: a held vehicle avoids in either mode. Level
        flight keeps its obstacle barriers in the plane, as in formation."""
        got = getattr(self, "_hold_safety", None)
        if got is None:
            base = self._model.safety
            if base is None:
                env = self._model.envelope
                base = safety_params(self.cfg, self._model.airframe.mass_kg, env, mode="cbf")[0]
            if self.mission_params.level:
                base = replace(base, horizontal_obstacles=True)
            got = self._hold_safety = base
        return got

    def _safety_for(self, ref):
        """The safety layer's parameters for this step: level flight (a reference in force
        with the level law) keeps its obstacle barriers in the plane (paper-mapping item 27)."""
        base = self._model.safety
        if ref is None or not self.mission_params.level:
            return base
        cached = getattr(self, "_safety_level", None)
        if cached is None or cached[0] is not base:
            cached = self._safety_level = (base, replace(base, horizontal_obstacles=True))
        return cached[1]

    @property
    def reference(self):
        """The operator's Route in force now on the mission clock (None: the config's
        reference); one installed to start later (``references.install``) takes over then."""
        return self.references.now(self.mission_time_s)

    @reference.setter
    def reference(self, route) -> None:
        self.references.set(route)

    def reference_state(self, t_s: float | None = None):
        """(r, r', r'') in force at mission time ``t_s`` (default now); None without any."""
        t = self.mission_time_s if t_s is None else t_s
        active = self.reference if t_s is None else self.references.at(t)
        if active is not None:
            ref = active.state(t)
        elif self.mission is not None:
            ref = self.mission.reference(t)
        elif self.level_z_m is None:
            return None
        else:
            ref = (np.zeros(3), np.zeros(3), np.zeros(3))
        if self.level_z_m is not None:
            r, rd, rdd = (np.array(x, float) for x in ref)
            r[2], rd[2], rdd[2] = self.level_z_m, 0.0, 0.0
            ref = (r, rd, rdd)
        return ref

    @property
    def mission_params(self) -> MissionParams:
        """The mission terms in force (level while ``level_z_m`` is set by `stop`)."""
        params = self.mission.params if self.mission is not None else MissionParams()
        if self.level_z_m is not None and not params.level:
            params = replace(params, level=True, band=None)
        return params

    def _yaw_step(self, dt_s: float) -> float:
        """psi_d for this step: one rate-limited step of the shortest turn to the target."""
        target = self._model.yaw_rad
        err = math.remainder(target - self._yaw_rad, 2.0 * math.pi)
        limit = math.radians(self.cfg.controller.yaw_rate_dps) * dt_s
        self._yaw_rad = target if abs(err) <= limit else self._yaw_rad + math.copysign(limit, err)
        return self._yaw_rad

    def _fixed_arrays(self, k: int):
        """Pair indices (ego 0 with each heard neighbour) and drag rows for k neighbours."""
        got = self._shape_cache.get(k)
        if got is None:
            got = (np.zeros(k, np.intp), np.arange(1, k + 1, dtype=np.intp),
                   np.tile(self.drag_nspm, (k + 1, 1)))
            self._shape_cache[k] = got
        return got

    def step(self, p_enu_m, v_enu_mps, neighbours: list[HeardNeighbour],
             obstacles: list[HeardObstacle], dt_s: float,
             floor_z_m: float = float("nan"), lost_ids=(), lost_p_enu_m=(),
             t_s: float | None = None, ceiling_z_m: float = float("nan"),
             home_z_m: float = float("nan")) -> AgentSetpoint:
        """(8)-(13) on what is heard, the rejoin pull toward ``lost_p_enu_m`` (last heard
        positions of the lost initial neighbours ``lost_ids``), the safety layer (floor
        ``floor_z_m``, ceiling ``ceiling_z_m``, swarm frame, NaN: none), then saturation
        and (27). ``home_z_m``: the vehicle's home in the swarm frame, which the altitude
        band is measured from (NaN: not known yet, no band)."""
        k = len(neighbours)
        p, v, s_given, h = np.empty((k + 1, 3)), np.empty((k + 1, 3)), np.empty((k + 1, 3)), \
            np.zeros((k + 1, 3))
        p[0], v[0], s_given[0] = p_enu_m, v_enu_mps, np.nan
        for row, nb in enumerate(neighbours, 1):
            p[row], v[row], s_given[row] = nb.p_enu_m, nb.v_enu_mps, nb.s_mps
        pairs_i, pairs_j, drag = self._fixed_arrays(k)
        desired, attract, comm, brake = self.neighbour_terms(
            tuple(nb.vehicle_id for nb in neighbours))
        m = len(obstacles)
        obs_p, obs_v = np.empty((m, 3)), np.empty((m, 3))
        for row, o in enumerate(obstacles):
            obs_p[row], obs_v[row] = o.p_enu_m, o.v_enu_mps
        h[0] = np.nan if self._h is None else self._h   # NaN: (13) starts at its input
        if t_s is not None:     # vehicle time: the mission clock starts at the first step
            if self._t0_s is None:
                self._t0_s = float(t_s) - self.mission_time_s
            self.mission_time_s = float(t_s) - self._t0_s
        ref = self.reference_state()
        if ref is None:
            out = control_step(p, v, h, obs_p, obs_v, pairs_i, pairs_j, desired, attract, drag,
                               dt_s, self.gains, self.geometry, s_override=s_given,
                               comm_radius_m=comm)
        else:
            ids = [self.vehicle_id] + [nb.vehicle_id for nb in neighbours]
            ids_all = self.cfg.vehicles
            slots = (np.array([self._slots[i] for i in ids]) if self._slots else None)
            params = self.mission_params
            hs = np.full((k + 1, 3), np.nan)
            if self._h_slot is not None:
                hs[0] = self._h_slot
            out, hs_next = moving_frame_step(p, v, h, hs, obs_p, obs_v, pairs_i, pairs_j, desired,
                                             attract, drag, self.mass_kg, dt_s, self.gains,
                                             self.geometry, ref, slots, params,
                                             s_override=s_given, comm_radius_m=comm,
                                             centroid_enu_m=heard_centroid(p, len(ids_all)),
                                             home_z_m=home_z_m if math.isfinite(home_z_m)
                                             else None)
            self._h_slot = hs_next[0].copy()
        if t_s is None:
            self.mission_time_s += dt_s
        self._h = out.h_next_mps[0].copy()
        u_all = out.u_n
        comp = self._observe(v[0], t_s, dt_s)
        if comp.any():
            u_all = u_all.copy()
            u_all[0] += comp
        if len(lost_ids):
            geo = self.geometry
            sep = geo.min_separation_m if self.safety is None else self.safety.separation_m
            speed = self.cfg.mission.rejoin_speed_mps
            stop = [rejoin_stop_m(self.desired_m(j), self.comm_radius_to(j), sep, speed)
                    for j in lost_ids]
            u_all = u_all.copy()
            u_all[0] += rejoin_force(p[0], v[0], lost_p_enu_m, stop, self.mass_kg, speed)
        if self._model.safety is not None:
            f_dist = None
            if comp.any():          # the barriers model the estimated disturbance
                f_dist = np.zeros((k + 1, 3))
                f_dist[0] = -comp
            safe = safety_filter(p, v, u_all, pairs_i, pairs_j, attract, obs_p, obs_v,
                                 _ego_only(k, floor_z_m), self.mass_kg, drag, *self._envelope,
                                 self._safety_for(ref), n_solve=1, brake_mps2=brake,
                                 comm_radius_m=comm, disturbance_n=f_dist,
                                 lookahead_s=self.lookahead_s, ceiling_z_m=_ego_only(k, ceiling_z_m))
        else:       # the paper's law alone: only the floor and ceiling rows (item 38)
            safe = floor_ceiling_filter(p[:1], v[:1], u_all[:1], floor_z_m, self.mass_kg,
                                        drag[:1], *self._envelope, self.hold_safety,
                                        brake[:, :1], self.lookahead_s, ceiling_z_m)
        u_nom, safe_on = safe.u_n[0], bool(safe.active[0])
        infeasible, floor_margin = int(safe.infeasible[0]), float(safe.floor_margin_m[0])
        ceiling_margin = float(safe.ceiling_margin_m[0])
        u_sat, thrust, euler, sat_t, sat_a = setpoint_from_force_one(
            u_nom, self.mass_kg, self._yaw_step(dt_s), self._limits)
        if self.observer_on:
            self._dob_prev = (None if t_s is None else float(t_s), np.array(v[0], float),
                              np.array(u_sat, float))
        linked = tuple(nb.vehicle_id for nb, a in zip(neighbours, out.field.pair_active) if a)
        grad = out.field.obstacle_grad_n[0] if m else ()
        active_obs = tuple(o.obstacle_id for o, b, g in zip(obstacles, out.field.obstacle_active[0], grad)
                           if b and (g[0] or g[1] or g[2]))
        return AgentSetpoint(u_sat, out.s_mps[0], thrust, euler, euler_zyx_to_rot(euler),
                             sat_t, sat_a, linked, active_obs, safe_on, infeasible, floor_margin,
                             ceiling_margin)
