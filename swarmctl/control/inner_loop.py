"""The autopilots' own inner loops (attitude -> rate -> torque): their gains, by parameter name.

Two control structures, each with its autopilot's parameter names and shipped defaults
(the simulated vehicle of ``sitl_bridge`` flies them; ``swarmctl.domain.actuation``
derives the lag an agent's safety layer must allow for from them):

- ``px4``: PX4 ``mc_att_control`` (``AttitudeControl::update``: quaternion error to the
  reduced (tilt-first) attitude, the yaw error scaled by MC_YAW_WEIGHT, rate setpoint =
  MC_*_P x error, each axis clipped at MC_*RATE_MAX) feeding ``mc_rate_control``
  (``RateControl::update``: torque = K (P e + I int(e) - D omega_dot), the integral
  clipped at MC_*R_INT_LIM and slowed by 1 - (e / 400 deg/s)^2). Defaults from
  src/modules/mc_att_control/mc_att_control_params.c and
  src/modules/mc_rate_control/mc_rate_control_params.c (PX4 v1.14/v1.15).
- ``ardupilot``: ArduCopter ``AC_AttitudeControl`` (``input_quaternion``: the attitude
  target is shaped by ``input_shaping_angle``, a sqrt controller of gain 1/ATC_INPUT_TC
  with the angular acceleration limited to ATC_ACCEL_*_MAX; ``attitude_controller_run_quat``:
  rate = sqrt_controller(angle error, ATC_ANG_*_P) + the target's rate fed forward) feeding
  ``AC_AttitudeControl_Multi::rate_controller_run`` (AC_PID: target filter FLTT, error
  filter FLTE, D on the error through FLTD, I clipped at IMAX). Defaults from
  libraries/AC_AttitudeControl/AC_AttitudeControl.cpp (var_info) and
  AC_AttitudeControl_Multi.h (AC_ATC_MULTI_RATE_*).

Angles in the parameter tables are in the autopilot's own units (PX4: deg/s; ArduPilot:
centidegrees/s^2); the dataclasses hold SI units (rad, rad/s, rad/s^2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

#: the laws with an autopilot's structure (beside the paper's ``pd`` (30) and ``finite_time`` (35))
AUTOPILOT_LAWS = ("px4", "ardupilot")


@dataclass(frozen=True)
class Px4InnerGains:
    """PX4 mc_att_control + mc_rate_control gains, SI units, roll/pitch/yaw order."""

    att_p: tuple = (6.5, 6.5, 2.8)                   # MC_ROLL_P, MC_PITCH_P, MC_YAW_P (1/s)
    yaw_weight: float = 0.4                          # MC_YAW_WEIGHT
    rate_max_radps: tuple = (math.radians(220.0), math.radians(220.0), math.radians(200.0))
    rate_p: tuple = (0.15, 0.15, 0.2)                # MC_*RATE_P
    rate_i: tuple = (0.2, 0.2, 0.1)                  # MC_*RATE_I
    rate_d: tuple = (0.003, 0.003, 0.0)              # MC_*RATE_D
    rate_k: tuple = (1.0, 1.0, 1.0)                  # MC_*RATE_K (scales P, I and D)
    int_lim: tuple = (0.3, 0.3, 0.3)                 # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
    dgyro_cutoff_hz: float = 30.0                    # IMU_DGYRO_CUTOFF (omega_dot for the D term)


@dataclass(frozen=True)
class ArduInnerGains:
    """ArduCopter AC_AttitudeControl_Multi gains, SI units, roll/pitch/yaw order."""

    input_tc_s: float = 0.15                          # ATC_INPUT_TC
    accel_max_radps2: tuple = (math.radians(1100.0), math.radians(1100.0), math.radians(270.0))
    ang_p: tuple = (4.5, 4.5, 4.5)                    # ATC_ANG_RLL_P, ATC_ANG_PIT_P, ATC_ANG_YAW_P
    rate_p: tuple = (0.135, 0.135, 0.18)              # ATC_RAT_*_P
    rate_i: tuple = (0.135, 0.135, 0.018)             # ATC_RAT_*_I
    rate_d: tuple = (0.0036, 0.0036, 0.0)             # ATC_RAT_*_D
    imax: tuple = (0.5, 0.5, 0.5)                     # ATC_RAT_*_IMAX
    filt_t_hz: tuple = (20.0, 20.0, 20.0)             # ATC_RAT_*_FLTT
    filt_e_hz: tuple = (0.0, 0.0, 2.5)                # ATC_RAT_*_FLTE (0: no filter)
    filt_d_hz: tuple = (20.0, 20.0, 0.0)              # ATC_RAT_*_FLTD (0: no filter)
    rate_max_radps: tuple = (0.0, 0.0, 0.0)           # ATC_RATE_R/P/Y_MAX (0: no limit)


# parameter name -> (field, axis index or None, factor from the autopilot's unit to SI)
_DEG = math.pi / 180.0
_CDEG = _DEG / 100.0
PX4_PARAMS = {
    "MC_ROLL_P": ("att_p", 0, 1.0), "MC_PITCH_P": ("att_p", 1, 1.0), "MC_YAW_P": ("att_p", 2, 1.0),
    "MC_YAW_WEIGHT": ("yaw_weight", None, 1.0),
    "MC_ROLLRATE_MAX": ("rate_max_radps", 0, _DEG), "MC_PITCHRATE_MAX": ("rate_max_radps", 1, _DEG),
    "MC_YAWRATE_MAX": ("rate_max_radps", 2, _DEG),
    "MC_RR_INT_LIM": ("int_lim", 0, 1.0), "MC_PR_INT_LIM": ("int_lim", 1, 1.0),
    "MC_YR_INT_LIM": ("int_lim", 2, 1.0), "IMU_DGYRO_CUTOFF": ("dgyro_cutoff_hz", None, 1.0),
}
for _ax, _name in enumerate(("ROLL", "PITCH", "YAW")):
    for _term in ("P", "I", "D", "K"):
        PX4_PARAMS[f"MC_{_name}RATE_{_term}"] = (f"rate_{_term.lower()}", _ax, 1.0)

ARDU_PARAMS = {
    "ATC_INPUT_TC": ("input_tc_s", None, 1.0),
    "ATC_ACCEL_R_MAX": ("accel_max_radps2", 0, _CDEG), "ATC_ACCEL_P_MAX": ("accel_max_radps2", 1, _CDEG),
    "ATC_ACCEL_Y_MAX": ("accel_max_radps2", 2, _CDEG),
    "ATC_ANG_RLL_P": ("ang_p", 0, 1.0), "ATC_ANG_PIT_P": ("ang_p", 1, 1.0), "ATC_ANG_YAW_P": ("ang_p", 2, 1.0),
    "ATC_RATE_R_MAX": ("rate_max_radps", 0, _DEG), "ATC_RATE_P_MAX": ("rate_max_radps", 1, _DEG),
    "ATC_RATE_Y_MAX": ("rate_max_radps", 2, _DEG),
}
for _ax, _name in enumerate(("RLL", "PIT", "YAW")):
    for _term, _field in (("P", "rate_p"), ("I", "rate_i"), ("D", "rate_d"), ("IMAX", "imax"),
                          ("FLTT", "filt_t_hz"), ("FLTE", "filt_e_hz"), ("FLTD", "filt_d_hz")):
        ARDU_PARAMS[f"ATC_RAT_{_name}_{_term}"] = (_field, _ax, 1.0)

_TABLES = {"px4": (Px4InnerGains, PX4_PARAMS), "ardupilot": (ArduInnerGains, ARDU_PARAMS)}
# parameters that must be > 0 (the rest >= 0)
_POSITIVE = {"att_p", "rate_k", "input_tc_s", "ang_p", "dgyro_cutoff_hz"}


def inner_gains(law: str, params: dict | None = None):
    """The gains of ``law`` ("px4" | "ardupilot"): the autopilot's defaults with ``params``
    (autopilot parameter name -> value in its units) applied. ValueError naming the parameter
    for an unknown name or a value out of range."""
    if law not in _TABLES:
        raise ValueError(f"att_law {law!r} has no autopilot parameters (one of {', '.join(AUTOPILOT_LAWS)})")
    cls, table = _TABLES[law]
    values = {f.name: f.default for f in fields(cls)}
    for name, raw in (params or {}).items():
        key = str(name).upper()
        if key not in table:
            raise ValueError(f"att_params.{name}: not a parameter of the {law} law "
                             f"(known: {', '.join(sorted(table))})")
        field, axis, factor = table[key]
        try:
            x = float(raw)
        except (TypeError, ValueError):
            raise ValueError(f"att_params.{name}: {raw!r} is not a number") from None
        if not math.isfinite(x) or x < 0 or (field in _POSITIVE and x == 0):
            bound = "> 0" if field in _POSITIVE else ">= 0"
            raise ValueError(f"att_params.{name}: must be a finite number {bound}, got {raw!r}")
        if field == "yaw_weight" and x > 1:
            raise ValueError(f"att_params.{name}: must be within [0, 1], got {raw!r}")
        if axis is None:
            values[field] = x * factor
        else:
            v = list(values[field])
            v[axis] = x * factor
            values[field] = tuple(v)
    return cls(**values)


__all__ = ["AUTOPILOT_LAWS", "ARDU_PARAMS", "ArduInnerGains", "PX4_PARAMS", "Px4InnerGains",
           "inner_gains"]
