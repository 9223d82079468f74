"""Formation missions flown in `swarmctl sim` (6-DOF, actuator limits, safety layer): the ring
of configs/ring10.yaml on a shorter route with one turn and an obstacle crossing it."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from swarmctl import config, sim
from swarmctl.domain.mission import plan

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def flown():
    tree = yaml.safe_load((ROOT / "configs" / "ring10.yaml").read_text())
    tree["mission"]["route"] = {"waypoints_enu_m": [[150.0, 0.0, 30.0], [150.0, 90.0, 30.0]],
                                "speed_mps": 6.0, "start_s": 8.0}
    tree["obstacles"] = [{"id": "north", "path": {"type": "constant",
                                                  "start_enu_m": [90.0, -90.0, 30.0],
                                                  "velocity_enu_mps": [0.0, 3.0, 0.0]}}]
    tree["sim"]["duration_s"] = 62.0
    cfg = config.from_tree(tree, "ring10-short")
    return cfg, sim.run(cfg)


def test_ring_flies_its_route_level_without_losing_an_edge(flown):
    """Theorem 1 in the moving frame: no initial edge reaches Delta, no pair comes within
    delta, no obstacle within delta_o; the centroid follows r(t) within 5 m after 20 s and
    rests on the goal within 1 m; plane horizontal holds every vehicle within 0.5 m of r_z
    once formed (after 10 s)."""
    cfg, rec = flown
    m = plan(cfg)
    t, p, o = rec.t_s, rec.p_enu_m, rec.obstacle_p_enu_m
    n = p.shape[1]
    i, j = np.triu_indices(n, 1)
    d = np.linalg.norm(p[:, i] - p[:, j], axis=2)
    p0 = cfg.start_positions()
    edge = np.linalg.norm(p0[i] - p0[j], axis=1) < cfg.geometry.comm_radius_m - cfg.geometry.eps_m
    assert edge.sum() == 20                                  # 10 sides + 10 second neighbours
    assert d[:, edge].max() < cfg.geometry.comm_radius_m
    assert d.min() > cfg.geometry.min_separation_m
    assert np.linalg.norm(p[:, :, None] - o[:, None], axis=3).min() > \
        cfg.geometry.obstacle_min_separation_m
    ref = np.array([m.reference(x)[0] for x in t])
    err = np.linalg.norm(p.mean(axis=1) - ref, axis=1)
    assert err[t >= 20].max() < 5.0
    goal = np.array([150.0, 90.0, 30.0])
    assert np.linalg.norm(p[-1].mean(axis=0) - goal) < 1.0
    assert m.route.end_s < t[-1] - 3.0                       # the route did end in the run
    assert np.abs(p[t >= 10, :, 2] - ref[t >= 10, None, 2]).max() < 0.5
    # the obstacle came through the ring: it did make vehicles dodge
    assert np.linalg.norm(p[:, :, None] - o[:, None], axis=3).min() < cfg.geometry.obstacle_active_m


def test_each_agent_computes_the_centralised_moving_frame_step():
    """One implementation: an agent that hears every neighbour computes, from the same
    config and mission clock, the same r(t) and the same u as `swarmctl sim` does for it
    (moving frame, slot term, altitude law, safety layer, saturation)."""
    from swarmctl.agent.controller import AgentController, HeardNeighbour, HeardObstacle
    from swarmctl.control.reference import moving_frame_step
    from swarmctl.control.thrust import setpoint_from_force
    from swarmctl.domain.model import build_model, pair_terms, safe_u

    cfg = config.load(ROOT / "configs" / "ring10.yaml")
    model, m = build_model(cfg), plan(cfg)
    rng = np.random.default_rng(5)
    t = 40.0                                                  # on the first leg, cruising
    ref = m.reference(t)
    p = ref[0] + m.slots_enu_m + rng.normal(0, 1.0, (10, 3))
    v = ref[1] + rng.normal(0, 0.5, (10, 3))
    obs_p, obs_v = np.array([[ref[0][0] + 20.0, 0.0, 30.0]]), np.array([[0.0, 3.0, 0.0]])
    i, j, desired, attract = pair_terms(cfg, model, p)
    af = model.airframe
    out, _ = moving_frame_step(p, v, None, None, obs_p, obs_v, i, j, desired, attract,
                               af.drag_nspm, af.mass_kg, 0.02, model.gains, model.geom, ref,
                               m.slots_enu_m, m.params)
    u_safe = safe_u(model, p, v, out.u_n, i, j, attract, obs_p, obs_v)
    _, _, sat = setpoint_from_force(u_safe, af.mass_kg, model.yaw_rad, model.limits)
    ids = cfg.vehicle_ids
    for k in (0, 3, 7):
        agent = AgentController(cfg, ids[k])
        agent.mission_time_s = t
        heard = [q for q in range(10) if q != k
                 and np.linalg.norm(p[q] - p[k]) < cfg.geometry.comm_radius_m]
        nbs = [HeardNeighbour(ids[q], p[q], v[q], out.s_mps[q]) for q in heard]
        sp = agent.step(p[k], v[k], nbs, [HeardObstacle("o", obs_p[0], obs_v[0])], 0.02,
                        floor_z_m=float(model.floor_z_m[k]))
        assert np.allclose(sp.s_mps, out.s_mps[k], atol=1e-9)
        assert np.allclose(sp.u_n, sat.u_n[k], atol=1e-9)
        assert agent.mission_time_s == pytest.approx(t + 0.02)


def test_operator_route_commands_build_the_same_reference_in_every_agent():
    """`formation goto` on two agents of one swarm gives the same r(t) (from the reference
    in force, not from each vehicle's own view); a speed above the safety layer's limit is
    refused with the reason, a new route while the reference moves replaces it from its
    state then; a preset whose edges are not initial edges is refused."""
    from swarmctl.agent.controller import AgentController
    from swarmctl.agent.missions import plan_reference
    from swarmctl.agent.reconfigure import FormationError, plan

    cfg = config.load(ROOT / "configs" / "ring10.yaml")
    a, b = AgentController(cfg, 1), AgentController(cfg, 6)
    for ctl in (a, b):
        ctl.mission_time_s = 300.0                     # the config's route has ended
    ra = plan_reference(cfg, a, "formation_goto", {"goal_m": [700.0, 400.0, 30.0]}, 1.0)
    rb = plan_reference(cfg, b, "formation_goto", {"goal_m": [700.0, 400.0, 30.0],
                                                   "from_m": [0.0, 0.0, 0.0]}, 1.0)
    assert ra.start_enu_m == pytest.approx((700.0, 300.0, 30.0))   # where the route ended
    for t in (301.0, 310.0, 330.0):
        assert ra.state(t)[0] == pytest.approx(rb.state(t)[0])
    assert ra.state(400.0)[0] == pytest.approx([700.0, 400.0, 30.0])
    with pytest.raises(FormationError, match="exceeds"):
        plan_reference(cfg, a, "formation_goto", {"goal_m": [0.0, 0.0, 30.0], "speed_mps": 40.0}, 1.0)
    a.reference = ra
    # while r(t) moves a new command replaces it at its start: braked from r'(t0) to rest
    # (no step in r or r'), then 5 s at 1 m/s east from where the brake ends
    rv = plan_reference(cfg, a, "formation_velocity", {"velocity_mps": [1.0, 0.0, 0.0],
                                                       "duration_s": 5.0}, 10.0)
    r0, v0, _ = ra.state(310.0)
    assert np.linalg.norm(v0) > 1.0
    assert rv.state(310.0)[0] == pytest.approx(r0) and rv.state(310.0)[1] == pytest.approx(v0)
    assert rv.state(rv.end_s + 1.0)[0] == pytest.approx(rv.stop_enu_m + [5.0, 0.0, 0.0])
    with pytest.raises(FormationError, match="initial edge"):
        plan(cfg, 1, {"preset": {"type": "line", "spacing_m": 20.0}}, 0.0,
             {v: 22.0 for v in cfg.vehicle_ids if v != 1}, a.slots)
    sched, _ = plan(cfg, 1, {"preset": {"type": "ring", "spacing_m": 24.0}, "duration_s": 10.0},
                    0.0, {v: 22.0 for v in cfg.vehicle_ids if v != 1}, a.slots)
    assert sched.to_m[2] == pytest.approx(24.0)
    assert np.linalg.norm(sched.slots_at(11.0)[1]) == pytest.approx(24.0 / (2 * np.sin(np.pi / 10)))


def test_report_follows_the_mission(flown, tmp_path):
    """The recording carries r(t): the summary's mission block reports the centroid's
    tracking error and the altitude error of level flight from it (the same numbers as
    computed from the positions), the npz keeps it, and the report draws the mission figure."""
    from swarmctl.report.figures import fig_mission
    from swarmctl.report.recording import Recording
    from swarmctl.report.report_md import render_report
    from swarmctl.report.summary import summarize

    cfg, rec = flown
    summary = summarize(rec)
    m = summary["mission"]
    err = np.linalg.norm(rec.p_enu_m.mean(axis=1) - rec.reference_p_enu_m, axis=1)
    assert m["tracking_error_max_m"] == pytest.approx(err[rec.t_s >= 20].max())
    assert m["tracking_error_final_m"] == pytest.approx(err[-1])
    assert m["route_flown_m"] == pytest.approx(plan(cfg).route.length_m, rel=1e-3)
    assert m["altitude_error_max_m"] < 0.5
    back = Recording.load_npz(rec.save_npz(tmp_path / "r.npz"))
    assert np.array_equal(back.reference_p_enu_m, rec.reference_p_enu_m) and back.reference_level
    import dataclasses
    stopped = dataclasses.replace(rec, events=[{"t_s": 30.0, "kind": "command", "text":
                                                "vehicle 1: stop {} from operator [x] accepted: ..."}])
    m_stop = summarize(stopped)["mission"]                  # judged up to the accepted stop
    assert m_stop["until_s"] < 30.0
    assert m_stop["tracking_error_final_m"] == pytest.approx(err[rec.t_s < 30.0][-1])
    fig = fig_mission(rec)
    assert fig is not None and len(fig.axes) == 4          # route, error (+ progress axis), altitude
    assert "## Mission (virtual leader)" in render_report(summary, [], tmp_path)


def test_stop_levels_a_3d_formation_before_landing():
    """`stop` on a 3-D formation first flies the level-flight law at the altitude the CLI
    sends (the reported mean): a vehicle alone at rest 2 m above it is pulled down by
    m w^2 2 m = 1 N (without the level law it hovers, u = 0), and the landing waits until
    it and every neighbour it hears are within 0.5 m of that altitude."""
    from swarmctl.agent.commands import level_reached
    from swarmctl.agent.controller import AgentController

    cfg = config.load(ROOT / "configs" / "paper-6dof.yaml")
    ctl = AgentController(cfg, 1)
    p = np.array([0.0, 0.0, 12.0])
    free = ctl.step(p, np.zeros(3), [], [], 0.02)
    assert free.u_n == pytest.approx(np.zeros(3), abs=1e-9)
    ctl.reset()
    ctl.level_z_m = 10.0
    assert ctl.mission_params.level
    lev = ctl.step(p, np.zeros(3), [], [], 0.02)
    assert lev.u_n == pytest.approx([0.0, 0.0, -0.5 * 1.0 ** 2 * 2.0], abs=1e-9)
    assert level_reached(10.3, [9.8, 10.45], 10.0)
    assert not level_reached(10.3, [9.8, 10.6], 10.0)


def test_the_level_waits_for_the_neighbours_in_formation_only():
    """A neighbour on hold or landing (flags without FLAG_READY: an adopted vehicle the
    same `stop` is landing) is not waited for: with it a PX4 `stop` leveled for the whole
    90 s timeout while it descended, and the swarm was still in the air 120 s later."""
    from types import SimpleNamespace as NS

    from swarmctl.agent.commands import level_reached, leveling_heights
    from swarmctl.bus.codec import FLAG_AIRBORNE, FLAG_ARMED, FLAG_READY

    def heard(z, flags):
        return NS(state=NS(position_enu_m=(0.0, 0.0, z), flags=flags))
    flying = heard(10.2, FLAG_READY | FLAG_ARMED | FLAG_AIRBORNE)
    landing = heard(-12.0, FLAG_ARMED | FLAG_AIRBORNE)
    assert leveling_heights([flying, landing]) == [10.2]
    assert level_reached(10.1, leveling_heights([flying, landing]), 10.0)
    assert not level_reached(10.1, [h.state.position_enu_m[2] for h in (flying, landing)], 10.0)


def test_stop_levels_only_a_stacked_formation():
    """The CLI asks for the level layout when two vehicles are within 2 delta horizontally
    (landing straight down would bring them within delta), at the mean reported altitude;
    a formation spread out horizontally lands where it is."""
    from swarmctl.cli.operator import stop_level_z

    stacked = [(0.0, 0.0, 10.0), (3.0, 4.0, 16.0), (40.0, 0.0, 13.0)]   # 5 m apart horizontally
    assert stop_level_z(stacked, 5.0) == pytest.approx(13.0)
    spread = [(0.0, 0.0, 10.0), (18.0, 0.0, 30.0), (0.0, 25.0, -5.0)]
    assert stop_level_z(spread, 5.0) is None
    assert stop_level_z(spread, 5.0, force=True) == pytest.approx(35.0 / 3)
    assert stop_level_z(stacked, None) is None


def test_new_distances_without_a_layout_stop_the_slot_pull():
    """`formation set --distance` on a shape's swarm: the old slots would pull against the new
    d_ij, so the schedule drops them at its start; `--shape` offsets become the new slots
    (centred), blended like the d_ij."""
    from swarmctl.agent.controller import AgentController
    from swarmctl.agent.reconfigure import plan

    cfg = config.load(ROOT / "configs" / "ring10.yaml")
    a = AgentController(cfg, 1)
    current = {v: 22.0 for v in cfg.vehicle_ids if v != 1}
    sched, _ = plan(cfg, 1, {"distance_m": 30.0, "duration_s": 5.0}, 0.0, current, a.slots)
    assert sched.drop_slots and sched.slots_to is None
    offs = {str(v): list(m) for v, m in zip(cfg.vehicle_ids, 1.1 * np.asarray(plan_offsets(cfg)))}
    sched, _ = plan(cfg, 1, {"shape": offs, "duration_s": 5.0}, 0.0, current, a.slots)
    assert not sched.drop_slots
    assert sched.slots_at(10.0)[1] == pytest.approx(1.1 * np.asarray(plan_offsets(cfg))[0])


def plan_offsets(cfg):
    return plan(cfg).slots_enu_m
