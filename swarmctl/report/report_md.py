"""summary + figures -> report.md (tables, Theorem 1 pass/fail, events timeline).

The Theorem 1 section checks the four objectives of the paper's Theorem 1:
(1) no initial edge reaches Delta - eps (band edge of (6)), (2) no pair within
delta_ij, (3) no UAV within delta^o of an obstacle ((7)), (4) initial edges
converge to d_ij and the UAVs come to rest.
"""

from __future__ import annotations

import os
from pathlib import Path

from .figures import caption
from .recording import Recording

MAX_TABLE_ROWS = 60
MAX_TIMELINE_ROWS = 300


def _num(x, fmt: str = ".3f") -> str:
    return "—" if x is None else format(x, fmt)


def _pf(ok) -> str:
    return "n/a" if ok is None else ("**PASS**" if ok else "**FAIL**")


def _table(header: list[str], rows: list[list[str]], total: int | None = None) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows[:MAX_TABLE_ROWS]]
    n = len(rows) if total is None else total
    if n > MAX_TABLE_ROWS:
        out.append(f"\n_{n - MAX_TABLE_ROWS} more rows in summary.json_")
    return out + [""]


def _first(items: list[dict], fmt, extra: int = 0, n: int = 5) -> str:
    """'none' or 'K: a, b, ... (first n by time)' for a verdict cell."""
    total = len(items) + extra
    if not total:
        return "none"
    head = ", ".join(fmt(e) for e in items[:n])
    return head if total <= n else f"{total} in total; first: {head}, …"


def _delta_cell(p: dict) -> str:
    """Δ, or a mixed fleet's Δ_i by vehicle (those that differ from Δ)."""
    own = {v: r for v, r in (p.get("comm_radius_by_vehicle") or {}).items() if r != p["comm_radius_m"]}
    if not own:
        return f"{p['comm_radius_m']:g}"
    return f"{p['comm_radius_m']:g} (Δ_i: " + ", ".join(f"{v}: {r:g}" for v, r in own.items()) + ")"


def _lost_at(c: dict) -> str:
    """The band edge of (6): Δ − ε, or per pair Δ_ij − ε = min(Δ_i, Δ_j) − ε (mixed fleet)."""
    by_edge = c.get("lost_at_m_by_edge")
    if not by_edge:
        return f"Δ − ε = {c['lost_at_m']:g} m"
    lo, hi = min(by_edge.values()), max(by_edge.values())
    return f"Δ_ij − ε = {lo:g}…{hi:g} m (per pair, Δ_ij = min(Δ_i, Δ_j))"


def _theorem_section(s: dict) -> list[str]:
    th, p, c, v = s["theorem1"], s["params"], s["connectivity"], s["violations"]
    lost = _first(c["lost_edges"], lambda e: f"{e['pair']} @ {e['t_s']:.2f} s")
    sep = _first(v["separation"], lambda e: f"{e['pair']} @ {e['t_s']:.2f} s ({e['distance_m']:.2f} m)",
                 s["violations_truncated"]["separation"])
    obs = _first(v["obstacle"], lambda e: f"UAV {e['vehicle']}/obs {e['obstacle']} @ {e['t_s']:.2f} s "
                 f"({e['distance_m']:.2f} m)", s["violations_truncated"]["obstacle"])
    rows = [
        ["(1) connectivity: no initial edge reaches Δ − ε", _lost_at(c), lost,
         _pf(th["1_no_initial_edge_lost"])],
        ["(2) collision avoidance: no pair ≤ δ", f"δ = {p['min_separation_m']:g} m", sep, _pf(th["2_no_pair_within_delta"])],
        ["(3) obstacle avoidance: no UAV ≤ δᵒ", f"δᵒ = {p['obstacle_min_separation_m']:g} m", obs,
         _pf(th["3_no_obstacle_within_delta_o"])],
        ["(4a) initial edges: final distance → d_ij", f"rel. tol {th['formation_rel_tol']:g}",
         f"max |err| = {_num(th['final_abs_err_max_m'])} m (rel {_num(th['final_rel_err_max'])})",
         _pf(th["4_formation_converged"])],
        ["(4b) UAVs at rest", f"‖v‖ ≤ {th['rest_speed_tol_mps']:g} m/s",
         f"max final speed = {_num(th['final_speed_max_mps'])} m/s", _pf(th["4_at_rest"])],
    ]
    verdict = "all objectives met" if th["all_passed"] else "at least one objective FAILED"
    return ["## Theorem 1 invariants", "", f"Overall: {_pf(th['all_passed'])} — {verdict}.", "",
            *_table(["objective", "threshold", "observed", "result"], rows)]


