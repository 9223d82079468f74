"""Config -> simulator objects shared by `swarmctl sim`, the bridge CLI and `swarmctl run`
(the obstacles are built by ``swarmctl.domain.obstacles``, re-exported here; the
bridge's vehicles by ``sitl_bridge.from_config``)."""
from __future__ import annotations

from .config import ScenarioCfg
from .domain.obstacles import build_obstacle, build_obstacles  # noqa: F401  (re-exported)

DEFAULT_GROUND_Z_M = -30.0


def ground_z_of(cfg: ScenarioCfg) -> float:
    """The ground plane of a flown scenario in the swarm frame (default 30 m below the origin)."""
    return cfg.sim.ground_z_m if cfg.sim.ground_z_m is not None else DEFAULT_GROUND_Z_M
