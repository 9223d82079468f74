"""Scenario configuration: pydantic models, YAML loading and validation.

Loaded and validated once at the edge. Every refusal names the file and the
field. Beyond types and units, a config must satisfy the paper's
Assumption 1 (the initial graph (6) is connected) and Assumption 2
(delta < d_ij < Delta for initial neighbours, d_ij > delta for all pairs).

``models``: the sections and their field rules; ``loading``: YAML, overrides,
key files and the checks that span fields.
"""
from __future__ import annotations

from .models import (  # noqa: F401
    G_MPS2, Vec3, ConfigError, Origin, SWARM_NAME_MAX, SWARM_NAME_PATTERN, Swarm, GeometryCfg,
    SafetyCfg, ControllerCfg, AirframeCfg, VehicleCfg, ConstantPath, RotatingPath,
    WaypointPath, ObstacleCfg, ShapeCfg, FormationCfg, RouteCfg, SimCfg, BusSecurityCfg,
    BusCfg, MissionCfg, ScenarioCfg, SIM_DURATION_MAX_S)
from .disturbance import DisturbanceCfg, WindCfg  # noqa: F401
from .loading import (  # noqa: F401
    parse_override, load, from_tree, holdable_distances, check_assumptions, check_shape)