def _timeline(s: dict) -> list[str]:
    items = [(float("inf") if e["t_s"] is None else float(e["t_s"]), str(e["kind"]), str(e["text"])) for e in s["events"]]
    items += [(e["t_s"], "analysis", f"initial edge {e['pair']} lost (≥ Δ − ε)") for e in s["connectivity"]["lost_edges"]]
    items += [(e["t_s"], "analysis", f"pair {e['pair']} within δ (min {e['distance_m']:.2f} m)")
              for e in s["violations"]["separation"]]
    items += [(e["t_s"], "analysis", f"UAV {e['vehicle']} within δᵒ of obstacle {e['obstacle']} (min {e['distance_m']:.2f} m)")
              for e in s["violations"]["obstacle"]]
    items.sort(key=lambda x: (x[0], x[1]))
    out = ["## Events timeline", "",
           "Recorded events (commands, alerts) sorted by time; `analysis` rows are derived from the time series.", ""]
    if not items:
        return out + ["_no events_", ""]
    rows = [[f"{t:.3f}", k, txt.replace("|", "\\|")] for t, k, txt in items[:MAX_TIMELINE_ROWS]]
    out += ["| t [s] | kind | text |", "|---|---|---|"] + ["| " + " | ".join(r) + " |" for r in rows]
    if len(items) > MAX_TIMELINE_ROWS:
        out.append(f"\n_{len(items) - MAX_TIMELINE_ROWS} more events in summary.json_")
    return out + [""]


def _height_section(h: dict | None) -> list[str]:
    """The height band the agents keep beyond the paper: floor (home + min_height_m) and
    ceiling (home + max_height_m, when set), per vehicle."""
    if not h or h.get("min_height_m") is None:
        return []
    top = h.get("max_height_m")
    kept = [f"floor {h['min_height_m']:g} m above home: {_pf(h['floor_kept'])}"]
    if top is not None:
        kept.append(f"ceiling {top:g} m: {_pf(h['ceiling_kept'])}")
    highest = h.get("highest_above_home_m") or {}
    rows = [[vid, _num(lo["min_m"], ".2f"), _num(lo["t_min_s"], ".2f"),
             _num(highest.get(vid, {}).get("max_m"), ".2f"),
             _num(highest.get(vid, {}).get("t_max_s"), ".2f")]
            for vid, lo in h["lowest_above_home_m"].items()]
    return ["## Height above home", "", "; ".join(kept) + ".", "",
            *_table(["UAV", "lowest [m]", "at t [s]", "highest [m]", "at t [s]"], rows)]


