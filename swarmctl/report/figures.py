"""PNG figures analogous to the paper's Figs 6-21 (matplotlib Agg canvas, no pyplot, never a display).

Each ``fig_*`` function is pure (Recording -> Figure or None when the data are
absent, e.g. all-NaN attitudes of a point-mass run). Large swarms are capped:
pair plots show the initial edges (at most MAX_PAIR_LINES), per-vehicle plots the
first MAX_VEHICLE_LINES vehicles (obstacle plots: the closest ones), and long
runs are decimated to MAX_POINTS samples for drawing only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.ticker import MaxNLocator

from .recording import Recording, edge_indices, pair_distances_m, pair_scope
from .summary import CHUNK_ELEMS, obstacle_minima, pair_stats, wrap_angle_rad

MAX_PAIR_LINES = 20
MAX_VEHICLE_LINES = 20
MAX_ALL_PAIRS_PLOT_N = 7  # up to 21 pairs: plot all pairs (like Fig 6); beyond, initial edges
MAX_POINTS = 4000
DPI = 110
_AXES = ("x (east)", "y (north)", "z (up)")


def _new_fig(size_in: tuple[float, float]) -> Figure:
    """A pyplot-free Agg figure: no global state, no display, safe in threads."""
    fig = Figure(figsize=size_in, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _stride(rec: Recording) -> slice:
    return slice(None, None, max(1, rec.t_s.size // MAX_POINTS))


def _has_data(a: np.ndarray) -> bool:
    return bool(np.isfinite(a).any())


def _plotted_pairs(rec: Recording) -> tuple[list[tuple[int, int]], str]:
    if rec.n_vehicles <= MAX_ALL_PAIRS_PLOT_N:
        _, pairs = pair_scope(rec, MAX_ALL_PAIRS_PLOT_N)
        note = "all pairs"
    else:
        pairs, note = list(rec.initial_edges), "initial edges"
    if len(pairs) > MAX_PAIR_LINES:
        # the most critical ones: half by largest max distance (-> Delta), half by smallest min (-> delta)
        ii, jj = edge_indices(rec, pairs)
        st = pair_stats(rec.p_enu_m, ii, jj)
        by_max = np.argsort(-np.nan_to_num(st["max_m"], nan=-np.inf), kind="stable")
        by_min = np.argsort(np.nan_to_num(st["min_m"], nan=np.inf), kind="stable")
        pick = list(dict.fromkeys(by_max[:MAX_PAIR_LINES // 2].tolist()))
        pick += [k for k in by_min.tolist() if k not in pick][:MAX_PAIR_LINES - len(pick)]
        note += f": {MAX_PAIR_LINES} most critical of {len(pairs)}"
        pairs = [pairs[k] for k in sorted(pick)]
    return pairs, note


def _envelope(rec: Recording, s: slice, chunk_elems: int = CHUNK_ELEMS) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample min / max distance over all initial edges (drawn as a band for large N)."""
    ii, jj = edge_indices(rec)
    p = rec.p_enu_m[s]
    lo, hi = np.full(p.shape[0], np.nan), np.full(p.shape[0], np.nan)
    step = max(1, chunk_elems // max(ii.size, 1))
    for t0 in range(0, p.shape[0], step):
        d = pair_distances_m(p[t0:t0 + step], ii, jj)
        lo[t0:t0 + step], hi[t0:t0 + step] = np.nanmin(d, axis=1), np.nanmax(d, axis=1)
    return lo, hi


def _vehicle_cols(rec: Recording) -> tuple[np.ndarray, str]:
    n = min(rec.n_vehicles, MAX_VEHICLE_LINES)
    note = "" if n == rec.n_vehicles else f" (first {n} of {rec.n_vehicles} vehicles)"
    return np.arange(n), note


def _legend(ax, n_lines: int) -> None:
    if n_lines:
        ax.legend(fontsize=7, ncol=1 + n_lines // 8, loc="best", framealpha=0.8)


def _title(rec: Recording, what: str) -> str:
    return f"{what} — {rec.case} [{rec.model}]"


def fig_pair_distances(rec: Recording, plotted: tuple[list[tuple[int, int]], str] | None = None) -> Figure | None:
    """Distances between UAVs with delta (black) and Delta (red) lines -- Figs 6/7, eq (6)."""
    if rec.n_vehicles < 2:
        return None
    pairs, note = plotted or _plotted_pairs(rec)
    s = _stride(rec)
    ii, jj = edge_indices(rec, pairs)
    d = pair_distances_m(rec.p_enu_m[s], ii, jj)
    fig = _new_fig((8, 4.8))
    ax = fig.subplots()
    t = rec.t_s[s]
    for k, (i, j) in enumerate(pairs):
        ax.plot(t, d[:, k], lw=1.1, label=f"‖p{i}−p{j}‖")
    n_extra = 3
    if len(rec.initial_edges) > len(pairs) and rec.n_vehicles > MAX_ALL_PAIRS_PLOT_N:
        lo, hi = _envelope(rec, s)
        ax.fill_between(t, lo, hi, color="grey", alpha=0.2, lw=0,
                        label=f"range over all {len(rec.initial_edges)} initial edges")
        n_extra += 1
    ax.axhline(rec.comm_radius_m, color="red", lw=1.5, label=f"Δ = {rec.comm_radius_m:g} m")
    ax.axhline(rec.comm_radius_m - rec.eps_m, color="red", lw=0.8, ls=":", label=f"Δ − ε = {rec.comm_radius_m - rec.eps_m:g} m")
    ax.axhline(rec.min_separation_m, color="black", lw=1.5, label=f"δ = {rec.min_separation_m:g} m")
    ax.set(xlabel="time [s]", ylabel="distance [m]", title=_title(rec, f"Inter-UAV distances ({note})"))
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    _legend(ax, len(pairs) + n_extra)
    return fig


def fig_velocity_errors(rec: Recording, plotted: tuple[list[tuple[int, int]], str] | None = None) -> Figure | None:
    """Velocity errors v_i - v_j per axis for the plotted pairs -- Figs 8/9."""
    if rec.n_vehicles < 2:
        return None
    pairs, note = plotted or _plotted_pairs(rec)
    s = _stride(rec)
    ii, jj = edge_indices(rec, pairs)
    dv = rec.v_enu_mps[s][:, ii, :] - rec.v_enu_mps[s][:, jj, :]
    fig = _new_fig((8, 7))
    axs = fig.subplots(3, 1, sharex=True)
    for a, ax in enumerate(axs):
        for k, (i, j) in enumerate(pairs):
            ax.plot(rec.t_s[s], dv[:, k, a], lw=1.0, label=f"v{i}−v{j}")
        ax.set_ylabel(f"{_AXES[a]} [m/s]")
        ax.grid(alpha=0.3)
    axs[0].set_title(_title(rec, f"Velocity errors between UAVs ({note})"))
    axs[-1].set_xlabel("time [s]")
    _legend(axs[0], len(pairs))
    return fig


def fig_obstacle_distances(rec: Recording, m: int) -> Figure | None:
    """Distances between the UAVs and obstacle m with the delta_o line -- Figs 10-13, eq (7)."""
    mins, _ = obstacle_minima(rec)
    cols = np.sort(np.argsort(np.nan_to_num(mins[m], nan=np.inf), kind="stable")[:MAX_VEHICLE_LINES])
    note = "" if cols.size == rec.n_vehicles else f" ({cols.size} closest of {rec.n_vehicles} vehicles)"
    s = _stride(rec)
    d = np.linalg.norm(rec.p_enu_m[s][:, cols, :] - rec.obstacle_p_enu_m[s][:, m:m + 1, :], axis=-1)  # (T',K)
    fig = _new_fig((8, 4.8))
    ax = fig.subplots()
    for k, n in enumerate(cols):
        ax.plot(rec.t_s[s], d[:, k], lw=1.1, label=f"UAV {rec.vehicle_ids[n]}")
    ax.axhline(rec.obstacle_min_separation_m, color="black", lw=1.5,
               label=f"δᵒ = {rec.obstacle_min_separation_m:g} m")
    ax.set(xlabel="time [s]", ylabel="distance [m]",
           title=_title(rec, f"Distances to obstacle {rec.obstacle_ids[m]}{note}"))
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    _legend(ax, cols.size + 1)
    return fig


def _per_vehicle_3(rec: Recording, data: np.ndarray, labels: tuple[str, str, str], unit: str, what: str) -> Figure | None:
    if not _has_data(data):
        return None
    cols, note = _vehicle_cols(rec)
    s = _stride(rec)
    fig = _new_fig((8, 7))
    axs = fig.subplots(3, 1, sharex=True)
    for a, ax in enumerate(axs):
        for n in cols:
            ax.plot(rec.t_s[s], data[s, n, a], lw=1.0, label=f"UAV {rec.vehicle_ids[n]}")
        ax.set_ylabel(f"{labels[a]} [{unit}]")
        ax.grid(alpha=0.3)
    axs[0].set_title(_title(rec, what + note))
    axs[-1].set_xlabel("time [s]")
    _legend(axs[0], cols.size)
    return fig


def fig_attitudes(rec: Recording) -> Figure | None:
    """Roll/pitch/yaw of every UAV in degrees -- Figs 14/15."""
    return _per_vehicle_3(rec, np.degrees(rec.euler_rad), ("roll φ", "pitch θ", "yaw ψ"), "deg", "Attitudes")


def fig_attitude_errors(rec: Recording) -> Figure | None:
    """Attitude tracking errors euler - euler_des, wrapped to ±180 deg -- Figs 16/17."""
    err = np.degrees(wrap_angle_rad(rec.euler_rad - rec.euler_des_rad))
    return _per_vehicle_3(rec, err, ("φ − φᵈ", "θ − θᵈ", "ψ − ψᵈ"), "deg", "Attitude tracking errors")


def fig_torques(rec: Recording) -> Figure | None:
    """Body torques tau_x, tau_y, tau_z -- Figs 19/21 ("rotational force")."""
    return _per_vehicle_3(rec, rec.torque_nm, ("τx", "τy", "τz"), "N·m", "Torques")


def fig_thrust(rec: Recording) -> Figure | None:
    """Total thrust T_i of each UAV (eq (27)), saturated samples marked -- Figs 18/20."""
    if not _has_data(rec.thrust_n):
        return None
    cols, note = _vehicle_cols(rec)
    s = _stride(rec)
    fig = _new_fig((8, 4.8))
    ax = fig.subplots()
    for n in cols:
        (ln,) = ax.plot(rec.t_s[s], rec.thrust_n[s, n], lw=1.0, label=f"UAV {rec.vehicle_ids[n]}")
        sat = rec.sat_thrust[s, n]
        if sat.any():
            ax.plot(rec.t_s[s][sat], rec.thrust_n[s, n][sat], "x", ms=3, color=ln.get_color())
    if rec.sat_thrust.any():
        ax.plot([], [], "kx", ms=4, label="thrust-saturated")
    ax.set(xlabel="time [s]", ylabel="total thrust [N]", title=_title(rec, "Total thrust" + note))
    ax.grid(alpha=0.3)
    _legend(ax, cols.size + int(rec.sat_thrust.any()))
    return fig


def fig_lambda2(rec: Recording, lost_edges: list[dict] | None = None) -> Figure | None:
    """Algebraic connectivity lambda2(L(G(t))) of the graph of (6) (> 0 <=> connected, Lemma 1)."""
    if not _has_data(rec.lambda2):
        return None
    s = _stride(rec)
    fig = _new_fig((8, 4))
    ax = fig.subplots()
    (l1,) = ax.plot(rec.t_s[s], rec.lambda2[s], color="tab:blue", lw=1.3, label="λ₂ (> 0 ⇔ connected)")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set(xlabel="time [s]", ylabel="λ₂ [-]", title=_title(rec, "Algebraic connectivity"))
    ax.grid(alpha=0.3)
    handles = [l1]
    if lost_edges:
        lost_t = np.sort([e["t_s"] for e in lost_edges])
        ax2 = ax.twinx()
        (l2,) = ax2.step(np.r_[rec.t_s[0], lost_t, rec.t_s[-1]], np.r_[0, np.arange(1, lost_t.size + 1), lost_t.size],
                         where="post", color="red", lw=1.1, ls="--",
                         label=f"initial edges lost (of {len(rec.initial_edges)})")
        ax2.set_ylabel("initial edges lost [count]", color="red")
        ax2.set_ylim(0, max(1, len(rec.initial_edges)) * 1.05)
        ax2.yaxis.set_major_locator(MaxNLocator(integer=True))
        handles.append(l2)
        ax = ax2  # legend on the top-most axes so no line is drawn over it
    ax.legend(handles=handles, fontsize=8, loc="center left", framealpha=0.9)
    return fig


def fig_trajectories(rec: Recording) -> Figure | None:
    """3-D and top (east-north) view of trajectories with obstacle paths (cf. Fig 5)."""
    cols, note = _vehicle_cols(rec) if rec.n_vehicles > 100 else (np.arange(rec.n_vehicles), "")
    s = _stride(rec)
    p, po = rec.p_enu_m[s], rec.obstacle_p_enu_m[s]
    fig = _new_fig((12, 5.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    label_v = rec.n_vehicles <= MAX_VEHICLE_LINES
    for n in cols:
        (ln,) = ax2.plot(p[:, n, 0], p[:, n, 1], lw=1.0, label=f"UAV {rec.vehicle_ids[n]}" if label_v else None)
        c = ln.get_color()
        ax3.plot(p[:, n, 0], p[:, n, 1], p[:, n, 2], lw=1.0, color=c)
        ax2.plot(p[0, n, 0], p[0, n, 1], "o", ms=4, color=c)
        ax2.plot(p[-1, n, 0], p[-1, n, 1], "s", ms=4, color=c)
    for m, oid in enumerate(rec.obstacle_ids):
        ax3.plot(po[:, m, 0], po[:, m, 1], po[:, m, 2], "k--", lw=1.2)
        ax3.scatter(po[-1, m, 0], po[-1, m, 1], po[-1, m, 2], color="black", marker="X", s=30)
        ax2.plot(po[:, m, 0], po[:, m, 1], "k--", lw=1.2, label="obstacle path" if m == 0 else None)
        ax2.add_patch(Circle((po[-1, m, 0], po[-1, m, 1]), rec.obstacle_min_separation_m, color="grey", alpha=0.3))
        ax2.annotate(oid, (po[-1, m, 0], po[-1, m, 1]), fontsize=8)
    if cols.size < rec.n_vehicles:
        ax2.scatter(p[-1, :, 0], p[-1, :, 1], s=2, color="grey", alpha=0.5, label=f"all {rec.n_vehicles} UAVs at end")
    ax2.plot([], [], "ko", ms=4, label="start")
    ax2.plot([], [], "ks", ms=4, label="end")
    ax3.set(xlabel="east [m]", ylabel="north [m]", zlabel="up [m]", title="3-D view")
    ax2.set(xlabel="east [m]", ylabel="north [m]", title="top view (δᵒ disc at final obstacle position)")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, loc="best")
    fig.suptitle(_title(rec, "Trajectories" + note))
    return fig


def fig_mission(rec: Recording) -> Figure | None:
    """The virtual leader: route r(t) against the centroid's path (top view), the
    centroid's tracking error and the distance r(t) has flown over time, and in level
    flight every vehicle's altitude error z_i - r_z."""
    ref = rec.reference_p_enu_m
    if ref is None:
        return None
    s = _stride(rec)
    t, r, c = rec.t_s[s], ref[s], rec.p_enu_m[s].mean(axis=1)
    panels = 3 if rec.reference_level else 2
    fig = _new_fig((5.0 * panels, 4.5))
    ax = fig.add_subplot(1, panels, 1)
    ax.plot(r[:, 0], r[:, 1], "k--", lw=1.2, label="reference r(t)")
    ax.plot(c[:, 0], c[:, 1], lw=1.0, label="centroid")
    ax.set(xlabel="east [m]", ylabel="north [m]", title="route (top view)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = fig.add_subplot(1, panels, 2)
    ax.plot(t, np.linalg.norm(c - r, axis=1), lw=1.0, label="|centroid - r(t)|")
    ax.set(xlabel="t [s]", ylabel="tracking error [m]", title="tracking error and progress")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    flown = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))])
    ax2.plot(t, flown, "k:", lw=1.0, label="route flown by r(t)")
    ax2.set_ylabel("route flown [m]")
    ax.legend(handles=ax.get_lines() + ax2.get_lines(), fontsize=8, loc="upper left")
    if rec.reference_level:
        ax = fig.add_subplot(1, panels, 3)
        dz = rec.p_enu_m[s, :, 2] - r[:, None, 2]
        for n in range(rec.n_vehicles):
            ax.plot(t, dz[:, n], lw=0.8, label=f"UAV {rec.vehicle_ids[n]}")
        ax.set(xlabel="t [s]", ylabel="z_i - r_z [m]", title="altitude error (plane horizontal)")
        ax.grid(alpha=0.3)
        _legend(ax, rec.n_vehicles)
    fig.suptitle(_title(rec, "Mission: virtual leader"))
    return fig


