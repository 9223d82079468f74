"""live_snapshot field by field: the link rule of (6) on asymmetric heard sets and at the
band's edges, and each value's conversion to plain JSON (numbers worked out by hand).

delta = 1, Delta = 10, eps = 0.5: the band of (6) is 1.5 < d < 9.5.
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from swarmctl.monitor import Alert, Limits, ObstacleSample, VehicleSample, health_line
from swarmctl.web.snapshot import live_snapshot

LIM = Limits(delta_m=1.0, comm_radius_m=10.0, delta_o_m=2.0, eps_m=0.5, detection_m=10.0,
             linked=frozenset({(1, 2)}))


def _links(vs, lim=LIM):
    return {(e["a"], e["b"]): e for e in live_snapshot(t_s=0.0, vehicles=vs, limits=lim)["links"]}


def _two(d, h1, h2, ids=(1, 2)):
    return [VehicleSample(ids[0], (0.0, 0.0, 5.0), heard=h1),
            VehicleSample(ids[1], (d, 0.0, 5.0), heard=h2)]


@pytest.mark.parametrize("h1,h2,link", [
    (frozenset({2}), frozenset(), True),       # A hears B, B does not hear A
    (frozenset(), frozenset({1}), True),       # B hears A, A does not hear B
    (frozenset({2}), frozenset({1}), True),
    (frozenset(), frozenset(), False),
    (None, None, True),                        # both unknown: geometry only
    (None, frozenset(), False),                # one unknown, the other hears no one
    (frozenset(), None, False),
    (None, frozenset({1}), True),
    (frozenset({7}), frozenset({8}), False),   # heard ids not in the snapshot
])
def test_a_link_needs_one_side_to_hear_the_other(h1, h2, link):
    """The page draws i-j when i hears j or j hears i, by geometry only when neither heard
    set is known: the same rule as the monitor's heard graph (its edge count agrees)."""
    vs = _two(4.0, h1, h2)
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM)
    assert (len(snap["links"]) == 1) is link
    assert snap["health"]["heard_edges"] == int(link)
    if link:
        assert snap["links"][0] == {"a": 1, "b": 2, "d_m": 4.0, "margin_m": 6.0, "margin": 0.6,
                                    "initial": True}


def test_a_link_names_the_smaller_id_first_whatever_the_order():
    """Vehicles 9 and 4 given in that order, only 9 hears 4: the link is 4-9, not initial."""
    vs = _two(3.0, frozenset({4}), frozenset(), ids=(9, 4))
    assert list(_links(vs)) == [(4, 9)] and not _links(vs)[(4, 9)]["initial"]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM)
    assert [v["id"] for v in snap["vehicles"]] == [4, 9]
    assert snap["vehicles"][1]["heard"] == [4] and snap["vehicles"][0]["heard"] == []


@pytest.mark.parametrize("d,link", [(1.5, False), (1.51, True), (9.49, True), (9.5, False),
                                    (12.0, False)])
def test_the_band_is_open_at_delta_plus_eps_and_Delta_minus_eps(d, link):
    """Heard both ways: a link strictly inside (1.5, 9.5) only."""
    assert bool(_links(_two(d, frozenset({2}), frozenset({1})))) is link


def test_margins_are_to_the_pairs_own_Delta():
    """Vehicle 2 reaches 6 m: the 4 m pair has 6 - 4 = 2 m of margin, 2/6 = 0.3333."""
    lim = dataclasses.replace(LIM, vehicle_comm_m=((2, 6.0),))
    e = _links(_two(4.0, None, None), lim)[(1, 2)]
    assert (e["margin_m"], e["margin"]) == (2.0, 0.3333)
    assert _links(_two(5.6, None, None), lim) == {}          # 5.6 > 6 - 0.5


