"""The swarm model a config defines (swarmctl/domain/model.py): the airframe arrays, the
thrust envelope, the initial graph, the safety layer's radii and each vehicle's floor and
ceiling, worked by hand from configs/paper.yaml and configs/paper-6dof.yaml (the three
vehicles of Section 4 at (-40,-30,0), (-15,-40,5), (0,-40,0): 27.4, 41.2 and 15.8 m apart)."""
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from swarmctl import config
from swarmctl.config import G_MPS2
from swarmctl.control.safety import envelope_accel_mps2
from swarmctl.domain.model import (FLOOR_MARGIN_MIN_M, _inner_gains, _laws, build_model,
                                   initial_edge_ids, pair_comm_m, pair_terms, safe_u,
                                   safety_params)

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _load(name, *overrides):
    return config.load(CONFIGS / name, overrides=list(overrides))


def test_the_6dof_airframe_arrays_and_envelope():
    """0.5 kg, T_max = 2 m g = 9.81 N, T_min = 0.05 m g = 0.24525 N, 35 deg, motor lag 20 ms
    on each of the three vehicles; saturation on: the thrust limits are the envelope."""
    m = build_model(_load("paper-6dof.yaml"))
    af = m.airframe
    assert m.n == 3 and af.n == 3
    assert np.allclose(af.mass_kg, 0.5) and np.allclose(af.inertia_kgm2, [[0.003, 0.002, 0.0025]] * 3)
    assert np.allclose(af.drag_nspm, 0.01) and np.allclose(af.att_kp, 400.0)
    assert np.allclose(af.att_kd, 40.0) and af.att_law == "pd" and af.inner_gains is None
    assert af.att_zeta1 == 0.8 and af.ground_z_m is None
    assert np.allclose(af.thrust_max_n, 2 * 0.5 * G_MPS2)
    assert np.allclose(af.thrust_tau_s, 0.02) and af.torque_max_nm is None
    for lim in (m.limits, m.envelope):
        assert np.allclose(lim.thrust_min_n, 0.05 * 0.5 * G_MPS2)
        assert np.allclose(lim.thrust_max_n, 2 * 0.5 * G_MPS2)
        assert np.allclose(lim.tilt_max_rad, math.radians(35.0))
    assert m.desired_uniform_m == 40.0 and m.yaw_rad == 0.0
    assert np.allclose(m.initial_p, [[-40, -30, 0], [-15, -40, 5], [0, -40, 0]])
    assert np.allclose(m.initial_v, [[0, 0.6, 0], [0, 0.4, 0], [0, 0.1, 0]])
    assert m.initial_v.dtype == float
    assert m.comm_radii_m is None and m.comm_max_m == 50.0


def test_the_printed_airframe_has_no_motor_lag_and_no_saturation():
    """configs/paper.yaml: motor_tau_s 0 (no lag array), saturate false (no thrust limits,
    the envelope still there for the safety layer: T_max = 10 m g)."""
    m = build_model(_load("paper.yaml"))
    assert m.airframe.thrust_tau_s is None and m.limits is None
    assert np.allclose(m.envelope.thrust_max_n, 10 * 0.5 * G_MPS2)
    assert m.safety is None                          # safety.mode: paper


def test_an_autopilot_airframe_carries_its_torque_and_gains():
    """px4-sih: torque at full command given, its gains per vehicle; motor lag 50 ms."""
    m = build_model(_load("paper-6dof.yaml", "airframe=px4-sih"))
    af = m.airframe
    assert af.att_law == "px4" and len(af.inner_gains) == 3
    assert all(g is not None for g in af.inner_gains)
    assert af.torque_max_nm.shape == (3, 3) and np.allclose(af.thrust_tau_s, 0.05)
    assert np.allclose(af.thrust_max_n, 20.0)             # 4 x SIH_T_MAX 5 N


