"""The fleet's batched formation step gives each agent exactly the setpoint its own
`AgentController.step` gives on what it heard (block-diagonal stacking, no pair across
blocks), over several steps of controller state (filter (13), mission clock, yaw)."""
import asyncio

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.controller import AgentController, HeardNeighbour, HeardObstacle
from swarmctl.agent.fleet import FleetStepper, StepRequest, batched_step

FIELDS = ("u_n", "s_mps", "thrust_n", "euler_des_rad", "r_des_enu_flu")


def _random_frame(cfg, rng, p, v, s, obstacles):
    """Per vehicle: a random subset of the others as heard (random order), with noise."""
    ids = cfg.vehicle_ids
    reqs = []
    for k, vid in enumerate(ids):
        others = [m for m in range(len(ids)) if m != k and rng.random() < 0.7]
        rng.shuffle(others)
        nbs = [HeardNeighbour(ids[m], p[m] + rng.normal(0, 0.1, 3), v[m], s[m]) for m in others]
        obs = obstacles(k)
        lost = (ids[(k + 1) % len(ids)],) if rng.random() < 0.3 else ()
        lost_p = tuple(p[(k + 1) % len(ids)][None] + 5.0) if lost else ()
        reqs.append(dict(p_enu_m=p[k], v_enu_mps=v[k], neighbours=nbs, obstacles=obs,
                         dt_s=0.02, floor_z_m=float(p[k][2] - 3.0), lost_ids=lost,
                         lost_p_enu_m=lost_p))
    return reqs


@pytest.mark.parametrize("path,shared_obstacles", [("configs/paper-6dof.yaml", True),
                                                   ("configs/paper-6dof.yaml", False),
                                                   ("configs/grid25.yaml", True)])
