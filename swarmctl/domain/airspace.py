"""The airspace a config gives its formation: the altitude band between the floor and
the ceiling (``formation.altitude_band_m``, docs/paper-mapping.md item 34) and the geofence
(``mission.fence``, item 35), checked once when the mission is planned, and the admission
rules for routes inside them. Pure."""
from __future__ import annotations

import numpy as np

from ..config import ConfigError, ScenarioCfg
from ..control.band import AltitudeBand, outside_band

# the floor and ceiling barriers sit at least this far inside home + min/max_height_m
# (domain.model.safety_params: max(controller.safety.margin_m, FLOOR_MARGIN_MIN_M))
from .model import FLOOR_MARGIN_MIN_M


def band_of(cfg: ScenarioCfg) -> AltitudeBand | None:
    """The config's altitude band (heights above home), or None."""
    f = cfg.formation
    if f.altitude_band_m is None:
        return None
    lo, hi = f.altitude_band_m
    return AltitudeBand(float(lo), float(hi), f.altitude_band_gain_n_per_m, f.altitude_sat_m)


def barrier_gap_m(cfg: ScenarioCfg) -> float:
    """How far inside min_height_m / max_height_m the floor and ceiling barriers stop a
    vehicle."""
    return max(cfg.controller.safety.margin_m, FLOOR_MARGIN_MIN_M)


def check_band(cfg: ScenarioCfg, band: AltitudeBand, ground_z_m: float | None,
               start_enu_m, waypoints_enu_m=(), source: str = "<config>") -> None:
    """Refuse (ConfigError, one line naming the fields) a band the formation cannot rest
    in: one that reaches into the floor's or the ceiling's barrier, a shape taller than
    it, or (when the ground is known) a start or route waypoint whose centroid height
    lies outside it."""
    mi, gap = cfg.mission, barrier_gap_m(cfg)
    what = f"{source}: formation.altitude_band_m {[band.lo_m, band.hi_m]}"
    if band.lo_m < mi.min_height_m + gap:
        raise ConfigError(f"{what}: its bottom must be at least {gap:g} m (the floor barrier's "
                          f"margin) above mission.min_height_m = {mi.min_height_m:g} m")
    if mi.max_height_m is not None and band.hi_m > mi.max_height_m - gap:
        raise ConfigError(f"{what}: its top must be at least {gap:g} m (the ceiling barrier's "
                          f"margin) below mission.max_height_m = {mi.max_height_m:g} m")
    lo, hi = band.inner_m
    slots = cfg.slot_offsets()
    if slots is not None and not cfg.formation.plane == "horizontal":
        tall = float(np.ptp(slots[:, 2]))
        if tall > hi - lo:
            raise ConfigError(f"{what}: the shape's slots span {tall:.1f} m of height, more "
                              f"than the band holds ({hi - lo:.1f} m inside its "
                              f"{band.inset_m:g} m inset)")
    if ground_z_m is None:
        return
    points = [("the start centroid (the formation's hold point)", start_enu_m)]
    points += [(f"mission.route waypoint {k}", w) for k, w in enumerate(waypoints_enu_m)]
    for name, pt in points:
        h = float(pt[2]) - ground_z_m
        if outside_band(h, band):
            raise ConfigError(f"{what}: {name} is {h:.1f} m above the ground (sim.ground_z_m), "
                              f"outside the band's [{lo:g}, {hi:g}] m where the formation "
                              f"can rest")


def check_route_heights(cfg: ScenarioCfg, ground_z_m: float | None, waypoints_enu_m,
                        source: str = "<config>") -> None:
    """Refuse (ConfigError) a ``mission.route`` waypoint that puts the formation's centroid
    where the floor or the ceiling barrier stops it (the ground known: sim.ground_z_m)."""
    if ground_z_m is None:
        return
    mi, gap = cfg.mission, barrier_gap_m(cfg)
    for k, w in enumerate(waypoints_enu_m):
        h = float(w[2]) - ground_z_m
        if h <= mi.min_height_m + gap:
            raise ConfigError(f"{source}: mission.route waypoint {k} is {h:.1f} m above the "
                              f"ground: at or below the floor barrier, mission.min_height_m = "
                              f"{mi.min_height_m:g} m + {gap:g} m")
        if mi.max_height_m is not None and h >= mi.max_height_m - gap:
            raise ConfigError(f"{source}: mission.route waypoint {k} is {h:.1f} m above the "
                              f"ground: at or above the ceiling barrier, mission.max_height_m = "
                              f"{mi.max_height_m:g} m - {gap:g} m")


