"""``RunMonitor``: the monitor of ``swarmctl run``, fed with in-process samples.

``swarmctl run`` holds the bridge and the agents in its own process, so it
samples them directly (the bridge's truth, each agent's heard set and phase)
and steps the shared ``MonitorCore`` (``monitor.state``) every ``period_s`` of
vehicle time: the same health line, alerts and events as ``swarmctl monitor``.
It also copies every agent event (commands as received, lifecycle) to the log.
Duck-typed on the agents and the bridge: nothing from ``swarmctl.agent`` is
imported (the monitor sits below the agent layer).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from .health import (FLOOR_PHASES, HealthLine, Limits, ObstacleSample, VehicleSample,
                     limits_from_config)
from .mission import mission_view
from .state import EventLog, MonitorCore

log = logging.getLogger(__name__)


@dataclass
class RunMonitor:
    """Health publisher + event log of ``swarmctl run`` (called from its supervisor)."""

    cfg: object
    session: object = None
    out_dir: Path | None = None
    events: list = field(default_factory=list)     # the run's events (alerts appended)
    period_s: float = 0.5                           # vehicle time between health lines
    limits: Limits | None = None

    def __post_init__(self):
        from ..bus.monitor import HealthPublisher
        self.limits = self.limits or limits_from_config(self.cfg)
        publisher = HealthPublisher(self.session, self.cfg.swarm.name) if self.session else None
        self.core = MonitorCore(self.limits,
                                EventLog(Path(self.out_dir) / "events.jsonl" if self.out_dir
                                         else None), publisher, self.events)
        self._next_t = None
        self._seen: dict[int, int] = {}
        self._t0 = None

    @property
    def log(self) -> EventLog:
        return self.core.log

    @property
    def active(self) -> dict[str, str]:
        return self.core.active

    @property
    def last(self) -> HealthLine | None:
        return self.core.last

    def hook(self, t_formation_s: float, bridge, agents) -> None:
        """Best effort: a monitor fault is logged once and never stops the flight."""
        try:
            self._hook(t_formation_s, bridge, agents)
        except Exception as exc:
            if not getattr(self, "_failed", False):
                self._failed = True
                log.exception("monitor failed (health line stopped): %s", exc)
                self.core.event(t_formation_s, "alert", f"monitor failed: {exc}", bridge.t_s)

    def _hook(self, t_formation_s: float, bridge, agents) -> None:
        t = bridge.t_s
        if self._t0 is None:
            self._t0 = t - t_formation_s
        self.drain(agents)
        if self._next_t is not None and t + 1e-9 < self._next_t:
            return
        self._next_t = t + self.period_s
        vehicles = [s for s in (_agent_sample(a) for a in agents) if s is not None]
        if not vehicles:
            return
        obs = bridge.obstacle_states(t_formation_s)
        obstacles = [ObstacleSample(oid, tuple(obs.p_enu_m[k]), tuple(obs.v_enu_mps[k]),
                                    float(obs.radius_m[k])) for k, oid in enumerate(obs.ids)]
        obstacles += operator_obstacle_samples(agents, t)
        self.core.step(t_formation_s, vehicles, obstacles, vehicle_t_s=t,
                       mission=_agent_mission(agents, vehicles))

    def drain(self, agents) -> None:
        """Append the agents' new events (commands as received, lifecycle) to the log."""
        for a in agents:
            k = self._seen.get(a.vehicle_id, 0)
            for e in a.events[k:]:
                t0 = self._t0 or 0.0
                self.core.log.write({"t_s": round(e["t_s"] - t0, 3), "kind": e["kind"],
                                     "text": e["text"], "vehicle_t_s": round(e["t_s"], 3)})
            self._seen[a.vehicle_id] = len(a.events)

    def close(self, agents=()) -> None:
        self.drain(agents)
        self.core.close()


def _agent_sample(agent) -> VehicleSample | None:
    link = getattr(agent, "link", None)
    st = link.state if link is not None and link.flavour is not None else None
    if st is None or st.p_enu_m is None:
        return None
    heard = frozenset(agent.bus.neighbours()) if agent.bus is not None else frozenset()
    v = st.v_enu_mps if st.v_enu_mps is not None else (0.0, 0.0, 0.0)
    phase = agent.phase.value
    return VehicleSample(agent.vehicle_id, tuple(st.p_enu_m), tuple(v), heard,
                         phase not in ("failed", "link_lost", "hold"), phase == "hold",
                         None if st.rel_alt_m is None or phase not in FLOOR_PHASES
                         else float(st.rel_alt_m), agent_guaranteed_mps(agent),
                         *agent_ceiling(agent))


def agent_ceiling(agent) -> tuple:
    """(height above home, source) of the ceiling the agent flies under (None, None)."""
    c = getattr(agent, "ceiling", None)
    return (None, None) if c is None or c.height_m is None else (c.height_m, c.source)


def agent_guaranteed_mps(agent) -> float | None:
    """The obstacle speed the agent guarantees, once it flies its own setpoints."""
    if getattr(agent, "actuation", None) is None or agent.controller is None:
        return None
    return agent.controller.guaranteed_obstacle_mps


def _agent_mission(agents, vehicles):
    """The mission as the first agent in formation flies it (every agent computes the same
    r(t); a held one's mission clock stops with its steps, and a route it was given would
    never reach its end): its reference in force (an operator route, else the config's
    route or hold) at its mission clock; None without one."""
    flying = [a for a in agents if getattr(getattr(a, "phase", None), "value", None) == "formation"]
    lead = (flying or list(agents) or [None])[0]
    ctl = getattr(lead, "controller", None)
    plan = getattr(ctl, "mission", None)
    ref = getattr(ctl, "reference", None)
    src = "route"
    if ref is None and plan is not None:
        ref, src = (plan.route, "config") if plan.route is not None else (plan.hold, "hold")
    if ref is None or not hasattr(ref, "progress_m"):
        return None
    return mission_view(ref, ctl.mission_time_s, vehicles,
                        bool(plan is not None and plan.params.level), src)


def operator_obstacle_samples(agents, t_vehicle_s: float) -> list[ObstacleSample]:
    """Operator obstacles known to any agent (same command to all: same set), by id.
    An agent's registry is whatever ``extra_obstacles`` has a ``states(t)`` (the agent's
    ``OperatorObstacles``): (id, centre, velocity, radius) per obstacle."""
    seen = {}
    for a in agents:
        states = getattr(getattr(a, "extra_obstacles", None), "states", None)
        if callable(states):
            for oid, c, v, r in states(t_vehicle_s):
                seen.setdefault(oid, ObstacleSample(oid, tuple(c), tuple(v), r))
    return list(seen.values())
