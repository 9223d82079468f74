"""Formation reconfiguration: validate new desired distances d_ij and blend to them.

Pure except ``install``: a ``FormationSpec`` (one value, per pair, or a shape)
becomes a full d_ij table, is checked against Assumption 2 and realisability
in 3-D, and a ``Schedule`` blends each pair's d_ij from its current value to
the new one with a smoothstep over vehicle time. Every agent receives the same
request and validates the same table against the same config, so either all
accept or all refuse; a refusal changes nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ..config import ScenarioCfg, holdable_distances
from ..control import graph
from ..domain.model import initial_edge_ids
from ..control.shapes import SHAPE_TYPES, ShapeError, shape_edges, slot_offsets

PairKey = tuple[int, int]   # (smaller id, larger id)

MAX_DURATION_S = 3600.0
MAX_DELAY_S = 600.0
_REL_TOL = 1e-6


class FormationError(ValueError):
    """A formation request refused; the message says why."""


def pair_key(a: int, b: int) -> PairKey:
    return (min(int(a), int(b)), max(int(a), int(b)))


def parse_pair_name(name: str) -> PairKey:
    """``"1-2"`` -> (1, 2)."""
    parts = str(name).split("-")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise FormationError(f"pair {name!r}: expected 'I-J' with two vehicle ids")
    a, b = (int(p) for p in parts)
    if a == b:
        raise FormationError(f"pair {name!r}: a vehicle cannot pair with itself")
    return pair_key(a, b)


def _finite_number(x, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise FormationError(f"{what} must be a finite number, got {x!r}")
    return float(x)


def linked_pairs(cfg: ScenarioCfg) -> set[PairKey]:
    """The initial graph's edges (6): the pairs the controller keeps linked."""
    return {pair_key(a, b) for a, b in initial_edge_ids(cfg)}


def config_distances(cfg: ScenarioCfg) -> dict[PairKey, float]:
    """d_ij of the config for every pair."""
    ids = cfg.vehicle_ids
    i, j = graph.all_pairs(len(ids))
    d = cfg.desired_pair_m(i, j)
    return {pair_key(ids[a], ids[b]): float(x) for a, b, x in zip(i, j, d)}


def distances_from_args(cfg: ScenarioCfg, args: dict,
                        in_force: dict[PairKey, float] | None = None) -> dict[PairKey, float]:
    """The requested d_ij table (every pair) from a command's args.

    Exactly one of ``distance_m`` (all pairs), ``pairs`` ({"1-2": 30, ...};
    unnamed pairs keep the d_ij in force: ``in_force``, the table the last accepted
    ``formation_set`` set, else the config's), ``shape`` ({"1": [x, y, z], ...}
    offsets of every vehicle; d_ij = |offset_i - offset_j|), ``preset``.
    """
    given = [k for k in ("distance_m", "pairs", "shape", "preset") if args.get(k) is not None]
    if len(given) != 1:
        raise FormationError("give exactly one of distance_m, pairs, shape, preset")
    ids = set(cfg.vehicle_ids)
    table = config_distances(cfg)
    if in_force:
        table.update({k: float(v) for k, v in in_force.items() if k in table})
    if given[0] == "preset":
        off = preset_offsets(cfg, args["preset"])
        order, big = cfg.vehicle_ids, cfg.comm_radius_by_id()     # Delta_ij = min(Delta_i, Delta_j)
        return {k: min(float(np.linalg.norm(off[order.index(k[0])] - off[order.index(k[1])])),
                       big[k[0]], big[k[1]]) for k in table}
    if given[0] == "distance_m":
        d = _finite_number(args["distance_m"], "distance_m")
        return {k: d for k in table}
    if given[0] == "pairs":
        pairs = args["pairs"]
        if not isinstance(pairs, dict) or not pairs:
            raise FormationError("pairs must be a non-empty mapping 'I-J' -> metres")
        for name, value in pairs.items():
            key = parse_pair_name(name)
            for vid in key:
                if vid not in ids:
                    raise FormationError(f"pair {name}: vehicle {vid} is not in the swarm")
            table[key] = _finite_number(value, f"pairs[{name}]")
        return table
    shape = args["shape"]
    if not isinstance(shape, dict):
        raise FormationError("shape must map vehicle id -> [x, y, z] offset")
    offsets = {}
    for name, xyz in shape.items():
        if not str(name).isdigit() or int(name) not in ids:
            raise FormationError(f"shape: vehicle {name} is not in the swarm")
        if not isinstance(xyz, (list, tuple)) or len(xyz) != 3:
            raise FormationError(f"shape[{name}]: expected [x, y, z]")
        offsets[int(name)] = np.array([_finite_number(x, f"shape[{name}]") for x in xyz])
    missing = sorted(ids - set(offsets))
    if missing:
        raise FormationError(f"shape: no offset for vehicles {missing}")
    return {k: float(np.linalg.norm(offsets[k[0]] - offsets[k[1]])) for k in table}


