"""The invariant monitor: the swarm's health line, its alerts and the events log.

One implementation, three layers (each module below says more):

* ``health``: pure health math (no I/O, no clock): samples -> ``HealthLine`` ->
  ``alerts`` (Theorem 1's quantities: lambda2 of the heard graph, closest pair vs
  delta, obstacle margin vs delta_o, initial links vs Delta, obstacle closing speed
  vs the measured envelope);
* ``state``: the edge-triggered alert state machine and the per-line step shared by
  ``swarmctl run`` and ``swarmctl monitor`` (alert / alert_cleared events, the
  events log, the health publication);
* ``observer`` / ``service``: the standalone ``swarmctl monitor``, which learns the
  samples from what the vehicles publish on the bus (it only reads, and publishes
  the health line); ``recorder``: its fixed-rate recording for the report.

``RunMonitor`` (``run``) is what ``swarmctl run`` feeds with in-process samples.
"""
from .health import (MEASURED_ENVELOPE_MPS, Alert, HealthLine, Limits, Margins,  # noqa: F401
                     ObstacleSample, VehicleSample, alerts, health_extra, health_line,
                     initial_links, limits_from_config, margins, obstacle_envelope_mps,
                     to_swarm_health)
from .state import AlertState, EventLog, MonitorCore  # noqa: F401
from .run import RunMonitor, operator_obstacle_samples  # noqa: F401

__all__ = ["MEASURED_ENVELOPE_MPS", "Alert", "AlertState", "EventLog", "HealthLine", "Limits",
           "Margins", "MonitorCore", "ObstacleSample", "RunMonitor", "VehicleSample", "alerts",
           "health_extra", "health_line", "initial_links", "limits_from_config", "margins",
           "obstacle_envelope_mps", "operator_obstacle_samples", "to_swarm_health"]