def test_batched_step_equals_each_agents_own_step(path, shared_obstacles):
    cfg = config.load(path)
    rng = np.random.default_rng(7)
    ids = cfg.vehicle_ids
    own = [AgentController(cfg, vid) for vid in ids]
    fleet = [AgentController(cfg, vid) for vid in ids]
    assert own[0].safety is not None
    if path.endswith("grid25.yaml"):
        assert own[0].mission is not None          # the moving-frame path (a route)
    p = cfg.start_positions() + rng.normal(0, 2, (len(ids), 3))
    v = rng.normal(0, 1, (len(ids), 3))
    obs_all = [HeardObstacle("a", p[0] + (6.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
               HeardObstacle("b", p[-1] + (0.0, 5.0, 0.0), (0.0, -1.0, 0.0))]

    def obstacles(k):
        return obs_all if shared_obstacles else obs_all[k % 2:k % 2 + 1 + k % 3 // 2]
    groups_seen, acted, whole_swarm_heard = set(), set(), 0
    for step in range(6):
        s = rng.normal(0, 0.5, (len(ids), 3))
        frame = _random_frame(cfg, rng, p, v, s, obstacles)
        t = 3.0 + 0.02 * step
        want = [c.step(**f, t_s=t) for c, f in zip(own, frame)]
        got = batched_step([StepRequest(c, **f, t_s=t) for c, f in zip(fleet, frame)])
        for w, g in zip(want, got):
            for name in FIELDS:
                np.testing.assert_array_equal(getattr(g, name), getattr(w, name), err_msg=name)
            assert (g.linked_ids, g.obstacle_ids, g.safety_active, g.safety_infeasible,
                    g.thrust_saturated, g.tilt_saturated) == \
                   (w.linked_ids, w.obstacle_ids, w.safety_active, w.safety_infeasible,
                    w.thrust_saturated, w.tilt_saturated)
            assert g.floor_margin_m == w.floor_margin_m
        acted |= {name for w in want for name in ("safety_active", "obstacle_ids", "linked_ids")
                  if getattr(w, name)}
        groups_seen.add(len({tuple(o.obstacle_id for o in f["obstacles"]) for f in frame}))
        whole_swarm_heard += sum(len(f["neighbours"]) == len(ids) - 1 for f in frame)
        p = p + v * 0.02
    assert acted == {"safety_active", "obstacle_ids", "linked_ids"}   # every term exercised
    if not shared_obstacles:
        assert max(groups_seen) > 1                 # the grouping by obstacles was exercised
    if own[0].observer_on:
        # the disturbance observer's estimate and the centroid anchor (whole swarm heard)
        # took part: each agent's own d_hat evolves the same in the batch
        assert all(np.isfinite(c.d_hat_enu_mps2).all() for c in fleet)
        for w, g in zip(own, fleet):
            np.testing.assert_array_equal(g.d_hat_enu_mps2, w.d_hat_enu_mps2)
        if path.endswith("paper-6dof.yaml"):   # grid25 flies slots: no anchor
            assert whole_swarm_heard > 0 and own[0].mission.params.anchor_gain_n_per_m > 0


def test_stepper_batches_a_frame_once_and_bounds_a_missing_member():
    """Every joined member handing over -> one batch; a member that does not come -> the
    others are answered after max_wait_s, not held."""
    cfg = config.load("configs/paper-6dof.yaml")
    cs = [AgentController(cfg, vid) for vid in cfg.vehicle_ids]
    p = cfg.start_positions()

    def req(c, k):
        return StepRequest(c, p[k], np.zeros(3), [], [], 0.02, t_s=1.0)

    async def main():
        st = FleetStepper(max_wait_s=0.05)
        for _ in cs:
            st.join()
        await asyncio.gather(*(st.step(req(c, k)) for k, c in enumerate(cs)))
        assert (st.batches, st.stepped, st.timeouts) == (1, len(cs), 0)
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        await asyncio.gather(*(st.step(req(c, k)) for k, c in enumerate(cs[:-1])))
        assert (st.batches, st.timeouts) == (2, 1)
        assert 0.04 <= loop.time() - t0 < 1.0
        st.leave()
        await asyncio.gather(*(st.step(req(c, k)) for k, c in enumerate(cs[:-1])))
        assert (st.batches, st.timeouts) == (3, 1)
    asyncio.run(main())


def test_one_agents_fault_fails_that_agent_only_and_the_others_fly_on():
    """An exception in one agent's part of the batch (here its reference, which both its
    own step and the batch read) reaches that agent alone, as its own step would have
    raised it; the frame's other agents get the setpoints their own steps give."""
    cfg = config.load("configs/paper-6dof.yaml")
    ids = cfg.vehicle_ids
    own = [AgentController(cfg, vid) for vid in ids]
    fleet = [AgentController(cfg, vid) for vid in ids]
    p = cfg.start_positions()

    def broken(*a, **kw):
        raise ZeroDivisionError("injected")
    fleet[1].reference_state = broken

    def frame(cs):
        return [StepRequest(c, p[k], np.zeros(3),
                            [HeardNeighbour(ids[m], p[m], np.zeros(3), np.zeros(3))
                             for m in range(len(ids)) if m != k], [], 0.02, t_s=1.0)
                for k, c in enumerate(cs)]

    async def main():
        st = FleetStepper(max_wait_s=0.05)
        for _ in fleet:
            st.join()
        return await asyncio.gather(*(st.step(r) for r in frame(fleet)), return_exceptions=True)
    got = asyncio.run(main())
    assert isinstance(got[1], ZeroDivisionError)
    for k in (0, 2):
        r = frame(own)[k]
        want = own[k].step(r.p_enu_m, r.v_enu_mps, r.neighbours, r.obstacles, r.dt_s, t_s=r.t_s)
        np.testing.assert_array_equal(got[k].u_n, want.u_n)
    with pytest.raises(ZeroDivisionError):         # without isolation: raised for all
        batched_step(frame([AgentController(cfg, vid) for vid in ids[:1]] + [fleet[1]]))


def test_the_batched_step_is_the_barrier_qp_of_what_each_agent_hears(barrier_qp):
    """Both sides of the test above go through the one safety kernel, so a barrier bug
    would be on both. Here vehicles 1 and 2 hear only each other at d_ij = 40 m, opening
    at 10 m/s (the connectivity barrier brakes each, tests/agent/test_agent_controller.py):
    in one batch, each agent's u is the QP's answer written from the barriers' physics."""
    from swarmctl.control.position import control_step
    from swarmctl.sim import build_model, pair_terms
    cfg = config.load("configs/paper-6dof.yaml", overrides=["controller.disturbance_observer=false"])
    model = build_model(cfg)
    e = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
    p = np.array([[-40.0, -30.0, 0.0], [-40.0, -30.0, 0.0] + 40.0 * e, [-20.0, 0.0, 0.0]])
    v = np.array([-5.0 * e, 5.0 * e, np.zeros(3)])
    cs = [AgentController(cfg, vid) for vid in (1, 2)]
    got = batched_step([StepRequest(c, p[k], v[k], [HeardNeighbour(3 - c.vehicle_id, p[1 - k],
                                                                   v[1 - k], np.zeros(3))],
                                    [], 0.02, t_s=1.0) for k, c in enumerate(cs)])
    i, j, desired, attract = pair_terms(cfg, model, p)
    first = (i == 0) & (j == 1)
    for k in (0, 1):
        order = [k, 1 - k]                       # ego first, as each agent sees it
        out = control_step(p[order], v[order], np.array([[np.nan] * 3, [0.0] * 3]),
                           np.zeros((0, 3)), np.zeros((0, 3)), np.array([0]), np.array([1]),
                           desired[first], attract[first], model.airframe.drag_nspm[:2], 0.02,
                           model.gains, model.geom, s_override=np.array([[np.nan] * 3, [0.0] * 3]))
        want, active = barrier_qp(cfg, cs[k].lookahead_s, p[order], v[order], out.u_n[0])
        assert active == (0,) and got[k].safety_active, (k, active)
        np.testing.assert_allclose(got[k].u_n, want, atol=1e-5)
