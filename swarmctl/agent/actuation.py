"""The actuation one agent identifies in flight (docs/paper-mapping.md item 31).

Each control step records the thrust axis it commanded and the one the autopilot reports
(ATTITUDE_QUATERNION); every ``REFIT_STEPS`` it fits the first-order lag between them
(:func:`swarmctl.control.lag.first_order_lag_s`) and hands the controller

* the lag: the larger of the autopilot's own (from its attitude gains, the flavour's
  ``SetpointSemantics.attitude_lag_s``) and the one seen in flight, so a vehicle slower
  than its params say is caught and one faster is never trusted beyond them;
* the thrust a full throttle gives, m g / hover throttle (the hover estimator's), where
  that is below the config's envelope;
* the linear drag rate c the horizontal motion shows (the achieved acceleration from the
  velocity against the commanded one a lag earlier), for the guaranteed obstacle speed
  (G'); the control law's own drag compensation stays the config's (compensating an
  over-estimated drag would feed the velocity back positively).
"""
from __future__ import annotations

import math
import numpy as np

from ..control.lag import first_order_lag_s, linear_drag_per_s
from ..control.thrust import G_MPS2

# a refit every 250 steps (5 s at 50 Hz), the lag and the drag on alternate ones: each
# costs a fraction of a millisecond, on 0.2 % of the steps (below the step time's p99)
REFIT_STEPS = 250
WINDOW_STEPS = 250         # fitted over the last 5 s
FIT_WEIGHT = 0.3           # each new fit's share of the running estimate
MAX_DRAG_PER_S = 3.0       # a drag fit beyond this is taken as this (a 0.33 s time constant)


class ActuationIdentifier:
    """Commanded vs reported thrust axes -> lag; hover throttle -> full-throttle thrust."""

    def __init__(self, prior_lag_s: float, dt_s: float):
        self.prior_lag_s = float(prior_lag_s)
        self.dt_s = float(dt_s)
        self.fitted_lag_s: float | None = None
        self.drag_per_s: float | None = None     # linear drag rate seen in flight (1/s)
        self.fits = 0
        # rings of the last WINDOW_STEPS samples (horizontal parts), preallocated: a step
        # allocates nothing that outlives it (no work for the cyclic collector)
        self._cmd = np.zeros((WINDOW_STEPS, 2))
        self._meas = np.zeros((WINDOW_STEPS, 2))
        self._acc_cmd = np.zeros((WINDOW_STEPS, 2))
        self._vel = np.zeros((WINDOW_STEPS, 2))
        self._n_att = self._n_vel = 0       # samples written to each pair of rings
        self._since_fit = 0
        self._refits = 0

    @property
    def lag_s(self) -> float:
        fitted = self.fitted_lag_s
        return self.prior_lag_s if fitted is None else max(self.prior_lag_s, fitted)

    def sample(self, r_des_enu_flu, r_enu_flu, accel_cmd_enu_mps2=None, v_enu_mps=None) -> bool:
        """One step's commanded and reported attitude (rotation matrices, ENU <- FLU) and
        commanded acceleration (u / m) and reported velocity; True when a refit changed
        what the barriers use."""
        if r_des_enu_flu is None or r_enu_flu is None:
            return False
        k = self._n_att % WINDOW_STEPS
        self._cmd[k] = np.asarray(r_des_enu_flu, float)[:2, 2]
        self._meas[k] = np.asarray(r_enu_flu, float)[:2, 2]
        self._n_att += 1
        if accel_cmd_enu_mps2 is not None and v_enu_mps is not None:
            k = self._n_vel % WINDOW_STEPS
            self._acc_cmd[k] = np.asarray(accel_cmd_enu_mps2, float)[:2]
            self._vel[k] = np.asarray(v_enu_mps, float)[:2]
            self._n_vel += 1
        self._since_fit += 1
        if self._since_fit < REFIT_STEPS or self._n_att < REFIT_STEPS:
            return False
        self._since_fit = 0
        self._refits += 1
        before = (self.lag_s, self.drag_per_s)
        if self._refits % 2 == 1:
            tau, _ = first_order_lag_s(self.dt_s, _window(self._cmd, self._n_att),
                                       _window(self._meas, self._n_att))
            if tau is not None and tau < 1.0:
                self.fitted_lag_s = tau if self.fitted_lag_s is None else \
                    (1.0 - FIT_WEIGHT) * self.fitted_lag_s + FIT_WEIGHT * tau
                self.fits += 1
        elif self._n_vel >= REFIT_STEPS:
            c, _ = linear_drag_per_s(self.dt_s, _window(self._acc_cmd, self._n_vel),
                                     _window(self._vel, self._n_vel),
                                     int(round(self.lag_s / self.dt_s)))
            if c is not None:
                c = min(max(c, 0.0), MAX_DRAG_PER_S)
                self.drag_per_s = c if self.drag_per_s is None else \
                    (1.0 - FIT_WEIGHT) * self.drag_per_s + FIT_WEIGHT * c
        return abs(self.lag_s - before[0]) > 1e-3 or self.drag_per_s != before[1]


def _window(ring: np.ndarray, written: int) -> np.ndarray:
    """The ring's samples oldest first (all ``WINDOW_STEPS`` of them once it is full)."""
    if written < ring.shape[0]:
        return ring[:written]
    k = written % ring.shape[0]
    return np.concatenate([ring[k:], ring[:k]])


def full_throttle_thrust_n(mass_kg: float, hover_throttle: float | None) -> float | None:
    """m g / hover throttle: the thrust at normalized throttle 1 where thrust is linear
    in it (PX4's raw attitude-setpoint thrust, ArduCopter's with GUID_OPTIONS bit 3)."""
    if hover_throttle is None or not math.isfinite(hover_throttle) or hover_throttle <= 0.05:
        return None
    return mass_kg * G_MPS2 / hover_throttle


__all__ = ["ActuationIdentifier", "full_throttle_thrust_n"]
