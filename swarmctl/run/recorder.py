"""The recording of ``swarmctl run``: the bridge's truth and the agents' last
setpoints, sampled inside the bridge frame (``Bridge.frame_hooks``) at
``sim.record_hz``, turned into a :class:`swarmctl.report.Recording` at the end."""
from __future__ import annotations

import numpy as np

from ..config import ScenarioCfg
from ..control import graph
from ..frames import rot_to_euler_zyx


class RunRecorder:
    """Samples the bridge truth and the agents' last setpoints once per record period.

    Per sample only copies (positions, velocities, attitude matrices, thrust,
    setpoints); derived series (Euler angles, lambda_2) are computed in one
    batch at the end, so recording costs the lockstep loop little."""

    def __init__(self, cfg: ScenarioCfg, bridge, agents, period_s: float, ground_z_m: float,
                 duration_s: float | None = None):
        self.cfg, self.bridge, self.agents, self.period_s = cfg, bridge, agents, period_s
        self.ground_z_m = ground_z_m        # the vehicles' homes (the bridge's ground plane)
        # the formation time recorded: frames after it (the run's end is seen by a wall-time
        # poll, a few frames late under load) are not part of the run
        self.duration_s = duration_s
        self.rows = self._empty()           # the take-off until the engagement, then from it
        self.t0 = None                      # vehicle time of the engagement
        self._takeoff_closest = None        # the take-off's closest pair, kept at engagement
        self._next = None
        index = {v.id: k for k, v in enumerate(bridge.vehicles)}
        self._order = np.array([index[i] for i in cfg.vehicle_ids])   # config order

    @staticmethod
    def _empty() -> dict:
        return {k: [] for k in ("t", "p", "v", "o", "r", "euld", "thr", "u", "st", "sa", "ref")}

    def engage(self, t_s: float) -> None:
        """The formation engaged at vehicle time t_s (at or before the latest sample):
        the report starts here; the samples since are kept, their obstacles placed on
        the formation's clock."""
        self._takeoff_closest = self.takeoff_closest()
        self.t0 = t_s
        keep = [k for k, t in enumerate(self.rows["t"]) if t >= t_s - 1e-9]
        rows = {name: [col[k] for k in keep] for name, col in self.rows.items()}
        rows["o"] = [self.bridge.obstacle_states(t - t_s).p_enu_m.reshape(-1, 3)
                     for t in rows["t"]]
        self.rows = rows
        if not keep:
            self._next = None

    def takeoff_closest(self) -> tuple | None:
        """The closest two vehicles from the take-off to the engagement (the join
        included), sampled at the record rate: ``(distance_m, id_a, id_b, vehicle_t_s)``;
        None before two vehicles and a sample."""
        if self._takeoff_closest is not None or self.t0 is not None:
            return self._takeoff_closest
        if not self.rows["t"] or len(self.cfg.vehicle_ids) < 2:
            return None
        p = np.array(self.rows["p"])
        i, j = graph.all_pairs(p.shape[1])
        d = np.linalg.norm(p[:, i] - p[:, j], axis=-1)
        t, k = np.unravel_index(int(np.argmin(d)), d.shape)
        ids = self.cfg.vehicle_ids
        return float(d[t, k]), ids[i[k]], ids[j[k]], float(self.rows["t"][t])

    @property
    def samples(self) -> int:
        return len(self.rows["t"])

    def maybe_sample(self) -> None:
        t = self.bridge.t_s
        if (self.t0 is not None and self.duration_s is not None
                and t - self.t0 > self.duration_s + 1e-9):
            return
        if self._next is not None and t + 1e-9 < self._next:
            return
        # on the period's grid, not period after the frame that sampled (20 ms frames against
        # a 40 ms period lost a sample in ten: 23 Hz recorded for 25)
        nxt = t + self.period_s if self._next is None else self._next + self.period_s
        self._next = nxt if nxt > t else t + self.period_s
        st, k = self.bridge.state, self._order
        sps = [a.last_setpoint for a in self.agents]
        nan3 = np.full(3, np.nan)
        rows = self.rows
        rows["t"].append(t)
        rows["p"].append(st.p_enu_m[k])
        rows["v"].append(st.v_enu_mps[k])
        t_obs = 0.0 if self.t0 is None else t - self.t0   # obstacles move from the engagement
        rows["o"].append(self.bridge.obstacle_states(t_obs).p_enu_m.reshape(-1, 3))
        rows["r"].append(st.r_enu_flu[k])
        rows["euld"].append(np.array([s.euler_des_rad if s else nan3 for s in sps]))
        rows["thr"].append(st.thrust_n[k])
        rows["u"].append(np.array([s.u_n if s else nan3 for s in sps]))
        rows["st"].append(np.array([bool(s and s.thrust_saturated) for s in sps]))
        rows["sa"].append(np.array([bool(s and s.tilt_saturated) for s in sps]))
        # the virtual leader r(t) as the agents have it (every agent computes the same)
        ref = self.agents[0].controller.reference_state() if self.agents else None
        rows["ref"].append(nan3 if ref is None else np.asarray(ref[0], float))

    def _lambda2(self, p: np.ndarray) -> np.ndarray:
        """lambda_2 of the proximity graph (6) at every sample, (T,)."""
        n = p.shape[1]
        i, j = graph.all_pairs(n)
        d = np.linalg.norm(p[:, i] - p[:, j], axis=-1)
        geo = self.cfg.geometry
        act = graph.in_band(d, geo.min_separation_m, self.cfg.pair_comm_m(i, j), geo.eps_m)
        return graph.algebraic_connectivity_series(n, i, j, act.astype(float))

    def time_origin(self) -> float:
        """Vehicle time of the report's t = 0: the engagement, else the first sample."""
        if self.t0 is not None:
            return self.t0
        return self.rows["t"][0] if self.rows["t"] else 0.0

    def recording(self, wall_s: float, events: list, case: str):
        from ..report import Recording
        from ..domain.model import build_model

        r = dict(self.rows)
        r["t"] = [t - self.time_origin() for t in r["t"]]
        cfg = self.cfg
        ids = cfg.vehicle_ids
        n = len(ids)
        model = build_model(cfg)
        ai, aj = graph.all_pairs(n)
        # d_ij at the end of the run, as the agents had it (operator `formation set`
        # changes it in flight)
        desired = np.full((n, n), cfg.formation.desired_m)
        for a, b in zip(ai, aj):
            desired[a, b] = desired[b, a] = self.agents[a].controller.desired_m(ids[b])
        # the initial edges are those of the graph when the formation was engaged
        p0 = r["p"][0]
        d0 = np.linalg.norm(p0[ai] - p0[aj], axis=1)
        geo = cfg.geometry
        keep = graph.in_band(d0, geo.min_separation_m, cfg.pair_comm_m(ai, aj), geo.eps_m)
        t_n = len(r["t"])
        p_all = np.array(r["p"])
        ref = np.array(r["ref"]).reshape(t_n, 3) if t_n else None
        return Recording(
            case=case, model="mavlink", vehicle_ids=ids, obstacle_ids=[o.id for o in cfg.obstacles],
            t_s=np.array(r["t"]), p_enu_m=p_all, v_enu_mps=np.array(r["v"]),
            obstacle_p_enu_m=np.array(r["o"]).reshape(t_n, len(cfg.obstacles), 3),
            euler_rad=rot_to_euler_zyx(np.array(r["r"]).reshape(t_n, n, 3, 3)),
            euler_des_rad=np.array(r["euld"]),
            thrust_n=np.array(r["thr"]), torque_nm=np.full((t_n, n, 3), np.nan),
            u_n=np.array(r["u"]), sat_thrust=np.array(r["st"]), sat_tilt=np.array(r["sa"]),
            lambda2=self._lambda2(p_all.reshape(t_n, n, 3)), comm_radius_m=geo.comm_radius_m,
            comm_radii_m=cfg.comm_radii_m().tolist() if cfg.mixed_comm else None,
            min_separation_m=geo.min_separation_m,
            obstacle_min_separation_m=geo.obstacle_min_separation_m, eps_m=model.gains.eps_m,
            desired_m=desired, initial_edges=[(ids[a], ids[b]) for a, b in zip(ai[keep], aj[keep])],
            wall_time_s=wall_s, events=sorted(events, key=lambda e: e["t_s"]),
            home_z_m=[self.ground_z_m] * n, min_height_m=cfg.mission.min_height_m,
            max_height_m=cfg.mission.max_height_m,
            reference_p_enu_m=ref if ref is not None and np.isfinite(ref).all() else None,
            reference_level=bool(self.agents and self.agents[0].controller.mission_params.level))
