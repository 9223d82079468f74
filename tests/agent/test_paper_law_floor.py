"""The paper's law alone (``controller.safety.mode: paper``) flown by an agent still
keeps its floor and ceiling (docs/paper-mapping.md item 38): the layer's floor and
ceiling rows filter u of (12), and nothing else of the layer does (no separation,
connectivity or obstacle row: the printed law keeps its own behaviour there). The
fleet's batched step gives the same setpoints as each agent's own step."""
import numpy as np

from swarmctl import config
from swarmctl.agent.controller import AgentController, HeardNeighbour
from swarmctl.agent.fleet import StepRequest, batched_step
from swarmctl.control.safety import envelope_accel_mps2

PAPER = "configs/paper.yaml"


def _controller(cfg, vid=1):
    c = AgentController(cfg, vid)
    assert c.safety is None           # the paper's law alone: no barrier layer
    return c


def _neighbours(cfg, p_ego, close=False):
    """The other two vehicles, one of them 4 m away (inside delta = 5 m) if ``close``."""
    out = []
    for k, vid in enumerate(cfg.vehicle_ids[1:], 1):
        p = np.asarray(cfg.start_positions()[k], float)
        if close and k == 1:
            p = np.asarray(p_ego, float) + (4.0, 0.0, 0.0)
        out.append(HeardNeighbour(vid, p, np.zeros(3), np.zeros(3)))
    return out


def test_a_vehicle_sinking_onto_its_floor_is_braked_by_the_floor_row():
    """3 m above its floor, sinking at 6 m/s: no airframe brakes that in 3 m at the
    envelope's braking acceleration, so the floor row must act (push up), and the
    vertical force it leaves is an upward brake; the same state 300 m up is unfiltered."""
    cfg = config.load(PAPER)
    p = np.array(cfg.start_positions()[0], float) + (0.0, 0.0, 30.0)
    v = np.array([0.0, 0.0, -6.0])
    low = _controller(cfg).step(p, v, _neighbours(cfg, p), [], 0.001,
                                floor_z_m=float(p[2] - 3.0))
    high = _controller(cfg).step(p, v, _neighbours(cfg, p), [], 0.001,
                                 floor_z_m=float(p[2] - 300.0))
    assert low.safety_active and not high.safety_active
    assert low.floor_margin_m == 3.0 and high.floor_margin_m == 300.0
    assert low.u_n[2] > high.u_n[2] and low.u_n[2] > 0.0    # upward: braking the descent


def test_the_ceiling_row_acts_the_same_way_from_above():
    cfg = config.load(PAPER, overrides=["mission.max_height_m=60"])
    p = np.array(cfg.start_positions()[0], float) + (0.0, 0.0, 30.0)
    v = np.array([0.0, 0.0, 6.0])
    sp = _controller(cfg).step(p, v, _neighbours(cfg, p), [], 0.001,
                               floor_z_m=float(p[2] - 40.0), ceiling_z_m=float(p[2] + 3.0))
    free = _controller(cfg).step(p, v, _neighbours(cfg, p), [], 0.001,
                                 floor_z_m=float(p[2] - 40.0))
    assert sp.safety_active and not free.safety_active
    assert sp.ceiling_margin_m == 3.0 and free.ceiling_margin_m == float("inf")
    assert sp.u_n[2] < free.u_n[2]


def test_only_the_height_rows_a_neighbour_inside_delta_is_the_laws_own_business():
    """With the floor far below, a neighbour 4 m ahead closing at 3 m/s (where the default
    layer's separation row brakes) leaves u of (12) unfiltered: the paper's law keeps its
    printed form."""
    cfg = config.load(PAPER)
    p = np.array(cfg.start_positions()[0], float) + (0.0, 0.0, 30.0)
    v = np.array([3.0, 0.0, 0.0])
    sp = _controller(cfg).step(p, v, _neighbours(cfg, p, close=True), [], 0.001,
                               floor_z_m=float(p[2] - 30.0))
    assert not sp.safety_active and sp.safety_infeasible == 0
    cbf = config.load(PAPER, overrides=["controller.safety.mode=cbf"])
    with_layer = AgentController(cbf, 1).step(p, v, _neighbours(cbf, p, close=True),
                                              [], 0.001, floor_z_m=float(p[2] - 30.0))
    assert with_layer.safety_active          # the control: the full layer would act here


def test_the_floor_row_never_asks_more_than_the_envelope_gives():
    """Even when no brake can keep the floor (0.5 m above it at 20 m/s down), the
    filtered force stays inside the envelope (thrust at most T_max), not unbounded."""
    cfg = config.load(PAPER)
    c = _controller(cfg)
    p = np.array(cfg.start_positions()[0], float) + (0.0, 0.0, 30.0)
    sp = c.step(p, np.array([0.0, 0.0, -20.0]), _neighbours(cfg, p), [], 0.001,
                floor_z_m=float(p[2] - 0.5))
    af = cfg.airframe_of(cfg.vehicles[0])
    t_max = af.thrust_max_mg * af.mass_kg * 9.81
    force = sp.u_n + (0.0, 0.0, af.mass_kg * 9.81)
    assert sp.safety_active and np.linalg.norm(force) <= t_max * (1 + 1e-6)
    _, up = envelope_accel_mps2(af.mass_kg, af.thrust_min_mg * af.mass_kg * 9.81, t_max,
                                np.radians(af.tilt_max_deg))
    assert sp.u_n[2] > 0.5 * float(up) * af.mass_kg       # a hard upward brake


def test_batched_fleet_step_equals_each_agents_own_step_in_paper_mode():
    cfg = config.load(PAPER)
    ids = cfg.vehicle_ids
    rng = np.random.default_rng(3)
    own = [_controller(cfg, vid) for vid in ids]
    fleet = [_controller(cfg, vid) for vid in ids]
    p = cfg.start_positions() + (0.0, 0.0, 20.0) + rng.normal(0, 1, (len(ids), 3))
    acted = False
    for step in range(5):
        v = rng.normal(0, 3, (len(ids), 3))
        frame = []
        for k in range(len(ids)):
            nbs = [HeardNeighbour(ids[m], p[m], v[m], rng.normal(0, 0.3, 3))
                   for m in range(len(ids)) if m != k]
            frame.append(dict(p_enu_m=p[k], v_enu_mps=v[k], neighbours=nbs, obstacles=[],
                              dt_s=0.001, floor_z_m=float(p[k][2] - rng.uniform(0.5, 20)),
                              ceiling_z_m=float(p[k][2] + rng.uniform(0.5, 20))))
        t = 1.0 + 0.001 * step
        want = [c.step(**f, t_s=t) for c, f in zip(own, frame)]
        got = batched_step([StepRequest(c, **f, t_s=t) for c, f in zip(fleet, frame)])
        for w, g in zip(want, got):
            np.testing.assert_array_equal(g.u_n, w.u_n)
            np.testing.assert_array_equal(g.euler_des_rad, w.euler_des_rad)
            assert (g.thrust_n, g.safety_active, g.safety_infeasible, g.floor_margin_m,
                    g.ceiling_margin_m) == (w.thrust_n, w.safety_active, w.safety_infeasible,
                                            w.floor_margin_m, w.ceiling_margin_m)
            acted |= w.safety_active
    assert acted                             # the height rows were exercised