def test_vehicle_and_obstacle_mappings():
    """Mappings with "id" instead of vehicle_id / obstacle_id; heard as a list; an obstacle
    without velocity or radius is at rest and a point; its surface distance is to the
    nearest vehicle (3 m); extra keys of a vehicle mapping are its details, overridden by
    ``details``."""
    vs = [{"id": 2, "p_enu_m": (3.0, 0.0, 5.0), "heard": [1], "mode": "POSCTL", "phase": "x"},
          {"vehicle_id": "1", "p_enu_m": (0.0, 0.0, 5.0), "heard": None, "ok": False,
           "on_hold": True, "height_above_home_m": 4.0}]
    obs = [{"id": 7, "p_enu_m": (6.0, 0.0, 5.0)},
           {"obstacle_id": "rock", "id": "ignored", "p_enu_m": (0.0, 5.0, 5.0),
            "v_enu_mps": (1.0, 0.0, 0.0), "radius_m": 2.0}]
    snap = live_snapshot(t_s=1.0, vehicles=vs, limits=LIM, obstacles=obs,
                         details={2: {"phase": "formation"}})
    v1, v2 = snap["vehicles"]
    assert (v1["id"], v1["ok"], v1["on_hold"], v1["heard"]) == (1, False, True, None)
    assert v1["height_above_home_m"] == 4.0 and v1["phase"] == "" and v1["mode"] == ""
    assert v1["armed"] is None and v1["link_ages_s"] == {} and v1["yaw_enu_rad"] is None
    assert (v2["id"], v2["heard"], v2["mode"], v2["phase"]) == (2, [1], "POSCTL", "formation")
    assert snap["obstacles"] == [
        {"id": "7", "p_enu_m": [6.0, 0.0, 5.0], "v_enu_mps": [0.0, 0.0, 0.0], "radius_m": 0.0,
         "surface_m": 3.0},
        {"id": "rock", "p_enu_m": [0.0, 5.0, 5.0], "v_enu_mps": [1.0, 0.0, 0.0],
         "radius_m": 2.0, "surface_m": 3.0}]
    assert snap["health"]["on_hold"] == [1] and snap["health"]["vehicles_ok"] == 1
    assert snap["health"]["min_obstacle"]["pair"] == [2, "7"]
    empty = live_snapshot(t_s=1.0, vehicles=[], limits=LIM, obstacles=obs[:1])
    assert empty["obstacles"][0]["surface_m"] is None and empty["links"] == []
    assert empty["vehicles"] == [] and empty["health"]["lambda2"] is None


def test_link_ages_sorted_numerically_then_by_name():
    vs = [VehicleSample(1, (0.0, 0.0, 5.0))]
    ages = {10: 0.5, 2: 0.25, "x": 1.0, "3": 0.12345}
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, details={1: {"link_ages_s": ages,
                                                                       "armed": 0}})
    got = snap["vehicles"][0]["link_ages_s"]
    assert list(got) == ["2", "3", "10", "x"] and got["3"] == 0.123
    assert snap["vehicles"][0]["armed"] is False


def test_desired_distances_as_one_number_a_mapping_or_a_matrix():
    """One d for all pairs; a mapping keyed (b, a) or "b-a" listed as a < b, sorted; an
    (N, N) matrix in the order of the vehicles (ids 3, 5, 8) gives each i < j pair."""
    vs = [VehicleSample(k, (2.0 * k, 0.0, 5.0)) for k in (5, 3, 8)]
    def des(x):
        return live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, desired_m=x)["targets"]["desired_m"]
    assert des(None) is None and des(4.12345) == 4.123 and des(3) == 3.0
    assert des({"8-3": 5.0, (5, 3): 4.0}) == [{"a": 3, "b": 5, "d_m": 4.0},
                                             {"a": 3, "b": 8, "d_m": 5.0}]
    m = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [2.0, 3.0, 0.0]])
    assert des(m) == [{"a": 3, "b": 5, "d_m": 1.0}, {"a": 3, "b": 8, "d_m": 2.0},
                      {"a": 5, "b": 8, "d_m": 3.0}]


