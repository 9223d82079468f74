"""The per-vehicle controller (with the safety layer) equals the centralised one when every
neighbour is heard."""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.controller import AgentController, HeardNeighbour, HeardObstacle
from swarmctl.control.position import control_step
from swarmctl.control.thrust import setpoint_from_force
from swarmctl.sim import build_model, pair_terms, safe_u


def test_distributed_step_equals_centralised_step():
    # the paper's law (item 32's observer and anchor: tests/scenarios/test_wind.py)
    cfg = config.load("configs/paper-6dof.yaml", overrides=["controller.disturbance_observer=false"])
    model = build_model(cfg)
    rng = np.random.default_rng(21)
    p = cfg.start_positions() + rng.normal(0, 2, (3, 3))
    v = rng.normal(0, 1, (3, 3))
    obs_p = np.array([[-20.0, -35.0, 2.0]])
    obs_v = np.array([[2.0, 0.0, 0.0]])
    i, j, desired, attract = pair_terms(cfg, model, p)
    h0 = np.zeros((3, 3))
    first = control_step(p, v, h0, obs_p, obs_v, i, j, desired, attract,
                         model.airframe.drag_nspm, 0.02, model.gains, model.geom)
    out = control_step(p, v, first.v_hat_mps, obs_p, obs_v, i, j, desired, attract,
                       model.airframe.drag_nspm, 0.02, model.gains, model.geom)
    u_safe = safe_u(model, p, v, out.u_n, i, j, attract, obs_p, obs_v)
    assert not np.allclose(u_safe, out.u_n)          # the layer acts in this state
    _, _, sat = setpoint_from_force(u_safe, model.airframe.mass_kg, model.yaw_rad, model.limits)
    for k, vid in enumerate(cfg.vehicle_ids):
        agent = AgentController(cfg, vid)
        nbs = [HeardNeighbour(cfg.vehicle_ids[m], p[m], v[m], out.s_mps[m]) for m in range(3) if m != k]
        sp = agent.step(p[k], v[k], nbs, [HeardObstacle("o", obs_p[0], obs_v[0])], 0.02)
        assert np.allclose(sp.u_n, sat.u_n[k], atol=1e-12)
        assert np.allclose(sp.s_mps, out.s_mps[k], atol=1e-12)


def test_unheard_neighbour_exerts_no_force():
    cfg = config.load("configs/paper-6dof.yaml")
    agent = AgentController(cfg, 1)
    alone = agent.step(np.zeros(3), np.zeros(3), [], [], 0.02)
    assert alone.linked_ids == ()
    assert np.allclose(alone.u_n, 0.0, atol=1e-12)  # at rest, nothing heard: hover
    assert abs(alone.thrust_n - 0.5 * 9.81) < 1e-9


