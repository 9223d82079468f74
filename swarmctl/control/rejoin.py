"""Rejoin after a lost link (a law beyond the paper; docs/paper-mapping.md item 17).

Theorem 1 keeps every initial edge; under actuator limits a push the airframe
cannot brake (a gust, an obstacle beyond the envelope, a neighbour put on hold
while the others move) can still stretch one past Delta, after which (6) gives
that pair no force at all and the potentials of (10) never bring it back. Each
vehicle then flies toward the last position it heard of every initial
neighbour it lost, with a bounded velocity reference, but only while it is
farther than ``stop_m`` from that position:

    v_ref = v_rejoin * unit(sum_j unit(p_j_last - p_i)) over ||p_j_last - p_i|| > stop_j,
    u_rejoin = m k (v_ref - v_i)          (v_ref = 0, i.e. brake, when none is that far)

added to u_i of (12) before the safety layer. The stop distance is what keeps
two vehicles that cannot hear each other apart: if both fly toward where they
last heard the other (last heard at most Delta apart) and each stops at
stop_m >= (Delta + D_s)/2 + v_rejoin/k from that point (the last term: what the
velocity loop travels while it brakes), they end at least D_s apart, however
they moved; a neighbour lost by a bus outage (heard last well inside Delta) is
not approached at all. Pure numpy, no I/O.
"""
from __future__ import annotations

import numpy as np

REJOIN_GAIN_PS = 1.0     # 1/s: velocity-error gain of the pull


def rejoin_stop_m(desired_m: float, comm_radius_m: float, separation_m: float,
                  speed_mps: float, gain_ps: float = REJOIN_GAIN_PS) -> float:
    """Where the pull toward a lost neighbour's last heard position stops: d_ij, but never
    closer than (Delta + D_s)/2 plus the distance the velocity loop needs to brake from
    ``speed_mps`` (speed / gain; see the module doc)."""
    return max(float(desired_m), 0.5 * (comm_radius_m + separation_m)) + speed_mps / gain_ps


def rejoin_force(p_enu_m, v_enu_mps, lost_p_enu_m, stop_m, mass_kg: float, speed_mps: float,
                 gain_ps: float = REJOIN_GAIN_PS) -> np.ndarray:
    """u_rejoin (3,) toward the lost neighbours' last heard positions ``lost_p_enu_m`` (K,3)
    that are farther than ``stop_m`` (K,); braking to rest when none is."""
    p = np.asarray(p_enu_m, float)
    lost = np.asarray(lost_p_enu_m, float).reshape(-1, 3)
    if lost.shape[0] == 0:
        return np.zeros(3)
    d = lost - p
    n = np.linalg.norm(d, axis=1)
    far = n > np.asarray(stop_m, float).reshape(-1)
    heading = (d[far] / n[far, None]).sum(axis=0) if far.any() else np.zeros(3)
    norm = np.linalg.norm(heading)
    v_ref = speed_mps * heading / norm if norm > 1e-9 else np.zeros(3)
    return mass_kg * gain_ps * (v_ref - np.asarray(v_enu_mps, float))
