"""The ``airframe`` section: a vehicle's physics and its attitude loop, and the named presets.

``airframe: px4-sih`` (or ``{preset: px4-sih, mass_kg: 1.2, ...}``: explicit keys
override the preset's) expands to the parameter set below; no preset is today's paper
airframe (the defaults of :class:`AirframeCfg`). Each preset is derived from its
simulator's source and defaults (docs/bridge.md, "Airframe presets"):

- ``px4-sih``: PX4's simulator-in-hardware quadrotor (src/modules/simulation/
  simulator_sih, sih_params.c defaults; ``Sih::generate_force_and_torques``) flown by
  PX4's attitude and rate controllers (``att_law: px4``).
- ``arducopter-sitl``: ArduPilot SITL's default multicopter model
  (libraries/SITL/SIM_Frame.h ``Frame::Model``, SIM_Frame.cpp, SIM_Motor.cpp) flown by
  ArduCopter's AC_AttitudeControl (``att_law: ardupilot``).
"""
from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from ..control.inner_loop import AUTOPILOT_LAWS, inner_gains
from .base import G_MPS2, Vec3, _finite, _Model


def _px4_sih() -> dict:
    mass, t_max, q_max, l_roll, l_pitch, kdv, t_tau = 1.0, 5.0, 0.1, 0.2, 0.2, 1.0, 0.05
    # control allocation (ControlAllocationPseudoInverse::updateControlAllocationMatrixScale)
    # normalises a symmetric quad X so that full roll/pitch moves each rotor by sqrt(2)/2 and
    # full yaw by 1: torque at full command = 4 x that x the rotor's moment in Sih
    half_sqrt2 = math.sqrt(2.0) / 2
    return dict(
        preset="px4-sih", mass_kg=mass, inertia_kgm2=(0.025, 0.025, 0.030),
        drag_nspm=(kdv, kdv, kdv), thrust_max_mg=4 * t_max / (mass * G_MPS2),
        hover_thrust=mass * G_MPS2 / (4 * t_max), motor_tau_s=t_tau,
        torque_max_nm=(4 * half_sqrt2 * l_roll * t_max, 4 * half_sqrt2 * l_pitch * t_max, 4 * q_max),
        # the PX4 SIH build flown by the real-autopilot tests reports MC_ROLL_P = MC_PITCH_P
        # = 4.0 (newer PX4 than v1.15's 6.5): its tilt lag measured 0.21 s against the
        # bridge's 0.12 s at 6.5 (bench/sitl_vs_bridge.py)
        att_law="px4", att_params={"MC_ROLL_P": 4.0, "MC_PITCH_P": 4.0})


def _arducopter_sitl() -> dict:
    mass, diag, hover, ref_spd, ref_angle_deg = 3.0, 0.35, 0.39, 15.08, 45.0
    rotor_max_n = mass * G_MPS2 / (4 * hover)     # thrust linear in the throttle (MOT_THST_EXPO = propExpo)
    arm = diag * math.sin(math.radians(45.0))     # rotor at diagonal_size, 45 deg off the roll axis
    # AP_MotorsMatrix::normalise_rpy_factors: full roll/pitch/yaw moves each rotor by 0.5;
    # SIM_Motor's yaw torque 0.05 diagonal_size thrust command, linearised at hover
    rotor_hover_n = mass * G_MPS2 / 4
    return dict(
        preset="arducopter-sitl", mass_kg=mass,
        # SIM_Frame.cpp: no inertia given -> 50 % of the mass on a ring of radius diag / 2
        inertia_kgm2=(mass * 0.25 * (diag / 2) ** 2, mass * 0.25 * (diag / 2) ** 2,
                      mass * 0.5 * (diag / 2) ** 2),
        # linear drag through the model's reference test: m g tan(refAngle) at refSpd
        drag_nspm=(mass * G_MPS2 * math.tan(math.radians(ref_angle_deg)) / ref_spd,) * 3,
        thrust_max_mg=1.0 / hover, hover_thrust=hover,
        motor_tau_s=0.0,           # SIM_Motor: no lag, a slew limit of 150 / s (full range in 7 ms)
        torque_max_nm=(4 * 0.5 * rotor_max_n * arm, 4 * 0.5 * rotor_max_n * arm,
                       4 * 0.5 * 0.05 * diag * 2 * rotor_hover_n),
        tilt_max_deg=30.0,         # ANGLE_MAX 3000 cdeg (GUIDED attitude targets are limited to it)
        att_law="ardupilot")


