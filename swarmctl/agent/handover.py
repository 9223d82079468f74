"""Pure pieces of the agent's step around the law: the hand-over hold before the
controller engages, and the invariants of Theorem 1 checked on what one vehicle
hears. No I/O."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..bus.records import CEILING_SOURCES
from ..config import G_MPS2
from ..control.thrust import setpoint_from_force_one

# The hand-over hover's position hold (1/s^2, 1/s): critically damped at 2 rad/s, well
# inside the attitude loop's bandwidth; 2 s of it take a 0.1 m/s drift to ~1 cm.
HOVER_HOLD_KP = 4.0
HOVER_HOLD_KD = 4.0


def hold_setpoint(p_enu_m, v_enu_mps, p_hold_enu_m, mass_kg: float, yaw_rad: float,
                  limits: tuple[float, float, float] | None) -> tuple[np.ndarray, np.ndarray]:
    """The force (thrust vector, N, ENU, gravity included) and (27)'s Euler angles
    (rad) that hold the vehicle at ``p_hold_enu_m`` at heading ``yaw_rad``: a PD
    acceleration ``-kp (p - p_hold) - kd v``, saturated to ``limits`` like the law's."""
    a = (-HOVER_HOLD_KP * (np.asarray(p_enu_m, float) - p_hold_enu_m)
         - HOVER_HOLD_KD * np.asarray(v_enu_mps, float))
    u, _, euler, _, _ = setpoint_from_force_one(mass_kg * a, mass_kg, yaw_rad, limits)
    return u + np.array([0.0, 0.0, mass_kg * G_MPS2]), euler


@dataclass(frozen=True)
class Breach:
    """One invariant broken: what (``kind`` "pair", "obstacle", "floor", "ceiling" or
    "fence" and the other's id), the distance or height (m), the limit it is at or within
    (at or above, the ceiling and the fence) (m) and by how much."""
    kind: str
    other: str
    value_m: float
    limit_m: float

    @property
    def by_m(self) -> float:
        if self.kind in ("ceiling", "fence"):
            return self.value_m - self.limit_m
        return self.limit_m - self.value_m

    @property
    def text(self) -> str:
        """e.g. ``obstacle op1 at 4.62 m <= delta_o 5.00 m (by 0.38 m)``."""
        by = f"(by {self.by_m:.2f} m)"
        if self.kind == "floor":
            return (f"floor: {self.value_m:.2f} m above home <= min_height_m "
                    f"{self.limit_m:.2f} m {by}")
        if self.kind == "ceiling":        # ``other``: what set it (config or fence)
            return (f"ceiling: {self.value_m:.2f} m above home >= "
                    f"{self.other or CEILING_SOURCES[0]} {self.limit_m:.2f} m {by}")
        if self.kind == "fence":
            return (f"fence: {self.value_m:.2f} m from its centre >= radius "
                    f"{self.limit_m:.2f} m {by}")
        limit = "delta" if self.kind == "pair" else "delta_o"
        return f"{self.kind} {self.other} at {self.value_m:.2f} m <= {limit} {self.limit_m:.2f} m {by}"


def invariant_breaches(own_id: int, p_enu_m, neighbours, obstacles, delta_m: float,
                       delta_o_m: float, floor_margin_m: float, min_height_m: float,
                       ceiling_margin_m: float = math.inf,
                       max_height_m: float | None = None,
                       fence=None, ceiling_source: str = CEILING_SOURCES[0]) -> list[Breach]:
    """What of Theorem 1 (2)/(3), the floor, the ceiling and the fence this vehicle sees
    broken: a pair at or within delta, an obstacle at or within delta_o, reaching the
    floor or the ceiling (``ceiling_margin_m``: height left below home + ``max_height_m``;
    one each; ``ceiling_source``: what set the ceiling, the config or the autopilot's
    fence) or the fence's radius (``fence``: mission.fence, None: none)."""
    out = []
    p_enu_m = tuple(float(x) for x in p_enu_m)    # math.dist on tuples, not array items
    if floor_margin_m <= 0.0:
        out.append(Breach("floor", "", floor_margin_m + min_height_m, float(min_height_m)))
    if max_height_m is not None and ceiling_margin_m <= 0.0:
        out.append(Breach("ceiling", ceiling_source, max_height_m - ceiling_margin_m,
                          float(max_height_m)))
    if fence is not None:
        d = math.hypot(p_enu_m[0] - fence.centre_enu_m[0], p_enu_m[1] - fence.centre_enu_m[1])
        if d >= fence.radius_m:
            out.append(Breach("fence", "", d, float(fence.radius_m)))
    for nb in neighbours:
        d = math.dist(nb.p_enu_m, p_enu_m)
        if d <= delta_m:
            out.append(Breach("pair", f"{own_id}-{nb.vehicle_id}", d, float(delta_m)))
    for o in obstacles:
        d = math.dist(o.p_enu_m, p_enu_m)
        if d <= delta_o_m:
            out.append(Breach("obstacle", str(o.obstacle_id), d, float(delta_o_m)))
    return out


def step_due(t_s: float, next_t_s: float | None, dt_s: float) -> tuple[bool, float | None]:
    """Whether the sample at vehicle time ``t_s`` gets a control step, and the next step's
    time. A sample a quarter period early still counts: time_boot_ms is whole
    milliseconds and autopilots' stream periods jitter (PX4 at "50 Hz" is 19-21 ms
    apart); a strict comparison skips such samples and halves the rate (in lockstep,
    every skipped step also stalls the frame). Telemetry faster than the control rate
    is still thinned to 1/dt_s."""
    if next_t_s is not None and t_s < next_t_s - 0.25 * dt_s:
        return False, next_t_s
    return True, (t_s + dt_s if next_t_s is None or t_s > next_t_s + dt_s else next_t_s + dt_s)
