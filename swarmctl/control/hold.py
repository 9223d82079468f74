"""The agent's position hold: a bounded-speed PD law toward the hold point, stepped
aside for approaching obstacles and put through the safety layer
(docs/paper-mapping.md item 30).

On hold the formation law (12) is off, but the vehicle is still flown by its
agent: the nominal input is the hold law

    (H1)  v_r = sat_{v_max}( -(k_p / k_d) (p - p_hold) ),   a = -k_d (v - v_r),
          u_nom = m a + D v

(``sat_{v_max}`` scales a vector to at most ``v_max`` in norm; near the point it is
the PD law ``a = -k_p (p - p_hold) - k_d v``, critically damped at sqrt(k_p) rad/s
for k_d = 2 sqrt(k_p); far from it, after an avoidance, the vehicle flies back at
no more than ``v_max`` instead of at full tilt). p_hold is stepped aside (H3,
:func:`yield_offset_m`) while an obstacle's path or position comes within
D_o + 1 m of it, so that the nominal input itself side-steps (the safety
layer's side-step barrier only keeps a side-step possible; a vehicle pulled back
to its point would otherwise flee along the obstacle's path), and the safety layer of
:mod:`swarmctl.control.safety` edits it into

    (H2)  u = argmin |u - u_nom|^2  s.t. the separation, obstacle and floor barriers

with the same barriers, envelope and braking accelerations as the formation's
filter, and no connectivity rows (a held vehicle does not keep links; its
neighbours do). Pure: no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HoldGains:
    """(H1)'s gains: k_p (1/s^2), k_d (1/s) and the return speed bound v_max (m/s)."""

    kp_ps2: float = 4.0       # critically damped at 2 rad/s with kd = 4 (the hand-over hover's)
    kd_ps: float = 4.0
    speed_max_mps: float = 2.0


HOLD_GAINS = HoldGains()
# (H3) steps the hold point this far beyond the safety layer's obstacle clearance D_o
YIELD_MARGIN_M = 1.0
# (H3) leans its step this far toward up (level flight: left) of the obstacle's path
YIELD_BIAS_M = 1.0


def hold_accel_mps2(p_enu_m, v_enu_mps, p_hold_enu_m, gains: HoldGains = HOLD_GAINS) -> np.ndarray:
    """(H1): the acceleration (ENU, m/s^2) that brings the vehicle back to ``p_hold_enu_m``
    and keeps it there: ``-k_d (v - v_r)`` with ``v_r`` the PD's velocity toward the point,
    bounded to ``speed_max_mps``."""
    e = np.asarray(p_enu_m, float) - np.asarray(p_hold_enu_m, float)
    v_r = -(gains.kp_ps2 / gains.kd_ps) * e
    speed = math.sqrt(float(v_r @ v_r))
    if speed > gains.speed_max_mps:
        v_r *= gains.speed_max_mps / speed
    return -gains.kd_ps * (np.asarray(v_enu_mps, float) - v_r)


def yield_offset_m(p_hold_enu_m, obs_p_enu_m, obs_v_enu_mps, clearance_m: float,
                   horizontal: bool = False) -> np.ndarray:
    """(H3): how far the hold point steps aside (m, ENU) for the obstacles, summed over
    them. Per obstacle, with r = p_hold - p_o split along its velocity into a = r . v^
    (> 0: the point is still ahead of it) and the miss vector m = r - a v^ (a static
    obstacle: a = 0, m = r), the point steps by s along n^, n = m + b e (e: up, or in
    level flight, ``horizontal``, left of v in the plane; both across v; b =
    YIELD_BIAS_M, so that a path through the point does not flip the side with every
    centimetre of m), s >= 0 the least step with |m + s n^| = R:

        R = c                                while it approaches (a > 0): its path clears
        R = sqrt(c^2 - a^2)                  once it recedes: its position clears

    (c = ``clearance_m``), continuous where a = 0 and zero once the obstacle is c away:
    the vehicle flies back to its hold point after it passed."""
    p_hold = np.asarray(p_hold_enu_m, float)
    out = np.zeros(3)
    for p_o, v_o in zip(np.asarray(obs_p_enu_m, float).reshape(-1, 3),
                        np.asarray(obs_v_enu_mps, float).reshape(-1, 3)):
        r, v = p_hold - p_o, v_o.copy()
        if horizontal:
            r[2] = v[2] = 0.0
        speed = math.sqrt(float(v @ v))
        vh = v / speed if speed > 1e-3 else np.zeros(3)
        a = float(r @ vh)
        m = r - a * vh
        reach = clearance_m if a > 0.0 else math.sqrt(max(clearance_m ** 2 - a * a, 0.0))
        mm = float(m @ m)
        if mm >= reach * reach:
            continue
        if horizontal:
            e = np.array([-vh[1], vh[0], 0.0]) if speed > 1e-3 else np.zeros(3)
        else:
            e = np.array([0.0, 0.0, 1.0]) - vh[2] * vh      # up, across v
            if float(e @ e) < 1e-6:                          # a vertical path: east
                e = np.array([1.0, 0.0, 0.0])
        n = m + YIELD_BIAS_M * e / max(math.sqrt(float(e @ e)), 1e-12) if e.any() else m
        norm = math.sqrt(float(n @ n))
        if norm < 1e-9:
            n, norm = np.array([1.0, 0.0, 0.0]), 1.0
        n = n / norm
        mn = float(m @ n)
        out += (-mn + math.sqrt(mn * mn - mm + reach * reach)) * n
    return out


def hold_input_n(p_enu_m, v_enu_mps, p_hold_enu_m, mass_kg: float, drag_nspm,
                 gains: HoldGains = HOLD_GAINS) -> np.ndarray:
    """u_nom of (H1) (N, ENU, without gravity: the virtual input of (12) that (27) turns
    into thrust and attitude): ``m a + D v``, the drag the vehicle feels compensated."""
    a = hold_accel_mps2(p_enu_m, v_enu_mps, p_hold_enu_m, gains)
    return mass_kg * a + np.asarray(drag_nspm, float) * np.asarray(v_enu_mps, float)


__all__ = ["HOLD_GAINS", "HoldGains", "YIELD_BIAS_M", "YIELD_MARGIN_M",
           "hold_accel_mps2", "hold_input_n",
           "yield_offset_m"]