def write_figures(rec: Recording, out_dir: str | Path, lost_edges: list[dict] | None = None) -> list[Path]:
    """Render every available figure to ``out_dir/*.png``; returns the written paths in order."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plotted = _plotted_pairs(rec) if rec.n_vehicles >= 2 else None
    figs: list[tuple[str, Figure | None]] = [
        ("pair_distances", fig_pair_distances(rec, plotted)),
        ("velocity_errors", fig_velocity_errors(rec, plotted)),
    ]
    figs += [(f"obstacle_{_safe(oid)}_distances", fig_obstacle_distances(rec, m)) for m, oid in enumerate(rec.obstacle_ids)]
    figs += [
        ("attitudes", fig_attitudes(rec)),
        ("attitude_errors", fig_attitude_errors(rec)),
        ("thrust", fig_thrust(rec)),
        ("torques", fig_torques(rec)),
        ("lambda2", fig_lambda2(rec, lost_edges)),
        ("trajectories", fig_trajectories(rec)),
        ("mission", fig_mission(rec)),
    ]
    paths = []
    for name, fig in figs:
        if fig is None:
            continue
        path = out / f"{name}.png"
        fig.tight_layout()
        fig.savefig(path)
        paths.append(path)
    return paths


FIGURE_CAPTIONS = {
    "pair_distances": "Inter-UAV distances with δ (black) and Δ (red) — cf. paper Figs 6/7",
    "velocity_errors": "Velocity errors v_i − v_j — cf. Figs 8/9",
    "attitudes": "Attitudes — cf. Figs 14/15",
    "attitude_errors": "Attitude tracking errors — cf. Figs 16/17",
    "thrust": "Total thrust — cf. Figs 18/20",
    "torques": "Torques (rotational force) — cf. Figs 19/21",
    "lambda2": "Algebraic connectivity λ₂ of the graph of eq (6)",
    "trajectories": "Trajectories and obstacle paths",
    "mission": "Virtual leader: route vs centroid, tracking error, route progress, altitude errors",
}


def caption(path: Path) -> str:
    """Human caption of a figure written by :func:`write_figures`."""
    stem = Path(path).stem
    if stem.startswith("obstacle_") and stem.endswith("_distances"):
        return f"Distances to obstacle {stem[len('obstacle_'):-len('_distances')]} with δᵒ — cf. Figs 10-13"
    return FIGURE_CAPTIONS.get(stem, stem)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


__all__ = ["write_figures", "caption"]
