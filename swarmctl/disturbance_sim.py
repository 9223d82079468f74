"""Wind on the simulated airframes and the disturbance observer of item 32, for the stepped
loop of ``swarmctl sim`` (the same pure functions the agents run: swarmctl/control/
disturbance.py; the wind: swarmctl/domain/wind.py).

:meth:`DisturbanceLoop.of` is None for a config without wind, without an airframe drag
on the air-relative velocity and with the observer off: such a run is unchanged.
"""
from __future__ import annotations

import numpy as np

from .config import ScenarioCfg
from .config.disturbance import observer_on
from .control.disturbance import (actuator_lag_step, disturbance_cap_mps2, local_centroids,
                                  observer_step)
from .domain.model import SwarmModel
from .domain.wind import WindField, WindParams, wind_force_enu_n, wind_params_of

G_MPS2 = 9.81


class DisturbanceLoop:
    """The wind each vehicle feels and each vehicle's observer state d_hat (N,3)."""

    def __init__(self, cfg: ScenarioCfg, model: SwarmModel, wind: WindParams, observer_on: bool,
                 control_dt_s: float):
        af = model.airframe
        n = model.n
        self.mass = np.asarray(af.mass_kg, float)
        self.drag = np.asarray(af.drag_nspm, float).reshape(n, 3)
        vt = [cfg.airframe_of(v).terminal_velocity_mps for v in cfg.vehicles]
        self.air_drag = np.array([self.drag[k] if t is None else
                                  np.full(3, self.mass[k] * G_MPS2 / t) for k, t in enumerate(vt)])
        self.wind = WindField(wind, n)
        self.observer_on = observer_on
        dc = cfg.controller.disturbance
        self.tau_s = dc.tau_s
        self.actuator_tau_s = dc.actuator_tau_s
        self._u_model = np.full((n, 3), np.nan)
        env = model.envelope
        self.cap = disturbance_cap_mps2(self.mass, env.thrust_min_n, env.thrust_max_n,
                                        env.tilt_max_rad, dc.max_share)
        self.dt_s = control_dt_s
        self.hear_m = model.geom.comm_radius_m
        self.d_hat_enu_mps2 = np.full((n, 3), np.nan)
        self._v_prev = None
        self._u_prev = None

    @classmethod
    def of(cls, cfg: ScenarioCfg, model: SwarmModel, model_name: str, control_dt_s: float):
        on = observer_on(cfg, model_name)
        wind = wind_params_of(cfg.sim.wind)
        air = any(cfg.airframe_of(v).terminal_velocity_mps is not None for v in cfg.vehicles)
        if wind is None and not air and not on:
            return None
        return cls(cfg, model, wind or WindParams(), on, control_dt_s)

    # --- the plant ---------------------------------------------------------------------------
    def wind_accel(self, v_enu_mps, dt_s: float) -> np.ndarray:
        """(N,3) the wind's acceleration on each vehicle at velocity ``v`` (held for the next
        ``dt_s``, then the gusts advance): (-D_air (v - w) + D v) / m."""
        f = wind_force_enu_n(v_enu_mps, self.wind.w_enu_mps, self.air_drag, self.drag)
        self.wind.step(dt_s)
        return f / self.mass[:, None]

    # --- the controller side -----------------------------------------------------------------
    def centroids(self, p_enu_m) -> np.ndarray:
        """(N,3) the centroid each vehicle hears (the anchor's c_i)."""
        return local_centroids(p_enu_m, self.hear_m)

    def compensate(self, v_enu_mps, u_n) -> np.ndarray:
        """u of (12) plus -m d_hat, d_hat updated from the last applied force and the
        velocity change since (unchanged with the observer off)."""
        if not self.observer_on:
            return u_n
        if self._v_prev is not None:
            u_mean, self._u_model = actuator_lag_step(self._u_model, self._u_prev, self.dt_s,
                                                      self.actuator_tau_s)
            self.d_hat_enu_mps2 = observer_step(self.d_hat_enu_mps2, self._v_prev, v_enu_mps,
                                                u_mean, self.mass, self.drag, self.dt_s,
                                                self.tau_s, self.cap)
        d = np.nan_to_num(self.d_hat_enu_mps2)
        return u_n - self.mass[:, None] * d

    def force_n(self):
        """(N,3) m d_hat, the disturbance force the safety layer is told of (None: off)."""
        if not self.observer_on:
            return None
        return self.mass[:, None] * np.nan_to_num(self.d_hat_enu_mps2)

    def applied(self, v_enu_mps, u_applied_n) -> None:
        """Record the force applied from this control step on, at velocity ``v``."""
        self._v_prev = np.array(v_enu_mps, float)
        self._u_prev = np.array(u_applied_n, float)


__all__ = ["DisturbanceLoop"]
