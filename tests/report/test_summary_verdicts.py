"""summarize()'s verdicts at their thresholds, on small still or hand-moved recordings.

Theorem 1's objectives and the report's other verdicts are judged with exact bounds:
lambda2 > 1e-9 at *every* finite sample ("connected throughout", not at the end),
|d_final - d_ij| <= 5 % of d_ij, |v_final| <= 0.1 m/s, heights strictly inside the
floor / ceiling until a vehicle's landing, and the mission's arrival within
max(3 m, 10 % of the route flown) of r(t) at rest. Positions are chosen so each distance
is exact in floating point (conftest: delta = 5 m, Delta = 50 m, eps = 0.5 m, dt = 0.1 s).
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from swarmctl.report import summarize
from swarmctl.report.summary import (
    close_pair_candidates,
    episodes,
    json_safe,
    landing_t_s,
    mission_stats,
    wrap_angle_rad,
    write_summary,
)

from .conftest import make_recording

T = 301                      # 0 .. 30 s at 0.1 s


def _still(xs=(0.0, 21.0), T=T, speed=0.0, **kw):
    """Vehicles at rest on the x axis at 10 m (x in ``xs``), each moving at ``speed`` along
    y only in the last sample's velocity (the position does not move)."""
    n = len(xs)
    p = np.zeros((T, n, 3))
    p[:, :, 0] = xs
    p[:, :, 2] = 10.0
    v = np.zeros((T, n, 3))
    v[-1, :, 1] = speed
    return make_recording(p, v, **kw)


def _des(d):
    return np.array([[0.0, d], [d, 0.0]])


# ---------------------------------------------------------------- connectivity

def test_connected_throughout_is_every_sample_not_the_end():
    """lambda2 = 1 everywhere but 0 in the last sample: not connected throughout (the minimum
    at the end); 0 in the first sample and 1 at the end: not either, although connected
    at the end. 1e-9 counts as disconnected, 2e-9 as connected."""
    for k, lam_k, connected in ((-1, 0.0, False), (0, 0.0, False), (150, 1e-9, False),
                                (150, 2e-9, True)):
        lam = np.ones(T)
        lam[k] = lam_k
        c = summarize(_still(lambda2=lam))["connectivity"]
        assert c["connected_throughout"] is connected, (k, lam_k)
        assert c["lambda2_min"] == lam_k
        assert c["t_lambda2_min_s"] == pytest.approx(0.1 * (k % T))
    lam = np.ones(T)
    lam[-1] = 0.0
    c = summarize(_still(lambda2=lam))["connectivity"]
    assert c["lambda2_final"] == 0.0
    lam = np.ones(T)
    lam[0] = 0.0
    assert summarize(_still(lambda2=lam))["connectivity"]["lambda2_final"] == 1.0


def test_samples_without_lambda2_are_not_judged():
    """NaN lambda2 (not computed) is skipped: ones elsewhere are connected throughout, the
    minimum taken over the finite samples; no finite sample at all is no verdict of
    connection (False) and no minimum."""
    lam = np.ones(T)
    lam[:10] = np.nan
    lam[20] = 0.5
    c = summarize(_still(lambda2=lam))["connectivity"]
    assert c["connected_throughout"] is True and c["lambda2_min"] == 0.5
    assert c["t_lambda2_min_s"] == pytest.approx(2.0)
    c = summarize(_still(lambda2=np.full(T, np.nan)))["connectivity"]
    assert c["connected_throughout"] is False and c["lambda2_min"] is None
    assert c["t_lambda2_min_s"] is None and c["lambda2_final"] is None


def test_an_edge_is_lost_at_Delta_minus_eps_and_lost_for_good():
    """1-2 at 40 m, one sample at exactly 49.5 m (= Delta - eps) at t = 10 s, then back:
    lost there, and Theorem 1 (1) fails although the link came back. 49.4 m is not lost."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 40.0
    p[100, 1, 0] = 49.5
    rec = make_recording(p, np.zeros_like(p), desired_m=_des(40.0))
    s = summarize(rec)
    assert s["connectivity"]["lost_edges"] == [{"pair": "1-2", "t_s": pytest.approx(10.0),
                                                "distance_m": 49.5}]
    assert s["theorem1"]["1_no_initial_edge_lost"] is False and s["theorem1"]["all_passed"] is False
    p[100, 1, 0] = 49.4
    s = summarize(make_recording(p, np.zeros_like(p), desired_m=_des(40.0)))
    assert s["connectivity"]["lost_edges"] == [] and s["theorem1"]["1_no_initial_edge_lost"]
    assert s["connectivity"]["lost_at_m"] == 49.5 and s["connectivity"]["lost_at_m_by_edge"] is None


def test_a_mixed_fleets_edges_are_lost_at_their_own_Delta():
    """Radios of 50 and 30 m: the 1-2 edge is lost at Delta_12 - eps = 30 - 0.5 = 29.5 m
    (at 29.6 m from t = 20 s: lost then; at 29.4 m: kept); each edge's bound is listed."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 20.0
    p[200:, 1, 0] = 29.6
    rec = dataclasses.replace(make_recording(p, np.zeros_like(p), desired_m=_des(20.0)),
                              comm_radii_m=[50.0, 30.0])
    c = summarize(rec)["connectivity"]
    assert c["lost_at_m"] == 29.5 and c["lost_at_m_by_edge"] == {"1-2": 29.5}
    assert [e["t_s"] for e in c["lost_edges"]] == [pytest.approx(20.0)]
    p[200:, 1, 0] = 29.4
    rec = dataclasses.replace(make_recording(p, np.zeros_like(p), desired_m=_des(20.0)),
                              comm_radii_m=[50.0, 30.0])
    assert summarize(rec)["connectivity"]["lost_edges"] == []
    assert summarize(rec)["params"]["comm_radius_by_vehicle"] == {"1": 50.0, "2": 30.0}