def preset_offsets(cfg: ScenarioCfg, preset) -> np.ndarray:
    """Slot offsets (N,3, vehicle order of the config) of a ``preset`` {type, spacing_m,
    heading_deg}: the shapes of ``formation.shape`` (swarmctl/control/shapes.py)."""
    if not isinstance(preset, dict):
        raise FormationError("preset must be a mapping {type, spacing_m[, heading_deg]}")
    kind = preset.get("type")
    if kind not in SHAPE_TYPES or kind == "custom":
        raise FormationError(f"preset type {kind!r}: expected one of "
                             f"{', '.join(t for t in SHAPE_TYPES if t != 'custom')}")
    spacing = _finite_number(preset.get("spacing_m"), "preset spacing_m")
    heading = _finite_number(preset.get("heading_deg", 0.0), "preset heading_deg")
    try:
        return slot_offsets(kind, len(cfg.vehicles), spacing, math.radians(heading))
    except ShapeError as exc:
        raise FormationError(str(exc)) from None


def check_preset_edges(cfg: ScenarioCfg, offsets) -> None:
    """Every edge of the new shape (slots within Delta) must be an initial edge: only those
    attract, so a shape edge between two vehicles that were not linked would not hold."""
    ids, linked = cfg.vehicle_ids, linked_pairs(cfg)
    for a, b in zip(*shape_edges(offsets, cfg.comm_radii_m(), cfg.geometry.eps_m)):
        key = pair_key(ids[a], ids[b])
        if key not in linked:
            raise FormationError(f"the shape puts {key[0]} and {key[1]} "
                                 f"{float(np.linalg.norm(offsets[a] - offsets[b])):.2f} m apart, "
                                 f"within Delta, but they are not an initial edge "
                                 f"(only initial edges attract)")


def _linked_bound_m(cfg: ScenarioCfg, hi0: float, a: int, b: int) -> float:
    """The longest d_ij a linked pair may be given: a mixed fleet's bound sits as far
    below the pair's Delta_ij as ``hi0`` below Delta."""
    big = cfg.comm_radius_by_id()
    return hi0 - (cfg.geometry.comm_radius_m - min(big[a], big[b]))


def check_preset_links(cfg: ScenarioCfg, offsets, preset: dict) -> None:
    """Every initial edge at a distance the safety layer can hold in the new shape, checked
    on the shape's own distances (the table caps pairs beyond Delta at Delta, so that a
    refusal would quote Delta, not what the spacing asked for)."""
    _, _, hi0, hi_name = holdable_distances(cfg)
    ids = cfg.vehicle_ids
    for a, b in sorted(linked_pairs(cfg)):
        d = float(np.linalg.norm(offsets[ids.index(a)] - offsets[ids.index(b)]))
        hi = _linked_bound_m(cfg, hi0, a, b)
        if not d < hi:
            raise FormationError(
                f"preset {preset.get('type')} with spacing {float(preset['spacing_m']):g} m "
                f"puts the linked pair {a}-{b} {d:.2f} m apart: it must be < {hi:g} m = "
                f"{hi_name}; give a smaller --spacing")


