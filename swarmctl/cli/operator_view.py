"""Rendering of `swarmctl status` / `swarmctl watch` (rich tables; JSON for scripts)."""
from __future__ import annotations

import asyncio
import json
import time

from ..bus.records import CEILING_SOURCES, SwarmHealth, VehicleStatus
from ..monitor import HealthLine, Limits, alerts, health_extra


def status_dict(st: VehicleStatus) -> dict:
    return {"vehicle": st.vehicle_id, "flavour": st.flavour, "mode": st.mode, "armed": st.armed,
            "state": st.state, "t_s": st.t_s,
            "position_enu_m": list(st.position_enu_m) if st.position_enu_m else None,
            "speed_mps": st.speed_mps, "neighbours_heard": st.neighbours_heard,
            "link_ages_s": st.link_ages_s, "last_setpoint_age_s": st.last_setpoint_age_s,
            "saturation_fraction": st.saturation_fraction, "obstacles_heard": st.obstacles_heard,
            "height_above_home_m": st.height_above_home_m, "floor_margin_m": st.floor_margin_m,
            "ceiling_margin_m": st.ceiling_margin_m, "max_height_m": st.max_height_m,
            "ceiling_source": st.ceiling_source, "altitude_band_m": st.altitude_band_m,
            "fence_m": st.fence_m, "fence_margin_m": st.fence_margin_m,
            "safety_active_fraction": st.safety_active_fraction,
            "link_rejected": st.link_rejected, "bus_dropped": st.bus_dropped,
            "own_state_out_of_range": st.own_state_out_of_range,
            "lookahead_s": st.lookahead_s, "guaranteed_obstacle_mps": st.guaranteed_obstacle_mps}


def _fmt(x, spec: str, none: str = "-") -> str:
    return none if x is None else format(x, spec)


def status_table(swarm: str, statuses: dict, now_s: float | None = None):
    from rich.table import Table
    now_s = time.monotonic() if now_s is None else now_s
    t = Table(title=f"swarm {swarm}: {len(statuses)} vehicles", title_justify="left")
    for col in ("vehicle", "flavour", "mode", "armed", "state", "position ENU m", "height m",
                "to ceiling m", "ceiling", "speed m/s", "heard", "link ages s", "setpoint age s", "saturation", "safety",
                "obstacle m/s", "status age s"):
        t.add_column(col, justify="right" if col not in ("flavour", "mode", "state") else "left")
    for vid, (st, heard_at) in sorted(statuses.items()):
        pos = ("-" if st.position_enu_m is None
               else "(" + ", ".join(f"{x:.1f}" for x in st.position_enu_m) + ")")
        ages = " ".join(f"{k}:{v:.2f}" for k, v in sorted(st.link_ages_s.items())) or "-"
        t.add_row(str(vid), st.flavour or "-", st.mode or "-", "yes" if st.armed else "no",
                  st.state, pos, _fmt(st.height_above_home_m, ".1f"),
                  _fmt(st.ceiling_margin_m, ".1f"), _ceiling_text(st), _fmt(st.speed_mps, ".2f"),
                  str(st.neighbours_heard), ages, _fmt(st.last_setpoint_age_s, ".2f"),
                  f"{st.saturation_fraction:.0%}", f"{st.safety_active_fraction:.0%}",
                  _fmt(st.guaranteed_obstacle_mps, ".1f"), f"{max(now_s - heard_at, 0.0):.1f}")
    return t


def _ceiling_text(st: VehicleStatus) -> str:
    """The ceiling in force and what set it: the config or the autopilot's fence."""
    if st.max_height_m is None:
        return "-"
    src = {"mission.max_height_m": "config"}.get(st.ceiling_source, st.ceiling_source or "?")
    return f"{st.max_height_m:g} m {src}"


def _console():
    """The terminal's width on a terminal; piped, wide enough that no line wraps."""
    import sys
    from rich.console import Console
    return Console(width=None if sys.stdout.isatty() else 240, soft_wrap=False)


def print_status(swarm: str, statuses: dict) -> None:
    _console().print(status_table(swarm, statuses))


