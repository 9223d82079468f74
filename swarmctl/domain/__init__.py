"""The shared domain: what the simulator, the SITL bridge, the agents and the fleet all stand on.

- ``obstacles``: moving obstacle paths (constant velocity, the paper's rotating
  velocity, waypoints) and the config's obstacles built from them;
- ``airframe``: the airframes' physical parameters and the point-mass model (3)
  as a scalar numba kernel;
- ``model``: the arrays a config defines once (gains, geometry, airframes,
  thrust envelope, safety layer, initial graph) and the candidate pairs of a step.

This layer imports only ``swarmctl.frames``, ``swarmctl.control`` and
``swarmctl.config`` (tests/test_layers.py checks it): no I/O, no simulator, no
bridge. ``sitl_bridge`` imports it; nothing here imports ``sitl_bridge``.
"""