def test_laws_are_one_name_or_one_per_vehicle():
    a, b = SimpleNamespace(att_law="px4"), SimpleNamespace(att_law="ardupilot")
    assert _laws([a, a]) == "px4" and _laws([a, b, a]) == ("px4", "ardupilot", "px4")
    g = SimpleNamespace(inner_gains=lambda: "g")
    none = SimpleNamespace(inner_gains=lambda: None)
    assert _inner_gains([none, none]) is None and _inner_gains([none, g]) == (None, "g")


def test_initial_graph_keys_are_the_pairs_within_delta():
    """All three pairs are within 50 m: keys i*N + j = 1, 2, 5; the comparison potential
    (38) keeps no edges. A start 60 m out has no edge to anyone."""
    assert build_model(_load("paper-6dof.yaml")).initial_edge_keys.tolist() == [1, 2, 5]
    keys = build_model(_load("paper-6dof.yaml", "controller.connectivity_preservation=false"))
    assert keys.initial_edge_keys.size == 0 and keys.initial_edge_keys.dtype == np.int64
    assert initial_edge_ids(_load("paper-6dof.yaml")) == [(1, 2), (1, 3), (2, 3)]


def test_initial_edge_ids_are_those_inside_the_band():
    """(6)'s band (delta + eps, Delta_ij - eps) = (5.1, 49.9) m: 49.95 m apart is no edge."""
    cfg = _load("paper-6dof.yaml", "vehicles.2.start_enu_m=[9.95,-30,0]",
                "formation.desired_m=30")
    assert initial_edge_ids(cfg) == [(1, 2), (2, 3)]


def test_floor_and_ceiling_sit_above_each_home():
    """sim.ground_z_m = -30, mission.min_height_m = 2: floor -28 m; no max_height_m: no
    ceiling (NaN). 40 m of ceiling: +10 m. An explicit ground replaces the config's."""
    m = build_model(_load("paper-6dof.yaml"))
    assert np.allclose(m.floor_z_m, -28.0) and np.all(np.isnan(m.ceiling_z_m))
    assert np.all(np.isnan(m.ceiling_or_nan_m)) and m.ceiling_or_nan_m.shape == (3,)
    m = build_model(_load("paper-6dof.yaml", "mission.max_height_m=40"))
    assert np.allclose(m.ceiling_z_m, 10.0) and np.allclose(m.ceiling_or_nan_m, 10.0)
    m = build_model(_load("paper-6dof.yaml", "mission.max_height_m=40"), ground_z_m=-5.0)
    assert np.allclose(m.floor_z_m, -3.0) and np.allclose(m.ceiling_z_m, 35.0)
    assert m.airframe.ground_z_m == -5.0
    m = build_model(_load("paper.yaml", "mission.max_height_m=40"))      # no ground
    assert np.all(np.isnan(m.floor_z_m)) and np.all(np.isnan(m.ceiling_z_m))
    assert m.floor_z_m.shape == (3,)


def test_ceiling_or_nan_of_a_model_without_ceiling_rows():
    m = build_model(_load("paper-6dof.yaml"))
    from dataclasses import replace
    assert np.all(np.isnan(replace(m, ceiling_z_m=None).ceiling_or_nan_m))
    assert replace(m, ceiling_z_m=None).ceiling_or_nan_m.shape == (3,)


def test_safety_radii_keep_eps_and_the_margin_inside_each_bound():
    """Delta - eps - margin = 50 - 0.1 - 0.3 = 49.6, delta + eps + margin = 5.4, delta_o +
    eps + margin = 5.4; obstacles heard within Delta (no obstacle_detection_m); the floor
    barrier max(0.3, 1) = 1 m up; brake = 0.7 of the envelope's accelerations."""
    cfg = _load("paper-6dof.yaml")
    env = build_model(cfg).envelope
    mass = np.full(3, 0.5)
    sp, (omni, up) = safety_params(cfg, mass, env)
    assert sp.comm_limit_m == pytest.approx(49.6) and sp.separation_m == pytest.approx(5.4)
    assert sp.obstacle_clearance_m == pytest.approx(5.4)
    assert sp.gamma_ps == 1.0 and sp.brake_fraction == 0.7 and sp.lookahead_s == 0.1
    assert sp.obstacle_range_m == 50.0 and sp.hear_range_m == 50.0
    assert sp.floor_margin_m == FLOOR_MARGIN_MIN_M == 1.0
    assert sp.fence_centre_m == (0.0, 0.0) and sp.fence_radius_m == np.inf
    o, u = envelope_accel_mps2(mass, env.thrust_min_n, env.thrust_max_n, env.tilt_max_rad)
    assert np.allclose(omni, 0.7 * o) and np.allclose(up, 0.7 * u)
    # up = (T_max cos 35 - m g) / m = 9.81 (2 cos 35 - 1)
    assert np.allclose(up, 0.7 * G_MPS2 * (2 * math.cos(math.radians(35)) - 1))


