"""The standalone monitor's recording: the observed swarm at a fixed rate -> ``Recording``.

What the monitor sees is the vehicles' own states (position, velocity) and the
obstacles it hears, not a simulator's truth: the ``Recording`` it builds has no
attitude, thrust or control columns (NaN) and NaN where a vehicle or an obstacle
was not heard. Its ``lambda2`` is that of the proximity graph (6) of the observed
positions, as in ``swarmctl run``'s report (the health line's lambda2 is that of
the *heard* graph), NaN (not judged) in the samples before every vehicle of the config
was first heard. The initial edges are the config's (the links the law keeps).
"""
from __future__ import annotations

import numpy as np

from ..control import graph
from .health import initial_links


class ObservedRecorder:
    """``sample(t_s, vehicles, obstacles)`` once per ``period_s`` of the monitor's clock
    (``due(t_s)`` says when); ``recording(...)`` at the end."""

    def __init__(self, cfg, period_s: float):
        self.cfg, self.period_s = cfg, float(period_s)
        self.t: list[float] = []
        # per sample: (rows (k, 7) = column, p, v of each vehicle heard; {obstacle id: p});
        # 100 vehicles cost ~5.6 kB a sample, 200 MB an hour at 10 Hz (--record-hz)
        self.rows: list[tuple[np.ndarray, dict]] = []
        self.col: dict[int, int] = {v: k for k, v in enumerate(cfg.vehicle_ids)}
        self.ref: list = []          # r(t) per sample (NaN: no reference known then)
        self._next: float | None = None

    @property
    def samples(self) -> int:
        return len(self.t)

    def due(self, t_s: float) -> bool:
        if self._next is not None and t_s + 1e-9 < self._next:
            return False
        nxt = t_s + self.period_s if self._next is None else self._next + self.period_s
        self._next = nxt if nxt > t_s else t_s + self.period_s   # on the period's grid
        return True

    def sample(self, t_s: float, vehicles, obstacles, reference_enu_m=None) -> None:
        col = self.col
        for s in vehicles:
            col.setdefault(s.vehicle_id, len(col))    # a vehicle not in the config
        rows = np.array([(col[s.vehicle_id], *s.p_enu_m, *s.v_enu_mps) for s in vehicles],
                        float).reshape(-1, 7)
        self.t.append(float(t_s))
        self.rows.append((rows, {o.obstacle_id: o.p_enu_m for o in obstacles}))
        self.ref.append((np.nan,) * 3 if reference_enu_m is None else tuple(reference_enu_m))

    def recording(self, wall_s: float, events: list, desired: dict | None = None,
                  level: bool = False):
        """The ``Recording`` of what was observed (None with fewer than 2 samples); its
        r(t) where the monitor knew it, the first known before (r rests on its start
        until the mission clock starts), None if never known; ``level``: plane horizontal."""
        from ..report import Recording
        if len(self.t) < 2:
            return None
        cfg = self.cfg
        ids = sorted(self.col)
        order = np.array([self.col[v] for v in ids])       # id order <- column
        col = {v: k for k, v in enumerate(ids)}
        oids = sorted({o for _, os in self.rows for o in os})
        ocol = {o: k for k, o in enumerate(oids)}
        t_n, n, m = len(self.t), len(ids), len(oids)
        pv = np.full((t_n, n, 6), np.nan)
        po = np.full((t_n, m, 3), np.nan)
        for k, (rows, os) in enumerate(self.rows):
            pv[k, rows[:, 0].astype(int)] = rows[:, 1:]
            for oid, pp in os.items():
                po[k, ocol[oid]] = pp
        pv = pv[:, order]
        p, v = pv[..., :3], pv[..., 3:]
        geo = cfg.geometry
        i, j = graph.all_pairs(n)
        d = np.linalg.norm(p[:, i] - p[:, j], axis=-1)
        by_id = cfg.comm_radius_by_id()       # Delta_i (a vehicle not in the config: Delta)
        radii = np.array([by_id.get(vid, geo.comm_radius_m) for vid in ids], float)
        act = graph.in_band(np.nan_to_num(d, nan=np.inf), geo.min_separation_m,
                            np.minimum(radii[i], radii[j]), geo.eps_m)
        lam = graph.algebraic_connectivity_series(n, i, j, act.astype(float))
        # before every vehicle of the config was heard once the graph is not known (its
        # rows are NaN, not absent links): not judged, so no disconnection at t = 0
        expected = [col[v] for v in cfg.vehicle_ids if v in col]
        heard = np.isfinite(p[:, expected, 0]) if expected else np.ones((t_n, 0), bool)
        lam[~np.logical_or.accumulate(heard, axis=0).all(axis=1)] = np.nan
        des = np.full((n, n), np.nan)     # a vehicle not in the config: no d_ij
        for (a, b), dm in config_distances(cfg).items():
            if a in col and b in col:
                des[col[a], col[b]] = des[col[b], col[a]] = dm
        for (a, b), dm in (desired or {}).items():
            if a in col and b in col:
                des[col[a], col[b]] = des[col[b], col[a]] = dm
        nan3 = np.full((t_n, n, 3), np.nan)
        t0 = self.t[0]
        ref = np.array(self.ref, float).reshape(t_n, 3)
        known = np.flatnonzero(np.isfinite(ref).all(axis=1))
        if known.size:
            ref[:known[0]] = ref[known[0]]
            for k in range(known[0] + 1, t_n):      # a gap: the last known r(t)
                if not np.isfinite(ref[k]).all():
                    ref[k] = ref[k - 1]
        return Recording(
            case=cfg.case or "default", model="mavlink", vehicle_ids=ids, obstacle_ids=oids,
            t_s=np.array(self.t) - t0, p_enu_m=p, v_enu_mps=v, obstacle_p_enu_m=po,
            euler_rad=nan3, euler_des_rad=nan3.copy(), thrust_n=np.full((t_n, n), np.nan),
            torque_nm=nan3.copy(), u_n=nan3.copy(), sat_thrust=np.zeros((t_n, n), bool),
            sat_tilt=np.zeros((t_n, n), bool), lambda2=lam, comm_radius_m=geo.comm_radius_m,
            comm_radii_m=radii.tolist() if cfg.mixed_comm else None,
            min_separation_m=geo.min_separation_m,
            obstacle_min_separation_m=geo.obstacle_min_separation_m, eps_m=geo.eps_m,
            desired_m=des, initial_edges=sorted(e for e in initial_links(cfg)
                                                if e[0] in col and e[1] in col),
            wall_time_s=wall_s,
            events=sorted(({**e, "t_s": e["t_s"] - t0} for e in events), key=lambda e: e["t_s"]),
            home_z_m=None, min_height_m=cfg.mission.min_height_m,
            reference_p_enu_m=ref if known.size else None, reference_level=bool(level))


def config_distances(cfg) -> dict:
    """d_ij of the config for every pair, (small id, large id) -> m."""
    ids = cfg.vehicle_ids
    i, j = graph.all_pairs(len(ids))
    d = cfg.desired_pair_m(i, j)
    return {(min(ids[a], ids[b]), max(ids[a], ids[b])): float(x) for a, b, x in zip(i, j, d)}
