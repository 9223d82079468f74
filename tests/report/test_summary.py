"""summarize(): analytic answers on synthetic recordings (see conftest.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmctl.report import summarize
from swarmctl.report.summary import close_pair_candidates, episodes, pair_stats

from .conftest import DELTA_M, DT_S, EPS_M, make_recording, regroup_x_m


def _brute_pair_d(rec, i, j):
    a, b = rec.index_of(i), rec.index_of(j)
    return np.array([np.sqrt(np.sum((rec.p_enu_m[k, a] - rec.p_enu_m[k, b]) ** 2)) for k in range(rec.t_s.size)])


def test_schema_and_required_keys(separating):
    s = summarize(separating)
    for k in ("schema", "case", "model", "sim_time_s", "wall_time_s", "real_time_factor", "params", "pairs",
              "pairs_scope", "obstacles", "connectivity", "final_speed_mps", "saturation", "violations", "events"):
        assert k in s, k
    assert s["schema"] == "swarmctl.summary/1"
    assert s["case"] == "separating" and s["model"] == "6dof"
    assert s["sim_time_s"] == pytest.approx(20.0)
    assert s["real_time_factor"] == pytest.approx(20.0 / 5.0)
    assert set(s["params"]) >= {"comm_radius_m", "min_separation_m", "obstacle_min_separation_m"}
    assert set(s["connectivity"]) >= {"initial_edges", "lost_edges", "lambda2_min", "connected_throughout"}
    assert set(s["pairs"]) == {"1-2", "1-3", "2-3"} and s["pairs_scope"] == "all"
    for v in s["pairs"].values():
        assert set(v) >= {"initial_m", "min_m", "max_m", "final_m", "desired_m"}
    json.dumps(s, allow_nan=False)  # strict JSON


def test_lost_edge_time_matches_analytic_crossing(separating):
    """||p12|| = 10 + 3t reaches Delta - eps = 49.5 at t* = 13.1667 s: lost at the first sample >= t*."""
    s = summarize(separating)
    lost = {e["pair"]: e["t_s"] for e in s["connectivity"]["lost_edges"]}
    t_star = (DELTA_M - EPS_M - 10.0) / 3.0
    assert "1-2" in lost
    assert t_star <= lost["1-2"] < t_star + DT_S + 1e-9
    # 2-3 against a brute-force reference; 1-3 never gets near Delta
    d23 = _brute_pair_d(separating, 2, 3)
    assert lost["2-3"] == pytest.approx(separating.t_s[np.argmax(d23 >= DELTA_M - EPS_M)])
    assert "1-3" not in lost
    assert [e["t_s"] for e in s["connectivity"]["lost_edges"]] == sorted(lost.values())
    assert s["theorem1"]["1_no_initial_edge_lost"] is False


def test_pair_min_max_final(separating):
    s = summarize(separating)
    p12, p13 = s["pairs"]["1-2"], s["pairs"]["1-3"]
    assert (p12["initial_m"], p12["min_m"], p12["max_m"], p12["final_m"]) == pytest.approx((10, 10, 70, 70))
    assert p13["initial_m"] == pytest.approx(np.sqrt(9 + 400))
    assert p13["max_m"] == pytest.approx(np.sqrt(9 + 400))
    assert p13["final_m"] == pytest.approx(np.sqrt(9 + 100))
    assert p13["min_m"] == pytest.approx(3.0, abs=1e-3)  # analytic min 3 m at t = 13.33 s
    assert p13["t_min_s"] == pytest.approx(40 / 3, abs=DT_S)
    d23 = _brute_pair_d(separating, 2, 3)
    assert (s["pairs"]["2-3"]["min_m"], s["pairs"]["2-3"]["max_m"]) == pytest.approx((d23.min(), d23.max()))
    assert p12["desired_m"] == 40.0 and p13["desired_m"] == 40.0      # the design's d_ij
    # Theorem 1 (4) against it: 1-2 ends at 70 m, 30 m off (the largest error: p13 ends at
    # sqrt(109) = 10.44 m, 29.56 m off; p23 at sqrt(67^2 + 10^2) = 67.74 m, 27.74 m off)
    th = s["theorem1"]
    assert th["4_formation_converged"] is False
    assert th["final_abs_err_max_m"] == pytest.approx(30.0)
    assert th["final_rel_err_max"] == pytest.approx(30.0 / 40.0)


def test_separation_violation_episode(separating):
    """||p13|| <= delta = 5 m for t in [10.667, 16] s: one episode, onset within one sample."""
    s = summarize(separating)
    sep = s["violations"]["separation"]
    assert [e["pair"] for e in sep] == ["1-3"]
    assert 32 / 3 <= sep[0]["t_s"] < 32 / 3 + DT_S
    assert sep[0]["t_end_s"] == pytest.approx(16.0, abs=DT_S)
    assert sep[0]["distance_m"] == pytest.approx(3.0, abs=1e-3)
    assert s["theorem1"]["2_no_pair_within_delta"] is False


def test_connectivity_lambda2(separating, obstacle_pass):
    s = summarize(separating)
    assert s["connectivity"]["initial_edges"] == ["1-2", "1-3", "2-3"]
    assert s["connectivity"]["lambda2_min"] == pytest.approx(separating.lambda2.min())
    assert s["connectivity"]["lambda2_min"] == pytest.approx(0.0, abs=1e-9)
    assert s["connectivity"]["connected_throughout"] is False
    s2 = summarize(obstacle_pass)
    assert s2["connectivity"]["lost_edges"] == []
    assert s2["connectivity"]["lambda2_min"] == pytest.approx(3.0)  # complete graph K3
    assert s2["connectivity"]["connected_throughout"] is True


def test_a_link_lost_and_regained_is_not_connected_throughout(regrouping):
    """lambda2 drops to 0 and recovers: "connected throughout" and "no initial edge lost"
    are verdicts on the whole run, so both fail although the swarm ends connected, in
    formation and at rest (every other objective of Theorem 1 passes: the run fails on (1)
    alone). Each edge is lost at the first sample at or past its analytic crossing."""
    s = summarize(regrouping)
    c = s["connectivity"]
    assert c["lambda2_min"] == pytest.approx(0.0, abs=1e-9)
    assert c["lambda2_final"] == pytest.approx(3.0)           # K3 again at the end
    assert c["connected_throughout"] is False
    t = regrouping.t_s
    fine = np.linspace(0.0, 10.0, 100001)
    crossing = {"1-2": fine[np.argmax(regroup_x_m(fine) >= DELTA_M - EPS_M)],
                "2-3": fine[np.argmax(np.hypot(regroup_x_m(fine), 20.0) >= DELTA_M - EPS_M)]}
    lost = {e["pair"]: e["t_s"] for e in c["lost_edges"]}
    assert sorted(lost) == ["1-2", "2-3"] and [e["pair"] for e in c["lost_edges"]] == ["2-3", "1-2"]
    for pair, t_star in crossing.items():
        assert t_star - 1e-4 <= lost[pair] < t_star + DT_S, (pair, lost[pair], t_star)
        assert lost[pair] in t
    assert c["t_lambda2_min_s"] == lost["1-2"]     # disconnected once 1-2 goes too (2-3 went first)
    assert s["pairs"]["1-2"]["max_m"] == pytest.approx(60.0) and s["pairs"]["1-2"]["final_m"] == 30.0
    th = s["theorem1"]
    assert th["1_no_initial_edge_lost"] is False
    assert (th["2_no_pair_within_delta"], th["3_no_obstacle_within_delta_o"],
            th["4_formation_converged"], th["4_at_rest"]) == (True, True, True, True)
    assert th["all_passed"] is False


def test_saturation_fractions(separating):
    sat = summarize(separating)["saturation"]
    T = separating.t_s.size
    assert sat["1"] == pytest.approx({"thrust": 50 / T, "tilt": 101 / T, "any": 101 / T})
    assert sat["2"] == pytest.approx({"thrust": 0.0, "tilt": 51 / T, "any": 51 / T})
    assert sat["3"] == {"thrust": 0.0, "tilt": 0.0, "any": 0.0}


def test_obstacle_minima_and_violation(obstacle_pass):
    s = summarize(obstacle_pass)
    ob = s["obstacles"]
    assert set(ob) == {"o1", "o2"} and set(ob["o1"]) == {"1", "2", "3"}
    assert ob["o1"]["1"]["min_m"] == pytest.approx(7.0)
    assert ob["o1"]["1"]["t_min_s"] == pytest.approx(10.0)
    assert ob["o2"]["2"]["min_m"] == pytest.approx(3.0)
    assert ob["o1"]["3"]["min_m"] == pytest.approx(22.0) and ob["o2"]["3"]["min_m"] == pytest.approx(18.0)
    assert ob["o2"]["1"]["min_m"] == pytest.approx(33.0) and ob["o1"]["2"]["min_m"] == pytest.approx(37.0)
    viol = s["violations"]["obstacle"]
    assert [(e["obstacle"], e["vehicle"]) for e in viol] == [("o2", 2)]
    assert viol[0]["t_s"] == pytest.approx(8.0, abs=DT_S)
    assert viol[0]["t_end_s"] == pytest.approx(12.0, abs=DT_S)
    assert viol[0]["distance_m"] == pytest.approx(3.0)
    assert s["violations"]["separation"] == []
    th = s["theorem1"]
    assert th["3_no_obstacle_within_delta_o"] is False and th["2_no_pair_within_delta"] is True
    # the rigid triangle keeps its designed sides exactly; it still moves at 2 m/s
    assert th["4_formation_converged"] is True and th["final_abs_err_max_m"] == pytest.approx(0.0, abs=1e-9)
    assert th["4_at_rest"] is False
    assert s["final_speed_mps"] == pytest.approx({"1": 2.0, "2": 2.0, "3": 2.0})


def test_events_sorted_and_json(separating):
    s = summarize(separating)
    assert [e["t_s"] for e in s["events"]] == [0.0, 1.0, 12.0]
    assert s["events"][2] == {"t_s": 12.0, "kind": "alert", "text": "link degraded"}
    json.loads(json.dumps(s, allow_nan=False))


def test_nan_values_become_null(obstacle_pass):
    rec = obstacle_pass
    rec.lambda2[:] = np.nan
    rec.desired_m[:] = np.nan
    s = summarize(rec)
    assert s["connectivity"]["lambda2_min"] is None and s["connectivity"]["connected_throughout"] is False
    assert s["pairs"]["1-2"]["desired_m"] is None and s["theorem1"]["4_formation_converged"] is None
    json.dumps(s, allow_nan=False)


def test_episodes_kernel():
    m = np.array([[1, 0], [1, 1], [0, 1], [1, 1]], bool)
    assert episodes(m) == [(0, 0, 2), (0, 3, 4), (1, 1, 4)]
    assert episodes(np.zeros((0, 3), bool)) == []


def test_chunking_does_not_change_results(separating):
    ii, jj = np.triu_indices(3, 1)
    a = pair_stats(separating.p_enu_m, ii, jj, lost_at_m=49.5)
    b = pair_stats(separating.p_enu_m, ii, jj, lost_at_m=49.5, chunk_elems=7)  # 2 samples per chunk
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def _random_swarm(n, T, seed=1, spread_m=200.0):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-spread_m, spread_m, (n, 3))
    vel = rng.normal(0, 1.0, (n, 3))
    t = np.arange(T) * DT_S
    p = p0[None] + t[:, None, None] * vel[None]
    return p, np.broadcast_to(vel, p.shape).copy()


def test_large_n_scope_and_kdtree_matches_dense():
    """N=80 > 50: pairs restricted to initial edges; KD-tree separation path == dense path."""
    p, v = _random_swarm(80, 30, spread_m=40.0)
    rec = make_recording(p, v, lambda2=np.ones(30), desired_m=np.full((80, 80), 20.0))
    s = summarize(rec, dense_separation_max_n=10_000)
    s_kd = summarize(rec, dense_separation_max_n=10)
    assert s["pairs_scope"] == "initial_edges"
    assert set(s["pairs"]) == set(s["connectivity"]["initial_edges"])
    assert s["violations"]["separation"], "random swarm should contain close pairs"
    assert s["violations"] == s_kd["violations"]
    ci, cj = close_pair_candidates(rec.p_enu_m, 5.0, dense_max_n=10)
    di, dj = close_pair_candidates(rec.p_enu_m, 5.0, dense_max_n=10_000)
    assert sorted(zip(ci, cj)) == sorted(zip(di, dj))


def test_n1000_initial_edge_scope_agrees_with_all_pairs():
    """N = 1000: the default summary (initial edges, neighbour-search separation) finds
    the same separation violations as the chunked all-pairs scan. (Its speed is a bench
    goal, not a timed test.)"""
    p, v = _random_swarm(1000, 20, spread_m=150.0)
    rec = make_recording(p, v, lambda2=np.ones(20), desired_m=np.full((1000, 1000), 20.0),
                         sat_thrust=np.zeros((20, 1000), bool))
    s = summarize(rec)
    assert s["pairs_scope"] == "initial_edges" and len(s["pairs"]) == len(rec.initial_edges)
    assert len(s["saturation"]) == 1000
    assert s["violations"]["separation"], "expected a few close pairs at this density"
    dense = summarize(rec, dense_separation_max_n=2000)  # all 499500 pairs, chunked
    assert dense["violations"] == s["violations"]


def test_obstacle_chunking_matches_unchunked(obstacle_pass):
    from swarmctl.report.recording import obstacle_distances_m
    from swarmctl.report.summary import obstacle_minima

    d = obstacle_distances_m(obstacle_pass)  # (T,M,N) reference
    for chunk in (6, 10_000_000):
        mins, amin = obstacle_minima(obstacle_pass, chunk_elems=chunk)
        np.testing.assert_array_equal(mins, d.min(axis=0))
        np.testing.assert_array_equal(amin, d.argmin(axis=0))


def test_violation_column_chunking_is_exact(separating):
    from swarmctl.report.summary import _violations

    ii, jj = np.triu_indices(3, 1)
    t = separating.t_s
    dist = lambda c: np.linalg.norm(separating.p_enu_m[:, ii[c]] - separating.p_enu_m[:, jj[c]], axis=-1)  # noqa: E731
    a = _violations(t, 3, dist, 25.0, lambda k: {"k": int(k)})
    b = _violations(t, 3, dist, 25.0, lambda k: {"k": int(k)}, chunk_elems=t.size)  # one column per chunk
    assert a == b and {e["k"] for e in a} == {0, 1, 2}
