"""The take-off join: from the vehicles' homes to the formation's start points without
two vehicles ever closer than delta (+ a margin). Pure: no I/O.

The paper's law starts at the initial positions p_i(0) (Assumption 2: delta < d_ij
for every pair); how the vehicles get there is outside it. A plan is a sequence of
stages; in stage k every vehicle flies the straight leg W[k, i] -> W[k+1, i] (or
stays put). A stage begins only when every vehicle has finished the one before
(the agents' barrier), so inside a stage any vehicle may be anywhere on its leg at
any time: the worst case of a pair in a stage is the distance between the two legs
as segments, whatever either's timing. ``min_separation_m`` is the minimum of that
over pairs and stages (independent of speeds and of who is late), and
``sampled_min_m`` is the minimum over the nominal timed paths (every vehicle at
its speed from the stage's start) sampled every ``sample_s``.

Plans tried, in order:

- ``direct``: climb straight up at the home to the start point's height, then fly
  straight to the start point. With homes below the start points (the default)
  the second stage is empty: the vertical take-off of ``swarmctl run`` as before.
- ``layered``: vehicle r (in order of start height, then config order) climbs at
  its home to its own layer ``z_base + r (delta + margin)``, ``z_base`` the highest
  start point; all cross at their layers (any two layers are delta + margin apart
  vertically); then they descend onto their start points, the lowest layer first,
  in groups whose columns are delta + margin apart horizontally (a vehicle
  descends only below the layers of those still waiting, and onto a start no
  lower than those already down).

A pair may not come closer during the join than ``min(delta + margin, its distance
at the homes, its distance at the start points)``: the configuration's own ends
are what the operator chose (homes >= delta apart, Assumption 2 for the starts).
``JoinRefused`` (one line) when neither plan keeps that.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ConfigError


class JoinRefused(ConfigError):
    """No take-off join keeps the separation (the line names the pair and the stage)."""


@dataclass(frozen=True)
class JoinParams:
    delta_m: float            # min_separation_m
    margin_m: float           # kept beyond delta by legs that cross or stack
    speed_mps: float          # horizontal legs
    climb_mps: float          # vertical legs (climb and descent)
    sample_s: float = 0.05    # the nominal timeline's sampling


@dataclass(frozen=True)
class JoinPlan:
    kind: str                        # "direct" | "layered"
    stage_names: tuple
    waypoints_enu_m: np.ndarray      # (S+1, N, 3): everyone's position at each stage boundary
    t_stage_s: np.ndarray            # (S+1,) nominal boundary times from the climb's start
    leg_speed_mps: np.ndarray        # (S, N) the speed each leg is flown at
    min_separation_m: float          # worst case over any timing inside a stage
    sampled_min_m: float             # over the nominal timed paths
    closest: tuple                   # (index i, index j, stage) of the worst case
    # waits[k][i]: the vehicles (indices) that must have finished stage k - 1 before
    # vehicle i begins stage k: those with a leg before k that comes within the pair's
    # floor of i's leg k (the others cannot meet it, however late they are)
    waits: tuple = ()

    @property
    def stages(self) -> int:
        return len(self.stage_names)

    @property
    def trivial(self) -> bool:
        """Only the vertical climb moves anyone (homes below the start points)."""
        w = self.waypoints_enu_m
        return bool(np.all(np.abs(w[2:] - w[1:-1]) < 1e-9)) if len(w) > 2 else True

    def position(self, t_s: float) -> np.ndarray:
        """(N, 3) nominal positions at ``t_s`` after the climb's start."""
        return _positions(self.waypoints_enu_m, self.t_stage_s, self.leg_speed_mps, t_s)