def test_safety_radii_follow_the_configs_margin_detection_range_and_fence():
    cfg = _load("paper-6dof.yaml", "controller.safety.margin_m=2", "geometry.obstacle_detection_m=30",
                "controller.safety.gamma_ps=3", "controller.safety.lookahead_s=0.3",
                "controller.safety.brake_fraction=0.5",
                "mission.fence={centre_enu_m: [-20, -35], radius_m: 80}")
    sp, _ = safety_params(cfg, np.full(3, 0.5), build_model(cfg).envelope)
    assert sp.comm_limit_m == pytest.approx(47.9) and sp.separation_m == pytest.approx(7.1)
    assert sp.obstacle_clearance_m == pytest.approx(7.1) and sp.obstacle_range_m == 30.0
    assert sp.floor_margin_m == 2.0 and sp.gamma_ps == 3.0 and sp.lookahead_s == 0.3
    assert sp.brake_fraction == 0.5
    assert sp.fence_centre_m == (-20.0, -35.0) and sp.fence_radius_m == 80.0
    assert build_model(cfg).safety == sp


def test_the_hold_layer_can_ask_for_the_barriers_in_paper_mode():
    """``mode`` replaces the config's: "cbf" gives the radii even when the config is paper."""
    cfg = _load("paper.yaml")
    env = build_model(cfg).envelope
    assert safety_params(cfg, np.full(3, 0.5), env)[0] is None
    sp, _ = safety_params(cfg, np.full(3, 0.5), env, mode="cbf")
    assert sp is not None and sp.separation_m == pytest.approx(5.4)
    assert safety_params(_load("paper-6dof.yaml"), np.full(3, 0.5), env, mode="paper")[0] is None


def test_safe_u_without_the_layer_is_the_input():
    m = build_model(_load("paper.yaml"))
    u = np.ones((3, 3))
    assert safe_u(m, m.initial_p, m.initial_v, u, [], [], [], np.zeros((0, 3)),
                  np.zeros((0, 3))) is u


def _fall(m, z_m, vz_mps):
    """Vehicle 0 at height z, moving vertically at vz."""
    p = m.initial_p.copy()
    p[0, 2] = z_m
    v = np.zeros((3, 3))
    v[0, 2] = vz_mps
    i, j, _, attract = pair_terms(_load("paper-6dof.yaml"), m, p)
    return p, v, i, j, attract


def test_safe_u_keeps_the_floor_and_the_ceiling():
    """At 0.5 m above the floor barrier (-28 + 1 m), falling at 3 m/s, the layer must push
    vehicle 0 up; 0.5 m under the ceiling barrier (10 - 1 m) climbing at 3 m/s, down."""
    m = build_model(_load("paper-6dof.yaml", "mission.max_height_m=40"))
    hover = np.zeros((3, 3))                  # u of (12): zero is hover (F = u + m g e3)
    p, v, i, j, a = _fall(m, -26.5, -3.0)
    u = safe_u(m, p, v, hover, i, j, a, np.zeros((0, 3)), np.zeros((0, 3)))
    assert u[0, 2] > hover[0, 2] + 0.5
    # a 1 N downward disturbance (the observer's m d_hat) is in the barriers' model: it
    # pushes harder (by about the 1 N, within the envelope)
    push = np.zeros((3, 3))
    push[0, 2] = -1.0
    ud = safe_u(m, p, v, hover, i, j, a, np.zeros((0, 3)), np.zeros((0, 3)), disturbance_n=push)
    assert ud[0, 2] > u[0, 2] + 0.5
    p, v, i, j, a = _fall(m, 8.5, 3.0)
    u = safe_u(m, p, v, hover, i, j, a, np.zeros((0, 3)), np.zeros((0, 3)))
    assert u[0, 2] < hover[0, 2] - 0.5


