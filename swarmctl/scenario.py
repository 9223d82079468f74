"""Config -> simulator objects shared by `swarmctl sim`, the bridge CLI and `swarmctl run`."""
from __future__ import annotations

from sitl_bridge.obstacles import ConstantVelocity, Obstacle, RotatingVelocity, Waypoints

from .config import ObstacleCfg, ScenarioCfg


def build_obstacle(o: ObstacleCfg) -> Obstacle:
    path = o.path
    if path.type == "constant":
        shape = ConstantVelocity(tuple(path.start_enu_m), tuple(path.velocity_enu_mps))
    elif path.type == "rotating":
        shape = RotatingVelocity(tuple(path.start_enu_m), path.speed_mps, path.rate_rps)
    else:
        shape = Waypoints(tuple(tuple(p) for p in path.points_enu_m), path.speed_mps, path.loop)
    return Obstacle(o.id, shape, o.radius_m, o.t_start_s)


def build_obstacles(cfg: ScenarioCfg) -> list[Obstacle]:
    return [build_obstacle(o) for o in cfg.obstacles]
