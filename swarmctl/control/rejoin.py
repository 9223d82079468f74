"""Rejoin after a lost link (a law beyond the paper; docs/paper-mapping.md).

Theorem 1 keeps every initial edge; under actuator limits a push the airframe
cannot brake (a gust, an obstacle beyond the envelope, a neighbour put on hold
while the others move) can still stretch one past Delta, after which (6) gives
that pair no force at all and the potentials of (10) never bring it back. Each
vehicle then flies toward the last position it heard of every initial
neighbour it lost (both ends do, so they meet), with a bounded velocity
reference, until the pair is back inside the connectivity barrier and (37)
holds it again:

    v_ref = v_rejoin * unit(sum_j unit(p_j_last - p_i)),   u_rejoin = m k (v_ref - v_i)

added to u_i of (12) before the safety layer, which still keeps separation,
obstacles and the floor. Pure numpy, no I/O.
"""
from __future__ import annotations

import numpy as np

REJOIN_GAIN_PS = 1.0     # 1/s: velocity-error gain of the pull


def rejoin_force(p_enu_m, v_enu_mps, lost_p_enu_m, mass_kg: float, speed_mps: float,
                 gain_ps: float = REJOIN_GAIN_PS) -> np.ndarray:
    """u_rejoin (3,) toward the lost neighbours' last heard positions ``lost_p_enu_m`` (K,3)."""
    p = np.asarray(p_enu_m, float)
    lost = np.asarray(lost_p_enu_m, float).reshape(-1, 3)
    if lost.shape[0] == 0:
        return np.zeros(3)
    d = lost - p
    n = np.linalg.norm(d, axis=1, keepdims=True)
    heading = (d / np.maximum(n, 1e-9)).sum(axis=0)
    norm = np.linalg.norm(heading)
    v_ref = speed_mps * heading / norm if norm > 1e-9 else np.zeros(3)
    return mass_kg * gain_ps * (v_ref - np.asarray(v_enu_mps, float))
