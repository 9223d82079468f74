"""The agents of one process stepped as one fleet: one batched control step per frame.

A ground station flying many vehicles runs one agent per vehicle (its own
MAVLink link, bus end, lifecycle), but the formation step of all of them is
one call of the kernels: every agent's local problem (ego plus the neighbours
*it* heard, `AgentController.step`) is stacked into one block-diagonal problem
and ``control_step`` / ``moving_frame_step`` / ``safety_filter`` run once.

Layout of the stacked problem for blocks b = 0..B-1 with k_b heard neighbours:
the B ego rows first (row b), then each block's neighbour rows (block b's at
``B + sum_{b' < b} k_b'``); the pairs are (b, each of its neighbour rows), in the
order the agent lists them. No pair joins two blocks, so the field (9)-(10),
the filter (13), the law (12) and the safety layer's rows of an ego see only its
own block, with its pair terms summed in the same order as in the agent's own
(k+1)-body problem: the setpoints are bit-identical to ``AgentController.step``
(tests/agent/test_fleet_step.py holds them equal on random heard sets). With the
ego rows first, the safety layer solves its first B rows (``n_solve``), the egos.

Each agent's disturbance observer (item 32) updates its own estimate from its own
row and adds its compensation to its own ego row; the centroid anchor sees each
block's own heard centroid: both stay per block inside the one kernel call.

What is *not* shared between blocks: obstacles (every row of a problem sees
all its obstacles) and the virtual leader's state (r, r', r'') of the moving
frame. Blocks are therefore grouped by (config, obstacles heard, reference,
mission terms, which optional terms are on); each group is one kernel call.
In a lockstep run with no obstacles every agent of the fleet is in one group.

``FleetStepper`` gathers the agents' requests of one frame: an agent in the
formation hands its inputs over (``await stepper.step(...)``) and gets its
setpoint when every member in formation has handed over, or after
``max_wait_s`` of wall time with whoever has (a vehicle that skipped a sample
never holds the others longer than that).
"""
from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass, field
from itertools import chain

import numpy as np

from ..control.disturbance import heard_centroid
from ..control.position import control_step
from ..control.reference import moving_frame_step
from ..control.rejoin import rejoin_force, rejoin_stop_m
from ..control.safety import floor_ceiling_filter, safety_filter
from ..control.thrust import ThrustLimits, setpoint_from_force
from ..frames import euler_zyx_to_rot
from .controller import AgentController, AgentSetpoint, HeardNeighbour, HeardObstacle


@dataclass
class StepRequest:
    """The arguments of one ``AgentController.step`` call (same names and meaning)."""
    controller: AgentController
    p_enu_m: object
    v_enu_mps: object
    neighbours: list[HeardNeighbour]
    obstacles: list[HeardObstacle]
    dt_s: float
    floor_z_m: float = float("nan")
    lost_ids: tuple = ()
    lost_p_enu_m: tuple = ()
    t_s: float | None = None
    ceiling_z_m: float = float("nan")
    home_z_m: float = float("nan")


@dataclass
class _Block:
    """One agent's local problem, as ``AgentController.step`` builds it (rows: ego, then
    the heard neighbours in the order given); its rows are stacked by ``_group_step``."""
    req: StepRequest
    ids: tuple
    terms: tuple              # AgentController.neighbour_terms: desired, attract, comm, brake
    obs_p: np.ndarray
    obs_v: np.ndarray
    h0: np.ndarray
    ref: object
    key: tuple = field(default=())


_NAN3 = (math.nan, math.nan, math.nan)


def _prepare(req: StepRequest) -> _Block:
    """The local problem of ``req`` (the first half of ``AgentController.step``, with
    its mission-clock update)."""
    c = req.controller
    nb_ids = tuple(nb.vehicle_id for nb in req.neighbours)
    terms = c.neighbour_terms(nb_ids)
    obs = req.obstacles
    if obs:
        obs_p = np.array([o.p_enu_m for o in obs], float).reshape(-1, 3)
        obs_v = np.array([o.v_enu_mps for o in obs], float).reshape(-1, 3)
    else:
        obs_p = obs_v = np.zeros((0, 3))    # writeable: a read-only array is another kernel type
    h0 = _NAN3 if c._h is None else c._h
    if req.t_s is not None:
        if c._t0_s is None:
            c._t0_s = float(req.t_s) - c.mission_time_s
        c.mission_time_s = float(req.t_s) - c._t0_s
    ref = c.reference_state()
    b = _Block(req, (c.vehicle_id,) + nb_ids, terms, obs_p, obs_v, h0, ref)
    ref_key = None if ref is None else b"".join(np.asarray(x, float).tobytes() for x in ref)
    params = None if ref is None else c.mission_params
    level = ref is not None and params.level
    b.key = (id(c.cfg), float(req.dt_s), obs_p.tobytes(), obs_v.tobytes(), ref_key, params,
             bool(c._slots), terms[2] is not None, c._model.safety is not None, level)
    return b


