"""Neighbour bus: Zenoh session, payload codec, range-based dropout.

* ``codec``      compact binary states, validation, ``ReplayGuard``
* ``records``    JSON status/health/commands, validation
* ``session``    Zenoh config builder, key expressions, router helper
* ``filters``    pure receive pipeline: range dropout, loss/latency, expiry
* ``neighbours`` ``NeighbourBus`` (what an agent uses), ``ObstaclePublisher``
* ``commands``   ``serve_commands`` / ``request`` over queryables

See docs/bus.md.
"""
