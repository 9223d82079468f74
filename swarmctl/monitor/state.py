"""The monitor's per-line step, shared by ``swarmctl run`` and ``swarmctl monitor``.

``AlertState`` is the edge-triggered alert state machine: an alert (keyed by the
condition, ``health.Alert.key``) is *raised* on the first line that finds it and
*cleared* on the first line that no longer does; a condition that persists over
many lines is logged once. ``MonitorCore.step`` is one line: health math ->
alerts (with ``monitor.stall``'s mission_stalled) -> edges -> events (``alert`` / ``alert_cleared``, in ``events`` and
``OUT/events.jsonl``) -> the line published on ``swarmctl/<swarm>/health``.
Who calls it decides the time base (``swarmctl run``: formation time and the
bridge's vehicle time; ``swarmctl monitor``: the monitor's own clock).
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

from .health import Alert, HealthLine, Limits, alerts, health_line, to_swarm_health
from .stall import stall_alert

log = logging.getLogger(__name__)


@dataclass
class AlertState:
    """The active alerts (key -> text as first raised)."""

    active: dict[str, str] = field(default_factory=dict)

    def update(self, found: tuple[Alert, ...]) -> tuple[list[str], list[str]]:
        """Take the alerts of one line; returns (texts raised now, texts cleared now).
        A cleared alert is reported with its text of the last line that had it."""
        now = {}
        for a in found:
            now.setdefault(a.key, a.text)
        raised = [text for key, text in now.items() if key not in self.active]
        cleared = [self.active[key] for key in self.active if key not in now]
        self.active = now
        return raised, cleared


class EventLog:
    """Append-only JSON lines (one event per line, flushed per write)."""

    def __init__(self, path: Path | None):
        self.path = Path(path) if path else None
        self._fh = open(self.path, "a", encoding="utf-8") if self.path else None

    def write(self, event: dict) -> None:
        if self._fh is not None:
            self._fh.write(json.dumps(event, separators=(",", ":"), default=str) + "\n")
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


@dataclass
class MonitorCore:
    """Limits + alert state + events log + health publisher: ``step`` per line."""

    limits: Limits
    log: EventLog = field(default_factory=lambda: EventLog(None))
    publisher: object = None                        # bus.monitor.HealthPublisher or None
    events: list = field(default_factory=list)     # {"t_s", "kind", "text"} of alerts
    alert_state: AlertState = field(default_factory=AlertState)
    last: HealthLine | None = None
    last_alerts: tuple = ()

    @property
    def active(self) -> dict[str, str]:
        return self.alert_state.active

    def step(self, t_s: float, vehicles, obstacles, *, absent: int = 0,
             vehicle_t_s: float | None = None, mission=None) -> HealthLine:
        """One health line at ``t_s`` from the samples: alerts raised/cleared are logged
        (``vehicle_t_s``: the vehicles' time of it, when one is shared), then published.
        ``mission``: the ``monitor.mission.MissionSample`` of the same samples (or None)."""
        vehicles, obstacles = list(vehicles), list(obstacles)
        line = health_line(t_s, vehicles, obstacles, self.limits, absent=absent)
        if mission is not None:
            line = replace(line, mission=mission.as_dict())
        found = alerts(line, self.limits)
        stalled = stall_alert(line.mission, vehicles, obstacles, self.limits)
        if stalled is not None:
            found += (stalled,)
        raised, cleared = self.alert_state.update(found)
        for text in raised:
            self.event(t_s, "alert", text, vehicle_t_s)
        for text in cleared:
            self.event(t_s, "alert_cleared", text, vehicle_t_s)
        self.last, self.last_alerts = line, found
        if self.publisher is not None:
            try:
                self.publisher.publish(to_swarm_health(line, self.limits, found))
            except Exception:   # session closing: the health line is best effort
                pass
        return line

    def event(self, t_s: float, kind: str, text: str, vehicle_t_s: float | None = None,
              **extra) -> None:
        ev = {"t_s": round(float(t_s), 3), "kind": kind, "text": text}
        self.events.append(ev)
        row = {**ev, **extra}
        if vehicle_t_s is not None:
            row["vehicle_t_s"] = round(float(vehicle_t_s), 3)
        self.log.write(row)

    def close(self) -> None:
        self.log.close()
        if self.publisher is not None:
            self.publisher.close()
            self.publisher = None
