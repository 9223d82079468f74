"""The airspace one agent flies in, from its home (the autopilot's height above home):
the floor, the ceiling and the altitude band in the swarm frame.

The ceiling is the lower of the config's ``mission.max_height_m`` and the autopilot's own
altitude fence where it is enabled (ArduPilot FENCE_ALT_MAX, PX4 GF_MAX_VER_DIST; read
with the setpoint parameters at connect, ``link.flavours``): a vehicle whose autopilot
would take it over at its fence must be kept below that fence by the safety layer, which
is what it keeps the ceiling for. Pure but for reading the agent's state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..bus.records import CEILING_SOURCES
from ..config import ScenarioCfg
from ..domain.airspace import band_of, barrier_gap_m
from ..link.flavours import SetpointSemantics, VehicleConfigError

CONFIG_SOURCE = CEILING_SOURCES[0]


@dataclass(frozen=True)
class Ceiling:
    """The ceiling in force: its height above home (None: none) and what set it."""

    height_m: float | None = None
    source: str | None = None          # CONFIG_SOURCE, "FENCE_ALT_MAX", "GF_MAX_VER_DIST"

    def text(self) -> str:
        if self.height_m is None:
            return "no ceiling (mission.max_height_m not set, no altitude fence enabled)"
        return f"ceiling {self.height_m:g} m above home from {self.source}"


def effective_ceiling(config_m: float | None, fence_m: float | None,
                      fence_param: str | None) -> Ceiling:
    """The lower of the config's ceiling and the autopilot's fence wins (a tie: the
    config's, which the operator set for this mission)."""
    if fence_m is not None and (config_m is None or fence_m < config_m):
        return Ceiling(float(fence_m), fence_param)
    if config_m is not None:
        return Ceiling(float(config_m), CONFIG_SOURCE)
    return Ceiling()


def ceiling_at_connect(cfg: ScenarioCfg, sem: SetpointSemantics) -> Ceiling:
    """The ceiling this vehicle flies under, from the config and the parameters read at
    connect; VehicleConfigError (one line naming both) when the autopilot's fence leaves
    no room above the floor or below the top of the altitude band."""
    mi = cfg.mission
    c = effective_ceiling(mi.max_height_m, sem.fence_ceiling_m, sem.fence_param)
    if c.height_m is None or c.source == CONFIG_SOURCE:
        return c             # the config's own ceiling was checked when it was loaded
    gap = barrier_gap_m(cfg)
    if c.height_m <= mi.min_height_m + gap:
        raise VehicleConfigError(
            f"the autopilot's {c.source} = {c.height_m:g} m leaves no room above "
            f"mission.min_height_m = {mi.min_height_m:g} m (the floor and ceiling barriers "
            f"sit {gap:g} m inside them): raise the fence or lower min_height_m")
    band = band_of(cfg)
    if band is not None and band.hi_m > c.height_m - gap:
        raise VehicleConfigError(
            f"the autopilot's {c.source} = {c.height_m:g} m is below the top of "
            f"formation.altitude_band_m {[band.lo_m, band.hi_m]} plus the ceiling barrier's "
            f"{gap:g} m: lower the band or raise the fence")
    return c


def home_z_m(st) -> float:
    """The vehicle's home in the swarm frame, from the autopilot's height above home
    (NaN before it is known)."""
    if st.rel_alt_m is None or st.p_enu_m is None:
        return math.nan
    return float(st.p_enu_m[2]) - st.rel_alt_m


def floor_z_m(cfg: ScenarioCfg, st) -> float:
    """home + mission.min_height_m (NaN: home not known yet)."""
    return home_z_m(st) + cfg.mission.min_height_m


def ceiling_z_m(ceiling: Ceiling, st) -> float:
    """home + the ceiling in force (NaN: none, or home not known yet)."""
    if ceiling.height_m is None:
        return math.nan
    return home_z_m(st) + ceiling.height_m


__all__ = ["CONFIG_SOURCE", "Ceiling", "ceiling_at_connect", "ceiling_z_m",
           "effective_ceiling", "floor_z_m", "home_z_m"]
