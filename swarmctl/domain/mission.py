"""A config's mission terms: the virtual leader's start, route and limits, the slot offsets
and the altitude law (swarmctl/control/reference.py), built once per run.

``plan`` is None for a config without any of ``formation.shape``, ``formation.plane:
horizontal``, ``formation.altitude_band_m`` or ``mission.route``: such a swarm flies the
paper's law unchanged. The simulator and every agent build the same plan from the same
config, so they compute the same r(t) without exchanging it.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..config import ConfigError, ScenarioCfg
from ..config.disturbance import observer_on as resolve_observer
from ..control.reference import (Hold, MissionParams, ReferenceError, ReferenceLimits, Route,
                                 check_speed, reference_limits)
from ..control.safety import envelope_accel_mps2
from ..control.thrust import G_MPS2
from .airspace import band_of, check_band, check_fence, check_route_heights


@dataclass(frozen=True)
class MissionPlan:
    params: MissionParams
    slots_enu_m: np.ndarray | None      # (N,3) c_i (None: no slot term)
    limits: ReferenceLimits
    hold: Hold                          # the reference before (and without) a route
    route: Route | None                 # mission.route of the config

    def reference(self, t_s: float, active=None):
        """(r, r', r'') of the reference in force at ``t_s``: ``active`` (a Route or Hold
        an operator command installed), else the config's route, else the hold point."""
        ref = active if active is not None else (self.route or self.hold)
        return ref.state(t_s)


def ground_plane_z(cfg: ScenarioCfg) -> float | None:
    """The ground the altitudes of ``formation`` are measured from (``sim.ground_z_m``)."""
    return cfg.sim.ground_z_m


def limits_of(cfg: ScenarioCfg) -> ReferenceLimits:
    """Reference speed and acceleration bounds from the airframes' envelope and the safety
    layer's braking share (reference.reference_limits)."""
    afs = [cfg.airframe_of(v) for v in cfg.vehicles]
    mass = np.array([a.mass_kg for a in afs])
    omni, _ = envelope_accel_mps2(mass, np.array([a.thrust_min_mg for a in afs]) * mass * G_MPS2,
                                  np.array([a.thrust_max_mg for a in afs]) * mass * G_MPS2,
                                  np.radians([a.tilt_max_deg for a in afs]))
    geo, sc = cfg.geometry, cfg.controller.safety
    clearance = geo.obstacle_min_separation_m + geo.eps_m + sc.margin_m
    return reference_limits(omni, sc.brake_fraction, geo.obstacle_detection_m or geo.comm_radius_m,
                            clearance)


def plan(cfg: ScenarioCfg, source: str = "<config>") -> MissionPlan | None:
    """The mission terms of ``cfg`` (None: none configured). Raises ConfigError."""
    f, route_cfg = cfg.formation, cfg.mission.route
    check_fence(cfg, source)
    if (f.shape is None and f.plane == "free" and f.altitude_band_m is None
            and route_cfg is None):
        return None
    ground = ground_plane_z(cfg)
    if f.plane == "horizontal" and ground is None:
        raise ConfigError(f"{source}: formation: altitudes are measured from sim.ground_z_m; "
                          f"set it (the ground plane in the swarm frame)")
    band = band_of(cfg)       # heights above each home: an agent's from its autopilot
    params = MissionParams(level=f.plane == "horizontal", band=band,
                           omega_rps=f.altitude_rate_rps, altitude_sat_m=f.altitude_sat_m,
                           slot_gain_n_per_m=f.slot_gain_n_per_m if f.shape is not None else 0.0,
                           slot_sat_m=f.slot_sat_m)
    start = cfg.start_positions().mean(axis=0)
    if params.level:
        start[2] = ground + f.altitude_m
    if route_cfg is not None:
        check_route_heights(cfg, ground, route_cfg.waypoints_enu_m, source)
    if band is not None:
        check_band(cfg, band, ground, start,
                   route_cfg.waypoints_enu_m if route_cfg is not None else (), source)
    limits = limits_of(cfg)
    route = None
    if route_cfg is not None:
        try:
            check_speed(route_cfg.speed_mps, limits)
            wps = [tuple(w) for w in route_cfg.waypoints_enu_m]
            if params.level:
                wps = [(w[0], w[1], w[2]) for w in wps]
            route = Route(tuple(start), tuple(wps), route_cfg.speed_mps, route_cfg.start_s,
                          route_cfg.loop, limits.accel_max_mps2)
        except ReferenceError as exc:
            raise ConfigError(f"{source}: mission.route: {exc}") from None
    return MissionPlan(params, cfg.slot_offsets(), limits, Hold(tuple(start)), route)


def flight_plan(cfg: ScenarioCfg, observer_on: bool | None = None,
                source: str = "<config>") -> MissionPlan | None:
    """:func:`plan` with the centroid anchor of item 32 when the disturbance observer is on
    (``observer_on``, None: ``config.disturbance.observer_on``) and ``controller.disturbance.
    anchor_gain_n_per_m`` > 0: a config without mission terms then holds its reference at
    the take-off centroid (``Hold``; a later ``formation goto`` installs its route, whose
    end is the new hold point), and the anchor acts wherever no slot term does."""
    p = plan(cfg, source)
    dc = cfg.controller.disturbance
    on = resolve_observer(cfg) if observer_on is None else observer_on
    if not on or dc.anchor_gain_n_per_m <= 0:
        return p
    if p is None:
        start = cfg.start_positions().mean(axis=0)
        p = MissionPlan(MissionParams(), None, limits_of(cfg), Hold(tuple(start)), None)
    if p.slots_enu_m is not None and p.params.slot_gain_n_per_m > 0:
        return p
    return replace(p, params=replace(p.params, anchor_gain_n_per_m=dc.anchor_gain_n_per_m,
                                     anchor_sat_m=dc.anchor_sat_m))


def with_slots(p: MissionPlan, slots_enu_m) -> MissionPlan:
    """The plan with new slot offsets (a ``formation set --preset`` installs them)."""
    return replace(p, slots_enu_m=None if slots_enu_m is None else np.asarray(slots_enu_m, float))


@dataclass(frozen=True)
class StallRule:
    """When a route counts as arrived: ``settle_s`` after its expected end the centroid
    rests within ``arrival_tolerance_m`` of the goal (the live monitor's
    ``mission_stalled`` rule and the run report's ``arrived`` judge by the same rule)."""
    settle_s: float = 15.0            # after the route's expected end
    tolerance_min_m: float = 3.0
    tolerance_fraction: float = 0.10  # of the route's length
    floor_band_m: float = 0.5         # "at its floor": within this of its floor barrier


RULE = StallRule()


def arrival_tolerance_m(length_m: float, rule: StallRule = RULE) -> float:
    """How far from the goal the centroid may rest and still have arrived."""
    return max(rule.tolerance_min_m, rule.tolerance_fraction * float(length_m))


__all__ = ["RULE", "MissionPlan", "StallRule", "arrival_tolerance_m", "flight_plan",
           "ground_plane_z", "limits_of", "plan", "with_slots"]