def health_view(health: tuple[SwarmHealth, float] | None, fraction: float) -> dict | None:
    """The watch's health line: the published numbers, margins and the alerts
    recomputed with the operator's ``fraction``."""
    if health is None:
        return None
    h, _ = health
    ex = health_extra(h)
    if not {"delta_m", "comm_radius_m", "delta_o_m"} <= set(ex):
        return {"t_s": h.t_s, "lambda2": h.lambda2, "min_pair_m": h.min_separation_m,
                "min_obstacle_m": h.min_obstacle_separation_m, "max_link_m": None,
                "alerts": [], "text": h.text}
    lim = Limits(ex["delta_m"], ex["comm_radius_m"], ex["delta_o_m"], 0.0, float("inf"),
                 alert_fraction=fraction, envelope_mps=ex.get("envelope_mps") or float("inf"),
                 min_height_m=ex.get("min_height_m"), max_height_m=ex.get("max_height_m"))
    line = HealthLine(h.t_s, h.vehicles_total, h.vehicles_ok, h.lambda2, h.min_separation_m,
                      _pair(ex.get("min_pair")), h.min_obstacle_separation_m,
                      _pair(ex.get("min_obstacle")), ex.get("max_link_m"), _pair(ex.get("max_link")),
                      max_closing_mps=ex.get("max_closing_mps"),
                      lowest_height_m=ex.get("lowest_height_m"), lowest_height=ex.get("lowest_height"),
                      max_link_comm_m=ex.get("max_link_comm_m"),
                      highest_height_m=ex.get("highest_height_m"),
                      highest_height=ex.get("highest_height"),
                      nearest_ceiling=_pair(ex.get("nearest_ceiling")))
    # margins and connectivity with the operator's fraction; lost links and
    # closing speeds as the monitor published them (they need data the line lacks)
    found = [a.text for a in alerts(line, lim)
             if a.key in ("pair", "obstacle", "link", "lambda2", "floor", "ceiling")]
    found += [a for a in ex.get("alerts", []) if "lost" in a or "closes on" in a]
    return {"t_s": h.t_s, "vehicles_total": h.vehicles_total, "vehicles_ok": h.vehicles_ok,
            "lambda2": h.lambda2, "connected": h.connected,
            "min_pair_m": h.min_separation_m, "min_pair": line.min_pair, "delta_m": lim.delta_m,
            "min_obstacle_m": h.min_obstacle_separation_m, "min_obstacle": line.min_obstacle,
            "delta_o_m": lim.delta_o_m, "max_link_m": line.max_link_m, "max_link": line.max_link,
            "comm_radius_m": lim.comm_radius_m, "max_closing_mps": line.max_closing_mps,
            "envelope_mps": ex.get("envelope_mps"), "alert_fraction": fraction,
            "on_hold": ex.get("on_hold", []), "lowest_height_m": line.lowest_height_m,
            "lowest_height": line.lowest_height, "min_height_m": lim.min_height_m,
            "highest_height_m": line.highest_height_m, "highest_height": line.highest_height,
            "max_height_m": lim.max_height_m, "nearest_ceiling": line.nearest_ceiling,
            "mission": ex.get("mission") if isinstance(ex.get("mission"), dict) else None,
            "alerts": found}


def _pair(x):
    return tuple(x) if isinstance(x, list) else x


def _ceiling_source(view: dict) -> str:
    """" FENCE_ALT_MAX" when the ceiling nearest is an autopilot's fence, not the config's."""
    near = view.get("nearest_ceiling")
    if not near or near[3] in (None, CEILING_SOURCES[0]):
        return ""
    return f" {near[3]} of vehicle {near[0]}"


def health_text(view: dict | None) -> str:
    if view is None:
        return ("health: no health line heard (is a `swarmctl monitor`, or the monitor of "
                "`swarmctl run`, running?)")
    if "delta_m" not in view:
        return f"health: {view}"
    parts = [f"t {view['t_s']:.1f} s",
             f"lambda2 {_fmt(view['lambda2'], '.3f')}" + ("" if view["connected"] else " DISCONNECTED"),
             f"min pair {_fmt(view['min_pair_m'], '.2f')} m (delta {view['delta_m']:g})",
             f"min obstacle {_fmt(view['min_obstacle_m'], '.2f')} m (delta_o {view['delta_o_m']:g})",
             f"max link {_fmt(view['max_link_m'], '.2f')} m (Delta {view['comm_radius_m']:g})",
             f"lowest {_fmt(view.get('lowest_height_m'), '.1f')} m above home"
             f" (min {_fmt(view.get('min_height_m'), 'g')})",
             f"highest {_fmt(view.get('highest_height_m'), '.1f')} m"
             f" (max {_fmt(view.get('max_height_m'), 'g')}{_ceiling_source(view)})",
             f"vehicles ok {view['vehicles_ok']}/{view['vehicles_total']}"
             + (f" (on hold: {', '.join(map(str, view['on_hold']))})" if view.get("on_hold") else "")]
    m = view.get("mission")
    if m:
        length = "loop" if m.get("loop") else f"{_fmt(m.get('length_m'), '.0f')} m"
        alt = m.get("altitude_error_max_m")
        parts.append(f"route {_fmt(m.get('progress_m'), '.0f')}/{length}, centroid to r(t) "
                     f"{_fmt(m.get('tracking_error_m'), '.2f')} m"
                     + ("" if alt is None else f", |z - r_z| <= {alt:.2f} m"))
    out = "health: " + " | ".join(parts)
    for a in view["alerts"]:
        out += f"\nALERT: {a}"
    return out


def print_watch(swarm: str, board, fraction: float, as_json: bool = False) -> None:
    view = health_view(board.health, fraction)
    if as_json:
        print(json.dumps({"health": view, "vehicles": [status_dict(st) for _, (st, _) in
                                                       sorted(board.statuses.items())]},
                         separators=(",", ":"), default=list))
        return
    con = _console()
    con.print(status_table(swarm, board.statuses))
    con.print(health_text(view), highlight=False, markup=False)


async def live_watch(swarm: str, board, fraction: float, interval_s: float,
                     duration_s: float | None, as_json: bool = False) -> None:
    """Refresh until ``duration_s`` (or Ctrl-C): in place on a terminal; piped (or with
    ``as_json``), one frame (one JSON line) per interval, so a log or a script sees them all."""
    import sys
    from rich.console import Group
    from rich.live import Live
    from rich.text import Text

    t_end = None if duration_s is None else time.monotonic() + duration_s
    if as_json or not sys.stdout.isatty():
        while True:
            print_watch(swarm, board, fraction, as_json=as_json)
            sys.stdout.flush()
            if t_end is not None and time.monotonic() + interval_s > t_end:
                return
            await asyncio.sleep(interval_s)

    def frame():
        view = health_view(board.health, fraction)
        text = Text(health_text(view))
        if view and view.get("alerts"):
            text.stylize("bold red", text.plain.find("ALERT"))
        return Group(status_table(swarm, board.statuses), text)

    with Live(frame(), console=_console(), refresh_per_second=max(1.0 / interval_s, 1.0),
              transient=False) as live:
        while t_end is None or time.monotonic() < t_end:
            await asyncio.sleep(interval_s)
            live.update(frame())
