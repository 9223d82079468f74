"""In-flight estimate of the hover throttle (pure: no I/O, no clock).

Why: SET_ATTITUDE_TARGET carries a *normalized* throttle and (27) asks for a
force; the agent maps one to the other with the autopilot's hover throttle
(PX4 MPC_THR_HOVER, ArduCopter MOT_THST_HOVER). Those parameters are
estimates: on ArduCopter SITL MOT_THST_HOVER was 7 % above the true value
(../shared/protocol-notes.md). The position controller (12) has no integral
action and, in the swarm's common mode, almost no velocity damping (the
potentials only see relative positions), so a 7 % thrust bias on every
vehicle makes the whole formation climb away at ~26 m/s (measured through the
bridge, docs/paper-mapping.md). PX4 runs a hover-thrust estimator for its own
position controller; with attitude setpoints from outside, the outside must.

Model (vertical axis, ENU): the body z axis b3 (from ATTITUDE_QUATERNION),
the throttle t actually sent, the true hover throttle h:

    a_z + g + (d_z / m) v_z = theta * x,   theta = 1 / h,
    x = g * t * b3_z          (autopilot without angle boost)
    x = g * t                 (ArduCopter angle boost: it divides by b3_z)

a_z is the finite difference of GLOBAL_POSITION_INT's v_z between
consecutive control steps, paired with the throttle of the earlier step.
Both y and x go through the same first-order low-pass (``tau_s``: kills the
1 cm/s quantisation noise and keeps y and x aligned in time); theta is then
estimated by a scalar Kalman filter with a random-walk model (PX4's HTE is
the same idea). Updates are skipped when the sample says little or would
mislead: a gap in the samples, throttle at its limits, a tilt above
``max_tilt_rad``. The estimate is kept within ``bounds`` x the autopilot's
parameter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

G_MPS2 = 9.81


@dataclass(frozen=True)
class HoverEstimatorParams:
    tau_s: float = 0.3              # low-pass of the measurement (vehicle s)
    process_std_per_s: float = 0.05  # random walk of theta (1/h) per sqrt(s)
    meas_std_mps2: float = 0.5      # filtered vertical-acceleration noise (m/s^2)
    bounds: tuple[float, float] = (0.6, 1.5)   # h / parameter
    max_tilt_rad: float = math.radians(45.0)
    max_gap_factor: float = 3.0     # a sample gap beyond this many periods restarts the filter


@dataclass(frozen=True)
class HoverEstimate:
    """Estimator state. ``hover`` is the current estimate of h."""
    hover: float
    hover_param: float              # the autopilot's parameter (prior, and the bounds' centre)
    theta: float                    # 1 / hover
    var: float                      # variance of theta
    t_s: float | None = None        # vehicle time of the last sample
    v_z_mps: float = 0.0
    thrust_x: float | None = None   # x of the throttle sent last (pairs with the next a_z)
    y_f: float | None = None        # low-passed y
    x_f: float | None = None        # low-passed x
    updates: int = 0


def initial(hover_param: float, prior_std: float = 0.15) -> HoverEstimate:
    """Start at the autopilot's parameter, ~15 % (1 sigma) uncertain."""
    theta = 1.0 / hover_param
    return HoverEstimate(hover_param, hover_param, theta, (prior_std * theta) ** 2)


def thrust_x(throttle: float, b3_z: float, angle_boost: bool) -> float:
    """x of the model for a throttle sent now (see the module docstring)."""
    return G_MPS2 * throttle * (1.0 if angle_boost else b3_z)


