"""An agent's low-rate status line (VehicleStatus on the bus), from its link, bus and stats."""
from __future__ import annotations

import time

import numpy as np

from ..bus.codec import VehicleStatus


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
        safety_active_fraction=stats.safety_active_steps / steps if steps else 0.0)