# --------------------------------------------------------- separation, obstacles

def test_a_pair_at_delta_is_a_violation_and_just_outside_is_not():
    """||p12|| <= delta = 5 m: exactly 5 m for one sample (t = 3 s) is one episode; 5.01 m
    is none."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 21.0
    p[30, 1, 0] = 5.0
    s = summarize(make_recording(p, np.zeros_like(p), desired_m=_des(21.0)))
    (e,) = s["violations"]["separation"]
    assert (e["pair"], e["distance_m"]) == ("1-2", 5.0)
    assert e["t_s"] == e["t_end_s"] == e["t_min_s"] == pytest.approx(3.0)
    assert s["theorem1"]["2_no_pair_within_delta"] is False
    p[30, 1, 0] = 5.01
    s = summarize(make_recording(p, np.zeros_like(p), desired_m=_des(21.0)))
    assert s["violations"]["separation"] == [] and s["theorem1"]["2_no_pair_within_delta"]


def test_an_obstacle_at_delta_o_is_a_violation():
    """Obstacle at x = 26 (vehicle 2 at x = 21): exactly 5 m = delta_o for the samples
    t in [1, 2] s, else 10 m away: one episode from 1 s to 2 s; 5.01 m is none."""
    rec = _still()
    o = np.tile([31.0, 0.0, 10.0], (T, 1))
    o[10:21, 0] = 26.0
    s = summarize(dataclasses.replace(rec, obstacle_ids=["o"], obstacle_p_enu_m=o[:, None, :]))
    (e,) = s["violations"]["obstacle"]
    assert (e["obstacle"], e["vehicle"], e["pair"], e["distance_m"]) == ("o", 2, "o:2", 5.0)
    assert e["t_s"] == pytest.approx(1.0) and e["t_end_s"] == pytest.approx(2.0)
    assert s["obstacles"]["o"]["2"] == {"min_m": 5.0, "t_min_s": pytest.approx(1.0)}
    assert s["theorem1"]["3_no_obstacle_within_delta_o"] is False
    o[10:21, 0] = 26.01
    s = summarize(dataclasses.replace(rec, obstacle_ids=["o"], obstacle_p_enu_m=o[:, None, :]))
    assert s["violations"]["obstacle"] == [] and s["theorem1"]["3_no_obstacle_within_delta_o"]


# ------------------------------------------------------------ Theorem 1 (4)

@pytest.mark.parametrize("desired,ok", [(20.0, True), (22.0, True), (19.9, False), (23.2, False)])
def test_the_formation_converged_within_5_percent_of_each_d_ij(desired, ok):
    """The pair ends 21 m apart: 1 m off a 20 m design is exactly 5 % (kept); 22 m: 1/22 =
    4.5 % (kept); 19.9 m: 5.5 % (not); 23.2 m: 9.5 % (not)."""
    th = summarize(_still(desired_m=_des(desired)))["theorem1"]
    assert th["4_formation_converged"] is ok
    assert th["final_abs_err_max_m"] == pytest.approx(abs(21.0 - desired))
    assert th["final_rel_err_max"] == pytest.approx(abs(21.0 - desired) / desired)
    assert th["all_passed"] is ok


def test_no_design_distance_is_no_verdict_and_does_not_fail_the_run():
    """d_ij of 0 or NaN is no design to converge to: no verdict (None), not a failure."""
    for d in (0.0, np.nan):
        th = summarize(_still(desired_m=_des(d)))["theorem1"]
        assert th["4_formation_converged"] is None and th["final_abs_err_max_m"] is None
        assert th["final_rel_err_max"] is None and th["all_passed"] is True


def test_a_tolerance_of_its_own():
    th = summarize(_still(desired_m=_des(20.0)), formation_rel_tol=0.04)["theorem1"]
    assert th["4_formation_converged"] is False and th["formation_rel_tol"] == 0.04
    th = summarize(_still(desired_m=_des(21.0), speed=0.3), rest_speed_tol_mps=0.5)["theorem1"]
    assert th["4_at_rest"] is True and th["rest_speed_tol_mps"] == 0.5


@pytest.mark.parametrize("speed,ok", [(0.0, True), (0.1, True), (0.1001, False), (np.nan, False)])
def test_at_rest_is_every_final_speed_at_most_0_1_m_s(speed, ok):
    """The last sample's speed: 0.1 m/s is at rest, 0.1001 m/s is not; an unknown (NaN)
    speed is not at rest."""
    s = summarize(_still(desired_m=_des(21.0), speed=speed))
    assert s["theorem1"]["4_at_rest"] is ok and s["theorem1"]["all_passed"] is ok
    if np.isnan(speed):
        assert s["theorem1"]["final_speed_max_mps"] is None and s["final_speed_mps"]["1"] is None
    else:
        assert s["theorem1"]["final_speed_max_mps"] == pytest.approx(speed)


def test_a_still_pair_at_its_design_passes_everything():
    s = summarize(_still(desired_m=_des(21.0)))
    th = s["theorem1"]
    assert (th["1_no_initial_edge_lost"], th["2_no_pair_within_delta"],
            th["3_no_obstacle_within_delta_o"], th["4_formation_converged"],
            th["4_at_rest"], th["all_passed"]) == (True,) * 6
    assert th["final_abs_err_max_m"] == 0.0 and s["connectivity"]["connected_throughout"]
    assert s["pairs"]["1-2"] == {"initial_m": 21.0, "min_m": 21.0, "t_min_s": 0.0,
                                 "max_m": 21.0, "final_m": 21.0, "desired_m": 21.0}


# ------------------------------------------------------------------- the run

def test_run_figures_scope_note_and_real_time_factor():
    """30 s simulated in 5 s of wall time: 6x; a wall time of 0 has no factor."""
    rec = _still()
    s = summarize(rec)
    assert (s["n_vehicles"], s["n_obstacles"], s["n_samples"]) == (2, 0, T)
    assert s["sim_time_s"] == pytest.approx(30.0) and s["real_time_factor"] == pytest.approx(6.0)
    assert s["pairs_scope_note"] == "all 1 i<j pairs (N=2 <= 50)"
    assert s["params"] == {"comm_radius_m": 50.0, "min_separation_m": 5.0,
                           "obstacle_min_separation_m": 5.0, "eps_m": 0.5,
                           "comm_radius_by_vehicle": None}
    assert summarize(dataclasses.replace(rec, wall_time_s=0.0))["real_time_factor"] is None
    small = summarize(_still(xs=(0.0, 10.0, 20.0)), max_all_pairs_n=2)
    assert small["pairs_scope"] == "initial_edges"
    assert small["pairs_scope_note"] == ("initial edges only (3 of 3 pairs; N=3 > 2); "
                                         "violations still cover all pairs")
    assert s["height"] is None and s["mission"] is None


def test_events_without_time_sort_last():
    ev = [{"t_s": None, "kind": "b", "text": "x"}, {"t_s": 2.0, "kind": "a", "text": "y"},
          {"t_s": 2.0, "kind": "0", "text": "z"}]
    got = summarize(_still(events=ev))["events"]
    assert [e["text"] for e in got] == ["z", "y", "x"]


# ------------------------------------------------------------------ heights

def _heights(rec, homes, lo=2.0, hi=None, events=()):
    return dataclasses.replace(rec, home_z_m=homes, min_height_m=lo, max_height_m=hi,
                               events=list(events))


def test_the_floor_and_ceiling_are_kept_strictly_inside():
    """Vehicles at z = 10 m. Homes at 8 m: 2 m above home = min_height_m, not kept; homes at
    7.99 m: kept. A ceiling of 2.01 m kept, of exactly 2 m not."""
    rec = _still()
    h = summarize(_heights(rec, [8.0, 7.99]))["height"]
    assert h["floor_kept"] is False
    assert h["lowest_above_home_m"]["1"] == {"min_m": 2.0, "t_min_s": 0.0}
    assert summarize(_heights(rec, [7.99, 7.99]))["height"]["floor_kept"] is True
    h = summarize(_heights(rec, [8.0, 8.0], lo=None, hi=2.01))["height"]
    assert h["floor_kept"] is None and h["ceiling_kept"] is True and h["min_height_m"] is None
    h = summarize(_heights(rec, [7.99, 8.0], lo=None, hi=2.0))["height"]
    assert h["ceiling_kept"] is False and h["max_height_m"] == 2.0
    assert h["highest_above_home_m"]["2"] == {"max_m": 2.0, "t_max_s": 0.0}


def test_heights_after_a_landing_are_not_judged():
    """Vehicle 2 drops to 1 m above home at 20 s: a floor breach, unless its landing began
    at 15 s (then judged until 15 s only); vehicle 1's landing does not excuse vehicle 2;
    a land event without a time, of another kind, or not naming a vehicle, excuses none."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 21.0
    p[:, :, 2] = 10.0
    p[200:, 1, 2] = 1.0
    rec = make_recording(p, np.zeros_like(p), desired_m=_des(21.0))
    land2 = {"t_s": 15.0, "kind": "lifecycle", "text": "vehicle 2: formation -> land (cmd)"}
    assert summarize(_heights(rec, [0.0, 0.0]))["height"]["floor_kept"] is False
    h = summarize(_heights(rec, [0.0, 0.0], events=[land2]))["height"]
    assert h["floor_kept"] is True and h["judged_until_landing_s"] == {"2": 15.0}
    assert h["lowest_above_home_m"]["2"]["min_m"] == 10.0
    land1 = {**land2, "text": "vehicle 1: formation -> land (cmd)"}
    assert summarize(_heights(rec, [0.0, 0.0], events=[land1]))["height"]["floor_kept"] is False
    for bad in ({**land2, "t_s": None}, {**land2, "kind": "alert"},
                {**land2, "text": "vehicle two: formation -> land (cmd)"},
                {**land2, "text": "vehicle 2: formation -> hold (cmd)"},
                {**land2, "text": "operator: formation -> land "}):
        assert summarize(_heights(rec, [0.0, 0.0], events=[bad]))["height"]["floor_kept"] \
            is False, bad