def batched_step(requests: list[StepRequest], *,
                 isolate: bool = False) -> list[AgentSetpoint | Exception]:
    """``[r.controller.step(...) for r in requests]`` with one kernel call per group.

    ``isolate``: an exception preparing one request (its agent's inputs or state) is
    that request's result, and one in a group's kernel call the result of that group's
    members only, instead of being raised: one agent's fault does not fail the others
    (its own step would have raised it to that agent alone)."""
    out: list = [None] * len(requests)
    groups: dict[tuple, list[int]] = {}
    blocks: dict[int, _Block] = {}
    for i, r in enumerate(requests):
        try:
            blocks[i] = _prepare(r)
        except Exception as exc:   # noqa: BLE001 (handed to that agent, as its own step would)
            if not isolate:
                raise
            out[i] = exc
            continue
        groups.setdefault(blocks[i].key, []).append(i)
    for members in groups.values():
        try:
            sps = _group_step([blocks[i] for i in members])
        except Exception as exc:   # noqa: BLE001
            if not isolate:
                raise
            sps = [exc] * len(members)
        for i, sp in zip(members, sps):
            out[i] = sp
    return out


def _stacked(blocks: list[_Block]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p, v, s_given of every row in the stacked layout: egos, then the neighbours."""
    reqs = [b.req for b in blocks]
    nbs = [nb for r in reqs for nb in r.neighbours]

    def rows(ego, heard):
        # one flat list of floats: numpy builds from it twice as fast as from rows
        flat = list(chain.from_iterable(ego))
        flat += chain.from_iterable(heard)
        return np.array(flat, float).reshape(-1, 3)
    return (rows([np.asarray(r.p_enu_m, float).tolist() for r in reqs],
                 [nb.p_enu_m for nb in nbs]),
            rows([np.asarray(r.v_enu_mps, float).tolist() for r in reqs],
                 [nb.v_enu_mps for nb in nbs]),
            rows([_NAN3] * len(reqs), [nb.s_mps for nb in nbs]))


def _block_centroids(p: np.ndarray, nb: int, ks: np.ndarray, n_swarm: int) -> np.ndarray:
    """(n,3) each row's block's :func:`heard_centroid` (its ego and its heard rows, in
    the agent's own order: the same sum as the agent's own step)."""
    out = np.empty_like(p)
    e0 = nb
    for b in range(nb):
        k = int(ks[b])
        rows = np.concatenate([p[b:b + 1], p[e0:e0 + k]])
        cen = heard_centroid(rows, n_swarm)
        out[b] = cen[0]
        out[e0:e0 + k] = cen[1:]
        e0 += k
    return out


def _group_step(blocks: list[_Block]) -> list[AgentSetpoint]:
    nb = len(blocks)
    first = blocks[0]
    c0 = first.req.controller
    cs = [b.req.controller for b in blocks]
    ks = np.array([len(b.ids) - 1 for b in blocks], np.intp)
    n = nb + int(ks.sum())
    p, v, s_given = _stacked(blocks)
    h = np.zeros((n, 3))
    h[:nb] = [b.h0 for b in blocks]
    own_drag = np.array([c.drag_nspm for c in cs], float)
    drag = np.concatenate([own_drag, np.repeat(own_drag, ks, axis=0)])
    own_mass = np.array([c.mass_kg for c in cs], float)
    mass = np.concatenate([own_mass, np.repeat(own_mass, ks)])
    pairs_i = np.repeat(np.arange(nb, dtype=np.intp), ks)
    pairs_j = np.arange(nb, n, dtype=np.intp)
    terms = [b.terms for b in blocks]
    desired = np.concatenate([t[0] for t in terms])
    attract = np.concatenate([t[1] for t in terms])
    comm = None if terms[0][2] is None else np.concatenate([t[2] for t in terms])
    obs_p, obs_v, ref = first.obs_p, first.obs_v, first.ref
    dt_s = first.req.dt_s
    if ref is None:
        res = control_step(p, v, h, obs_p, obs_v, pairs_i, pairs_j, desired, attract, drag,
                           dt_s, c0.gains, c0.geometry, s_override=s_given, comm_radius_m=comm)
    else:
        slots = None
        if c0._slots:
            slots = np.array([c._slots[b.ids[0]] for c, b in zip(cs, blocks)]
                             + [c._slots[i] for c, b in zip(cs, blocks) for i in b.ids[1:]],
                             float).reshape(-1, 3)
        hs = np.full((n, 3), np.nan)
        for b, c in enumerate(cs):
            if c._h_slot is not None:
                hs[b] = c._h_slot
        params = c0.mission_params
        centroid = None
        if params.anchor_gain_n_per_m > 0 and slots is None:
            centroid = _block_centroids(p, nb, ks, len(c0.cfg.vehicles))
        home = None
        if params.band is not None:    # each block's rows measure it from its ego's home
            home = np.concatenate([[b.req.home_z_m for b in blocks],
                                   np.repeat([b.req.home_z_m for b in blocks], ks)])
        res, hs_next = moving_frame_step(p, v, h, hs, obs_p, obs_v, pairs_i, pairs_j, desired,
                                         attract, drag, mass, dt_s, c0.gains, c0.geometry, ref,
                                         slots, params, s_override=s_given,
                                         comm_radius_m=comm, centroid_enu_m=centroid,
                                         home_z_m=home)
        for b, c in enumerate(cs):
            c._h_slot = hs_next[b].copy()
    u_all = res.u_n
    h_next = res.h_next_mps
    f_dist = None
    for b, blk in enumerate(blocks):
        c, req = cs[b], blk.req
        if req.t_s is None:
            c.mission_time_s += dt_s
        c._h = h_next[b].copy()
        if c.observer_on:       # each agent's own estimate (item 32), as in its own step
            comp = c._observe(v[b], req.t_s, dt_s)
            if comp.any():
                if u_all is res.u_n:
                    u_all = u_all.copy()
                u_all[b] += comp
                if f_dist is None:
                    f_dist = np.zeros((n, 3))
                f_dist[b] = -comp
        if len(req.lost_ids):
            geo = c.geometry
            sep = geo.min_separation_m if c.safety is None else c.safety.separation_m
            speed = c.cfg.mission.rejoin_speed_mps
            stop = [rejoin_stop_m(c.desired_m(j), c.comm_radius_to(j), sep, speed)
                    for j in req.lost_ids]
            if u_all is res.u_n:
                u_all = u_all.copy()
            u_all[b] += rejoin_force(p[b], v[b], req.lost_p_enu_m, stop, c.mass_kg, speed)
    own_brake = np.array([t[3][:, 0] for t in terms]).T
    own_env = np.array([c._envelope for c in cs], float)
    if c0._model.safety is not None:
        brake = np.concatenate([own_brake] + [t[3][:, 1:] for t in terms], axis=1)
        env = np.ascontiguousarray(np.concatenate([own_env, np.repeat(own_env, ks, axis=0)]).T)
        floor = np.full(n, np.nan)
        floor[:nb] = [b.req.floor_z_m for b in blocks]
        ceiling = np.full(n, np.nan)
        ceiling[:nb] = [b.req.ceiling_z_m for b in blocks]
        safe = safety_filter(p, v, u_all, pairs_i, pairs_j, attract, obs_p, obs_v, floor, mass,
                             drag, env[0], env[1], env[2], c0._safety_for(ref),
                             n_solve=nb, brake_mps2=brake, comm_radius_m=comm,
                             lookahead_s=np.array([c.lookahead_s for c in cs], float),
                             ceiling_z_m=ceiling, disturbance_n=f_dist)
    else:       # the paper's law alone: the egos' floor and ceiling rows only (item 38)
        env = np.ascontiguousarray(own_env.T)
        safe = floor_ceiling_filter(p[:nb], v[:nb], u_all[:nb],
                                    np.array([b.req.floor_z_m for b in blocks], float),
                                    mass[:nb], drag[:nb], env[0], env[1], env[2],
                                    c0.hold_safety, own_brake,
                                    np.array([c.lookahead_s for c in cs], float),
                                    np.array([b.req.ceiling_z_m for b in blocks], float))
    m = obs_p.shape[0]
    u_nom = safe.u_n[:nb]
    yaw = np.array([c._yaw_step(dt_s) for c in cs], float)
    own_mass = mass[:nb]
    if c0._limits is not None:
        lim = np.array([c._limits for c in cs], float)
        thrust, euler, sat = setpoint_from_force(u_nom, own_mass, yaw,
                                                 ThrustLimits(lim[:, 0], lim[:, 1], lim[:, 2]))
    else:
        thrust, euler, sat = setpoint_from_force(u_nom, own_mass, yaw, None)
    r_des = euler_zyx_to_rot(euler)
    for b, c in enumerate(cs):
        if c.observer_on:
            t_s = blocks[b].req.t_s
            c._dob_prev = (None if t_s is None else float(t_s), v[b].copy(), sat.u_n[b].copy())
    thrust_l, sat_t, sat_a = thrust.tolist(), sat.thrust_saturated.tolist(), \
        sat.tilt_saturated.tolist()
    safe_on = safe.active[:nb].tolist()
    infeasible = safe.infeasible[:nb].tolist()
    floor_margin = safe.floor_margin_m[:nb].tolist()
    ceiling_margin = safe.ceiling_margin_m[:nb].tolist()
    out, e0 = [], 0
    pair_active = res.field.pair_active.tolist()
    for b, blk in enumerate(blocks):
        k = int(ks[b])
        linked = tuple(i for i, a in zip(blk.ids[1:], pair_active[e0:e0 + k]) if a)
        e0 += k
        active_obs = ()
        if m:
            grad = res.field.obstacle_grad_n[b]
            active_obs = tuple(o.obstacle_id for o, bo, g in zip(
                blk.req.obstacles, res.field.obstacle_active[b], grad)
                if bo and (g[0] or g[1] or g[2]))
        out.append(AgentSetpoint(sat.u_n[b], res.s_mps[b], thrust_l[b], euler[b], r_des[b],
                                 sat_t[b], sat_a[b], linked, active_obs, bool(safe_on[b]),
                                 int(infeasible[b]), float(floor_margin[b]),
                                 float(ceiling_margin[b])))
    return out


class FleetStepper:
    """Gathers the formation steps of a process's agents into one ``batched_step``.

    ``join()`` when an agent's formation loop starts, ``leave()`` when it ends; while
    joined it calls ``await step(StepRequest(...))`` instead of ``controller.step``.
    A batch runs as soon as every joined agent has handed over its request, or
    ``max_wait_s`` of wall time after the first one came (then with those there).
    An exception in one agent's part of the batch is raised to that agent alone
    (``batched_step(isolate=True)``): the others get their setpoints and fly on.
    """

    def __init__(self, max_wait_s: float = 0.002) -> None:
        self.max_wait_s = float(max_wait_s)
        self.members = 0
        self._pending: list[tuple[StepRequest, asyncio.Future]] = []
        self._timer: asyncio.TimerHandle | None = None
        self.batches = 0            # kernel batches run
        self.stepped = 0            # agent steps answered
        self.timeouts = 0           # batches run on the wall-time bound

    def join(self) -> None:
        self.members += 1

    def leave(self) -> None:
        self.members = max(self.members - 1, 0)
        if self._pending and len(self._pending) >= self.members:
            self._flush()

    async def step(self, req: StepRequest) -> AgentSetpoint:
        loop = asyncio.get_running_loop()
        fut = loop.create_future()
        self._pending.append((req, fut))
        if len(self._pending) >= self.members:
            self._flush()
        elif self._timer is None:
            self._timer = loop.call_later(self.max_wait_s, self._on_timer)
        return await fut

    def _on_timer(self) -> None:
        self._timer = None
        if self._pending:
            self.timeouts += 1
            self._flush()

    def _flush(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        pending, self._pending = self._pending, []
        live = [(r, f) for r, f in pending if not f.done()]
        if not live:
            return
        sps = batched_step([r for r, _ in live], isolate=True)
        self.batches += 1
        self.stepped += len(live)
        for (_, f), sp in zip(live, sps):
            if isinstance(sp, Exception):
                f.set_exception(sp)      # that agent's fault ends that agent only
            else:
                f.set_result(sp)