def render_report(summary: dict, figures: list[Path], out_dir: str | Path,
                  extra_sections: list[tuple[str, str]] | dict[str, str] | None = None,
                  title: str = "swarmctl run report") -> str:
    """Markdown text of the report (pure; figure links relative to ``out_dir``)."""
    s, p, c = summary, summary["params"], summary["connectivity"]
    rtf = s["real_time_factor"]
    L = [f"# {title} — {s['case']}", "",
         *_table(["model", "vehicles", "obstacles", "sim time [s]", "wall time [s]", "real-time factor", "samples"],
                 [[s["model"], s["n_vehicles"], s["n_obstacles"], f"{s['sim_time_s']:.2f}", f"{s['wall_time_s']:.2f}",
                   _num(rtf, ".2f"), s["n_samples"]]]),
         "Parameters (paper notation):", "",
         *_table(["Δ comm radius [m]", "δ min separation [m]", "δᵒ obstacle separation [m]", "ε [m]"],
                 [[_delta_cell(p), f"{p['min_separation_m']:g}", f"{p['obstacle_min_separation_m']:g}",
                   f"{p['eps_m']:g}"]])]
    L += _theorem_section(s)

    L += ["## Connectivity", "",
          *_table(["initial edges", "lost edges", "λ₂ min", "t(λ₂ min) [s]", "λ₂ final", "connected throughout"],
                  [[len(c["initial_edges"]), len(c["lost_edges"]), _num(c["lambda2_min"], ".4g"),
                    _num(c["t_lambda2_min_s"], ".2f"), _num(c["lambda2_final"], ".4g"),
                    "yes" if c["connected_throughout"] else "**no**"]])]
    if c["lost_edges"]:
        L += _table(["lost edge", "t [s]", "distance [m]"],
                    [[e["pair"], f"{e['t_s']:.3f}", _num(e["distance_m"])] for e in c["lost_edges"]])

    L += ["## Pair distances", "", f"Scope: {s['pairs_scope_note']}.", ""]
    pair_rows = [[k, _num(v["initial_m"], ".2f"), _num(v["min_m"], ".2f"), _num(v["max_m"], ".2f"),
                  _num(v["final_m"], ".2f"), _num(v["desired_m"], ".2f"),
                  _num(None if v["final_m"] is None or v["desired_m"] is None else v["final_m"] - v["desired_m"], "+.2f")]
                 for k, v in sorted(s["pairs"].items(), key=lambda kv: (kv[1]["min_m"] is None, kv[1]["min_m"] or 0))]
    L += _table(["pair", "initial [m]", "min [m]", "max [m]", "final [m]", "desired d_ij [m]", "final − d_ij [m]"],
                pair_rows)

    if s["obstacles"]:
        L += ["## Obstacles", "", "Closest approach of each UAV (sorted, closest first).", ""]
        rows = [[oid, vid, _num(v["min_m"], ".2f"), _num(v["t_min_s"], ".2f")]
                for oid, per in s["obstacles"].items() for vid, v in per.items()]
        rows.sort(key=lambda r: float("inf") if r[2] == "—" else float(r[2]))
        L += _table(["obstacle", "UAV", "min distance [m]", "at t [s]"], rows)

    L += _height_section(s.get("height"))

    m = s.get("mission")
    if m:
        L += ["## Mission (virtual leader)", "",
              f"The centroid against the reference r(t); tracking judged from t = {m['settle_s']:g} s"
              + (f", altitudes from t = {m['altitude_settle_s']:g} s." if m.get("altitude_settle_s") else "."),
              ""]
        L += _table(["route flown [m]", "max tracking error [m]", "at t [s]", "final error [m]",
                     "max altitude error z_i − r_z [m]"],
                    [[_num(m["route_flown_m"], ".1f"), _num(m["tracking_error_max_m"], ".2f"),
                      _num(m["t_tracking_error_max_s"], ".1f"), _num(m["tracking_error_final_m"], ".3f"),
                      _num(m["altitude_error_max_m"], ".3f")]])

    L += ["## Saturation and final speed", "", "Fraction of samples saturated.", ""]
    rows = [[vid, f"{v['thrust']:.3f}", f"{v['tilt']:.3f}", f"{v['any']:.3f}", _num(s["final_speed_mps"].get(vid))]
            for vid, v in s["saturation"].items()]
    rows.sort(key=lambda r: -float(r[3]))
    L += _table(["UAV", "thrust", "tilt", "any", "final speed [m/s]"], rows)

    L += _timeline(s)

    if extra_sections:
        items = extra_sections.items() if isinstance(extra_sections, dict) else extra_sections
        for title, body in items:
            L += [f"## {title}", "", body.rstrip(), ""]

    if figures:
        L += ["## Figures", ""]
        for f in figures:
            rel = Path(os.path.relpath(Path(f), Path(out_dir))).as_posix()
            L += [f"### {caption(f)}", "", f"![{caption(f)}]({rel})", ""]
    return "\n".join(L).rstrip() + "\n"


def write_report(rec: Recording, summary: dict, figures: list[Path], out_dir: str | Path,
                 extra_sections: list[tuple[str, str]] | dict[str, str] | None = None,
                 title: str = "swarmctl run report") -> Path:
    """Write ``out_dir/report.md``; ``extra_sections`` = [(title, markdown), ...] appended before figures.

    ``rec`` is accepted for API symmetry (the report is rendered from ``summary``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.md"
    path.write_text(render_report(summary, figures, out, extra_sections, title))
    return path