def check_distances(cfg: ScenarioCfg, table: dict[PairKey, float]) -> None:
    """Assumption 2 and 3-D realisability; raises ``FormationError`` with the reason."""
    lo, lo_name, hi0, hi_name = holdable_distances(cfg)
    linked = linked_pairs(cfg)
    for (a, b), d in sorted(table.items()):
        hi = _linked_bound_m(cfg, hi0, a, b)
        if not d > lo:
            raise FormationError(f"d_{a}-{b} = {d:g} m must be > {lo:g} m = {lo_name}")
        if (a, b) in linked and not d < hi:
            raise FormationError(f"d_{a}-{b} = {d:g} m must be < {hi:g} m = {hi_name}, "
                                 f"for the linked pair {a}-{b}")
    check_realisable(cfg.vehicle_ids, table, linked)


def check_realisable(ids: list[int], table: dict[PairKey, float],
                     linked: set[PairKey] | None = None) -> None:
    """The linked pairs' distances must be those of a point set in R^3.

    Pairs that are not linked (no attraction, P^d only while heard) are free.
    Triangle inequality on every linked triple (readable reason), then
    classical MDS: the Gram matrix G = -1/2 J D^2 J of a fully linked group
    (or of every linked 4-clique, up to 20 vehicles) must be positive
    semidefinite of rank <= 3.
    """
    ids = sorted(ids)
    linked = set(table) if linked is None else linked
    for a, b, c in combinations(ids, 3):
        keys = (pair_key(a, b), pair_key(a, c), pair_key(b, c))
        if not all(k in linked for k in keys):
            continue
        ab, ac, bc = (table[k] for k in keys)
        for x, y, z, (p, q, r) in ((ab, ac, bc, (a, b, c)), (ac, ab, bc, (a, c, b)),
                                   (bc, ab, ac, (b, c, a))):
            if x > y + z + _REL_TOL * (y + z):
                raise FormationError(
                    f"not realisable: d_{p}-{q} = {x:g} m > d_{p}-{r} + d_{q}-{r} = {y + z:g} m "
                    f"(triangle inequality)")
    if len(ids) < 4:
        return   # three points with valid triangles always embed in a plane
    if all(pair_key(a, b) in linked for a, b in combinations(ids, 2)):
        _check_gram(ids, table)
    elif len(ids) <= 20:
        for quad in combinations(ids, 4):
            if all(pair_key(a, b) in linked for a, b in combinations(quad, 2)):
                _check_gram(list(quad), table)


def _check_gram(ids: list[int], table: dict[PairKey, float]) -> None:
    n = len(ids)
    d2 = np.zeros((n, n))
    for x, a in enumerate(ids):
        for y, b in enumerate(ids):
            if x != y:
                d2[x, y] = table[pair_key(a, b)] ** 2
    j = np.eye(n) - np.full((n, n), 1.0 / n)
    gram = -0.5 * j @ d2 @ j
    eig = np.sort(np.linalg.eigvalsh(gram))[::-1]
    tol = 1e-6 * max(float(eig[0]), 1.0)
    if eig[-1] < -tol:
        raise FormationError(f"not realisable in 3-D: the distances are not Euclidean "
                             f"(Gram matrix eigenvalue {eig[-1]:.3g} < 0)")
    if n > 3 and eig[3] > tol:
        raise FormationError(f"not realisable in 3-D: the distances need {int((eig > tol).sum())} "
                             f"dimensions (Gram rank > 3)")


def climb_range_m(start_enu_m, waypoints_enu_m) -> tuple[float, float]:
    """The lowest and highest dz of a route's points (and its start) above its start.
    The formation moves with r(t), so every vehicle's height changes by the same dz
    (the corners are rounded between waypoints, within their heights)."""
    dz = [float(w[2]) - float(start_enu_m[2]) for w in waypoints_enu_m] + [0.0]
    return min(dz), max(dz)


