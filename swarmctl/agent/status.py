"""An agent's low-rate status line (VehicleStatus on the bus), from its link, bus and stats."""
from __future__ import annotations

import math
import time

import numpy as np

from ..bus.records import VehicleStatus
from ..domain.airspace import barrier_gap_m, fence_distance_m
from ..frames import rot_to_euler_zyx

RECENT_EVENTS = 8         # events per status line (an observer at 2 Hz misses none below 16/s)
EVENT_TEXT_MAX = 240


def vehicle_status(agent) -> VehicleStatus:
    """What `swarmctl status` shows of one vehicle: lifecycle, autopilot mode, what it hears,
    its height above home and floor margin, the shares of saturated and safety-filtered steps."""
    st = agent.link.state if agent.link is not None and agent.link.flavour is not None else None
    stats = agent.stats
    age = (None if stats.last_setpoint_wall_s is None
           else time.monotonic() - stats.last_setpoint_wall_s)
    steps = stats.control_steps
    heard = agent.bus.neighbours() if agent.bus is not None else {}
    p = st.p_enu_m if st is not None else None
    v = st.v_enu_mps if st is not None else None
    rel = None if st is None or st.rel_alt_m is None else float(st.rel_alt_m)
    top, source = _ceiling(agent)
    band = agent.cfg.formation.altitude_band_m
    fence = agent.cfg.mission.fence
    return VehicleStatus(
        vehicle_id=agent.vehicle_id, state=agent.phase.value, t_s=agent._vehicle_time(),
        flavour=agent.link.flavour.name if st is not None else "",
        mode=st.mode if st is not None else "", armed=bool(st.armed) if st is not None else False,
        neighbours_heard=len(heard), last_setpoint_age_s=age,
        saturation_fraction=float(stats.saturated_steps / steps) if steps else 0.0,
        position_enu_m=None if p is None else tuple(float(x) for x in p),
        speed_mps=None if v is None else float(np.linalg.norm(v)),
        link_ages_s={str(k): round(float(h.age_s), 3) for k, h in sorted(heard.items())},
        obstacles_heard=len(agent.bus.obstacles()) if agent.bus is not None else 0,
        height_above_home_m=rel,
        floor_margin_m=None if rel is None else rel - agent.cfg.mission.min_height_m,
        ceiling_margin_m=None if rel is None or top is None else top - rel,
        max_height_m=top, ceiling_source=source,
        altitude_band_m=None if band is None else [float(x) for x in band],
        fence_m=None if fence is None else [*map(float, fence.centre_enu_m),
                                            float(fence.radius_m), barrier_gap_m(agent.cfg)],
        fence_margin_m=(None if fence is None or p is None
                        else fence.radius_m - fence_distance_m(fence, p)),
        safety_active_fraction=stats.safety_active_steps / steps if steps else 0.0,
        hover_estimate=_finite(stats.hover_estimate, 0.0, 1.0),
        yaw_enu_rad=(None if st is None or st.r_enu_flu is None
                     else _finite(float(rot_to_euler_zyx(np.asarray(st.r_enu_flu))[2]))),
        desired_m=_desired(agent, st), operator_obstacles=_operator_obstacles(agent),
        recent_events=[{"n": n, "t_s": round(float(e["t_s"]), 3), "kind": e["kind"],
                        "text": e["text"][:EVENT_TEXT_MAX]}
                       for n, e in enumerate(agent.events[-RECENT_EVENTS:],
                                             max(len(agent.events) - RECENT_EVENTS, 0))],
        link_rejected=agent.link.rejected_counts() if agent.link is not None else {},
        bus_dropped=dict(agent.bus.counters.dropped) if agent.bus is not None else {},
        own_state_out_of_range=(dict(agent.bus.own_out_of_range) if agent.bus is not None
                                else {}),
        rejoining=_rejoining(agent),
        **reference_fields(agent.controller), **actuation_fields(agent))


def _ceiling(agent) -> tuple:
    """(height above home, what set it) of the ceiling in force (agent/airspace.py): the
    config's mission.max_height_m or the autopilot's fence, the lower."""
    c = getattr(agent, "ceiling", None)
    if c is None:
        top = agent.cfg.mission.max_height_m
        return top, None if top is None else "mission.max_height_m"
    return c.height_m, c.source


def actuation_fields(agent) -> dict:
    """The barriers' lookahead and the guaranteed obstacle speed, once the agent flies
    its own setpoints (identified in flight: agent/actuation.py)."""
    ctl = agent.controller
    if ctl is None or getattr(agent, "actuation", None) is None:
        return {}
    speed = ctl.guaranteed_obstacle_mps
    return {"lookahead_s": round(float(ctl.lookahead_s), 3),
            "guaranteed_obstacle_mps": _finite(None if speed is None else round(speed, 2), 0.0)}


def reference_fields(ctl) -> dict:
    """The virtual leader as this agent flies it, for observers (``swarmctl monitor``): the
    vehicle time of its mission clock's 0 and the operator route in force (``Route.spec``;
    None: the config's reference, which an observer builds from the config)."""
    if ctl is None:
        return {}
    origin = ctl.mission_origin_s
    spec = getattr(ctl.reference, "spec", None)
    return {"mission_origin_s": None if origin is None else float(origin),
            "route": spec() if callable(spec) else None}


def _rejoining(agent) -> list:
    """The lost initial neighbours the agent flies back to (agent/rejoin.py)."""
    rejoin = getattr(agent, "rejoin", None)
    if rejoin is None or not rejoin.enabled:
        return []
    return [int(v) for v in rejoin.lost_ids]


def _finite(x, lo: float = -math.inf, hi: float = math.inf):
    return None if x is None or not math.isfinite(x) else min(max(float(x), lo), hi)


def _desired(agent, st) -> dict:
    """d_ij in force now where it differs from the config's (a `formation set`, also while
    it blends), per other vehicle: observers know the config; the full row of 100 vehicles
    in every status would cost them more to decode than all the states."""
    if getattr(agent, "_formation_schedule", None) is None and not agent.controller.desired_override_m:
        return {}       # the config's d_ij are in force (and the O(N) comparison is skipped)
    from .reconfigure import config_distances, current_desired, pair_key
    cached = _CONFIG_D.get(id(agent.cfg))
    if cached is None or cached[0] is not agent.cfg:
        cached = _CONFIG_D[id(agent.cfg)] = (agent.cfg, config_distances(agent.cfg))
    table, me = cached[1], agent.vehicle_id
    try:
        now = current_desired(agent, agent._vehicle_time())
    except Exception:   # noqa: BLE001 (a status line never fails on what is informative)
        return {}
    return {str(k): round(float(d), 3) for k, d in sorted(now.items())
            if math.isfinite(d) and d > 0 and abs(d - table.get(pair_key(me, k), -1.0)) > 5e-4}


_CONFIG_D: dict = {}


def _operator_obstacles(agent) -> list:
    """The agent's operator obstacles at its vehicle time (``OperatorObstacles.states``)."""
    states = getattr(agent.extra_obstacles, "states", None)
    if not callable(states):
        return []
    return [{"id": oid, "p_enu_m": [round(float(x), 3) for x in c],
             "v_enu_mps": [round(float(x), 3) for x in v], "radius_m": float(r)}
            for oid, c, v, r in states(agent._vehicle_time())]