def test_safe_u_keeps_an_obstacle_off_in_3d_or_only_in_the_plane():
    """An obstacle 6 m straight above vehicle 3, coming down at 4 m/s: the 3-D barrier
    pushes the vehicle down (away); level flight's horizontal barrier sees it at 0 m
    horizontally and never moves the vehicle vertically."""
    m = build_model(_load("paper-6dof.yaml"))
    p, v = m.initial_p.copy(), np.zeros((3, 3))
    hover = np.zeros((3, 3))                  # u of (12): zero is hover (F = u + m g e3)
    i, j, _, a = pair_terms(_load("paper-6dof.yaml"), m, p)
    op, ov = np.array([p[2] + [0.0, 0.0, 6.0]]), np.array([[0.0, 0.0, -4.0]])
    u3 = safe_u(m, p, v, hover, i, j, a, op, ov)
    assert u3[2, 2] < hover[2, 2] - 0.5
    uh = safe_u(m, p, v, hover, i, j, a, op, ov, horizontal_obstacles=True)
    assert uh[2, 2] == pytest.approx(hover[2, 2], abs=1e-6)


def test_pair_comm_is_each_pairs_smaller_delta():
    """configs/mixed-fleet.yaml: 50 m for vehicles 1-3, 35 m for 4 and 5."""
    m = build_model(_load("mixed-fleet.yaml"))
    assert pair_comm_m(m, [0, 0, 3], [1, 3, 4]).tolist() == [50.0, 35.0, 35.0]
    assert m.comm_max_m == 50.0
    assert pair_comm_m(build_model(_load("paper-6dof.yaml")), [0], [1]) is None


def test_comm_max_is_the_largest_delta_i():
    """A vehicle with Delta_i = 70 m above the 50 m of geometry: candidates within 70 m."""
    from dataclasses import replace
    m = build_model(_load("mixed-fleet.yaml"))
    assert replace(m, comm_radii_m=np.array([50.0, 70.0, 35.0, 35.0, 35.0])).comm_max_m == 70.0
    assert replace(m, comm_radii_m=np.array([35.0] * 5)).comm_max_m == 50.0


def test_pair_terms_list_every_pair_with_its_branch_and_distance():
    """Three vehicles: all pairs (0,1), (0,2), (1,2), every one an initial edge (attractive
    branch) with d_ij = 40 m; the comparison potential: none attractive; a pairs entry
    overrides one pair's distance."""
    cfg = _load("paper-6dof.yaml")
    m = build_model(cfg)
    i, j, d, attract = pair_terms(cfg, m, m.initial_p)
    assert i.tolist() == [0, 0, 1] and j.tolist() == [1, 2, 2]
    assert d.tolist() == [40.0] * 3 and attract.tolist() == [True] * 3
    cfg = _load("paper-6dof.yaml", "controller.connectivity_preservation=false")
    i, j, d, attract = pair_terms(cfg, build_model(cfg), m.initial_p)
    assert attract.tolist() == [False] * 3 and attract.dtype == bool
    cfg = _load("paper-6dof.yaml", "formation.pairs={1-3: 35}")
    _, _, d, _ = pair_terms(cfg, build_model(cfg), m.initial_p)
    assert d.tolist() == [40.0, 35.0, 40.0]