def test_the_first_landing_counts():
    ev = [{"t_s": 9.0, "kind": "lifecycle", "text": "vehicle 3: hold -> land (fault)"},
          {"t_s": 4.0, "kind": "lifecycle", "text": "vehicle 3: formation -> land (cmd)"},
          {"t_s": 1.0, "kind": "lifecycle", "text": "vehicle 3: takeoff -> ready"},
          {"t_s": 2.0, "kind": "lifecycle", "text": "vehicle"}]
    rec = _still(events=ev)
    assert landing_t_s(rec) == {3: 4.0}


# ------------------------------------------------------------------ mission

def _mission_rec(ref, p_centroid_x, events=(), level=False, T=T, z=None):
    """Two vehicles 10 m either side (in y) of a centroid on the x axis at ``p_centroid_x``
    (per sample); r(t) = ``ref`` (T, 3)."""
    p = np.zeros((T, 2, 3))
    p[:, 0, 0] = p[:, 1, 0] = p_centroid_x
    p[:, 0, 1], p[:, 1, 1] = -10.0, 10.0
    p[:, :, 2] = 30.0 if z is None else z
    rec = make_recording(p, np.zeros_like(p), desired_m=_des(20.0), events=list(events))
    return dataclasses.replace(rec, reference_p_enu_m=ref, reference_level=level)