def fence_distance_m(fence, p_enu_m) -> float:
    """Horizontal distance of a point from the fence's axis."""
    return float(np.hypot(float(p_enu_m[0]) - fence.centre_enu_m[0],
                          float(p_enu_m[1]) - fence.centre_enu_m[1]))


def check_fence(cfg: ScenarioCfg, source: str = "<config>") -> None:
    """Refuse (ConfigError) a ``mission.fence`` the swarm cannot start or fly inside: without
    the safety layer that keeps it, a start position or home outside its barrier
    (radius less the barrier's margin), or a ``mission.route`` waypoint where the formation,
    as wide as at its start, would not fit."""
    fence = cfg.mission.fence
    if fence is None:
        return
    if cfg.controller.safety.mode == "paper":
        raise ConfigError(f"{source}: mission.fence is kept by the safety layer, which "
                          f"controller.safety.mode: paper turns off")
    limit = fence.radius_m - barrier_gap_m(cfg)
    what = f"outside mission.fence (radius {fence.radius_m:g} m less the barrier's " \
           f"{barrier_gap_m(cfg):g} m)"
    starts = cfg.start_positions()
    homes = cfg.home_positions(0.0)
    for k, v in enumerate(cfg.vehicles):
        for field, p in (("start_enu_m", starts[k]), ("home_enu_m", homes[k])):
            d = fence_distance_m(fence, p)
            if d >= limit:
                raise ConfigError(f"{source}: vehicles.{k}.{field} (vehicle id {v.id}) is "
                                  f"{d:.1f} m from the fence's centre, {what}")
    route = cfg.mission.route
    if route is None:
        return
    c0 = starts.mean(axis=0)
    wide = float(np.max(np.hypot(starts[:, 0] - c0[0], starts[:, 1] - c0[1])))
    for k, w in enumerate(route.waypoints_enu_m):
        d = fence_distance_m(fence, w) + wide
        if d >= limit:
            raise ConfigError(f"{source}: mission.route waypoint {k}: the formation ({wide:.1f} m "
                              f"around its centroid) would reach {d:.1f} m from the fence's "
                              f"centre, {what}")


def fence_refusal(fence, gap_m: float, vehicle_id: int, p_enu_m, start_enu_m,
                  waypoints_enu_m) -> str | None:
    """Why a route cannot be admitted for the vehicle at ``p_enu_m`` (None: it can, or no
    fence): the formation moves with r(t), so the vehicle's position moves by each
    waypoint's offset from the route's start; one outside the fence's barrier is refused."""
    if fence is None or p_enu_m is None:
        return None
    limit = fence.radius_m - gap_m
    for w in waypoints_enu_m:
        q = [float(p_enu_m[i]) + float(w[i]) - float(start_enu_m[i]) for i in range(2)]
        d = fence_distance_m(fence, q)
        if d >= limit:
            return (f"vehicle {vehicle_id} would fly {d:.1f} m from the fence's centre, "
                    f"outside mission.fence (radius {fence.radius_m:g} m, its barrier "
                    f"{gap_m:g} m inside)")
    return None


def band_refusal(band: AltitudeBand | None, home_z_m: float | None, waypoints_enu_m) -> str | None:
    """Why a route for the formation's centroid cannot be admitted under ``band`` (None:
    it can, or no band or home is known): a waypoint whose height above ``home_z_m`` lies
    outside the inner band, where the band's pull and the reference would hold the
    formation apart and it would never arrive. Between waypoints r(t) stays within their
    heights."""
    if band is None or home_z_m is None:
        return None
    lo, hi = band.inner_m
    for w in waypoints_enu_m:
        h = float(w[2]) - float(home_z_m)
        if outside_band(h, band):
            return (f"the route puts the formation's centroid {h:.1f} m above home, outside "
                    f"formation.altitude_band_m [{band.lo_m:g}, {band.hi_m:g}] m (it rests "
                    f"within [{lo:g}, {hi:g}] m)")
    return None


__all__ = ["band_of", "band_refusal", "barrier_gap_m", "check_band", "check_fence",
           "check_route_heights", "fence_distance_m", "fence_refusal"]