def test_pair_terms_mark_only_the_initial_edges_attractive():
    """configs/mixed-fleet.yaml: 3-4 and 3-5 start 46 m apart, beyond their 35 m: candidate
    pairs (within 50 m) but on the repulsive branch; the edges are 1-2, 1-3, 1-4, 2-3, 2-5."""
    cfg = _load("mixed-fleet.yaml")
    m = build_model(cfg)
    i, j, d, attract = pair_terms(cfg, m, m.initial_p)
    edges = {(int(a), int(b)) for a, b, t in zip(i, j, attract) if t}
    assert edges == {(0, 1), (0, 2), (0, 3), (1, 2), (1, 4)}
    assert len(i) == 10                                   # all pairs of 5


def test_large_swarms_list_only_the_pairs_within_delta():
    """Beyond 64 vehicles the candidates are the pairs within the largest Delta (a grid of
    100 at its spacing: far fewer than the 4950 pairs), each nearer than Delta."""
    cfg = _load("grid100.yaml")
    m = build_model(cfg)
    i, j, d, attract = pair_terms(cfg, m, m.initial_p)
    assert 0 < len(i) < 4950
    dist = np.linalg.norm(m.initial_p[i] - m.initial_p[j], axis=1)
    assert dist.max() < m.comm_max_m
    keys = set((i.astype(np.int64) * m.n + j)[attract].tolist())
    assert keys == set(m.initial_edge_keys.tolist())


def test_gains_brake_and_attitude_constants_reach_the_model():
    """The gains of (12) with the geometry's eps, the braking accelerations of the safety
    layer, the swarm's one att_zeta1 (0.5 here), integer edge keys; one vehicle: its law."""
    cfg = _load("paper-6dof.yaml", "airframe.att_zeta1=0.5")
    m = build_model(cfg)
    assert m.gains == cfg.controller.to_gains(0.1) and m.gains.eps_m == 0.1
    _, brake = safety_params(cfg, np.full(3, 0.5), m.envelope)
    assert np.allclose(m.brake_mps2[0], brake[0]) and np.allclose(m.brake_mps2[1], brake[1])
    assert m.airframe.att_zeta1 == 0.5 and m.initial_edge_keys.dtype == np.int64
    assert _laws([SimpleNamespace(att_law="pd")]) == "pd"
    # indices that arrive as floats select the same vehicles
    mixed = build_model(_load("mixed-fleet.yaml"))
    assert pair_comm_m(mixed, np.array([0.0]), np.array([3.0])).tolist() == [35.0]


def test_pair_terms_of_a_shape_are_its_slot_distances():
    """A line at 20 m spacing: d_12 = 20, d_13 = 40, d_23 = 20 (not one uniform distance)."""
    cfg = _load("paper-6dof.yaml", "formation.shape={type: line, spacing_m: 20}",
                "formation.desired_m=null")
    m = build_model(cfg)
    _, _, d, _ = pair_terms(cfg, m, m.initial_p)
    assert d == pytest.approx([20.0, 40.0, 20.0])


def test_safe_u_brakes_each_pair_at_its_own_delta_ij():
    """configs/mixed-fleet.yaml: vehicle 4 (Delta 35 m) 34 m from vehicle 1 (50 m), on
    their initial edge, flying apart at 3 m/s: the pair's Delta_ij is 35 m, so the
    connectivity barrier pulls vehicle 4 back towards 1 (and 1 towards 4). A pair of 50 m
    vehicles (1 and 2) at the same 34 m and speed is far inside its Delta: left alone."""
    cfg = _load("mixed-fleet.yaml")
    m = build_model(cfg)
    p, v = m.initial_p.copy(), np.zeros((5, 3))
    for a, b in ((0, 3), (0, 1)):
        e = (p[b] - p[a]) / np.linalg.norm(p[b] - p[a])
        p[b] = p[a] + 34.0 * e
        v[b] = 3.0 * e
    i, j, _, attract = pair_terms(cfg, m, p)
    assert set(zip(i[attract].tolist(), j[attract].tolist())) >= {(0, 1), (0, 3)}
    u = safe_u(m, p, v, np.zeros((5, 3)), i, j, attract, np.zeros((0, 3)), np.zeros((0, 3)))
    e03 = (p[3] - p[0]) / 34.0
    assert u[3] @ e03 < -0.5 and u[0] @ e03 > 0.5
    e01 = (p[1] - p[0]) / 34.0
    assert u[1] @ e01 == pytest.approx(0.0, abs=1e-9)


