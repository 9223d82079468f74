"""Pure pieces of the agent's step around the law: the hand-over hold before the
controller engages, and the invariants of Theorem 1 checked on what one vehicle
hears. No I/O."""
from __future__ import annotations

import math

import numpy as np

from ..config import G_MPS2
from ..control.thrust import setpoint_from_force_one

# The hand-over hover's position hold (1/s^2, 1/s): critically damped at 2 rad/s, well
# inside the attitude loop's bandwidth; 2 s of it take a 0.1 m/s drift to ~1 cm.
HOVER_HOLD_KP = 4.0
HOVER_HOLD_KD = 4.0


def hold_setpoint(p_enu_m, v_enu_mps, p_hold_enu_m, mass_kg: float, yaw_rad: float,
                  limits: tuple[float, float, float] | None) -> tuple[np.ndarray, np.ndarray]:
    """The force (thrust vector, N, ENU, gravity included) and (27)'s Euler angles
    (rad) that hold the vehicle at ``p_hold_enu_m`` at heading ``yaw_rad``: a PD
    acceleration ``-kp (p - p_hold) - kd v``, saturated to ``limits`` like the law's."""
    a = (-HOVER_HOLD_KP * (np.asarray(p_enu_m, float) - p_hold_enu_m)
         - HOVER_HOLD_KD * np.asarray(v_enu_mps, float))
    u, _, euler, _, _ = setpoint_from_force_one(mass_kg * a, mass_kg, yaw_rad, limits)
    return u + np.array([0.0, 0.0, mass_kg * G_MPS2]), euler


def invariant_breaches(own_id: int, p_enu_m, neighbours, obstacles, delta_m: float,
                       delta_o_m: float, floor_margin_m: float, min_height_m: float) -> list[str]:
    """What of Theorem 1 (2)/(3) and the floor this vehicle sees broken: a pair at or
    within delta, an obstacle at or within delta_o, reaching the floor (one line each)."""
    out = []
    p_enu_m = tuple(float(x) for x in p_enu_m)    # math.dist on tuples, not array items
    if floor_margin_m <= 0.0:
        out.append(f"{floor_margin_m + min_height_m:.2f} m above home, "
                   f"at or below min_height_m = {min_height_m} m")
    for nb in neighbours:
        d = math.dist(nb.p_enu_m, p_enu_m)
        if d <= delta_m:
            out.append(f"pair {own_id}-{nb.vehicle_id} at {d:.2f} m <= delta")
    for o in obstacles:
        d = math.dist(o.p_enu_m, p_enu_m)
        if d <= delta_o_m:
            out.append(f"obstacle {o.obstacle_id} at {d:.2f} m <= delta_o")
    return out