def _ref_line(T=T, speed=2.0, stop_s=20.0):
    """r(t) along x at ``speed`` until ``stop_s``, then at rest (40 m flown at 2 m/s)."""
    t = np.arange(T) * 0.1
    ref = np.zeros((T, 3))
    ref[:, 0] = speed * np.minimum(t, stop_s)
    ref[:, 2] = 30.0
    return ref


def test_arrived_within_3_m_or_a_tenth_of_the_route_of_r_at_rest():
    """r(t) flies 40 m and rests on x = 40 (tolerance max(3, 4) = 4 m): a centroid ending
    at x = 36 (4 m short) arrived, at 35.9 m not. The largest error after the 20 s settle
    is the final one."""
    ref = _ref_line()
    m = mission_stats(_mission_rec(ref, np.full(T, 36.0)))
    assert m["route_flown_m"] == pytest.approx(40.0) and m["arrival_tolerance_m"] == \
        pytest.approx(4.0)
    assert m["arrived"] is True and m["tracking_error_final_m"] == pytest.approx(4.0)
    assert m["tracking_error_max_m"] == pytest.approx(4.0)
    assert m["t_tracking_error_max_s"] == pytest.approx(20.0) and m["settle_s"] == 20.0
    assert m["until_s"] == pytest.approx(30.0) and m["altitude_error_max_m"] is None
    assert "altitude_settle_s" not in m
    assert mission_stats(_mission_rec(ref, np.full(T, 35.9)))["arrived"] is False


def test_no_arrival_verdict_while_r_moves_and_no_mission_without_a_reference():
    """r(t) still moving at the last sample: arrived None. No reference: no mission block.
    A short route (1 m flown) has the 3 m floor of the tolerance."""
    ref = _ref_line(stop_s=40.0)                   # still moving at 30 s
    assert mission_stats(_mission_rec(ref, ref[:, 0]))["arrived"] is None
    assert mission_stats(_still()) is None
    short = _ref_line(speed=0.1, stop_s=10.0)       # 1 m
    m = mission_stats(_mission_rec(short, np.full(T, 1.0 - 2.99)))
    assert m["arrival_tolerance_m"] == 3.0 and m["arrived"] is True


def test_the_mission_is_judged_until_an_accepted_stop_or_land():
    """An accepted stop at 25 s: samples from 25 s on are left out (the vehicles leave r(t)
    then): judged until 24.9 s; a refused one, or another command, changes nothing; a stop
    before the first sample leaves nothing to judge."""
    ref = _ref_line()
    cx = np.full(T, 40.0)
    cx[250:] = 0.0                                  # flown away after the stop
    stop = {"t_s": 25.0, "kind": "command", "text": "vehicle 1: stop {} from op [r] accepted"}
    m = mission_stats(_mission_rec(ref, cx, [stop]))
    assert m["until_s"] == pytest.approx(24.9) and m["arrived"] is True
    assert m["tracking_error_final_m"] == pytest.approx(0.0)
    land = {**stop, "text": "vehicle 1: land {} from op [r] accepted"}
    assert mission_stats(_mission_rec(ref, cx, [land]))["until_s"] == pytest.approx(24.9)
    for other in ({**stop, "text": "vehicle 1: stop {} from op [r] refused: busy"},
                  {**stop, "text": "vehicle 1: formation {} from op [r] accepted"},
                  {**stop, "kind": "lifecycle"}):
        m = mission_stats(_mission_rec(ref, cx, [other]))
        assert m["until_s"] == pytest.approx(30.0) and m["arrived"] is False, other
    early = {**stop, "t_s": 0.0}
    assert mission_stats(_mission_rec(ref, cx, [early])) is None