def _apart(m, pairs, d_m=34.0, speed_mps=3.0):
    """The mixed fleet's start with, for each (a, b), vehicle b put d_m from a and flying
    away from it at speed_mps."""
    p, v = m.initial_p.copy(), np.zeros((m.n, 3))
    for a, b in pairs:
        e = (p[b] - p[a]) / np.linalg.norm(p[b] - p[a])
        p[b], v[b] = p[a] + d_m * e, speed_mps * e
    return p, v


def test_safe_u_keeps_only_the_initial_links():
    """Vehicle 3 (index 2, Delta 50 m) put 34 m from vehicle 4 (index 3, Delta 35 m) and
    flying away: not an initial edge of the mixed fleet, so nothing holds them together
    (the paper keeps the initial links only), while vehicle 4's own edge to vehicle 1 at
    34 m is held."""
    cfg = _load("mixed-fleet.yaml")
    m = build_model(cfg)
    p, v = _apart(m, [(0, 3)])
    p[2], v[2] = p[3] + [34.0, 0.0, 0.0], [3.0, 0.0, 0.0]     # east of vehicle 4, 42 m from 2
    i, j, _, attract = pair_terms(cfg, m, p)
    assert (2, 3) in set(zip(i.tolist(), j.tolist())) - set(zip(i[attract].tolist(),
                                                              j[attract].tolist()))
    u = safe_u(m, p, v, np.zeros((5, 3)), i, j, attract, np.zeros((0, 3)), np.zeros((0, 3)))
    e32 = (p[2] - p[3]) / 34.0
    assert u[2] @ e32 == pytest.approx(0.0, abs=1e-9)
    assert u[3] @ ((p[3] - p[0]) / 34.0) < -0.5


def test_safe_u_answers_inside_each_vehicles_own_envelope():
    """With the connectivity barrier of vehicles 1 and 4 active, a nominal 20 N up on
    vehicle 4 (a 6.87 N airframe) and 20 N down on vehicle 1: the answer's thrust
    |u + m g e3| stays within each one's thrust_max and its tilt within tilt_max (35 and
    30 degrees)."""
    cfg = _load("mixed-fleet.yaml")
    m = build_model(cfg)
    p, v = _apart(m, [(0, 3)])
    i, j, _, attract = pair_terms(cfg, m, p)
    u_nom = np.zeros((5, 3))
    u_nom[3, 2], u_nom[0, 2] = 20.0, -20.0
    u = safe_u(m, p, v, u_nom, i, j, attract, np.zeros((0, 3)), np.zeros((0, 3)))
    f = u + m.airframe.mass_kg[:, None] * G_MPS2 * np.array([0.0, 0.0, 1.0])
    thrust = np.linalg.norm(f, axis=1)
    tilt = np.arctan2(np.hypot(f[:, 0], f[:, 1]), f[:, 2])
    for k in (0, 3):
        assert thrust[k] <= m.envelope.thrust_max_n[k] + 1e-9
        assert tilt[k] <= m.envelope.tilt_max_rad[k] + 1e-9


def test_the_swarms_zeta1_is_the_paper_laws_in_a_mixed_fleet():
    """Vehicle 1 flies PX4's law (its airframe's att_zeta1 the default 0.8, unused), the
    others the finite-time law with att_zeta1 = 0.5: the swarm's zeta_1, which the
    simulator gives every finite-time vehicle, is 0.5."""
    cfg = _load("paper-6dof.yaml", "vehicles.0.airframe={preset: px4-sih}",
                "airframe.att_law=finite_time", "airframe.att_zeta1=0.5",
                "airframe.torque_max_nm=[0.5,0.5,0.2]")
    m = build_model(cfg)
    assert m.airframe.att_law == ("px4", "finite_time", "finite_time")
    assert m.airframe.att_zeta1 == 0.5
