"""A mixed fleet's agent: each vehicle judges a heard neighbour against Delta_ij =
min(own Delta_i, the neighbour's Delta_j), as the centralised simulator does."""
import numpy as np

from swarmctl import config
from swarmctl.agent.controller import AgentController, HeardNeighbour
from swarmctl.control.position import control_step
from swarmctl.control.thrust import setpoint_from_force
from swarmctl.sim import build_model, pair_comm_m, pair_terms, safe_u

MIXED = "configs/mixed-fleet.yaml"


def test_agents_equal_the_centralised_step_with_per_pair_delta():
    """Every agent hearing every other vehicle computes the centralised u (controller and
    safety layer with each pair's Delta_ij); the state puts 1-4 at 34 m, where the 35 m pair's
    barrier dominates (with the one 50 m Delta the two would differ)."""
    cfg = config.load(MIXED)
    model = build_model(cfg)
    p = cfg.start_positions().copy()
    p[3] = p[0] + 34.0 * np.array([-1.0, 1.0, 0.0]) / np.sqrt(2.0)
    rng = np.random.default_rng(5)
    v = rng.normal(0, 0.5, p.shape)
    obs = np.zeros((0, 3))
    i, j, desired, attract = pair_terms(cfg, model, p)
    comm = pair_comm_m(model, i, j)
    h0 = np.zeros_like(p)
    out = control_step(p, v, h0, obs, obs, i, j, desired, attract, model.airframe.drag_nspm, 0.02,
                       model.gains, model.geom, comm_radius_m=comm)
    one = control_step(p, v, h0, obs, obs, i, j, desired, attract, model.airframe.drag_nspm, 0.02,
                       model.gains, model.geom)
    assert np.linalg.norm(out.u_n[3] - one.u_n[3]) > 1.0       # the per-pair Delta matters here
    u_safe = safe_u(model, p, v, out.u_n, i, j, attract, obs, obs)
    _, _, sat = setpoint_from_force(u_safe, model.airframe.mass_kg, model.yaw_rad, model.limits)
    ids = cfg.vehicle_ids
    for k, vid in enumerate(ids):
        agent = AgentController(cfg, vid)
        agent.reset()
        nbs = [HeardNeighbour(ids[m], p[m], v[m], out.s_mps[m]) for m in range(len(ids)) if m != k]
        sp = agent.step(p[k], v[k], nbs, [], 0.02)
        h_first = control_step(p, v, None, obs, obs, i, j, desired, attract,
                               model.airframe.drag_nspm, 0.02, model.gains, model.geom,
                               s_override=np.where(np.arange(len(ids))[:, None] == k, np.nan,
                                                   out.s_mps), comm_radius_m=comm)
        u_c = safe_u(model, p, v, h_first.u_n, i, j, attract, obs, obs)
        _, _, sat_c = setpoint_from_force(u_c, model.airframe.mass_kg, model.yaw_rad, model.limits)
        assert np.allclose(sp.u_n, sat_c.u_n[k], atol=1e-9), vid


def test_neighbour_range_is_the_shorter_radio():
    """Vehicle 4 (35 m) to 1 (50 m): 35 m both ways; 1 to 2: 50 m. A neighbour heard at
    34.95 m is not linked by (6) for the 35 m pair (beyond Delta_ij - eps)."""
    cfg = config.load(MIXED)
    four, one = AgentController(cfg, 4), AgentController(cfg, 1)
    assert four.comm_radius_to(1) == 35.0 and one.comm_radius_to(4) == 35.0
    assert one.comm_radius_to(2) == 50.0
    far = np.array([0.0, 34.95, 0.0])
    sp = four.step(np.zeros(3), np.zeros(3), [HeardNeighbour(1, far, np.zeros(3), np.zeros(3))],
                   [], 0.02)
    assert sp.linked_ids == ()
    sp2 = one.step(np.zeros(3), np.zeros(3), [HeardNeighbour(2, far, np.zeros(3), np.zeros(3))],
                   [], 0.02)
    assert sp2.linked_ids == (2,)


def test_rejoin_stops_short_of_the_pairs_own_delta():
    """Rejoin pulls toward a lost neighbour until (Delta_ij + D_s)/2 + speed/gain (or d_ij):
    for 4 (35 m radio) lost from 1 with d_14 = 10 m that is 23.2 m, so 1's last position
    26 m away still pulls 4 toward it (with the fleet's 50 m it would stop at 30.7 m)."""
    import yaml
    with open(MIXED) as fh:
        tree = yaml.safe_load(fh)
    tree["formation"]["pairs"]["1-4"] = 10.0
    cfg = config.from_tree(tree, MIXED)
    four = AgentController(cfg, 4)
    lost_p = np.array([[26.0, 0.0, 0.0]])
    sp = four.step(np.zeros(3), np.zeros(3), [], [], 0.02, lost_ids=(1,), lost_p_enu_m=lost_p)
    assert sp.u_n[0] > 0.5 * four.mass_kg * cfg.mission.rejoin_speed_mps   # toward 1
