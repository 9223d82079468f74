"""The lag from an attitude/thrust setpoint to the acceleration it achieves, per airframe.

The horizontal acceleration of a multicopter is its tilt times g, so it lags the
attitude setpoint as the tilt does; the vertical one follows the collective thrust
through the motors. :func:`actuation_lag` returns both as an equivalent first-order
lag with dead time (FOPDT, ``dead_time_s + tau_s``), for the safety layer to size its
lookahead. Pure: it reads only the airframe's parameters.

The tilt response theta(s) / theta_d(s) = G(s) = N(s) / D(s) of each law, linearised
about hover for one roll/pitch axis (b = torque_max_nm / J, rad/s^2 per unit command):

- ``pd`` (30):   G = a5 / (s^2 + a6 s + a5)
- ``px4``:       G = kp b (P s + I) / (tau_m s^4 + (1 + b D) s^3 + b P s^2 + b (I + kp P) s + kp b I)
  (MC_ROLL_P = kp, MC_ROLLRATE_P/I/D x K, rotor lag tau_m, D on the measured rate)
- ``ardupilot``: G = R (s + kp) / ((tc s + 1)(s + kp R)),
  R = b (D s^2 + P s + I) / ((tau_T s + 1)((1 + b D) s^2 + b P s + b I))
  (the input shaping 1 / (ATC_INPUT_TC s + 1), the angle P kp = ATC_ANG_RLL_P with the
  target rate fed forward, the rate PID of ATC_RAT_RLL_* with its target filter FLTT)

The FOPDT matches G's first two cumulants (the impulse response's mean T and variance
sigma^2, from the Taylor coefficients of ln G at s = 0):

    T = d1/d0 - n1/n0,   sigma^2 = (2 n2/n0 - (n1/n0)^2) - (2 d2/d0 - (d1/d0)^2)
    tau_s = sigma,       dead_time_s = max(T - sigma, 0)

so ``dead_time_s + tau_s`` is the steady lag behind a ramping setpoint (for PX4 it is
exactly 1 / MC_ROLL_P: the velocity constant of the outer P loop). Amplitude-dependent
limits come on top: a step beyond ``rate_max_radps / kp`` is rate-limited (PX4
MC_*RATE_MAX), ArduCopter's ATC_ACCEL_*_MAX adds about step / (2 tc accel_max).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from numpy.polynomial import polynomial as P

from ..config import AirframeCfg
from ..control.inner_loop import ArduInnerGains, Px4InnerGains


@dataclass(frozen=True)
class ActuationLag:
    """Equivalent first-order lags from setpoint to achieved acceleration."""

    tau_s: float                 # tilt (horizontal acceleration): first-order time constant
    dead_time_s: float           # tilt: dead time before it
    thrust_tau_s: float          # collective thrust (vertical acceleration): the motors' lag
    rate_max_radps: float | None  # roll/pitch rate limit of the law (None: none)

    @property
    def tilt_delay_s(self) -> float:
        """dead time + tau: the lag behind a ramping attitude setpoint."""
        return self.dead_time_s + self.tau_s

    @property
    def lookahead_s(self) -> float:
        """The longer of the tilt's and the thrust's lag."""
        return max(self.tilt_delay_s, self.thrust_tau_s)


def tilt_transfer(af: AirframeCfg) -> tuple:
    """(N, D): ascending polynomial coefficients of the roll axis' G(s) (module docstring)."""
    law = af.att_law
    if law in ("pd", "finite_time"):        # finite_time: its linear (pd) part
        return [af.att_kp], [af.att_kp, af.att_kd, 1.0]
    g = af.inner_gains()
    b = af.torque_max_nm[0] / af.inertia_kgm2[0]
    if isinstance(g, Px4InnerGains):
        kp, k = g.att_p[0], g.rate_k[0]
        p, i, d = k * g.rate_p[0], k * g.rate_i[0], k * g.rate_d[0]
        num = [kp * b * i, kp * b * p]
        den = [kp * b * i, b * (i + kp * p), b * p, 1 + b * d, af.motor_tau_s]
        return num, den
    if isinstance(g, ArduInnerGains):
        kp, p, i, d = g.ang_p[0], g.rate_p[0], g.rate_i[0], g.rate_d[0]
        tau_t = 1 / (2 * math.pi * g.filt_t_hz[0]) if g.filt_t_hz[0] > 0 else 0.0
        nr = [b * i, b * p, b * d]
        dr = P.polymul([1.0, tau_t], [b * i, b * p, 1 + b * d])
        num = P.polymul(nr, [kp, 1.0])
        den = P.polymul([1.0, g.input_tc_s], P.polyadd(P.polymul([0.0, 1.0], dr), P.polymul([kp], nr)))
        return list(num), list(den)
    raise ValueError(f"att_law {law!r}: no transfer function")


def _cumulants(num, den) -> tuple:
    n = list(num) + [0.0, 0.0, 0.0]
    d = list(den) + [0.0, 0.0, 0.0]
    rn1, rn2 = n[1] / n[0], n[2] / n[0]
    rd1, rd2 = d[1] / d[0], d[2] / d[0]
    mean = rd1 - rn1
    var = (2 * rn2 - rn1 ** 2) - (2 * rd2 - rd1 ** 2)
    return mean, var


def actuation_lag(af: AirframeCfg) -> ActuationLag:
    """The FOPDT of the tilt response and the thrust lag of an airframe (module docstring)."""
    mean, var = _cumulants(*tilt_transfer(af))
    sigma = float(math.sqrt(max(var, 0.0)))
    mean = float(mean)
    g = af.inner_gains()
    rate_max = None
    if isinstance(g, Px4InnerGains):
        rate_max = g.rate_max_radps[0]
    elif isinstance(g, ArduInnerGains) and g.rate_max_radps[0] > 0:
        rate_max = g.rate_max_radps[0]
    return ActuationLag(tau_s=sigma, dead_time_s=max(mean - sigma, 0.0),
                        thrust_tau_s=af.motor_tau_s, rate_max_radps=rate_max)


__all__ = ["ActuationLag", "actuation_lag", "tilt_transfer"]
