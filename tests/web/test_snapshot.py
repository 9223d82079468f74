"""live_snapshot: what the page draws, checked against numbers worked out by hand."""
from __future__ import annotations

import json
import math

import pytest

from swarmctl.monitor import Limits, ObstacleSample, VehicleSample
from swarmctl.web.snapshot import SCHEMA, live_snapshot

# delta = 1, Delta = 10, eps = 0.5: the band of (6) is 1.5 < d < 9.5
LIM = Limits(delta_m=1.0, comm_radius_m=10.0, delta_o_m=2.0, eps_m=0.5, detection_m=10.0,
             linked=frozenset({(1, 2), (1, 3)}))


def _three(heard1=frozenset({2, 3}), heard2=frozenset({1}), heard3=frozenset()):
    # a 3-4-5 right triangle: d12 = 3, d13 = 4, d23 = 5 (all in band)
    return [VehicleSample(1, (0.0, 0.0, 10.0), (1.0, 0.0, 0.0), heard1),
            VehicleSample(2, (3.0, 0.0, 10.0), (0.0, 0.0, 0.0), heard2),
            VehicleSample(3, (0.0, 4.0, 10.0), (0.0, 0.0, 0.0), heard3)]


def test_links_are_the_heard_in_band_pairs_with_their_margin_to_Delta():
    """A link is drawn for i-j exactly when one of them hears the other and
    delta + eps < d < Delta - eps (6); its margin is Delta - d (3-4-5 triangle:
    7, 6 and 5 m; relative 0.7 / 0.6 / 0.5); initial links are flagged."""
    snap = live_snapshot(t_s=2.0, vehicles=_three(), limits=LIM)
    links = {(e["a"], e["b"]): e for e in snap["links"]}
    # 2 hears nobody but 1, 3 hears nobody: 2-3 is not heard by either side
    assert set(links) == {(1, 2), (1, 3)}
    assert links[(1, 2)]["d_m"] == pytest.approx(3.0)
    assert links[(1, 2)]["margin_m"] == pytest.approx(7.0)
    assert links[(1, 3)]["margin_m"] == pytest.approx(6.0)
    assert links[(1, 3)]["margin"] == pytest.approx(0.6)
    assert links[(1, 2)]["initial"] and links[(1, 3)]["initial"]
    # 3 now hears 2: the 5 m pair is a link, not an initial one
    snap = live_snapshot(t_s=2.0, vehicles=_three(heard3=frozenset({2})), limits=LIM)
    links = {(e["a"], e["b"]): e for e in snap["links"]}
    assert links[(2, 3)]["margin_m"] == pytest.approx(5.0) and not links[(2, 3)]["initial"]


def test_out_of_band_pairs_are_no_links_even_when_heard():
    """Heard pairs closer than delta + eps or farther than Delta - eps are no edge of (6)."""
    vs = [VehicleSample(1, (0.0, 0.0, 0.0), heard=frozenset({2, 3})),
          VehicleSample(2, (1.2, 0.0, 0.0), heard=frozenset({1, 3})),     # 1.2 < 1.5
          VehicleSample(3, (0.0, 9.7, 0.0), heard=frozenset({1, 2}))]     # 9.7 > 9.5
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM)
    assert snap["links"] == []
    assert snap["health"]["lambda2"] == 0.0
    assert any(a["key"] == "lambda2" for a in snap["alerts"])