def test_the_mission_block_and_the_routes_pass_through():
    m = {"t_mission_s": 3.14159, "source": "route", "reference_enu_m": (1.00049, 2, 3),
         "progress_m": 1.234, "length_m": 44.0, "loop": 1, "centroid_enu_m": None,
         "tracking_error_m": 0.5, "altitude_error_max_m": float("nan"),
         "altitude_error_vehicle": 3}
    routes = [{"id": "r", "points_enu_m": [[0, 0, 0]], "loop": False}]
    snap = live_snapshot(t_s=0.0, vehicles=[], limits=LIM, mission=m, routes=routes,
                         swarm="s1", source="replay")
    assert snap["mission"] == {"t_mission_s": 3.142, "source": "route",
                               "reference_enu_m": [1.0, 2.0, 3.0], "progress_m": 1.23,
                               "length_m": 44.0, "loop": True, "centroid_enu_m": None,
                               "tracking_error_m": 0.5, "altitude_error_max_m": None,
                               "altitude_error_vehicle": 3}
    assert snap["targets"]["routes"] == routes
    assert (snap["swarm"], snap["source"]) == ("s1", "replay")
    assert live_snapshot(t_s=0.0, vehicles=[], limits=LIM)["mission"] is None
    bare = live_snapshot(t_s=0.0, vehicles=[], limits=LIM, mission={})["mission"]
    assert bare["source"] == "" and bare["loop"] is False and bare["reference_enu_m"] is None


def test_a_given_line_and_alerts_are_shown_as_given():
    """The monitor's own line (here from other positions: pair at 7 m) and alerts (an Alert,
    a mapping, a plain text) are what the page shows; the links stay the samples' own."""
    vs = _two(4.0, None, None)
    line = health_line(0.0, _two(7.0, None, None), [], LIM)
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, line=line,
                         alerts=[Alert("k", "t"), {"key": "m", "text": "u"}, {}, "plain"])
    assert snap["health"]["min_pair"] == {"m": 7.0, "pair": [1, 2], "margin": 6.0}
    assert snap["links"][0]["d_m"] == 4.0
    assert snap["alerts"] == [{"key": "k", "text": "t"}, {"key": "m", "text": "u"},
                              {"key": "", "text": ""}, {"key": "", "text": "plain"}]
    assert live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, alerts=[])["alerts"] == []


def test_floor_and_ceiling_blocks():
    """Floor 2 m, vehicle 1 at 3 m above home: margin (3 - 2)/2 = 0.5. Vehicle 2 at 15 m
    under its fence's 20 m: margin 0.25, source named. No ceiling anywhere: all None."""
    lim = dataclasses.replace(LIM, min_height_m=2.0)
    vs = [VehicleSample(1, (0.0, 0.0, 5.0), height_above_home_m=3.0),
          VehicleSample(2, (4.0, 0.0, 5.0), height_above_home_m=15.0, max_height_m=20.0,
                        ceiling_source="FENCE_ALT_MAX")]
    h = live_snapshot(t_s=0.0, vehicles=vs, limits=lim)["health"]
    assert h["floor"] == {"m": 3.0, "pair": [1], "margin": 0.5, "limit_m": 2.0}
    assert h["ceiling"] == {"m": 15.0, "pair": [2], "margin": 0.25, "limit_m": 20.0,
                            "source": "FENCE_ALT_MAX"}
    h0 = live_snapshot(t_s=0.0, vehicles=vs[:1], limits=LIM)["health"]
    assert h0["ceiling"] == {"m": None, "pair": None, "margin": None, "limit_m": None,
                             "source": None}
    assert h0["floor"] == {"m": 3.0, "pair": [1], "margin": None, "limit_m": None}
    none = live_snapshot(t_s=0.0, vehicles=[VehicleSample(1, (0.0, 0.0, 5.0))], limits=LIM)
    assert none["health"]["floor"]["pair"] is None


