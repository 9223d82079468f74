"""The invariants a flight must keep, read off its summary: one line per broken one.

What ``swarmctl run --check`` (and CI through it) fails on: objectives (1)-(3) of
Theorem 1 (no initial edge reaches Delta - eps, no pair within delta, no obstacle
within delta_o) and the height band the agents keep beyond the paper (above
home + ``mission.min_height_m``, below home + ``mission.max_height_m`` when set).
Objective (4) is a convergence, not an invariant: it is reported, not checked here.
Pure: a summary dict (``summary.summarize``) in, strings out.
"""
from __future__ import annotations

INVARIANTS = ("connectivity", "separation", "obstacle", "floor", "ceiling")


def _listed(items: list[str], more: int) -> str:
    return ", ".join(items) + (f" and {more} more" if more > 0 else "")


def broken_invariants(summary: dict, shown: int = 3) -> list[str]:
    """``"<invariant>: <what broke, where, when>"`` for each broken invariant (empty:
    every one kept), in the order of :data:`INVARIANTS`; at most ``shown`` cases each."""
    out = []
    conn = summary["connectivity"]
    lost = conn["lost_edges"]
    if lost:
        cases = [f"{e['pair']} at t {e['t_s']:.2f} s" for e in lost[:shown]]
        out.append(f"connectivity: initial edge {_listed(cases, len(lost) - shown)} reached "
                   f"Delta - eps = {conn['lost_at_m']:g} m")
    params = summary["params"]
    viol = summary["violations"]
    sep = viol["separation"]
    if sep:
        worst = sorted(sep, key=lambda e: e["distance_m"])
        cases = [f"{e['pair']} at {e['distance_m']:.2f} m (t {e['t_min_s']:.2f} s)"
                 for e in worst[:shown]]
        n = len(sep) + summary["violations_truncated"]["separation"]
        out.append(f"separation: pair {_listed(cases, n - shown)} within delta = "
                   f"{params['min_separation_m']:g} m")
    obs = viol["obstacle"]
    if obs:
        worst = sorted(obs, key=lambda e: e["distance_m"])
        cases = [f"{e['obstacle']} at {e['distance_m']:.2f} m of vehicle {e['vehicle']} "
                 f"(t {e['t_min_s']:.2f} s)" for e in worst[:shown]]
        n = len(obs) + summary["violations_truncated"]["obstacle"]
        out.append(f"obstacle: {_listed(cases, n - shown)} within delta_o = "
                   f"{params['obstacle_min_separation_m']:g} m")
    height = summary.get("height")
    if height is not None and height.get("floor_kept") is False:
        low = sorted(((v["min_m"], vid, v["t_min_s"]) for vid, v in
                      height["lowest_above_home_m"].items()
                      if v["min_m"] is not None and v["min_m"] <= height["min_height_m"]))
        cases = [f"vehicle {vid} at {m:.2f} m above home (t {t:.2f} s)" for m, vid, t in
                 low[:shown]]
        out.append(f"floor: {_listed(cases, len(low) - shown)}, at or below min_height_m = "
                   f"{height['min_height_m']:g} m")
    if height is not None and height.get("ceiling_kept") is False:
        high = sorted(((-v["max_m"], vid, v["t_max_s"]) for vid, v in
                       height["highest_above_home_m"].items()
                       if v["max_m"] is not None and v["max_m"] >= height["max_height_m"]))
        cases = [f"vehicle {vid} at {-m:.2f} m above home (t {t:.2f} s)" for m, vid, t in
                 high[:shown]]
        out.append(f"ceiling: {_listed(cases, len(high) - shown)}, at or above max_height_m = "
                   f"{height['max_height_m']:g} m")
    return out
