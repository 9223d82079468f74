"""The agent compiles its control kernels in preflight (swarmctl/agent/warmup.py), not in
flight: after ``warm_up`` on a copy of the controller, the steps an agent flies (formation
with neighbours and an obstacle under a floor and a ceiling, a goto's moving reference, a
rejoin, the hold) make numba compile nothing more. Without it the first formation step
compiled for about 27 s after an install or upgrade while the vehicle flew its last
setpoint. The controller warmed up is left as it was."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PROBE = r"""
import sys, numpy as np, numba
from numba.core.registry import CPUDispatcher
from swarmctl import config
from swarmctl.agent.controller import AgentController, HeardNeighbour, HeardObstacle
from swarmctl.agent.hold_law import hold_step
from swarmctl.agent.warmup import warm_up
from swarmctl.control.reference import velocity_route

def compiled():
    n = 0
    for name, mod in list(sys.modules.items()):
        if name.startswith(("swarmctl", "sitl_bridge")):
            for obj in vars(mod).values():
                if isinstance(obj, CPUDispatcher):
                    n += len(obj.signatures)
    return n

cfg = config.load("configs/paper-6dof.yaml")
ctl = AgentController(cfg, 2)
start = np.array(cfg.vehicles[1].start_enu_m, float)
warm_up(ctl, start)
assert ctl.mission_time_s == 0.0 and ctl.reference is None, "the controller was changed"
before = compiled()
p, v = start + np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.1, -0.2])
nbs = [HeardNeighbour(1, (p[0] - 25.0, p[1] + 10.0, p[2]), (0.1, 0.0, 0.0), (0.0, 0.0, 0.0)),
       HeardNeighbour(3, np.array([p[0] + 15.0, p[1], p[2] - 5.0]), np.zeros(3), np.zeros(3))]
obs = [HeardObstacle("op1", (p[0] + 6.0, p[1], p[2]), (-10.0, 0.0, 0.0))]
for k in range(5):
    ctl.step(p, v, nbs, obs, 0.02, floor_z_m=p[2] - 25.0, t_s=10.0 + 0.02 * k,
             ceiling_z_m=p[2] + 8.0, home_z_m=p[2] - 30.0)
ctl.reference = velocity_route(tuple(p), (0.0, 2.0, 0.0), 10.0, ctl.mission_time_s, 2.0)
for k in range(5):
    ctl.step(p, v, nbs[:1], obs, 0.02, floor_z_m=p[2] - 25.0, lost_ids=(3,),
             lost_p_enu_m=[nbs[1].p_enu_m], t_s=11.0 + 0.02 * k, ceiling_z_m=p[2] + 8.0,
             home_z_m=p[2] - 30.0)
hold_step(ctl, p, v, p, 1.2, nbs, obs, p[2] - 25.0, p[2] + 8.0)
after = compiled()
print(before, after)
sys.exit(0 if after == before and before > 0 else 1)
"""


def test_after_the_warm_up_flying_compiles_nothing_and_the_controller_is_unchanged():
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=REPO, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
