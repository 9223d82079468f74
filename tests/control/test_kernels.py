"""The fused point-mass loop of swarmctl.sim vs stepping the public functions one at a time.

``sim.run`` runs the point-mass model in one numba kernel per block of steps
(``sim._point_mass_loop``). It must be the same computation as the reference
loop written here with the public, per-step API: ``control_step`` ->
``setpoint_from_force`` -> ``step_point_mass``, with obstacle states from
``obstacle_states`` (scalar time).
"""
import numpy as np
import pytest

from sitl_bridge import dynamics
from sitl_bridge.obstacles import obstacle_states, obstacle_states_at
from swarmctl import config, sim
from swarmctl.control.position import control_step
from swarmctl.control.thrust import setpoint_from_force
from swarmctl.scenario import build_obstacles

STEPS = 400
VARIANTS = {
    "printed": [],
    "c1": ["controller.potential_shape=c1"],
    "mixed": ["controller.potential_shape=c1", "controller.inner_band=hold_max",
              "controller.w_form=proof", "controller.boundary_layer_mps=0.05",
              "controller.saturate=true"],
    "raw": ["controller.sliding_reference=raw", "controller.saturate=true"],
}


def _reference(cfg, steps, record_every):
    """The simulation loop of swarmctl.sim.run, one public call per step."""
    sw = sim.build_model(cfg)
    obstacles = build_obstacles(cfg)
    af, dt = sw.airframe, cfg.sim.dt_s
    p, v = sw.initial_p.copy(), sw.initial_v.copy()
    i, j, desired, attract = sim.pair_terms(cfg, sw, p)
    h = None
    rows = {k: [] for k in ("p", "v", "u", "thr", "eul", "o")}
    for k in range(steps + 1):
        obs_p, obs_v = obstacle_states(obstacles, k * dt)
        if h is None:
            h = control_step(p, v, np.zeros_like(p), obs_p, obs_v, i, j, desired, attract,
                             af.drag_nspm, dt, sw.gains, sw.geom).v_hat_mps.copy()
        out = control_step(p, v, h, obs_p, obs_v, i, j, desired, attract, af.drag_nspm, dt,
                           sw.gains, sw.geom)
        h = out.h_next_mps
        thrust, euler, sat = setpoint_from_force(out.u_n, af.mass_kg, sw.yaw_rad, sw.limits)
        if k % record_every == 0:
            for key, val in (("p", p), ("v", v), ("u", sat.u_n), ("thr", thrust),
                             ("eul", euler), ("o", obs_p)):
                rows[key].append(np.array(val))
        if k < steps:
            p, v = dynamics.step_point_mass(p, v, sat.u_n, af, dt)
    return {k: np.array(x) for k, x in rows.items()}


@pytest.mark.parametrize("case", ["connectivity", "comparison"])
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_fused_point_mass_loop_matches_stepping_the_public_functions(variant, case):
    cfg = config.load("configs/paper.yaml", case=case, overrides=VARIANTS[variant])
    # start the obstacle inside d_o of vehicle 1 so (7) and (11) act within the horizon
    tree_p = cfg.start_positions()[0] + np.array([9.0, 4.0, 1.0])
    obs = cfg.obstacles[0].model_copy(update={"path": cfg.obstacles[0].path.model_copy(
        update={"start_enu_m": tuple(tree_p)})})
    cfg = cfg.model_copy(update={"obstacles": [obs] + list(cfg.obstacles[1:])})
    dt = cfg.sim.dt_s
    rec = sim.run(cfg, model_name="point-mass", duration_s=STEPS * dt, record_hz=100.0)
    ref = _reference(cfg, STEPS, record_every=10)
    assert rec.p_enu_m.shape == ref["p"].shape == (STEPS // 10 + 1, 3, 3)
    # the obstacle potential is active at some point: the test exercises (7) and (11)
    assert np.linalg.norm(rec.p_enu_m[:, 0] - rec.obstacle_p_enu_m[:, 0], axis=-1).min() < 15.0
    for got, want in ((rec.p_enu_m, ref["p"]), (rec.v_enu_mps, ref["v"]), (rec.u_n, ref["u"]),
                      (rec.thrust_n, ref["thr"]), (rec.euler_des_rad, ref["eul"]),
                      (rec.obstacle_p_enu_m, ref["o"])):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_vectorised_obstacle_states_equal_the_scalar_ones():
    cfg = config.load("configs/paper.yaml")
    obstacles = build_obstacles(cfg)
    t = np.arange(0, 200.0, 0.173)
    p, v = obstacle_states_at(obstacles, t)
    for k in range(0, len(t), 37):
        ps, vs = obstacle_states(obstacles, t[k])
        np.testing.assert_array_equal(p[k], ps)
        np.testing.assert_array_equal(v[k], vs)
