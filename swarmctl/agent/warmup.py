"""Compile the control kernels before the vehicle flies on them.

numba compiles a kernel the first time it is called with each set of argument types,
and after an install or an upgrade (swarmctl/kernel_cache.py) nothing is cached: the
first formation step then took about 27 s of compiling, during which the vehicle flew
its last setpoint and the pacing watch handed it to the autopilot's hold. So in
preflight the agent runs, on a copy of its controller, the steps it will fly: the
formation step (on the config's reference and on a moving one, as a mission makes it),
with a neighbour, an obstacle, the floor and the ceiling in play, then the hold's step,
and the setpoint's thrust and quaternion. Once compiled (or loaded from the cache: a few
hundred ms) the real steps find every kernel ready.
"""
from __future__ import annotations

import asyncio
import copy
import time

import numpy as np

from ..config import G_MPS2
from ..control.reference import velocity_route
from ..frames import quat_ned_frd_from_euler_enu_flu
from .controller import AgentController, HeardNeighbour, HeardObstacle
from .hold_law import hold_step

DT_S = 0.02
COMPILED_S = 2.0       # longer than loading every kernel from the cache (0.2-0.5 s)


def warm_up(controller: AgentController, p_enu_m, thrust_from_force=None) -> float:
    """Run the steps the agent flies on a copy of ``controller`` at ``p_enu_m`` (its start
    point); ``thrust_from_force(force, mass, r_des)``: the link's mapping, also run. The
    controller itself is left as it was. Returns the wall seconds it took."""
    t0 = time.monotonic()
    p = np.asarray(p_enu_m, float)
    v = np.zeros(3)
    others = [j for j in controller.cfg.vehicle_ids if j != controller.vehicle_id]
    nbs = [HeardNeighbour(j, p + np.array([10.0 * (k + 1), 0.0, 0.0]), v, v)
           for k, j in enumerate(others[:2])]
    obs = [HeardObstacle("warm-up", p + np.array([0.0, 8.0, 0.0]), np.array([0.0, -2.0, 0.0]))]
    floor, ceiling, home = p[2] - 10.0, p[2] + 10.0, p[2] - 20.0
    for moving in (False, True):
        ctl = copy.deepcopy(controller)
        if moving:
            ctl.reference = velocity_route(tuple(p), (1.0, 0.0, 0.0), 5.0, 0.0, 2.0)
        lost = dict(lost_ids=(nbs[0].vehicle_id,), lost_p_enu_m=[nbs[0].p_enu_m]) if nbs else {}
        for k in range(3):
            sp = ctl.step(p, v, nbs, obs, DT_S, floor_z_m=floor, t_s=k * DT_S,
                          ceiling_z_m=ceiling, home_z_m=home)
            sp_lost = ctl.step(p, v, nbs[1:], obs, DT_S, floor_z_m=floor, t_s=(k + 0.5) * DT_S,
                               ceiling_z_m=ceiling, home_z_m=home, **lost)   # a rejoin
        for s in (sp, sp_lost):
            quat_ned_frd_from_euler_enu_flu(*s.euler_des_rad)
            if thrust_from_force is not None:
                thrust_from_force(s.u_n + np.array([0.0, 0.0, G_MPS2 * ctl.mass_kg]),
                                  ctl.mass_kg, s.r_des_enu_flu)
        hold_step(ctl, p, v, p, 0.0, nbs, obs, floor, ceiling)
    return time.monotonic() - t0


async def before_flight(agent) -> None:
    """Preflight: ``warm_up`` the agent's controller off the event loop (the link and the
    bus keep being served while numba compiles), logged when it had to compile."""
    ctl = copy.deepcopy(agent.controller)     # copied here: commands may change the original
    took = await asyncio.to_thread(warm_up, ctl, agent.start_enu_m, agent.link.thrust_from_force)
    if took > COMPILED_S:
        agent._log("preflight", f"control kernels compiled in {took:.1f} s (the first run "
                                f"after an install or an upgrade; cached from now on)")