def test_level_flight_altitude_error_after_10_s():
    """Level flight: |z_i - r_z| after the 10 s settle: vehicles at 31 m over r_z = 30 m
    from 10 s, 35 m before: 1 m."""
    ref = _ref_line()
    z = np.full((T, 2), 31.0)
    z[:100] = 35.0
    m = mission_stats(_mission_rec(ref, np.full(T, 40.0), level=True, z=z))
    assert m["altitude_error_max_m"] == pytest.approx(1.0) and m["altitude_settle_s"] == 10.0


def test_no_tracking_maximum_before_the_settle():
    """A recording of 10 s has no sample past the 20 s settle: no maximum."""
    ref = _ref_line(T=101)
    m = mission_stats(_mission_rec(ref, np.full(101, 20.0), T=101))
    assert m["tracking_error_max_m"] is None and m["t_tracking_error_max_s"] is None


# ------------------------------------------------------------------ helpers

def test_json_safe_and_wrap_angle():
    """numpy scalars and arrays become Python numbers and lists, tuples lists, keys text,
    non-finite floats null; angles wrap into [-pi, pi)."""
    got = json_safe({1: (np.float64(1.5), np.int64(2), np.array([np.inf, 3.0])),
                     "x": [float("nan"), "s", None, True]})
    assert got == {"1": [1.5, 2, [None, 3.0]], "x": [None, "s", None, True]}
    assert type(got["1"][1]) is int
    a = wrap_angle_rad(np.array([math.pi, -math.pi, 3 * math.pi / 2, 0.5]))
    assert a == pytest.approx([-math.pi, -math.pi, -math.pi / 2, 0.5])


def test_write_summary_is_strict_json(tmp_path):
    rec = _still()
    path = write_summary(rec, tmp_path / "deep" / "summary.json")
    assert path == tmp_path / "deep" / "summary.json"
    text = path.read_text()
    assert text.endswith("}\n") and json.loads(text)["schema"] == "swarmctl.summary/1"
    given = write_summary(rec, tmp_path / "s.json", summary={"schema": "x"})
    assert json.loads(given.read_text()) == {"schema": "x"}
    with pytest.raises(ValueError):
        write_summary(rec, tmp_path / "bad.json", summary={"x": float("nan")})


# --------------------------------------------------- landings, obstacle minima, files

def test_a_landing_after_other_events_counts_and_the_earliest_wins():
    """Landings are looked for in every event, whatever comes before them (an alert, a
    landing naming no vehicle number, a takeoff); vehicle 3's earliest landing (4 s, listed before its 9 s one) counts; the
    vehicle is the number before the first colon, even with a colon later in the text."""
    ev = [{"t_s": 0.5, "kind": "alert", "text": "link degraded"},
          {"t_s": 0.7, "kind": "lifecycle", "text": "vehicle x: formation -> land (cmd)"},
          {"t_s": 1.0, "kind": "lifecycle", "text": "vehicle 3: takeoff -> ready"},
          {"t_s": 4.0, "kind": "lifecycle", "text": "vehicle 3: formation -> land (cmd)"},
          {"t_s": 9.0, "kind": "lifecycle", "text": "vehicle 3: hold -> land (fault)"},
          {"t_s": 6.0, "kind": "lifecycle",
           "text": "vehicle 4: hold -> land (fault: link lost: 2)"}]
    assert landing_t_s(_still(events=ev)) == {3: 4.0, 4: 6.0}


def _obstacle_rec(vehicle_x, obstacle_x=31.0):
    """The still pair (x = 0, 21 m at z = 10 m) with vehicle 2's x per sample given and an
    obstacle at (``obstacle_x``, 0, 10)."""
    rec = _still()
    p = rec.p_enu_m.copy()
    p[:, 1, 0] = vehicle_x
    o = np.tile([obstacle_x, 0.0, 10.0], (T, 1))
    return dataclasses.replace(rec, p_enu_m=p, obstacle_ids=["o"], obstacle_p_enu_m=o[:, None, :])


def test_obstacle_minima_skip_unknown_positions_and_name_the_first_minimum():
    """Vehicle 2 is 10 m from the obstacle except 6 m at 1 s and at 2 s and unknown (NaN)
    at 0.5 s: its minimum is 6 m at the first of them (1 s), however the time is chunked
    (one sample per chunk, or all at once); vehicle 1 (31 m away) 31 m at 0 s. A vehicle
    never known has no minimum (NaN)."""
    from swarmctl.report.summary import obstacle_minima
    x = np.full(T, 21.0)
    x[[10, 20]] = 25.0
    x[5] = np.nan
    for chunk in (1, 2, 10_000_000):
        mins, amin = obstacle_minima(_obstacle_rec(x), chunk_elems=chunk)
        assert mins.dtype == float and mins.tolist() == [[31.0, 6.0]]
        assert amin.tolist() == [[0, 10]], chunk
    mins, _ = obstacle_minima(_obstacle_rec(np.full(T, np.nan)))
    assert mins[0, 0] == 31.0 and np.isnan(mins[0, 1])
    s = summarize(_obstacle_rec(x))
    assert s["obstacles"]["o"]["2"] == {"min_m": 6.0, "t_min_s": pytest.approx(1.0)}