PRESETS = {"paper": lambda: {"preset": "paper"}, "px4-sih": _px4_sih,
           "arducopter-sitl": _arducopter_sitl}


class AirframeCfg(_Model):
    preset: Literal["paper", "px4-sih", "arducopter-sitl"] | None = None
    mass_kg: float = Field(0.5, gt=0, le=100)
    inertia_kgm2: Vec3 = (0.003, 0.002, 0.0025)
    drag_nspm: Vec3 = (0.01, 0.01, 0.01)
    thrust_max_mg: float = Field(2.0, gt=1.0, le=10)
    thrust_min_mg: float = Field(0.05, ge=0, lt=1.0)
    tilt_max_deg: float = Field(35.0, gt=0, lt=89)
    att_kp: float = Field(2.0, gt=0)
    att_kd: float = Field(3.5, gt=0)
    # pd (30) | finite_time (35) | the autopilots' loops (swarmctl/control/inner_loop.py)
    att_law: Literal["pd", "finite_time", "px4", "ardupilot"] = "pd"
    # the px4 / ardupilot law's parameters by the autopilot's name and unit (MC_ROLL_P,
    # ATC_INPUT_TC, ...); the rest keep the autopilot's defaults
    att_params: dict[str, float] = {}
    att_zeta1: float = Field(0.8, gt=0, lt=1)
    motor_tau_s: float = Field(0.02, ge=0)
    # the torque at full command (px4 / ardupilot: the normalized torque's scale, required)
    torque_max_nm: Vec3 | None = None
    hover_thrust: float = Field(0.5, gt=0.05, lt=0.95)
    # the fastest it can fly: a heard state claiming more is implausible (bus.plausibility)
    max_speed_mps: float = Field(25.0, gt=0, le=150)
    # simulation only: the simulated autopilot's hover parameter (MPC_THR_HOVER /
    # MOT_THST_HOVER) when it is not the true hover_thrust (real parameters are estimates)
    hover_thrust_param: float | None = Field(None, gt=0.05, lt=0.95)
    # simulation only: drag on the air-relative velocity as ArduPilot's multicopter,
    # m g / V_t (V_t = 15 m/s there); None: drag_nspm (swarmctl/domain/wind.py)
    terminal_velocity_mps: float | None = Field(None, gt=0, le=200)
    _f = field_validator("inertia_kgm2", "drag_nspm")(_finite)

    @model_validator(mode="before")
    @classmethod
    def _expand_preset(cls, data):
        if isinstance(data, str):
            data = {"preset": data}
        if isinstance(data, dict) and data.get("preset") is not None:
            name = data["preset"]
            if name not in PRESETS:
                raise ValueError(f"preset {name!r}: not an airframe preset "
                                 f"(one of {', '.join(PRESETS)})")
            data = {**PRESETS[name](), **data}
        return data

    @field_validator("inertia_kgm2")
    @classmethod
    def _positive(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("inertia must be positive")
        return v

    @model_validator(mode="after")
    def _law_params(self):
        if self.att_law in AUTOPILOT_LAWS:
            inner_gains(self.att_law, self.att_params)       # ValueError names the parameter
            if self.torque_max_nm is None:
                raise ValueError(f"att_law {self.att_law} needs torque_max_nm (the torque at "
                                 "full command)")
        elif self.att_params:
            raise ValueError(f"att_params: att_law {self.att_law} takes none (only "
                             f"{' / '.join(AUTOPILOT_LAWS)})")
        return self

    def inner_gains(self):
        """The px4 / ardupilot law's gains (swarmctl.control.inner_loop), None for a paper law."""
        return inner_gains(self.att_law, self.att_params) if self.att_law in AUTOPILOT_LAWS else None
