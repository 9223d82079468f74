"""Wind: a mean wind plus coloured-noise turbulence per vehicle, and the force it puts on an
airframe through the drag on the air-relative velocity. Simulation physics, shared by
``swarmctl sim`` and the bridge (``sitl_bridge``); nothing that flies a real vehicle uses it.

Semantics follow ArduPilot SITL (libraries/SITL/SIM_Aircraft.cpp ``Aircraft::update_wind``,
libraries/SITL/SIM_Frame.cpp ``Frame::calculate_forces``):

* ``speed_mps`` / ``from_deg`` are SIM_WIND_SPD / SIM_WIND_DIR: the direction the wind
  comes FROM, compass degrees (0 north, 90 east). ArduPilot forms
  (cos dir, sin dir, 0) speed in NED and negates it ("the AHRS wants wind with opposite
  sense"), so the air moves toward dir + 180: in ENU w = -speed (sin dir, cos dir, 0).
* ``turbulence_mps`` is SIM_WIND_TURB, the standard deviation of the gust speed.
  ArduPilot runs a first-order IIR (coefficient 0.98 per physics step, input scaled by
  10 TURB (1 - 0.98), which makes the stationary std 1.005 TURB) on a horizontal gust
  speed along a random azimuth and on a vertical gust speed. Its correlation time is
  therefore 50 physics steps (41 ms at its 1200 Hz), tied to the simulator's rate. Here
  each axis is a first-order Gauss-Markov process with a rate-independent correlation
  time ``tau_s``, discretised exactly (x' = a x + sigma sqrt(1 - a^2) n, a = exp(-dt/tau)):
  the horizontal gust has E|g_h|^2 = TURB^2 (each horizontal axis TURB/sqrt(2)), the
  vertical std TURB, as ArduPilot's two speeds.
* The force is the drag on the air-relative velocity, F = -D_air (v - w). ArduPilot's
  multicopter applies a = -(v - w) g / V_t (V_t = 15 m/s, SIM_Multicopter.cpp
  ``frame->init(..., 15, ...)``), i.e. D_air = m g / V_t; ``airframe.terminal_velocity_mps``
  selects that, otherwise D_air = ``airframe.drag_nspm`` (0.01 N s/m in the paper's
  configs: 8 m/s of wind is then 0.08 N, which the paper's sign term alone nearly holds).

Pure vectorised functions; :class:`WindField` only holds the gust state and a seeded
``numpy.random.Generator`` (one stream per vehicle, so N vehicles are reproducible from
one seed whatever else draws numbers).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G_MPS2 = 9.81


@dataclass(frozen=True)
class WindParams:
    """Mean wind and turbulence (SIM_WIND_SPD, SIM_WIND_DIR, SIM_WIND_TURB semantics)."""

    speed_mps: float = 0.0
    from_deg: float = 0.0
    turbulence_mps: float = 0.0
    tau_s: float = 0.0413       # correlation time of the gusts (ArduPilot's at 1200 Hz)
    seed: int = 0


def mean_wind_enu_mps(params: WindParams) -> np.ndarray:
    """(3,) mean air velocity in ENU: blowing FROM ``from_deg`` (compass)."""
    a = math.radians(params.from_deg)
    return -params.speed_mps * np.array([math.sin(a), math.cos(a), 0.0])


def gust_sigma_mps(params: WindParams) -> np.ndarray:
    """(3,) per-axis std of the gust: TURB/sqrt(2) on each horizontal axis, TURB vertical."""
    t = params.turbulence_mps
    return np.array([t / math.sqrt(2.0), t / math.sqrt(2.0), t])


def gust_step(g_enu_mps, normal, dt_s: float, params: WindParams) -> np.ndarray:
    """One exact step of the first-order Gauss-Markov gust: g' = a g + sigma sqrt(1-a^2) n,
    a = exp(-dt/tau), ``normal`` (N,3) standard normal draws. Stationary std: sigma."""
    a = math.exp(-dt_s / params.tau_s)
    return a * np.asarray(g_enu_mps, float) + gust_sigma_mps(params) * math.sqrt(1.0 - a * a) \
        * np.asarray(normal, float)


def air_drag_nspm(mass_kg, drag_nspm, terminal_velocity_mps=None) -> np.ndarray:
    """(N,3) drag coefficient on the air-relative velocity: m g / V_t per axis (ArduPilot's
    multicopter) when ``terminal_velocity_mps`` is given, else ``drag_nspm``."""
    d = np.asarray(drag_nspm, float)
    if terminal_velocity_mps is None:
        return d.copy()
    m = np.asarray(mass_kg, float).reshape(-1, 1)
    return np.broadcast_to(m * G_MPS2 / np.asarray(terminal_velocity_mps, float).reshape(-1, 1),
                           d.shape).copy()


def wind_force_enu_n(v_enu_mps, w_enu_mps, air_drag, model_drag_nspm) -> np.ndarray:
    """(N,3) force to add to a model that already applies -D v (the dynamics of (1)/(3)) so
    that the total drag is -D_air (v - w): F = -D_air (v - w) + D v."""
    v = np.asarray(v_enu_mps, float)
    return -np.asarray(air_drag, float) * (v - np.asarray(w_enu_mps, float)) \
        + np.asarray(model_drag_nspm, float) * v


class WindField:
    """The wind each of N vehicles sees: mean + its own gust, advanced by :meth:`step`."""

    def __init__(self, params: WindParams, n: int):
        self.params = params
        self._rngs = [np.random.default_rng([int(params.seed), k]) for k in range(n)]
        self._mean = mean_wind_enu_mps(params)
        sigma = gust_sigma_mps(params)
        # start in the stationary distribution: no warm-up transient
        self.gust_enu_mps = sigma * self._normal() if params.turbulence_mps > 0 \
            else np.zeros((n, 3))

    def _normal(self) -> np.ndarray:
        return np.array([r.standard_normal(3) for r in self._rngs])

    @property
    def w_enu_mps(self) -> np.ndarray:
        """(N,3) air velocity at each vehicle now."""
        return self._mean + self.gust_enu_mps

    def step(self, dt_s: float) -> np.ndarray:
        """Advance the gusts by ``dt_s``; returns the new (N,3) air velocities."""
        if self.params.turbulence_mps > 0:
            self.gust_enu_mps = gust_step(self.gust_enu_mps, self._normal(), dt_s, self.params)
        return self.w_enu_mps


def wind_params_of(wind_cfg) -> WindParams | None:
    """WindParams of a ``sim.wind`` config section (None: no wind)."""
    if wind_cfg is None:
        return None
    return WindParams(wind_cfg.speed_mps, wind_cfg.from_deg, wind_cfg.turbulence_mps,
                      wind_cfg.tau_s, wind_cfg.seed)


def parse_wind(text: str) -> WindParams:
    """``SPEED,FROM_DEG[,TURB]`` (the ``--wind`` option) -> WindParams; ValueError naming the
    part that is wrong."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in (2, 3):
        raise ValueError(f"--wind {text!r}: expected SPEED,FROM_DEG[,TURB]")
    names = ("SPEED", "FROM_DEG", "TURB")
    vals = []
    for name, p in zip(names, parts):
        try:
            x = float(p)
        except ValueError:
            raise ValueError(f"--wind {text!r}: {name} {p!r} is not a number") from None
        if not math.isfinite(x):
            raise ValueError(f"--wind {text!r}: {name} must be finite")
        vals.append(x)
    if vals[0] < 0 or vals[0] > 60:
        raise ValueError(f"--wind {text!r}: SPEED must be in [0, 60] m/s")
    if len(vals) == 3 and not 0 <= vals[2] <= 20:
        raise ValueError(f"--wind {text!r}: TURB must be in [0, 20] m/s")
    return WindParams(vals[0], vals[1] % 360.0, vals[2] if len(vals) == 3 else 0.0)


__all__ = ["WindField", "WindParams", "air_drag_nspm", "gust_sigma_mps", "gust_step",
           "mean_wind_enu_mps", "parse_wind", "wind_force_enu_n", "wind_params_of"]
