"""The in-flight actuation identification (docs/paper-mapping.md item 31): the lag from
the commanded to the reported thrust axis and the linear drag, fitted from the samples
an agent records each step."""
import math

import numpy as np

from swarmctl.agent.actuation import REFIT_STEPS, ActuationIdentifier, full_throttle_thrust_n
from swarmctl.control.thrust import G_MPS2

DT_S = 0.02


def _axis_rot(tilt_e: float, tilt_n: float) -> np.ndarray:
    """A rotation whose body z axis has horizontal parts (tilt_e, tilt_n)."""
    z = np.array([tilt_e, tilt_n, math.sqrt(max(1.0 - tilt_e ** 2 - tilt_n ** 2, 0.0))])
    r = np.eye(3)
    r[:, 2] = z
    return r


def _fly(ident: ActuationIdentifier, lag_s: float, drag_per_s: float, steps: int):
    """A vehicle whose thrust axis follows the command with a first-order lag ``lag_s``
    and whose horizontal velocity obeys v' = a_cmd(t - lag) - c v, under a command that
    keeps changing (a sum of sines, so both fits see motion)."""
    meas = np.zeros(2)
    v = np.zeros(2)
    lag_steps = int(round(lag_s / DT_S))
    acc_hist = [np.zeros(2)] * (lag_steps + 1)
    changed = 0
    for k in range(steps):
        t = k * DT_S
        cmd = 0.2 * np.array([math.sin(1.3 * t), math.cos(0.7 * t)])
        acc = 3.0 * np.array([math.sin(0.9 * t), math.sin(0.5 * t + 1.0)])
        changed += ident.sample(_axis_rot(*cmd), _axis_rot(*meas), np.r_[acc, 0.0],
                                np.r_[v, 0.0])
        meas = meas + DT_S * (cmd - meas) / lag_s
        acc_hist.append(acc)
        v = v + DT_S * (acc_hist[-1 - lag_steps] - drag_per_s * v)
    return changed


def test_a_vehicle_slower_than_its_prior_is_caught_and_its_drag_is_seen():
    ident = ActuationIdentifier(prior_lag_s=0.1, dt_s=DT_S)
    changed = _fly(ident, lag_s=0.3, drag_per_s=0.8, steps=12 * REFIT_STEPS)
    assert changed > 0 and ident.fits >= 4
    assert abs(ident.lag_s - 0.3) < 0.05          # the lag seen in flight, not the prior
    assert abs(ident.drag_per_s - 0.8) < 0.25


def test_a_vehicle_faster_than_its_prior_is_never_trusted_beyond_it():
    ident = ActuationIdentifier(prior_lag_s=0.3, dt_s=DT_S)
    _fly(ident, lag_s=0.1, drag_per_s=0.5, steps=8 * REFIT_STEPS)
    assert ident.fitted_lag_s is not None and ident.fitted_lag_s < 0.15
    assert ident.lag_s == 0.3


def test_no_fit_before_a_full_window_and_none_at_rest():
    ident = ActuationIdentifier(prior_lag_s=0.2, dt_s=DT_S)
    assert _fly(ident, lag_s=0.4, drag_per_s=0.5, steps=REFIT_STEPS - 1) == 0
    assert ident.fitted_lag_s is None and ident.drag_per_s is None
    still = ActuationIdentifier(prior_lag_s=0.2, dt_s=DT_S)
    level = _axis_rot(0.0, 0.0)
    for _ in range(3 * REFIT_STEPS):      # hovering: nothing moves, no lag can be seen
        still.sample(level, level, np.zeros(3), np.zeros(3))
    assert still.fitted_lag_s is None and still.drag_per_s is None and still.lag_s == 0.2


def test_full_throttle_thrust_is_weight_over_the_hover_throttle():
    assert math.isclose(full_throttle_thrust_n(2.0, 0.5), 2.0 * G_MPS2 / 0.5)
    assert full_throttle_thrust_n(2.0, None) is None
    assert full_throttle_thrust_n(2.0, 0.01) is None     # not a hover throttle