def test_write_summary_makes_the_folders_and_indents_by_two(tmp_path):
    """The summary's folders are made as needed (two levels here); the JSON is indented
    by 2 spaces and ends in a newline."""
    path = write_summary(_still(), tmp_path / "a" / "b" / "summary.json",
                         summary={"schema": "x", "n": [1]})
    assert path.read_text() == '{\n  "schema": "x",\n  "n": [\n    1\n  ]\n}\n'


# --------------------------------------------------- the kernels at their edges

def _two_then_three(T=4):
    """3 vehicles, T samples: vehicle 3 unknown (NaN) in the first sample, vehicles 1
    and 2 3 m apart in the last one only, vehicle 3 far from both."""
    p = np.zeros((T, 3, 3))
    p[:, 1, 0] = 20.0
    p[-1, 1, 0] = 3.0
    p[:, 2, 0] = 100.0
    p[0, 2] = np.nan
    return p


@pytest.mark.parametrize("dense_max_n", [1, 100])
def test_close_pair_candidates_of_fewer_than_two_vehicles_or_none_close(dense_max_n):
    """No pair (0 or 1 vehicle) or none within the radius: two empty index arrays."""
    for p in (np.zeros((3, 0, 3)), np.zeros((3, 1, 3)), _two_then_three()):
        ci, cj = close_pair_candidates(p, 2.0, dense_max_n)
        assert (ci.dtype, cj.dtype, ci.size, cj.size) == (np.intp, np.intp, 0, 0)


def test_the_neighbour_search_judges_every_sample_with_two_known_vehicles():
    """Neighbour search (N > dense_max_n): a sample with fewer than two known vehicles is
    skipped, not the end of the scan; one with exactly two known is searched (vehicle
    3 unknown in sample 0 where 1 and 2 are close); a pair at exactly the radius (3 m,
    and 0.1 mm, where the absolute padding matters) and two vehicles at the same point
    (radius 0) are candidates."""
    p = _two_then_three()
    p[0, 1, 0] = 3.0                        # 1 and 2 close while 3 is unknown
    p[-1, 1, 0] = 20.0
    ci, cj = close_pair_candidates(p, 3.0, dense_max_n=1)
    assert (ci.tolist(), cj.tolist()) == ([0], [1])
    q = np.full((3, 2, 3), np.nan)
    q[0, 0] = 0.0                           # sample 0: one known vehicle
    q[1] = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    ci, cj = close_pair_candidates(q, 0.0, dense_max_n=1)
    assert (ci.tolist(), cj.tolist()) == ([0], [1])
    tiny = np.zeros((1, 2, 3))
    tiny[0, 1, 0] = 1e-4                    # exactly the radius, below 1 mm: still found
    assert close_pair_candidates(tiny, 1e-4, dense_max_n=1)[0].tolist() == [0]


def test_up_to_dense_max_n_the_candidates_are_exactly_those_within_the_radius():
    """N = dense_max_n = 2 is judged by the dense scan: a pair 3.000000001 m apart is not
    a candidate for 3 m (the neighbour search's padded radius would take it in)."""
    p = np.zeros((2, 2, 3))
    p[:, 1, 0] = 3.000000001
    assert close_pair_candidates(p, 3.0, dense_max_n=2)[0].size == 0
    assert close_pair_candidates(p, 3.0, dense_max_n=1)[0].tolist() == [0]


def test_episodes_of_a_single_sample():
    """One sample, one column, True: one episode (0, 0, 1); False: none."""
    assert episodes(np.ones((1, 1), bool)) == [(0, 0, 1)]
    assert episodes(np.zeros((1, 1), bool)) == []


def test_pairs_of_all_vehicles_beyond_the_initial_edges():
    """x = 0, 21, 60 m: 1-3 (60 m) is no initial edge but, N <= 50, it is listed among
    the pairs with its own distances."""
    s = summarize(_still(xs=(0.0, 21.0, 60.0)))
    assert s["connectivity"]["initial_edges"] == ["1-2", "2-3"]
    assert sorted(s["pairs"]) == ["1-2", "1-3", "2-3"]
    assert s["pairs"]["1-3"]["initial_m"] == 60.0 and s["pairs"]["2-3"]["final_m"] == 39.0


def test_sim_time_is_the_span_of_the_recording():
    """A recording from 5 s to 35 s simulated 30 s (6x in 5 s of wall time)."""
    rec = _still()
    s = summarize(dataclasses.replace(rec, t_s=rec.t_s + 5.0))
    assert s["sim_time_s"] == pytest.approx(30.0) and s["real_time_factor"] == pytest.approx(6.0)


