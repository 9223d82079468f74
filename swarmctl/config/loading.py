"""Scenario configuration: loading (YAML, ``--set`` overrides, key files) and the
checks beyond one field: the paper's Assumptions 1 and 2, holdable distances,
shapes. Every refusal names the file and the field."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from ..control import graph
from .models import ConfigError, ScenarioCfg

def _set_dotted(tree: dict, dotted: str, value):
    keys = dotted.split(".")
    node = tree
    for k in keys[:-1]:
        if isinstance(node, list):
            node = node[int(k)]
        elif isinstance(node, dict):
            node = node.setdefault(k, {})
        else:                       # a number or text where a section was expected
            raise KeyError(k)
    last = keys[-1]
    if isinstance(node, list):
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise KeyError(last)


def parse_override(text: str):
    """``key=value`` of ``--set``; the value is parsed as YAML (numbers, lists, bools)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected key=value")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]   # one line
        raise ConfigError(f"--set {key}: cannot parse value {raw!r}: {problem}") from None
    return key.strip(), value


def load(path: str | Path, case: str | None = None, overrides: list[str] = ()) -> ScenarioCfg:
    """Read, apply the case and ``--set`` overrides, validate. Raises ConfigError."""
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except yaml.YAMLError as exc:
        raise ConfigError(_yaml_error(path, exc)) from None
    if not isinstance(tree, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    return from_tree(tree, str(path), case, overrides)


def _yaml_error(path: Path, exc: yaml.YAMLError) -> str:
    """``file:line:column: problem`` (1-based, as editors count) in one line."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    context = getattr(exc, "context", None)
    where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
    return f"{where}: not valid YAML: {problem}" + (f" ({context})" if context else "")


def _validation_error(source: str, tree: dict, err: dict) -> str:
    """One line: file, field (list entries also by their id), problem."""
    loc = list(err["loc"])
    msg = err["msg"]
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):   # a short vector
        loc, msg = loc[:-1], "expected 3 numbers [x, y, z]"
    where = ".".join(str(x) for x in loc)
    if len(loc) >= 2 and loc[0] in ("vehicles", "obstacles") and isinstance(loc[1], int):
        try:
            ident = tree[loc[0]][loc[1]].get("id")
        except (AttributeError, IndexError, KeyError, TypeError):
            ident = None
        if ident is not None:
            where += f" ({'vehicle' if loc[0] == 'vehicles' else 'obstacle'} id {ident})"
    if err["type"] == "finite_number":
        msg = f"{err['input']!r} is not a finite number"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    return f"{source}: {where}: {msg}" if where else f"{source}: {msg}"


def from_tree(tree: dict, source: str = "<config>", case: str | None = None,
              overrides: list[str] = ()) -> ScenarioCfg:
    tree = copy.deepcopy(tree)
    _presets_as_mappings(tree)
    cases = tree.get("cases", {}) or {}
    chosen = case or tree.get("default_case")
    if chosen is not None:
        if chosen not in cases:
            raise ConfigError(f"{source}: case {chosen!r} not defined (cases: {sorted(cases)})")
        for key, value in cases[chosen].items():
            _set_dotted(tree, key, value)
        tree["case"] = chosen
    for text in overrides:
        key, value = parse_override(text)
        try:
            _set_dotted(tree, key, value)
        except (KeyError, IndexError, ValueError, TypeError):
            raise ConfigError(f"{source}: --set {key}: no such field") from None
    _resolve_key_files(tree, source)
    try:
        cfg = ScenarioCfg.model_validate(tree)
    except ValidationError as exc:
        raise ConfigError(_validation_error(source, tree, exc.errors()[0])) from None
    check_assumptions(cfg, source)
    check_homes(cfg, source)
    _check_key_files(cfg, source)
    return cfg


def _presets_as_mappings(tree: dict) -> None:
    """``airframe: px4-sih`` -> ``{preset: px4-sih}`` (here and in each vehicle), so that
    cases and ``--set airframe.mass_kg=...`` override a preset's keys."""
    if isinstance(tree.get("airframe"), str):
        tree["airframe"] = {"preset": tree["airframe"]}
    for v in tree.get("vehicles") or []:
        if isinstance(v, dict) and isinstance(v.get("airframe"), str):
            v["airframe"] = {"preset": v["airframe"]}


def check_homes(cfg: ScenarioCfg, source: str = "<config>") -> None:
    """vehicles[].home_enu_m (default: below start_enu_m) pairwise >= min_separation_m
    apart on the ground, and the take-off join's speeds within every airframe's."""
    if not cfg.has_homes:
        return
    h = cfg.home_positions(0.0)[:, :2]
    ids, delta = cfg.vehicle_ids, cfg.geometry.min_separation_m
    i, j = graph.all_pairs(len(h))
    dist = np.linalg.norm(h[i] - h[j], axis=1)
    for k in np.flatnonzero(dist < delta):
        raise ConfigError(f"{source}: vehicles: {ids[i[k]]} and {ids[j[k]]} have homes "
                          f"(home_enu_m) {dist[k]:.2f} m apart on the ground, less than "
                          f"geometry.min_separation_m ({delta:g} m)")
    m = cfg.mission
    for v in cfg.vehicles:
        vmax = cfg.airframe_of(v).max_speed_mps
        if max(m.takeoff_speed_mps, m.takeoff_climb_mps) > vmax:
            raise ConfigError(f"{source}: mission: takeoff_speed_mps / takeoff_climb_mps above "
                              f"vehicle {v.id}'s airframe max_speed_mps ({vmax:g} m/s)")


def _resolve_key_files(tree: dict, source: str) -> None:
    """vehicles[].signing_key_file relative to the config file's folder."""
    base = Path(source).parent if Path(source).is_file() else None
    vehicles = tree.get("vehicles")
    for v in vehicles if isinstance(vehicles, list) else []:   # else the model says what is wrong
        f = v.get("signing_key_file") if isinstance(v, dict) else None
        if base is not None and isinstance(f, str) and f and not Path(f).is_absolute():
            v["signing_key_file"] = str(base / f)


def _check_key_files(cfg: ScenarioCfg, source: str) -> None:
    from ..signing_key import SigningKeyError, load_key
    for i, v in enumerate(cfg.vehicles):
        if v.signing_key_file is not None:
            try:
                load_key(v.signing_key_file)
            except SigningKeyError as exc:
                raise ConfigError(f"{source}: vehicles.{i}.signing_key_file (vehicle id {v.id}): "
                                  f"{exc}") from None


def holdable_distances(cfg: ScenarioCfg, comm_m=None) -> tuple:
    """(lo, lo_name, hi, hi_name): every d_ij must be > lo, every linked pair's < hi.

    ``comm_m``: the pairs' Delta_ij of a mixed fleet (then ``hi`` is per pair); None: the
    one geometry.comm_radius_m.

    With the safety layer the loop holds what its barriers allow: pairs beyond
    delta + eps + margin, initial edges within Delta - eps - margin (at rest on
    d_ij every barrier is inactive, so the law of (12) converges there as in
    Theorem 1). The paper's law alone: Assumption 2 (delta < d_ij < Delta).
    """
    geo, sc = cfg.geometry, cfg.controller.safety
    big = geo.comm_radius_m if comm_m is None else np.asarray(comm_m, float)
    name = "Delta" if comm_m is None else "Delta_ij"
    if sc.mode == "cbf":
        return (geo.min_separation_m + geo.eps_m + sc.margin_m,
                "delta + eps + safety.margin_m, the closest the safety layer lets a pair come",
                big - geo.eps_m - sc.margin_m,
                f"{name} - eps - safety.margin_m, the longest the safety layer lets an initial edge get")
    return (geo.min_separation_m, "delta (Assumption 2)", big, f"{name} (Assumption 2)")


def check_assumptions(cfg: ScenarioCfg, source: str = "<config>") -> None:
    """Assumptions 1 and 2 of the paper on the initial positions."""
    geo = cfg.geometry
    p = cfg.start_positions()
    n = len(p)
    ids = cfg.vehicle_ids
    i, j = graph.all_pairs(n)
    dist = np.linalg.norm(p[i] - p[j], axis=1)
    d = cfg.desired_pair_m(i, j)
    for k in np.flatnonzero(dist <= geo.min_separation_m + geo.eps_m):
        raise ConfigError(f"{source}: vehicles: {ids[i[k]]} and {ids[j[k]]} start "
                          f"{dist[k]:.2f} m apart, inside min_separation_m + eps_m")
    mixed = cfg.mixed_comm
    comm = cfg.pair_comm_m(i, j)               # Delta_ij (all geometry.comm_radius_m unless mixed)
    lo, lo_name, hi, hi_name = holdable_distances(cfg, comm if mixed else None)
    hi = np.broadcast_to(hi, d.shape)
    for k in np.flatnonzero(d <= lo):
        raise ConfigError(f"{source}: formation: d_{ids[i[k]]}-{ids[j[k]]} = {d[k]:g} m must be > "
                          f"{lo:g} m = {lo_name}")
    linked = graph.in_band(dist, geo.min_separation_m, comm, geo.eps_m)
    if mixed:
        _check_mixed(cfg, source, i, j, dist, d, comm)
    if cfg.formation.shape is not None:
        check_shape(cfg, source, i, j, linked)
    for k in np.flatnonzero(linked & (d >= hi)):
        raise ConfigError(f"{source}: formation: d_{ids[i[k]]}-{ids[j[k]]} = {d[k]:g} m must be < "
                          f"{hi[k]:g} m = {hi_name}, for linked pairs"
                          + (f" (Delta_ij = {comm[k]:g} m)" if mixed else ""))
    if n > 1 and not graph.is_connected(n, i[linked], j[linked]):
        raise ConfigError(f"{source}: vehicles: the initial graph (6) is not connected "
                          f"(Assumption 1); comm_radius_m = {geo.comm_radius_m} m"
                          + (" (per vehicle: a pair links within min(Delta_i, Delta_j))"
                             if mixed else ""))
    for o in cfg.obstacles:
        start = np.asarray(o.path.points_enu_m[0] if o.path.type == "waypoints"
                           else o.path.start_enu_m, float)
        gap = np.linalg.norm(p - start, axis=1) - o.radius_m
        for k in np.flatnonzero(gap <= geo.obstacle_min_separation_m):
            raise ConfigError(f"{source}: obstacles: {o.id} starts {max(gap[k], 0.0):.2f} m from "
                              f"vehicle {ids[k]}'s start, inside obstacle_min_separation_m = "
                              f"{geo.obstacle_min_separation_m} m (delta_o)")
    if cfg.controller.beta_n <= 0 and cfg.controller.alpha4 <= 0:
        raise ConfigError(f"{source}: controller: beta_n and alpha4 cannot both be 0")


def _check_mixed(cfg: ScenarioCfg, source: str, i, j, dist, d, comm) -> None:
    """A mixed fleet (vehicles[].comm_radius_m): a pair within its Delta_ij at the start is
    an initial edge (it attracts, (37)) and must start inside Delta_ij - eps, where (6) sees
    it; a d_ij not from a shape (those are capped at Delta_ij) must be < Delta_ij - eps, else
    the formation asks two vehicles to hold a distance at which they no longer hear."""
    geo, ids = cfg.geometry, cfg.vehicle_ids
    for k in np.flatnonzero((dist < comm) & (dist >= comm - geo.eps_m)):
        raise ConfigError(f"{source}: vehicles: {ids[i[k]]} and {ids[j[k]]} start {dist[k]:.2f} m "
                          f"apart, within their Delta_ij = min(Delta_i, Delta_j) = {comm[k]:g} m "
                          f"but not inside Delta_ij - eps_m = {comm[k] - geo.eps_m:g} m")
    if cfg.formation.shape is None:
        for k in np.flatnonzero(d >= comm - geo.eps_m):
            raise ConfigError(f"{source}: formation: d_{ids[i[k]]}-{ids[j[k]]} = {d[k]:g} m must be "
                              f"< Delta_ij - eps_m = {comm[k] - geo.eps_m:g} m (Delta_ij = "
                              f"min(Delta_i, Delta_j) = {comm[k]:g} m; give the pair its own "
                              f"formation.pairs entry)")


def check_shape(cfg: ScenarioCfg, source: str, i, j, linked) -> None:
    """A shape is held when its own graph (slots within Delta) is connected and every one of
    its edges is an initial edge (only those attract); a pair linked at the start that the
    shape puts beyond the holdable bound could only be held by breaking the link."""
    from ..control.shapes import pair_distances
    sh, geo, ids = cfg.formation.shape, cfg.geometry, cfg.vehicle_ids
    n = len(ids)
    c = cfg.slot_offsets()
    slot_d = pair_distances(c, i, j)
    comm = cfg.pair_comm_m(i, j)
    lo, lo_name, hi, hi_name = holdable_distances(cfg, comm if cfg.mixed_comm else None)
    hi = np.broadcast_to(hi, slot_d.shape)
    edge = slot_d < comm
    what = f"formation.shape ({sh.type}{'' if sh.spacing_m is None else f', spacing {sh.spacing_m:g} m'})"
    if n > 1 and not graph.is_connected(n, i[edge], j[edge]):
        raise ConfigError(f"{source}: {what}: its slots are not connected within comm_radius_m "
                          f"= {geo.comm_radius_m:g} m (the formed shape would lose its graph)")
    for k in np.flatnonzero(edge & ~linked):
        raise ConfigError(f"{source}: {what}: vehicles {ids[i[k]]} and {ids[j[k]]} are "
                          f"{slot_d[k]:.2f} m apart in the shape but not linked at the start "
                          f"(only initial edges attract): start them within "
                          f"comm_radius_m = {comm[k]:g} m")
    for k in np.flatnonzero(linked & (slot_d >= hi)):
        raise ConfigError(f"{source}: {what}: vehicles {ids[i[k]]} and {ids[j[k]]} start linked "
                          f"but the shape puts them {slot_d[k]:.2f} m apart, not < {hi[k]:g} m = "
                          f"{hi_name}: start them farther apart or change the shape")