def test_a_mixed_fleets_links_are_judged_against_each_pairs_Delta_ij():
    """Vehicle 3's radio reaches 4.5 m (Delta_3), the others' 10 m: its pairs use
    Delta_ij = min(Delta_i, Delta_j) = 4.5, band 1.5 < d < 4.0. The 4 m pair 1-3 is no
    link (under the single Delta it was, with a margin of 6 m); 1-2 keeps 10 - 3 = 7 m."""
    import dataclasses
    lim = dataclasses.replace(LIM, vehicle_comm_m=((3, 4.5),))
    links = {(e["a"], e["b"]): e for e in live_snapshot(t_s=2.0, vehicles=_three(),
                                                          limits=lim)["links"]}
    assert set(links) == {(1, 2)} and links[(1, 2)]["margin_m"] == pytest.approx(7.0)
    vs = _three()
    vs[2] = VehicleSample(3, (0.0, 3.5, 10.0), (0.0, 0.0, 0.0), frozenset())
    links = {(e["a"], e["b"]): e for e in live_snapshot(t_s=2.0, vehicles=vs,
                                                          limits=lim)["links"]}
    assert links[(1, 3)]["margin_m"] == pytest.approx(1.0)          # 4.5 - 3.5
    assert links[(1, 3)]["margin"] == pytest.approx(1.0 / 4.5, abs=1e-4)


def test_health_values_from_independent_numbers():
    """lambda2 of the path 2-1-3 (two edges, unit weights) is 1; the closest pair is
    1-2 at 3 m, margin (3 - 1)/1 = 2; the obstacle (radius 1 at (0, -5)) is 5 - 1 = 4 m
    from vehicle 1's surface distance, margin (4 - 2)/2 = 1; the farthest initial link
    is 1-3 at 4 m, margin (10 - 4)/10 = 0.6."""
    obs = [ObstacleSample("rock", (0.0, -5.0, 10.0), (0.0, 0.0, 0.0), 1.0)]
    snap = live_snapshot(t_s=1.5, vehicles=_three(), limits=LIM, obstacles=obs,
                         desired_m={(2, 1): 3.5, "1-3": 4.5})
    h = snap["health"]
    assert snap["schema"] == SCHEMA and snap["t_s"] == 1.5
    assert h["lambda2"] == pytest.approx(1.0)
    assert h["min_pair"] == {"m": 3.0, "pair": [1, 2], "margin": 2.0}
    assert h["min_obstacle"]["m"] == pytest.approx(4.0)
    assert h["min_obstacle"]["pair"] == [1, "rock"]
    assert h["min_obstacle"]["margin"] == pytest.approx(1.0)
    assert h["max_link"]["pair"] == [1, 3] and h["max_link"]["margin"] == pytest.approx(0.6)
    assert snap["obstacles"][0]["surface_m"] == pytest.approx(4.0)
    assert snap["targets"]["desired_m"] == [{"a": 1, "b": 2, "d_m": 3.5},
                                            {"a": 1, "b": 3, "d_m": 4.5}]
    assert snap["targets"]["routes"] == []
    assert snap["limits"]["Delta_m"] == 10.0 and snap["limits"]["delta_o_m"] == 2.0
    assert snap["alerts"] == []


def test_details_and_mappings_plain_json_without_nan():
    """The status details (mode, armed, link ages, hover estimate, heading) reach the
    vehicle rows; a NaN or infinite number is sent as null (JSON has no NaN)."""
    vs = [{"vehicle_id": 1, "p_enu_m": [0, 0, 5], "heard": [2], "mode": "OFFBOARD",
           "armed": True, "yaw_enu_rad": math.pi / 2},
          VehicleSample(2, (3.0, 0.0, 5.0), (float("nan"), 0.0, 0.0), frozenset({1}),
                        height_above_home_m=float("inf"))]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM,
                         details={2: {"link_ages_s": {1: 0.12345}, "hover_estimate": 0.51,
                                      "phase": "formation"}})
    v1, v2 = snap["vehicles"]
    assert (v1["mode"], v1["armed"], v1["yaw_enu_rad"]) == ("OFFBOARD", True, 1.571)
    assert v2["link_ages_s"] == {"1": 0.123} and v2["hover_estimate"] == 0.51
    assert v2["phase"] == "formation"
    assert v2["v_enu_mps"][0] is None and v2["height_above_home_m"] is None
    json.loads(json.dumps(snap, allow_nan=False))
