"""The agent's position hold: a bounded-speed PD law toward the hold point, put
through the safety layer (docs/paper-mapping.md item 29).

On hold the formation law (12) is off, but the vehicle is still flown by its
agent: the nominal input is the hold law

    (H1)  v_r = sat_{v_max}( -(k_p / k_d) (p - p_hold) ),   a = -k_d (v - v_r),
          u_nom = m a + D v

(``sat_{v_max}`` scales a vector to at most ``v_max`` in norm; near the point it is
the PD law ``a = -k_p (p - p_hold) - k_d v``, critically damped at sqrt(k_p) rad/s
for k_d = 2 sqrt(k_p); far from it, after an avoidance, the vehicle flies back at
no more than ``v_max`` instead of at full tilt), and the safety layer of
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


def hold_input_n(p_enu_m, v_enu_mps, p_hold_enu_m, mass_kg: float, drag_nspm,
                 gains: HoldGains = HOLD_GAINS) -> np.ndarray:
    """u_nom of (H1) (N, ENU, without gravity: the virtual input of (12) that (27) turns
    into thrust and attitude): ``m a + D v``, the drag the vehicle feels compensated."""
    a = hold_accel_mps2(p_enu_m, v_enu_mps, p_hold_enu_m, gains)
    return mass_kg * a + np.asarray(drag_nspm, float) * np.asarray(v_enu_mps, float)


__all__ = ["HOLD_GAINS", "HoldGains", "hold_accel_mps2", "hold_input_n"]
