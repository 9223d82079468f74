"""configs/mixed-fleet.yaml in `swarmctl sim`: with each pair's own Delta_ij =
min(Delta_i, Delta_j) no initial edge ever reaches its Delta_ij - eps while an obstacle
pushes the short-range pair 1-4 apart; with the one Delta of 50 m for every pair (the
per-pair array removed from the fused loop) that pair is pushed past its 35 m."""
import numpy as np
import pytest

from swarmctl import config, sim
from swarmctl.domain import model as domain_model
from swarmctl.report.summary import summarize

MIXED = "configs/mixed-fleet.yaml"
# the fused point-mass loop, and the 6-DOF path (Python steps, safety layer via safe_u)
MODELS = [("point-mass", 60.0), ("6dof", 20.0)]


def _distance(rec, a, b):
    ids = rec.vehicle_ids
    return np.linalg.norm(rec.p_enu_m[:, ids.index(a)] - rec.p_enu_m[:, ids.index(b)], axis=1)


@pytest.fixture(scope="module")
def cfg():
    return config.load(MIXED)


@pytest.mark.parametrize("model, duration_s", MODELS)
def test_every_initial_edge_stays_inside_its_own_delta(cfg, model, duration_s):
    rec = sim.run(cfg, model_name=model, duration_s=duration_s)
    ids = rec.vehicle_ids
    radii = dict(zip(ids, cfg.comm_radii_m()))
    assert rec.comm_radii_m == cfg.comm_radii_m().tolist()
    assert set(rec.initial_edges) == {(1, 2), (1, 3), (1, 4), (2, 3), (2, 5)}
    for a, b in rec.initial_edges:
        d = _distance(rec, a, b)
        assert d.max() < min(radii[a], radii[b]) - cfg.geometry.eps_m, (a, b, d.max())
    # the obstacle does push the short pair: it comes within a few metres of its 35 m
    assert _distance(rec, 1, 4).max() > 30.0
    s = summarize(rec)
    th = s["theorem1"]
    assert th["1_no_initial_edge_lost"] and th["2_no_pair_within_delta"]
    assert th["3_no_obstacle_within_delta_o"]
    assert s["connectivity"]["lost_at_m_by_edge"]["1-4"] == pytest.approx(34.9)
    assert s["connectivity"]["lost_at_m_by_edge"]["1-2"] == pytest.approx(49.9)


@pytest.mark.parametrize("model, duration_s", MODELS)
def test_with_the_one_delta_the_short_pair_exceeds_its_radius(cfg, monkeypatch, model,
                                                              duration_s):
    """The same run with the kernels' scalar Delta (no per-pair array, in the controller and
    the safety layer): the barriers of 1-4 sit at 50 m, and the obstacle pushes 1 and 4
    beyond 35 m, where their radios no longer hear each other; the report, still judging
    1-4 against its 35 m, calls the edge lost."""
    monkeypatch.setattr(sim, "pair_comm_m", lambda model, i, j: None)
    monkeypatch.setattr(domain_model, "pair_comm_m", lambda model, i, j: None)
    rec = sim.run(cfg, model_name=model, duration_s=duration_s)
    assert _distance(rec, 1, 4).max() > 35.0
    lost = {e["pair"] for e in summarize(rec)["connectivity"]["lost_edges"]}
    assert "1-4" in lost
