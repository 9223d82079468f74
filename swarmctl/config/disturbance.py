"""Config sections of wind (``sim.wind``, simulation only) and of the disturbance observer
and centroid anchor (``controller.disturbance``; docs/paper-mapping.md item 32)."""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class WindCfg(_Model):
    """Mean wind + turbulence at every vehicle, ArduPilot's SIM_WIND_SPD / SIM_WIND_DIR /
    SIM_WIND_TURB semantics (swarmctl/domain/wind.py)."""

    speed_mps: float = Field(0.0, ge=0, le=60)
    from_deg: float = Field(0.0, ge=0, lt=360)     # compass direction it blows FROM
    turbulence_mps: float = Field(0.0, ge=0, le=20)  # std of the gust speed
    # correlation time of the gusts: ArduPilot's IIR (0.98 per step at its 1200 Hz physics
    # rate) is -1/(1200 ln 0.98) = 0.0413 s; a Dryden-like low-altitude gust is seconds
    tau_s: float = Field(0.0413, gt=0, le=600)
    seed: int = Field(0, ge=0, le=2**32 - 1)


class DisturbanceCfg(_Model):
    """The per-vehicle disturbance observer and the centroid anchor
    (swarmctl/control/disturbance.py)."""

    # low-pass time constant of the estimate of (achieved - commanded) acceleration
    tau_s: float = Field(0.2, gt=0, le=60)
    # the compensation is at most this share of the airframe's envelope: horizontally of
    # g tan(tilt_max), vertically of min(T_max/m - g, g - T_min/m)
    max_share: float = Field(0.8, gt=0, le=1)
    # centroid anchor: P^A = N k H(c - r) on the centroid c of what each vehicle hears
    anchor_gain_n_per_m: float = Field(0.3, ge=0, le=10)
    anchor_sat_m: float = Field(3.0, gt=0, le=100)
    # lag of the attitude loop + motors between the commanded and the produced force (an
    # autopilot's ~20 rad/s critically damped loop: 2/omega = 0.1 s, + 20 ms motor lag)
    actuator_tau_s: float = Field(0.12, ge=0, le=2)
    # velocity samples further apart than this (telemetry gaps) are not differenced
    max_gap_s: float = Field(0.2, gt=0, le=5)


def observer_on(cfg, model: str | None = None) -> bool:
    """``controller.disturbance_observer`` of ``cfg`` (a ScenarioCfg) resolved for ``model``
    (default ``sim.model``): None means on for the 6-DOF model unless the safety layer is in
    ``paper`` mode (the printed law, nothing added)."""
    on = cfg.controller.disturbance_observer
    if on is None:
        return (model or cfg.sim.model) == "6dof" and cfg.controller.safety.mode != "paper"
    return bool(on)


__all__ = ["DisturbanceCfg", "WindCfg", "observer_on"]
