"""One vehicle's share of the distributed controller, from what it actually hears.

Pure: given the ego state, the neighbour states that arrived over the bus
(position, velocity, sliding variable) and the obstacles detected, it builds
the local problem (ego at index 0, heard neighbours after it) and runs the
same `control_step` the simulator runs for the whole swarm. Only the ego row
is used. The graph (6)-(7) is therefore formed from what arrives.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import ScenarioCfg
from ..control.position import control_step
from ..control.thrust import setpoint_from_force
from ..frames import euler_zyx_to_rot
from ..sim import build_model


@dataclass(frozen=True)
class HeardNeighbour:
    vehicle_id: int
    p_enu_m: np.ndarray
    v_enu_mps: np.ndarray
    s_mps: np.ndarray


@dataclass(frozen=True)
class HeardObstacle:
    obstacle_id: str
    p_enu_m: np.ndarray
    v_enu_mps: np.ndarray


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


@dataclass
class AgentController:
    """The controller state of one vehicle (the filter h_i of (13))."""

    cfg: ScenarioCfg
    vehicle_id: int
    desired_override_m: dict = field(default_factory=dict)  # {neighbour id: d_ij}
    _h: np.ndarray | None = None

    def __post_init__(self):
        self._model = build_model(self.cfg)
        ids = self.cfg.vehicle_ids
        if self.vehicle_id not in ids:
            raise ValueError(f"vehicle {self.vehicle_id} is not in the config (ids {ids})")
        self._index = ids.index(self.vehicle_id)
        n = len(ids)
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

    @property
    def gains(self):
        return self._model.gains

    @property
    def geometry(self):
        return self._model.geom

    def desired_m(self, other_id: int) -> float:
        if other_id in self.desired_override_m:
            return float(self.desired_override_m[other_id])
        key = f"{min(other_id, self.vehicle_id)}-{max(other_id, self.vehicle_id)}"
        return float(self.cfg.formation.pairs.get(key, self.cfg.formation.desired_m))

    def reset(self) -> None:
        """Forget the filter state (the next step starts it at its input)."""
        self._h = None

    def step(self, p_enu_m, v_enu_mps, neighbours: list[HeardNeighbour],
             obstacles: list[HeardObstacle], dt_s: float) -> AgentSetpoint:
        p = np.vstack([np.asarray(p_enu_m, float).reshape(1, 3)]
                      + [nb.p_enu_m.reshape(1, 3) for nb in neighbours])
        v = np.vstack([np.asarray(v_enu_mps, float).reshape(1, 3)]
                      + [nb.v_enu_mps.reshape(1, 3) for nb in neighbours])
        s_given = np.vstack([np.full((1, 3), np.nan)] + [nb.s_mps.reshape(1, 3) for nb in neighbours])
        k = len(neighbours)
        pairs_i = np.zeros(k, np.intp)
        pairs_j = np.arange(1, k + 1, dtype=np.intp)
        desired = np.array([self.desired_m(nb.vehicle_id) for nb in neighbours], float)
        attract = np.array([self._attract.get(nb.vehicle_id, False) for nb in neighbours], bool)
        obs_p = np.array([o.p_enu_m for o in obstacles], float).reshape(-1, 3)
        obs_v = np.array([o.v_enu_mps for o in obstacles], float).reshape(-1, 3)
        drag = np.tile(self.drag_nspm, (k + 1, 1))
        h = np.zeros((k + 1, 3))
        h[0] = np.nan if self._h is None else self._h   # NaN: (13) starts at its input
        out = control_step(p, v, h, obs_p, obs_v, pairs_i, pairs_j, desired, attract, drag, dt_s,
                           self.gains, self.geometry, s_override=s_given)
        self._h = out.h_next_mps[0].copy()
        limits = self._model.limits
        if limits is not None:
            limits = type(limits)(np.atleast_1d(limits.thrust_min_n)[self._index],
                                  np.atleast_1d(limits.thrust_max_n)[self._index],
                                  np.atleast_1d(limits.tilt_max_rad)[self._index])
        thrust, euler, sat = setpoint_from_force(out.u_n[:1], self.mass_kg,
                                                 self._model.yaw_rad, limits)
        linked = tuple(nb.vehicle_id for nb, a in zip(neighbours, out.field.pair_active) if a)
        g_o = np.linalg.norm(out.field.obstacle_grad_n[0], axis=-1) if len(obstacles) else []
        active_obs = tuple(o.obstacle_id for o, b, g in zip(obstacles, out.field.obstacle_active[0], g_o)
                           if b and g > 0)
        return AgentSetpoint(sat.u_n[0], out.s_mps[0], float(thrust[0]), euler[0],
                             euler_zyx_to_rot(euler[0]), bool(sat.thrust_saturated[0]),
                             bool(sat.tilt_saturated[0]), linked, active_obs)
