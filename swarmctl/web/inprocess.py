"""The live page of ``swarmctl run --http``: snapshots of the swarm ``swarmctl run`` holds
in its own process (each agent's autopilot telemetry, what its bus hears, its phase; the
bridge's obstacles), the same samples its ``RunMonitor`` steps on.

Duck-typed on the agents and the bridge (nothing from ``swarmctl.agent`` is imported).
"""
from __future__ import annotations

from collections.abc import Callable

from ..frames import rot_to_euler_zyx
from ..monitor import ObstacleSample, VehicleSample, limits_from_config, operator_obstacle_samples
from ..monitor.run import agent_ceiling, agent_guaranteed_mps
from .snapshot import live_snapshot


class RunPage:
    """``snapshot()`` of the run now; ``t_formation(t_vehicle) -> t`` gives the monitor's
    time (formation time once engaged, else the take-off's)."""

    def __init__(self, cfg, bridge, agents: list, t_formation: Callable[[float], float],
                 monitor=None):
        self.cfg, self.bridge, self.agents, self.monitor = cfg, bridge, agents, monitor
        self.t_formation = t_formation
        self.limits = getattr(monitor, "limits", None) or limits_from_config(cfg)

    def snapshot(self) -> dict | None:
        t_vehicle = float(self.bridge.t_s)
        t = self.t_formation(t_vehicle)
        vehicles, details, desired = [], {}, {}
        for a in self.agents:
            s, d = _sample(a)
            if s is None:
                continue
            vehicles.append(s)
            details[s.vehicle_id] = d
            for j in (s.heard or ()):
                ctl = getattr(a, "controller", None)
                if ctl is not None and j != s.vehicle_id:
                    desired.setdefault((min(s.vehicle_id, j), max(s.vehicle_id, j)),
                                       float(ctl.desired_m(j)))
        if not vehicles:
            return None
        obs = self.bridge.obstacle_states(max(t, 0.0))
        obstacles = [ObstacleSample(oid, tuple(obs.p_enu_m[k]), tuple(obs.v_enu_mps[k]),
                                    float(obs.radius_m[k])) for k, oid in enumerate(obs.ids)]
        obstacles += operator_obstacle_samples(self.agents, t_vehicle)
        line = alerts = None
        core = getattr(self.monitor, "core", None)
        last = getattr(core, "last", None)
        if last is not None and abs(t - last.t_s) <= 2 * getattr(self.monitor, "period_s", 0.5) \
                and last.vehicles_total == len(vehicles):
            line, alerts = last, core.last_alerts     # the monitor's line, not a second one
        return live_snapshot(t_s=t, vehicles=vehicles, limits=self.limits, obstacles=obstacles,
                             details=details, line=line, alerts=alerts,
                             desired_m=desired or self.cfg.formation.desired_m,
                             swarm=self.cfg.swarm.name, source="swarmctl run")


def _sample(agent) -> tuple[VehicleSample | None, dict]:
    link = getattr(agent, "link", None)
    st = link.state if link is not None and link.flavour is not None else None
    if st is None or st.p_enu_m is None:
        return None, {}
    bus = getattr(agent, "bus", None)
    heard = bus.neighbours() if bus is not None else {}
    phase = agent.phase.value
    v = st.v_enu_mps if st.v_enu_mps is not None else (0.0, 0.0, 0.0)
    s = VehicleSample(agent.vehicle_id, tuple(st.p_enu_m), tuple(v), frozenset(heard),
                      phase not in ("failed", "link_lost", "hold"), phase == "hold",
                      None if st.rel_alt_m is None else float(st.rel_alt_m),
                      agent_guaranteed_mps(agent), *agent_ceiling(agent))
    yaw = None if st.r_enu_flu is None else float(rot_to_euler_zyx(st.r_enu_flu)[2])
    stats = getattr(agent, "stats", None)
    return s, {"yaw_enu_rad": yaw, "phase": phase, "mode": st.mode, "armed": bool(st.armed),
               "link_ages_s": {k: h.age_s for k, h in heard.items()},
               "hover_estimate": getattr(stats, "hover_estimate", None)}


async def start_run_page(cfg, http: tuple, bridge, agents: list,
                         t_formation: Callable[[float], float], monitor=None):
    """A listening ``LiveServer`` of the run's page on ``http`` = (host, port) (its URL
    printed); the caller runs ``server.run()`` beside the flight and cancels it after."""
    from .server import LiveServer
    view = RunPage(cfg, bridge, agents, t_formation, monitor)
    server = LiveServer(view.snapshot, http[0], http[1])
    await server.start()
    print(f"swarmctl run: live page at {server.url}", flush=True)
    return server


__all__ = ["RunPage", "start_run_page"]