def test_engaging_at_the_current_heading_turns_to_psi_d_at_the_yaw_rate_with_the_same_force():
    """A vehicle that took off facing north (ENU yaw pi/2) engages there and turns to the
    configured psi_d = 0 at controller.yaw_rate_dps, not in one step; (27) realises the same
    force vector at every heading, so the position loop does not notice the turn."""
    cfg = config.load("configs/paper-6dof.yaml")
    turning, level = AgentController(cfg, 1), AgentController(cfg, 1)
    turning.reset(np.pi / 2)
    level.reset()
    nb = [HeardNeighbour(2, (-15.0, -40.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]
    rate, dt = np.radians(cfg.controller.yaw_rate_dps), 0.02
    yaws = []
    for _ in range(int(np.pi / 2 / (rate * dt)) + 5):
        a, b = (c.step(np.array([-40.0, -30.0, 0.0]), np.zeros(3), nb, [], dt)
                for c in (turning, level))
        yaws.append(a.euler_des_rad[2])
        assert b.euler_des_rad[2] == 0.0
        assert np.allclose(a.thrust_n * a.r_des_enu_flu[:, 2], b.thrust_n * b.r_des_enu_flu[:, 2],
                           atol=1e-9)
    steps = -np.diff([np.pi / 2] + yaws)
    assert np.all(steps >= -1e-12) and np.all(steps <= rate * dt + 1e-12)
    assert yaws[0] == pytest.approx(np.pi / 2 - rate * dt) and yaws[-1] == 0.0


def test_a_goto_planned_after_a_hold_starts_at_the_mission_clock_of_now():
    """The mission clock runs on the control steps; on hold or in the hand-over back to
    formation there are none. A route planned 30 s of vehicle time after the last step
    must start 30 s later on the mission clock, not in the past (where r(t) would have
    jumped to its end: the formation raced past its goal on ArduCopter SITL)."""
    from swarmctl.agent import missions
    cfg = config.load("configs/paper-6dof.yaml")
    ctl = AgentController(cfg, 1)
    v = cfg.vehicles[0]
    ctl.step(np.array(v.start_enu_m, float), np.zeros(3), [], [], 0.02, t_s=10.0)
    stale = ctl.mission_time_s
    ctl.sync_mission_clock(40.0)
    assert ctl.mission_time_s == pytest.approx(stale + 30.0)
    route = missions.plan_reference(cfg, ctl, "formation_goto",
                                       {"goal_m": [10.0, -30.0, 0.0], "speed_mps": 4.0}, 1.0)
    assert route.spec()["t_start_s"] == pytest.approx(stale + 31.0)
    ctl.sync_mission_clock(20.0)                       # never backwards
    assert ctl.mission_time_s == pytest.approx(stale + 30.0)
    ctl.sync_mission_clock(40.05)      # a step behind (formation): every agent plans alike
    assert ctl.mission_time_s == pytest.approx(stale + 30.0)


def test_the_agents_filtered_input_is_the_barrier_qp_of_what_it_hears(barrier_qp):
    """Vehicle 1 and its initial neighbour 2 at d_ij = 40 m (the potentials pull nothing)
    but opening at 10 m/s: braking at 2 alpha = 7.6 m/s^2 takes 6.6 m of the 8.6 m left to
    R_c = 49.6 m after the lookahead, so dh/dt >= -gamma h asks vehicle 1 for its share of
    a braking (2.6 m/s^2, less than its own alpha) now. Its filtered u is the
    closest input to its nominal one (the position law on what it heard) that satisfies the
    connectivity and separation barriers and the envelope, found here from the barriers'
    physics by brute force, not by the kernel both of the agent's paths call."""
    cfg = config.load("configs/paper-6dof.yaml", overrides=["controller.disturbance_observer=false"])
    model = build_model(cfg)
    e = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
    p = np.array([[-40.0, -30.0, 0.0], [-40.0, -30.0, 0.0] + 40.0 * e, [-20.0, 0.0, 0.0]])
    v = np.array([-5.0 * e, 5.0 * e, np.zeros(3)])
    agent = AgentController(cfg, 1)
    nb = [HeardNeighbour(2, p[1], v[1], np.zeros(3))]
    sp = agent.step(p[0], v[0], nb, [], 0.02)
    # the nominal u of (12) on the pair vehicle 1 hears (the position law, not the layer)
    i, j, desired, attract = pair_terms(cfg, model, p)
    first = (i == 0) & (j == 1)
    assert attract[first].all()                         # 1-2 is an initial edge
    out = control_step(p[:2], v[:2], np.array([[np.nan] * 3, [0.0] * 3]), np.zeros((0, 3)),
                       np.zeros((0, 3)), i[first], j[first], desired[first], attract[first],
                       model.airframe.drag_nspm[:2], 0.02, model.gains, model.geom,
                       s_override=np.array([[np.nan] * 3, [0.0] * 3]))
    want, active = barrier_qp(cfg, agent.lookahead_s, p[:2], v[:2], out.u_n[0])
    assert active == (0,), active                       # the connectivity row, alone
    assert sp.safety_active and np.linalg.norm(want - out.u_n[0]) > 0.5   # it acts
    np.testing.assert_allclose(sp.u_n, want, atol=1e-5)