def test_lost_links_limits_and_numbers_are_plain_json():
    """1-2 at 10 m (= Delta): lost; t_s rounded to 1 ms; a non-finite position or time is
    null; the limits block is the config's."""
    vs = [VehicleSample(1, (0.0, 0.0, 5.0)), VehicleSample(2, (10.0, 0.0, 5.0)),
          VehicleSample(3, (math.inf, 0.0, 5.0))]
    line = health_line(0.0, vs[:2], [], LIM)
    snap = live_snapshot(t_s=1.23456, vehicles=vs, limits=LIM, line=line)
    assert snap["lost_links"] == [[1, 2]] and snap["t_s"] == 1.235
    assert snap["vehicles"][2]["p_enu_m"] == [None, 0.0, 5.0]
    assert snap["vehicles"][0]["p_enu_m"] == [0.0, 0.0, 5.0]
    assert snap["limits"] == {"delta_m": 1.0, "delta_o_m": 2.0, "Delta_m": 10.0, "eps_m": 0.5,
                              "alert_fraction": 0.1}
    json.loads(json.dumps(snap, allow_nan=False))
    assert live_snapshot(t_s=math.nan, vehicles=[], limits=LIM)["t_s"] is None
    odd = live_snapshot(t_s=0.0, vehicles=[], limits=LIM, desired_m=np.float64(2.5))
    assert odd["targets"]["desired_m"] == 2.5


def test_numbers_that_are_not_numbers_are_null():
    """A yaw or hover estimate that is text is null; a numeric string is a number."""
    vs = [VehicleSample(1, (0.0, 0.0, 5.0))]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM,
                         details={1: {"yaw_enu_rad": "north", "hover_estimate": "0.51234"}})
    v = snap["vehicles"][0]
    assert v["yaw_enu_rad"] is None and v["hover_estimate"] == 0.5123
    assert live_snapshot(t_s=0.0, vehicles=vs, limits=LIM,
                         details={1: {"yaw_enu_rad": [1.0]}})["vehicles"][0]["yaw_enu_rad"] is None


def test_ids_in_the_extremes_are_ints_or_texts():
    """The closest obstacle pair is [vehicle id, obstacle id]: an int and a text, also for a
    numpy integer id."""
    vs = [VehicleSample(np.int64(4), (0.0, 0.0, 5.0))]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM,
                         obstacles=[ObstacleSample("9", (3.0, 0.0, 5.0))])
    pair = snap["health"]["min_obstacle"]["pair"]
    assert pair == [4, "9"] and type(pair[0]) is int and type(pair[1]) is str


def test_numbers_are_rounded_as_the_schema_says():
    """Positions, velocities, obstacle positions, radii and surface distances to 1 mm;
    route progress and length to 1 cm; the mission's vectors and errors to 1 mm. Defaults:
    source "live", swarm ""."""
    vs = [VehicleSample(1, (1.23456, 0.0, 5.0), (0.12345, 0.0, 0.0))]
    obs = [ObstacleSample("o", (4.56789, 0.0, 5.0), radius_m=1.11111)]
    m = {"t_mission_s": 1.0, "progress_m": 1.234, "length_m": 44.126,
         "reference_enu_m": (1.00049, 2.0, 3.0), "centroid_enu_m": (2.00051, 0.0, 1.0),
         "tracking_error_m": 0.12345, "altitude_error_max_m": 0.98765}
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, obstacles=obs, mission=m)
    assert snap["vehicles"][0]["p_enu_m"] == [1.235, 0.0, 5.0]
    assert snap["vehicles"][0]["v_enu_mps"] == [0.123, 0.0, 0.0]
    o = snap["obstacles"][0]
    assert o["p_enu_m"] == [4.568, 0.0, 5.0] and o["radius_m"] == 1.111
    assert o["surface_m"] == 2.222                     # 4.56789 - 1.23456 - 1.11111
    ms = snap["mission"]
    assert (ms["progress_m"], ms["length_m"]) == (1.23, 44.13)
    assert ms["reference_enu_m"] == [1.0, 2.0, 3.0] and ms["centroid_enu_m"] == [2.001, 0.0, 1.0]
    assert (ms["tracking_error_m"], ms["altitude_error_max_m"]) == (0.123, 0.988)
    assert (snap["source"], snap["swarm"]) == ("live", "")


