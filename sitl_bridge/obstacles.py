"""Moving obstacles: the paths live in ``swarmctl.domain.obstacles`` (shared by the bridge,
the simulator and the agents); this module keeps the bridge's import path."""
from swarmctl.domain.obstacles import (ConstantVelocity, Obstacle, RotatingVelocity, Waypoints,
                                       obstacle_states, obstacle_states_at)

__all__ = ["ConstantVelocity", "Obstacle", "RotatingVelocity", "Waypoints", "obstacle_states",
           "obstacle_states_at"]