def segment_distance(a0, a1, b0, b1) -> float:
    """Closest distance between segments a0-a1 and b0-b1 (points if degenerate)."""
    a0, a1, b0, b1 = (np.asarray(x, float) for x in (a0, a1, b0, b1))
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    aa, ee, ff = d1 @ d1, d2 @ d2, d2 @ r
    if aa < 1e-12 and ee < 1e-12:
        return float(np.linalg.norm(r))
    if aa < 1e-12:
        s, t = 0.0, min(max(ff / ee, 0.0), 1.0)
    else:
        c = d1 @ r
        if ee < 1e-12:
            s, t = min(max(-c / aa, 0.0), 1.0), 0.0
        else:
            b = d1 @ d2
            den = aa * ee - b * b
            s = min(max((b * ff - c * ee) / den, 0.0), 1.0) if den > 1e-12 else 0.0
            t = (b * s + ff) / ee
            if t < 0.0:
                s, t = min(max(-c / aa, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((b - c) / aa, 0.0), 1.0), 1.0
    return float(np.linalg.norm(a0 + d1 * s - (b0 + d2 * t)))


def _leg_speeds(w: np.ndarray, p: JoinParams) -> np.ndarray:
    """(S, N): vertical legs at climb_mps, others at speed_mps."""
    d = w[1:] - w[:-1]
    horiz = np.linalg.norm(d[..., :2], axis=-1)
    return np.where(horiz < 1e-9, p.climb_mps, p.speed_mps)


def _stage_times(w: np.ndarray, speed: np.ndarray) -> np.ndarray:
    dur = (np.linalg.norm(w[1:] - w[:-1], axis=-1) / speed).max(axis=1)
    return np.concatenate([[0.0], np.cumsum(dur)])


def _positions(w, t_stage, speed, t_s) -> np.ndarray:
    """(N, 3) at ``t_s``, or (T, N, 3) for an array of times."""
    t = np.atleast_1d(np.asarray(t_s, float))
    k = np.clip(np.searchsorted(t_stage, t, side="right") - 1, 0, len(t_stage) - 2)
    d = w[k + 1] - w[k]                                        # (T, N, 3)
    length = np.linalg.norm(d, axis=-1)
    run = np.minimum(speed[k] * np.maximum(t - t_stage[k], 0.0)[:, None], length)
    frac = np.divide(run, length, out=np.ones_like(length), where=length > 1e-12)
    out = w[k] + d * frac[..., None]
    return out[0] if np.ndim(t_s) == 0 else out


def _floors(homes, starts, p: JoinParams) -> np.ndarray:
    """(N, N) the least distance each pair must keep during the join."""
    dh = np.linalg.norm(homes[:, None] - homes[None], axis=-1)
    ds = np.linalg.norm(starts[:, None] - starts[None], axis=-1)
    return np.minimum(np.minimum(dh, ds), p.delta_m + p.margin_m)


def _verify(kind, names, w, homes, starts, p: JoinParams):
    """The plan with its worst case and sampled minimum; the worst pair's shortfall
    (m, below its floor; <= 0 if kept)."""
    n = w.shape[1]
    floors = _floors(homes, starts, p)
    worst, closest, short = math.inf, (0, 1 if n > 1 else 0, 0), -math.inf
    for k in range(w.shape[0] - 1):
        for i in range(n):
            for j in range(i + 1, n):
                d = segment_distance(w[k, i], w[k + 1, i], w[k, j], w[k + 1, j])
                if floors[i, j] - d > short:
                    short, closest = floors[i, j] - d, (i, j, k)
                worst = min(worst, d)
    speed = _leg_speeds(w, p)
    t_stage = _stage_times(w, speed)
    sampled = math.inf
    if n > 1:
        iu, ju = np.triu_indices(n, 1)
        ts = np.arange(0.0, t_stage[-1] + p.sample_s, p.sample_s)
        for c in range(0, len(ts), 2000):       # bounded memory for long joins
            q = _positions(w, t_stage, speed, ts[c:c + 2000])
            sampled = min(sampled, float(np.linalg.norm(q[:, iu] - q[:, ju], axis=-1).min()))
    waits = tuple(tuple(tuple(j for j in range(n) if j != i and any(
        segment_distance(w[k, i], w[k + 1, i], w[m, j], w[m + 1, j]) < floors[i, j]
        for m in range(k))) for i in range(n)) for k in range(w.shape[0] - 1))
    plan = JoinPlan(kind, tuple(names), w, t_stage, speed, float(worst), sampled, closest, waits)
    return plan, short


def direct_plan(homes, starts, p: JoinParams):
    """Climb straight up to the start's height, then straight to the start (all at once)."""
    up = homes.copy()
    up[:, 2] = starts[:, 2]
    return _verify("direct", ("climb", "transit"), np.stack([homes, up, starts]),
                   homes, starts, p)


def layered_plan(homes, starts, p: JoinParams):
    """Own layer per vehicle, cross at the layers, descend in groups (module docstring)."""
    n = len(homes)
    gap = p.delta_m + p.margin_m
    order = sorted(range(n), key=lambda i: (starts[i, 2], i))      # rank -> vehicle index
    z_layer = np.empty(n)
    z_layer[order] = starts[:, 2].max() + gap * np.arange(n)
    climb = homes.copy()
    climb[:, 2] = z_layer
    over = starts.copy()
    over[:, 2] = z_layer
    w = [homes, climb, over]
    names = ["climb", "transit"]
    groups: list[list[int]] = []
    for i in order:
        cur = groups[-1] if groups else None
        if cur is not None and all(np.linalg.norm(starts[i, :2] - starts[q, :2]) >= gap
                                   for q in cur):
            cur.append(i)
        else:
            groups.append([i])
    for g, members in enumerate(groups):
        nxt = w[-1].copy()
        nxt[members] = starts[members]
        w.append(nxt)
        names.append(f"descent {g + 1}")
    return _verify("layered", names, np.stack(w), homes, starts, p)


def plan_join(homes_enu_m, starts_enu_m, params: JoinParams, kind: str = "auto",
              ids=None) -> JoinPlan:
    """The join of the vehicles from ``homes_enu_m`` (N, 3) to ``starts_enu_m`` (N, 3).

    ``kind``: "auto" (direct if it keeps the separation, else layered), "direct" or
    "layered" (that plan, refused if it does not keep it). ``ids`` name vehicles
    in the refusal. Raises :class:`JoinRefused`."""
    homes = np.asarray(homes_enu_m, float).reshape(-1, 3)
    starts = np.asarray(starts_enu_m, float).reshape(-1, 3)
    if homes.shape != starts.shape or not (np.isfinite(homes).all() and np.isfinite(starts).all()):
        raise JoinRefused("take-off join: homes and start points must be finite, one per vehicle")
    ids = list(ids) if ids is not None else list(range(1, len(homes) + 1))
    makers = {"direct": (direct_plan,), "layered": (layered_plan,),
              "auto": (direct_plan, layered_plan)}[kind]
    for make in makers:
        plan, short = make(homes, starts, params)
        if short <= 1e-9:
            return plan
    i, j, k = plan.closest
    floor = _floors(homes, starts, params)[i, j]
    raise JoinRefused(
        f"vehicles: take-off join ({plan.kind}): vehicles {ids[i]} and {ids[j]} would pass "
        f"{floor - short:.2f} m apart in its {plan.stage_names[k]}, less than "
        f"{floor:.2f} m (min_separation_m + mission.takeoff_margin_m, or their distance at "
        f"the homes or start points)")


def params_from_config(cfg) -> JoinParams:
    m = cfg.mission
    return JoinParams(cfg.geometry.min_separation_m, m.takeoff_margin_m, m.takeoff_speed_mps,
                      m.takeoff_climb_mps)


def plan_from_config(cfg, ground_z_m: float, kind: str = "auto") -> JoinPlan | None:
    """The join every agent computes from the config (None: no vehicle has a
    ``home_enu_m``, each takes off straight up below its start point as before).
    ``ground_z_m``: the height of homes given as [E, N]."""
    if not cfg.has_homes:
        return None
    return plan_join(cfg.home_positions(ground_z_m), cfg.start_positions(),
                     params_from_config(cfg), kind, cfg.vehicle_ids)


__all__ = ["JoinParams", "JoinPlan", "JoinRefused", "direct_plan", "layered_plan",
           "params_from_config", "plan_from_config", "plan_join", "segment_distance"]