def update(est: HoverEstimate, t_s: float, v_z_mps: float, drag_z_over_m: float,
           period_s: float, p: HoverEstimatorParams = HoverEstimatorParams()) -> HoverEstimate:
    """A new position sample (vehicle time, vertical velocity): the acceleration
    since the previous one, paired with the throttle sent then (:func:`sent`).
    Returns the new state; ``.hover`` is what the next setpoint should use."""
    dt = None if est.t_s is None else t_s - est.t_s
    x = est.thrust_x
    fresh = dict(t_s=t_s, v_z_mps=v_z_mps, thrust_x=None)
    if (dt is None or not dt > 0 or dt > p.max_gap_factor * period_s or x is None
            or not math.isfinite(v_z_mps) or not math.isfinite(est.v_z_mps)):
        return _replace(est, y_f=None, x_f=None, **fresh)      # restart the low-pass
    y = (v_z_mps - est.v_z_mps) / dt + G_MPS2 + drag_z_over_m * est.v_z_mps
    alpha = dt / (p.tau_s + dt)
    y_f = y if est.y_f is None else est.y_f + alpha * (y - est.y_f)
    x_f = x if est.x_f is None else est.x_f + alpha * (x - est.x_f)
    var = est.var + p.process_std_per_s ** 2 * dt
    gain = var * x_f / (x_f * x_f * var + p.meas_std_mps2 ** 2)
    theta = est.theta + gain * (y_f - x_f * est.theta)
    var = (1.0 - gain * x_f) * var
    lo, hi = p.bounds
    hover = (min(max(1.0 / theta, lo * est.hover_param), hi * est.hover_param) if theta > 0
             else hi * est.hover_param)
    return _replace(est, hover=hover, theta=1.0 / hover, var=var, y_f=y_f, x_f=x_f,
                    updates=est.updates + 1, **fresh)


def sent(est: HoverEstimate, throttle: float, b3_z: float, angle_boost: bool,
         p: HoverEstimatorParams = HoverEstimatorParams()) -> HoverEstimate:
    """The throttle just sent (with the thrust axis it was sent for). A throttle at
    its limits or a steep tilt says little about h: the next sample is not used."""
    usable = 0.02 < throttle < 0.98 and b3_z > math.cos(p.max_tilt_rad)
    return _replace(est, thrust_x=thrust_x(throttle, b3_z, angle_boost) if usable else None)


def _replace(est: HoverEstimate, **kw) -> HoverEstimate:
    return HoverEstimate(**{**est.__dict__, **kw})


class HoverThrottle:
    """One agent's hover throttle, step by step: the autopilot's parameter,
    refined by the estimate while the vehicle flies on our setpoints.

    ``for_sample`` on each position sample gives the throttle to map (27)
    with; ``sent`` records what went out. Samples taken while the autopilot is
    not in one of ``attitude_modes`` (e.g. its failsafe hold) are not used:
    that motion is the autopilot's, not our throttle's."""

    def __init__(self, param: float, angle_boost: bool, drag_z_over_m: float, period_s: float,
                 attitude_modes, enabled: bool = True,
                 p: HoverEstimatorParams = HoverEstimatorParams()) -> None:
        self.param = float(param)
        self.angle_boost = bool(angle_boost)
        self.drag_z_over_m = float(drag_z_over_m)
        self.period_s = float(period_s)
        self.attitude_modes = frozenset(attitude_modes)
        self.params = p
        self.est: HoverEstimate | None = initial(param) if enabled else None
        self._ours = False          # the last sample was taken under our setpoints

    @property
    def hover(self) -> float:
        return self.param if self.est is None else self.est.hover

    def for_sample(self, t_s: float, v_z_mps: float, mode: str) -> float:
        if self.est is not None:
            self._ours = mode in self.attitude_modes
            if self._ours:
                self.est = update(self.est, t_s, v_z_mps, self.drag_z_over_m, self.period_s,
                                  self.params)
            else:            # forget the pending pair: the next sample restarts the filter
                self.est = _replace(self.est, thrust_x=None, y_f=None, x_f=None)
        return self.hover

    def sent(self, throttle: float, b3_z: float) -> None:
        if self.est is not None and self._ours:
            self.est = sent(self.est, throttle, b3_z, self.angle_boost, self.params)
