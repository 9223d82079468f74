"""The hold's step over an agent controller's terms (docs/paper-mapping.md item 30):
(H1) toward the hold point stepped aside for obstacles (H3), through the safety layer
(H2), then saturation and (27). The hold loop (agent/hold.py) flies it."""
from __future__ import annotations

import numpy as np

from ..control.hold import HOLD_GAINS, YIELD_MARGIN_M, hold_input_n, yield_offset_m
from ..control.safety import safety_filter
from ..control.thrust import setpoint_from_force_one
from ..frames import euler_zyx_to_rot
from .controller import AgentController, AgentSetpoint, HeardNeighbour, HeardObstacle, _ego_only


def hold_step(ctl: AgentController, p_enu_m, v_enu_mps, p_hold_enu_m, yaw_enu_rad: float,
              neighbours: list[HeardNeighbour], obstacles: list[HeardObstacle],
              floor_z_m: float = float("nan"),
              ceiling_z_m: float = float("nan")) -> AgentSetpoint:
    """One step of the hold (docs/paper-mapping.md item 30): (H1) toward
    ``p_hold_enu_m`` stepped aside for the obstacles (H3), through the safety layer
    (H2), with separation rows to the heard ``neighbours`` (no connectivity rows), the
    ``obstacles``, the floor ``floor_z_m`` and the ceiling ``ceiling_z_m`` (swarm frame,
    NaN: none); then saturation and (27) at the fixed heading ``yaw_enu_rad``. ``s_mps`` is 0: a held vehicle flies no sliding surface."""
    k, m = len(neighbours), len(obstacles)
    p, v = np.empty((k + 1, 3)), np.zeros((k + 1, 3))
    p[0], v[0] = p_enu_m, v_enu_mps
    for row, nb in enumerate(neighbours, 1):
        p[row], v[row] = nb.p_enu_m, nb.v_enu_mps
    obs_p, obs_v = np.empty((m, 3)), np.empty((m, 3))
    for row, o in enumerate(obstacles):
        obs_p[row], obs_v[row] = o.p_enu_m, o.v_enu_mps
    pairs_i, pairs_j, drag = ctl._fixed_arrays(k)
    _, _, comm, brake = ctl.neighbour_terms(tuple(nb.vehicle_id for nb in neighbours))
    u = np.zeros((k + 1, 3))
    sp = ctl.hold_safety
    target = np.asarray(p_hold_enu_m, float) + yield_offset_m(
        p_hold_enu_m, obs_p, obs_v, sp.obstacle_clearance_m + YIELD_MARGIN_M,
        sp.horizontal_obstacles)
    u[0] = hold_input_n(p[0], v[0], target, ctl.mass_kg, ctl.drag_nspm, HOLD_GAINS)
    safe = safety_filter(p, v, u, pairs_i, pairs_j, np.zeros(k, np.bool_), obs_p, obs_v,
                         _ego_only(k, floor_z_m), ctl.mass_kg, drag, *ctl._envelope, sp,
                         n_solve=1, brake_mps2=brake, comm_radius_m=comm,
                         lookahead_s=ctl.lookahead_s,
                         ceiling_z_m=_ego_only(k, ceiling_z_m))
    u_sat, thrust, euler, sat_t, sat_a = setpoint_from_force_one(
        safe.u_n[0], ctl.mass_kg, float(yaw_enu_rad), ctl._limits)
    return AgentSetpoint(u_sat, np.zeros(3), thrust, euler, euler_zyx_to_rot(euler), sat_t,
                         sat_a, (), tuple(o.obstacle_id for o in obstacles),
                         bool(safe.active[0]), int(safe.infeasible[0]),
                         float(safe.floor_margin_m[0]), float(safe.ceiling_margin_m[0]))


__all__ = ["hold_step"]