def test_a_mapping_sample_with_both_ids_and_heard_ids_as_text():
    """vehicle_id wins over id; heard ids sent as text ("2") are the vehicles they name:
    1 hears 2, so 1-2 at 4 m is a link."""
    vs = [{"vehicle_id": 1, "id": 99, "p_enu_m": (0.0, 0.0, 5.0), "heard": ["2"]},
          {"id": 2, "p_enu_m": (4.0, 0.0, 5.0), "heard": []}]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM)
    assert [v["id"] for v in snap["vehicles"]] == [1, 2]
    assert [(e["a"], e["b"]) for e in snap["links"]] == [(1, 2)]


def test_link_ages_of_named_peers_sort_by_name():
    vs = [VehicleSample(1, (0.0, 0.0, 5.0))]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM,
                         details={1: {"link_ages_s": {"zeta": 0.1, "alpha": 0.2, 7: 0.3}}})
    assert list(snap["vehicles"][0]["link_ages_s"]) == ["7", "alpha", "zeta"]


def test_link_and_health_numbers_keep_their_decimals():
    """A pair 4.12345 m apart (linked): the link's d 4.123 m, margin 5.877 m (10 - 4.12345)
    and 0.5877; the health block's max link 4.123 m with margin 0.5877, the closest pair
    4.123 m with margin 3.1235 ((4.12345 - 1) / 1); the closing speed of an obstacle
    coming at 1.23456 m/s, 1.235; both vehicles ok; a height of 3.45678 m, 3.457."""
    vs = [VehicleSample(1, (0.0, 0.0, 5.0), height_above_home_m=3.45678),
          VehicleSample(2, (4.12345, 0.0, 5.0))]
    obs = [ObstacleSample("o", (-5.0, 0.0, 5.0), (1.23456, 0.0, 0.0))]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, obstacles=obs)
    assert snap["links"] == [{"a": 1, "b": 2, "d_m": 4.123, "margin_m": 5.877, "margin": 0.5877,
                              "initial": True}]
    h = snap["health"]
    assert h["max_link"] == {"m": 4.123, "pair": [1, 2], "margin": 0.5877}
    assert h["min_pair"] == {"m": 4.123, "pair": [1, 2], "margin": 3.1235}
    assert h["max_closing_mps"] == 1.235
    assert [v["ok"] for v in snap["vehicles"]] == [True, True]
    assert snap["vehicles"][0]["height_above_home_m"] == 3.457


def test_targets_ceiling_and_lambda2_keep_their_decimals():
    """Non-round numbers reach the page rounded to their stated precision: each d_ij (a
    mapping or a matrix) and the ceiling's limit to the millimetre, lambda2 to 6 decimals
    (it is small near a disconnection: four in a row give 2 - sqrt 2 = 0.585786); the
    health block counts the vehicles."""
    vs = [VehicleSample(k, (2.0 * k, 0.0, 5.0), height_above_home_m=15.0,
                        max_height_m=20.12345, ceiling_source="FENCE_ALT_MAX") for k in (5, 3, 8)]
    def des(x):
        return live_snapshot(t_s=0.0, vehicles=vs, limits=LIM, desired_m=x)["targets"]["desired_m"]
    assert des({"8-3": 5.12345}) == [{"a": 3, "b": 8, "d_m": 5.123}]
    m = np.full((3, 3), 1.23456)
    assert [e["d_m"] for e in des(m)] == [1.235, 1.235, 1.235]
    snap = live_snapshot(t_s=0.0, vehicles=vs, limits=LIM)
    h = snap["health"]
    assert h["ceiling"]["limit_m"] == 20.123
    # four in a row 8 m apart (Delta 10 m): the path graph P4, lambda2 = 2 - sqrt(2)
    row = [VehicleSample(k, (8.0 * k, 0.0, 5.0)) for k in range(1, 5)]
    h = live_snapshot(t_s=0.0, vehicles=row, limits=LIM)["health"]
    assert h["lambda2"] == 0.585786 and h["vehicles_total"] == 4