def height_refusal(vehicle_id, height_m, dz_lo_m: float, dz_hi_m: float,
                   min_height_m: float, max_height_m: float | None) -> str | None:
    """Why a route with climb range [dz_lo_m, dz_hi_m] cannot be admitted for a vehicle
    ``height_m`` above its home (None: it can, or the height is not known): it would
    take the vehicle to or below mission.min_height_m, or to or above mission.max_height_m.
    Only a route that moves toward the limit is refused (a vehicle still climbing to the
    formation may fly a level route)."""
    if height_m is None:
        return None
    low, high = height_m + dz_lo_m, height_m + dz_hi_m
    if dz_lo_m < 0.0 and low <= min_height_m:
        return (f"vehicle {vehicle_id} would fly {low:.1f} m above home, at or below "
                f"mission.min_height_m = {min_height_m:g} m (it is at {height_m:.1f} m, the "
                f"route takes the formation {-dz_lo_m:.1f} m lower)")
    if max_height_m is not None and dz_hi_m > 0.0 and high >= max_height_m:
        return (f"vehicle {vehicle_id} would fly {high:.1f} m above home, at or above "
                f"mission.max_height_m = {max_height_m:g} m (it is at {height_m:.1f} m, the "
                f"route takes the formation {dz_hi_m:.1f} m higher)")
    return None