def test_an_initial_edge_already_at_the_band_edge_is_lost_at_the_start():
    """An initial edge 49.5 m (= Delta - eps) long in the first sample is lost at t = 0."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 40.0
    p[0, 1, 0] = 49.5
    rec = make_recording(p, np.zeros_like(p), desired_m=_des(40.0), initial_edges=[(1, 2)])
    lost = summarize(rec)["connectivity"]["lost_edges"]
    assert lost == [{"pair": "1-2", "t_s": 0.0, "distance_m": 49.5}]


def test_the_neighbour_search_path_finds_the_pair_within_delta():
    """dense_separation_max_n = 1 (the neighbour search for any N >= 2): the pair 3 m
    apart at 1 s is a violation of delta = 5 m as with the dense scan."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 21.0
    p[10, 1, 0] = 3.0
    rec = make_recording(p, np.zeros_like(p), desired_m=_des(21.0))
    for n in (1, 200):
        (e,) = summarize(rec, dense_separation_max_n=n)["violations"]["separation"]
        assert (e["pair"], e["distance_m"], e["t_s"]) == ("1-2", 3.0, pytest.approx(1.0))


def test_a_clean_run_truncates_nothing():
    """No violation of either kind: none left out of the lists (0, 0)."""
    assert summarize(_still())["violations_truncated"] == {"separation": 0, "obstacle": 0}


def test_a_design_distance_of_1_m_is_judged():
    """d_ij = 1 m (the initial edge 1-2 ends 1 m apart): a design to converge to, met;
    only d_ij <= 0 or NaN is no design."""
    th = summarize(_still(xs=(0.0, 1.0), desired_m=_des(1.0), initial_edges=[(1, 2)]))[
        "theorem1"]
    assert th["4_formation_converged"] is True and th["final_abs_err_max_m"] == 0.0


def test_the_sample_at_the_landing_time_is_no_longer_judged_nor_after_it():
    """Vehicle 2 at 1 m above home from the sample of its landing on (landing logged at
    that sample's time): floor kept; the heights it left unjudged (NaN) are not its
    highest either: with a 9 m ceiling, its highest is 10 m before it, kept; its
    judgement ends at the landing."""
    p = np.zeros((T, 2, 3))
    p[:, 1, 0] = 21.0
    p[:, :, 2] = 8.0
    p[100, 1, 2] = 8.5
    p[150:, 1, 2] = 1.0
    rec = make_recording(p, np.zeros_like(p), desired_m=_des(21.0))
    t_land = float(rec.t_s[150])
    land2 = {"t_s": t_land, "kind": "lifecycle", "text": "vehicle 2: formation -> land (cmd)"}
    h = summarize(_heights(rec, [0.0, 0.0], lo=2.0, hi=9.0, events=[land2]))["height"]
    assert h["floor_kept"] is True and h["ceiling_kept"] is True
    assert h["lowest_above_home_m"]["2"] == {"min_m": 8.0, "t_min_s": 0.0}
    assert h["highest_above_home_m"]["2"] == {"max_m": 8.5, "t_max_s": pytest.approx(10.0)}
    assert h["judged_until_landing_s"] == {"2": t_land}


def test_a_ceiling_reached_exactly_is_not_kept():
    """Both vehicles exactly 2 m above home under a 2 m ceiling: not kept (strictly
    below is kept: 2.01 m)."""
    rec = _still()
    assert summarize(_heights(rec, [8.0, 8.0], lo=None, hi=2.0))["height"]["ceiling_kept"] \
        is False
    assert summarize(_heights(rec, [8.0, 8.0], lo=None, hi=2.01))["height"]["ceiling_kept"] \
        is True


def test_a_run_shorter_than_a_wall_second_has_its_real_time_factor():
    """30 s simulated in 0.5 s of wall time: 60x."""
    s = summarize(dataclasses.replace(_still(), wall_time_s=0.5))
    assert s["real_time_factor"] == pytest.approx(60.0)


def test_pair_stats_of_no_pair_and_of_a_pair_never_lost():
    """No pair: every statistic an empty float array (argmin, first_ge empty integers);
    a pair never at lost_at_m: first_ge -1, and only the listed statistics."""
    from swarmctl.report.summary import pair_stats
    p = _still().p_enu_m
    none = pair_stats(p, np.zeros(0, np.intp), np.zeros(0, np.intp), lost_at_m=49.5)
    assert set(none) == {"initial_m", "min_m", "max_m", "final_m", "argmin", "first_ge"}
    assert all(none[k].dtype == float and none[k].size == 0
               for k in ("initial_m", "min_m", "max_m", "final_m"))
    assert none["argmin"].dtype == np.intp and none["first_ge"].dtype == np.intp
    one = pair_stats(p, np.array([0]), np.array([1]), lost_at_m=49.5)
    assert set(one) == set(none) and one["first_ge"].tolist() == [-1]
    assert one["min_m"].tolist() == [21.0] and one["final_m"].tolist() == [21.0]


