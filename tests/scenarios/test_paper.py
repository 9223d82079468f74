"""The paper's Section 4 scenario in simulated time: Theorem 1's claims.

Point-mass model (3) with the printed controller, and the full 6-DOF model
within actuator limits (configs/paper-6dof.yaml). Each scenario is simulated
once per module and shared by the tests that check it.
"""
import numpy as np
import pytest

from swarmctl import config, sim
from swarmctl.report import summarize

pytestmark = pytest.mark.slow


def _run(path, case, model=None, duration=None, overrides=()):
    cfg = config.load(path, case=case, overrides=list(overrides))
    rec = sim.run(cfg, model_name=model, duration_s=duration)
    return rec, summarize(rec)


@pytest.fixture(scope="module")
def point_mass_connectivity():
    return _run("configs/paper.yaml", "connectivity")


@pytest.fixture(scope="module")
def point_mass_comparison():
    return _run("configs/paper.yaml", "comparison", duration=60.0)


@pytest.fixture(scope="module")
def six_dof_flight_gains():
    return _run("configs/paper-6dof.yaml", "connectivity")


def _assert_theorem1(rec, s, tol_final_m):
    conn = s["connectivity"]
    assert conn["lost_edges"] == []                        # (1): no initial edge lost
    assert conn["connected_throughout"]
    for key, pair in s["pairs"].items():
        assert pair["min_m"] > rec.min_separation_m, key     # (2): no pair closer than delta
        assert pair["max_m"] < rec.comm_radius_m, key
        assert abs(pair["final_m"] - 40.0) < tol_final_m, key  # (4): distances settle at d_ij
    for oid, per_vehicle in s["obstacles"].items():
        for vid, o in per_vehicle.items():
            assert o["min_m"] > rec.obstacle_min_separation_m, (oid, vid)  # (3)


def test_point_mass_with_connectivity_preservation_keeps_every_invariant(point_mass_connectivity):
    rec, s = point_mass_connectivity
    # the printed kink at d_ij leaves a chattering limit cycle a few dm wide
    _assert_theorem1(rec, s, tol_final_m=1.0)


def test_obstacle_1_meets_the_group_and_obstacle_2_never_activates(point_mass_connectivity):
    rec, s = point_mass_connectivity
    o1 = min(v["min_m"] for v in s["obstacles"]["o1"].values())
    o2 = min(v["min_m"] for v in s["obstacles"]["o2"].values())
    assert o1 < 15.0       # inside d_o: the obstacle potential acts (Figs 10-11)
    assert o2 > 15.0       # never inside d_o (Figs 12-13)


def test_comparison_potential_38_loses_an_initial_edge(point_mass_comparison):
    rec, s = point_mass_comparison
    assert len(s["connectivity"]["lost_edges"]) >= 1
    assert not s["connectivity"]["connected_throughout"]
    # it still avoids collisions (the repulsive piece is the same)
    assert all(p["min_m"] > rec.min_separation_m for p in s["pairs"].values())


def test_c1_shape_removes_the_limit_cycle():
    rec, s = _run("configs/paper.yaml", "connectivity", duration=150.0,
                  overrides=["controller.potential_shape=c1"])
    _assert_theorem1(rec, s, tol_final_m=0.01)
    assert max(s["final_speed_mps"].values()) < 0.01


def test_six_dof_within_limits_keeps_every_invariant_and_converges(six_dof_flight_gains):
    rec, s = six_dof_flight_gains
    _assert_theorem1(rec, s, tol_final_m=0.05)
    assert max(s["final_speed_mps"].values()) < 0.05
    # the envelope was actually used: tilt reached its limit at some point
    assert np.degrees(np.abs(rec.euler_rad[..., :2]).max()) > 30.0
    assert np.all(rec.thrust_n <= 2 * 0.5 * 9.81 + 1e-9)


def test_printed_shape_under_the_same_limits_loses_links_without_the_safety_layer():
    """With the printed kink and band, the saturated cascade cannot hold the formation alone;
    the safety layer between (12) and (27) keeps every initial edge."""
    printed = ["controller.potential_shape=printed", "controller.inner_band=printed"]
    rec, s = _run("configs/paper-6dof.yaml", "connectivity", duration=60.0,
                  overrides=printed + ["controller.safety.mode=paper"])
    assert len(s["connectivity"]["lost_edges"]) >= 1
    rec, s = _run("configs/paper-6dof.yaml", "connectivity", duration=60.0, overrides=printed)
    assert s["connectivity"]["lost_edges"] == []
    assert all(p["min_m"] > rec.min_separation_m for p in s["pairs"].values())


def test_six_dof_at_rest_does_not_chatter_with_the_boundary_layer():
    """At rest on the formation, sgn(s) of (12) switches +-beta every step: the attitude
    setpoint chatters ~2.5 deg peak to peak and the thrust ~0.18 N (a real airframe feels it
    as vibration). With the boundary layer (s/phi inside |s| < 5 cm/s) both are still."""
    def chatter(layer):
        rec, _ = _run("configs/paper-6dof.yaml", "connectivity", duration=150.0,
                      overrides=[f"controller.boundary_layer_mps={layer}"])
        late = rec.t_s > 120.0
        ang = np.degrees(rec.euler_des_rad[late][:, :, :2])
        thr = rec.thrust_n[late]
        return np.ptp(ang, axis=0).max(), np.ptp(thr, axis=0).max()
    ang0, thr0 = chatter(0.0)
    assert ang0 > 1.0 and thr0 > 0.05              # the sign switching, as printed
    ang, thr = chatter(0.05)
    assert ang < 0.05 and thr < 0.005