def smoothstep(x: float) -> float:
    """3x^2 - 2x^3 on [0, 1], clamped: zero slope at both ends."""
    x = min(max(float(x), 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class Schedule:
    """Blend of one agent's d_ij from ``from_m`` to ``to_m`` over [start_s, start_s + duration_s]
    of vehicle time (neighbour id -> metres)."""

    start_s: float
    duration_s: float
    from_m: dict
    to_m: dict
    slots_from: dict | None = None     # vehicle id -> slot offset c_i (a preset's, blended too)
    slots_to: dict | None = None
    drop_slots: bool = False           # new d_ij without a layout: the slot term stops at start
    table_m: dict | None = None        # the whole d_ij table it blends to (pair -> m): what
                                       # the next `formation set --pair` keeps for the others

    def slots_at(self, t_s: float) -> dict | None:
        if self.slots_to is None:
            return None
        f = self.fraction(t_s)
        return {k: np.asarray(self.slots_from[k]) + f * (np.asarray(self.slots_to[k])
                                                         - np.asarray(self.slots_from[k]))
                for k in self.slots_to}

    def fraction(self, t_s: float) -> float:
        if self.duration_s <= 0.0:
            return 1.0 if t_s >= self.start_s else 0.0
        return smoothstep((t_s - self.start_s) / self.duration_s)

    def desired_at(self, t_s: float) -> dict:
        f = self.fraction(t_s)
        return {k: self.from_m[k] + f * (self.to_m[k] - self.from_m[k]) for k in self.to_m}

    def done(self, t_s: float) -> bool:
        return t_s >= self.start_s + self.duration_s


def timing_from_args(args: dict, now_s: float) -> tuple[float, float]:
    """(start vehicle time, duration) from ``duration_s`` and either ``start_s``
    (absolute vehicle time; only meaningful when the vehicles share a time base,
    as in the SITL bridge) or ``delay_s`` (after receipt; the default, 1 s)."""
    duration = _finite_number(args.get("duration_s", 10.0), "duration_s")
    if not 0.0 <= duration <= MAX_DURATION_S:
        raise FormationError(f"duration_s must be in [0, {MAX_DURATION_S:g}] s")
    if args.get("start_s") is not None and args.get("delay_s") is not None:
        raise FormationError("give start_s or delay_s, not both")
    if args.get("start_s") is not None:
        start = _finite_number(args["start_s"], "start_s")
        if start < now_s - 0.5:
            raise FormationError(f"start_s = {start:g} s is in the past (vehicle time {now_s:.2f} s)")
        return max(start, now_s), duration
    delay = _finite_number(args.get("delay_s", 1.0), "delay_s")
    if not 0.0 <= delay <= MAX_DELAY_S:
        raise FormationError(f"delay_s must be in [0, {MAX_DELAY_S:g}] s")
    return now_s + delay, duration


def plan(cfg: ScenarioCfg, vehicle_id: int, args: dict, now_s: float,
         current_m: dict, current_slots: dict | None = None,
         table_in_force: dict | None = None) -> tuple[Schedule, dict[PairKey, float]]:
    """Validate a ``formation_set`` request and build this vehicle's schedule.

    ``current_m``: neighbour id -> the d_ij in force now (the blend starts there);
    ``table_in_force``: every pair's d_ij the last accepted request set (None: the
    config's), which the pairs a ``pairs`` request does not name keep.
    Raises ``FormationError``.
    """
    if not isinstance(args, dict):
        raise FormationError("args must be a mapping")
    table = distances_from_args(cfg, args, table_in_force)
    off = None
    if args.get("preset") is not None:
        off = preset_offsets(cfg, args["preset"])
        check_preset_links(cfg, off, args["preset"])
    check_distances(cfg, table)
    slots_from = slots_to = None
    drop_slots = False
    if args.get("preset") is not None:
        check_preset_edges(cfg, off)
    elif args.get("shape") is not None:
        # the offsets given are the new slots (centred): the d_ij are their distances
        off = np.array([args["shape"][str(v)] if str(v) in args["shape"] else args["shape"][v]
                        for v in cfg.vehicle_ids], float)
        off -= off.mean(axis=0)
    if current_slots:
        if off is not None:
            slots_to = {vid: off[k] for k, vid in enumerate(cfg.vehicle_ids)}
            slots_from = {vid: np.asarray(current_slots[vid], float) for vid in slots_to}
        else:
            # distances without a layout: the old slots would pull against the new d_ij
            drop_slots = True
    start, duration = timing_from_args(args, now_s)
    to_m = {other: table[pair_key(vehicle_id, other)] for other in cfg.vehicle_ids
            if other != vehicle_id}
    from_m = {other: float(current_m[other]) for other in to_m}
    return Schedule(start, duration, from_m, to_m, slots_from, slots_to, drop_slots,
                    dict(table)), table


def install(agent, schedule: Schedule) -> None:
    """Make ``schedule`` the agent's active reconfiguration (one tick hook, replaced
    by the next ``formation_set``)."""
    state = getattr(agent, "_formation_schedule", None)
    agent._formation_schedule = schedule
    if state is None:
        agent.tick_hooks.append(_tick)


def table_in_force(agent) -> dict | None:
    """Every pair's d_ij the agent's last accepted ``formation_set`` set (None: none, the
    config's are in force)."""
    sched = getattr(agent, "_formation_schedule", None)
    return None if sched is None else sched.table_m


def current_desired(agent, t_s: float) -> dict:
    """neighbour id -> d_ij in force at ``t_s`` (schedule, override or config)."""
    sched = getattr(agent, "_formation_schedule", None)
    if sched is not None:
        return sched.desired_at(t_s)
    return {other: agent.controller.desired_m(other) for other in agent.cfg.vehicle_ids
            if other != agent.vehicle_id}


def _tick(agent, t_s: float) -> None:
    sched = agent._formation_schedule
    agent.controller.desired_override_m = sched.desired_at(t_s)
    slots = sched.slots_at(t_s)
    if slots is not None:
        agent.controller.set_slots(slots)
    elif sched.drop_slots and t_s >= sched.start_s:
        agent.controller.set_slots(None)


__all__ = ["FormationError", "Schedule", "check_distances", "check_preset_edges", "check_realisable",
           "config_distances", "current_desired", "distances_from_args", "install",
           "linked_pairs", "pair_key", "plan", "preset_offsets", "smoothstep", "table_in_force",
           "timing_from_args"]