@pytest.mark.parametrize("radii", [None, [50.0, 30.0]])
def test_a_run_without_initial_edges_has_no_formation_verdict(radii):
    """Two vehicles 60 m apart (beyond Delta - eps): no initial edge, none lost, no d_ij
    to converge to (None), the band edge Delta - eps = 49.5 m reported (a mixed fleet
    without edges too)."""
    rec = dataclasses.replace(_still(xs=(0.0, 60.0)), comm_radii_m=radii)
    s = summarize(rec)
    c = s["connectivity"]
    assert c["initial_edges"] == [] and c["lost_edges"] == [] and c["lost_at_m"] == 49.5
    assert s["theorem1"]["4_formation_converged"] is None
    assert s["theorem1"]["1_no_initial_edge_lost"] is True


@pytest.mark.parametrize("chunk", [1, 2, 4_000_000])
def test_pair_stats_skip_unknown_samples_and_keep_the_first_times(chunk):
    """A pair 60 m apart at 0 s (lost at 49.5 m there), 30 m, unknown (NaN) at 0.2 s, 20 m
    at 0.3 s and at 0.5 s, 60 m again at 0.6 s: min 20 m first at 0.3 s, max 60 m, first
    sample at >= 49.5 m the first (0), however the time is chunked (one sample per chunk
    and up)."""
    from swarmctl.report.summary import pair_stats
    x = np.array([60.0, 30.0, np.nan, 20.0, 30.0, 20.0, 60.0, 30.0])
    p = np.zeros((x.size, 2, 3))
    p[:, 1, 0] = x
    st = pair_stats(p, np.array([0]), np.array([1]), lost_at_m=49.5, chunk_elems=chunk)
    assert st["min_m"].tolist() == [20.0] and st["argmin"].tolist() == [3]
    assert st["max_m"].tolist() == [60.0] and st["first_ge"].tolist() == [0]
    assert st["initial_m"].tolist() == [60.0] and st["final_m"].tolist() == [30.0]


def test_pair_stats_of_a_pair_never_known():
    """A pair unknown (NaN) at every sample: min and max NaN (floats), not +-inf."""
    from swarmctl.report.summary import pair_stats
    p = np.full((3, 2, 3), np.nan)
    st = pair_stats(p, np.array([0]), np.array([1]))
    assert st["min_m"].dtype == float and st["max_m"].dtype == float
    assert np.isnan(st["min_m"][0]) and np.isnan(st["max_m"][0])


def test_non_finite_numbers_are_reported_as_none():
    from swarmctl.report.summary import _f
    assert _f(np.float64(2.5)) == 2.5 and type(_f(np.float64(2.5))) is float
    assert _f(float("inf")) is None and _f(float("nan")) is None


def test_r_at_rest_is_judged_on_its_last_step():
    """Arrival is judged when r(t) did not move (< 1 mm) over the last sample step: r
    stopping at the last-but-one sample is at rest; moving exactly 1 mm in the last step
    is not; two samples are enough to tell."""
    ref = _ref_line(stop_s=29.9)                     # r[-1] == r[-2], r[-3] behind
    assert mission_stats(_mission_rec(ref, ref[:, 0]))["arrived"] is True
    ref = np.zeros((T, 3))
    ref[:, 2] = 30.0
    ref[-1, 0] = 1e-3
    assert mission_stats(_mission_rec(ref, ref[:, 0]))["arrived"] is None
    two = np.array([[5.0, 0.0, 30.0], [5.0, 0.0, 30.0]])
    assert mission_stats(_mission_rec(two, np.full(2, 5.0), T=2))["arrived"] is True


def test_arrival_and_final_error_are_of_the_last_sample():
    """The centroid 10 m short of r's rest point until the last sample, on it then:
    arrived, final error 0 (the sample before was 10 m off, beyond the 4 m tolerance)."""
    ref = _ref_line()
    cx = np.full(T, 30.0)
    cx[-1] = 40.0
    m = mission_stats(_mission_rec(ref, cx))
    assert m["arrived"] is True and m["tracking_error_final_m"] == 0.0


def test_the_altitude_error_counts_from_the_10_s_sample_on():
    """Vehicles 5 m above r_z up to and including the sample at exactly 10 s, 1 m after:
    the 10 s sample is judged (5 m)."""
    ref = _ref_line()
    z = np.full((T, 2), 31.0)
    z[:101] = 35.0
    m = mission_stats(_mission_rec(ref, np.full(T, 40.0), level=True, z=z))
    assert m["altitude_error_max_m"] == pytest.approx(5.0)


def test_obstacle_minima_with_as_many_obstacles_as_vehicles():
    """2 obstacles, 2 vehicles (x = 0, 21 m): each vehicle's minimum to each obstacle
    (at x = 31 m and x = -10 m, on the axis), at 0 s."""
    from swarmctl.report.summary import obstacle_minima
    rec = _still()
    o = np.stack([np.tile([31.0, 0.0, 10.0], (T, 1)), np.tile([-10.0, 0.0, 10.0], (T, 1))], 1)
    mins, amin = obstacle_minima(dataclasses.replace(rec, obstacle_ids=["a", "b"],
                                                     obstacle_p_enu_m=o))
    assert mins.tolist() == [[31.0, 10.0], [10.0, 31.0]] and amin.tolist() == [[0, 0], [0, 0]]
