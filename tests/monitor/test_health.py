"""The monitor's health math (``swarmctl.monitor.health``), one quantity at a time.

Every expected number is worked out by hand from the geometry. Unless a test says
otherwise: delta = delta_o = 5 m, Delta = 50 m, eps = 0.1 m (the band of (6) is
5.1 < d < 49.9), obstacles are looked at within 30 m of their surface, alert fraction 10 %:
the pair alert fires below 5.5 m, the obstacle alert below 5.5 m of the surface, the link
alert beyond 45 m.
"""
import dataclasses
import json

import pytest

from swarmctl import config
from swarmctl.bus.records import SwarmHealth
from swarmctl.monitor.health import (
    Alert,
    Limits,
    ObstacleSample,
    VehicleSample,
    alerts,
    floor_barrier_m,
    health_extra,
    health_line,
    initial_links,
    limits_from_config,
    margins,
    nearest_ceiling,
    obstacle_envelope_mps,
    to_swarm_health,
)

LIM = Limits(delta_m=5.0, comm_radius_m=50.0, delta_o_m=5.0, eps_m=0.1, detection_m=30.0,
             linked=frozenset({(1, 2), (2, 3)}), alert_fraction=0.1)


def _v(vid, x, y=0.0, z=10.0, **kw):
    return VehicleSample(vid, (float(x), float(y), float(z)), **kw)


def _line(vs, obs=(), lim=LIM, **kw):
    return health_line(3.0, list(vs), list(obs), lim, **kw)


# ----------------------------------------------------------------- the heard graph

@pytest.mark.parametrize("h1,h2,edge", [
    (frozenset({2}), frozenset(), True),      # 1 hears 2, 2 hears no one
    (frozenset(), frozenset({1}), True),      # 2 hears 1, 1 hears no one
    (frozenset({2}), None, True),             # 1 hears 2, 2's set unknown
    (None, frozenset({1}), True),
    (frozenset(), frozenset(), False),        # neither hears the other
    (None, frozenset(), False),               # one unknown, the other hears no one
    (frozenset(), None, False),
    (None, None, True),                       # both unknown: geometry only
    (frozenset({99}), frozenset({98}), False),  # they hear only vehicles not in the line
])
def test_an_asymmetric_heard_pair_is_an_edge_when_one_side_hears(h1, h2, edge):
    """Edge i-j of the heard graph when i hears j or j hears i (A hears B is enough,
    B need not hear A); geometry stands in only when both sets are unknown. Two vehicles
    20 m apart (in the band): one edge of weight 1 gives L = [[1, -1], [-1, 1]], whose
    eigenvalues are 0 and 2 (lambda2 = 2); no edge, lambda2 = 0 and the alert."""
    line = _line([_v(1, 0.0, heard=h1), _v(2, 20.0, heard=h2)])
    assert line.heard_edges == (1 if edge else 0)
    assert line.lambda2 == pytest.approx(2.0 if edge else 0.0)
    assert ("lambda2" in {a.key for a in alerts(line, LIM)}) is (not edge)


def test_a_one_way_chain_is_connected_and_a_one_way_star_too():
    """Four vehicles on a line 20 m apart (1-2, 2-3, 3-4 in the band; 1-3, 2-4 at 40 m in
    the band too; 1-4 at 60 m beyond it). Each hears only the next one: edges 1-2, 2-3, 3-4
    (the path P4, lambda2 = 2 - sqrt(2) = 0.5858). Vehicle 4 hears 1, 2, 3 and no one hears
    it: edges 2-4 and 3-4 only, vehicle 1 alone (lambda2 = 0)."""
    xs = (0.0, 20.0, 40.0, 60.0)
    chain = _line([_v(k + 1, x, heard=frozenset({k + 2}) if k < 3 else frozenset())
                   for k, x in enumerate(xs)])
    assert chain.heard_edges == 3 and chain.lambda2 == pytest.approx(2.0 - 2.0 ** 0.5)
    star = _line([_v(k + 1, x, heard=frozenset({1, 2, 3}) if k == 3 else frozenset())
                  for k, x in enumerate(xs)])
    assert star.heard_edges == 2 and star.lambda2 == pytest.approx(0.0)


def test_a_heard_pair_outside_the_band_or_its_own_Delta_is_no_edge():
    """Heard both ways: 5.05 m (below delta + eps = 5.1) and 49.95 m (above Delta - eps =
    49.9) are no edge; 30 m is one. In a mixed fleet whose vehicle 2 reaches 20 m, the 30 m
    pair 1-2 is beyond its Delta_12 - eps = 19.9 m: no edge."""
    both = {"heard": None}
    for d, edge in ((5.05, False), (5.2, True), (30.0, True), (49.8, True), (49.95, False)):
        assert _line([_v(1, 0.0, **both), _v(2, d, **both)]).heard_edges == int(edge), d
    mixed = dataclasses.replace(LIM, vehicle_comm_m=((2, 20.0),))
    assert _line([_v(1, 0.0), _v(2, 30.0)], lim=mixed).heard_edges == 0
    assert _line([_v(1, 0.0), _v(2, 19.0)], lim=mixed).heard_edges == 1
    assert _line([_v(1, 0.0), _v(3, 30.0)], lim=mixed).heard_edges == 1   # 3: the fleet's 50 m


def test_pair_comm_is_the_shorter_radio_of_the_two():
    """Delta_ij = min(Delta_i, Delta_j); a vehicle not listed has the fleet's Delta."""
    lim = dataclasses.replace(LIM, vehicle_comm_m=((3, 30.0), (4, 20.0)))
    got = lim.pair_comm_m([1, 3, 3, 4], [2, 4, 1, 7])
    assert got.tolist() == [50.0, 20.0, 30.0, 20.0]
    assert lim.pair_comm_m([], []).shape == (0,)


# ------------------------------------------------------------ counts, pairs, links

def test_one_vehicle_or_none_has_no_graph_and_counts_the_silent():
    """Fewer than two vehicles: no lambda2, no pair, no link (and no disconnection alert);
    the silent ones (``absent``) count in the total only."""
    one = _line([_v(1, 0.0, ok=False)], [ObstacleSample("o", (3.0, 0.0, 10.0))], absent=2)
    assert (one.vehicles_total, one.vehicles_ok) == (3, 0)
    assert one.lambda2 is None and one.min_pair is None and one.max_link is None
    assert one.min_obstacle == (1, "o") and one.min_obstacle_m == pytest.approx(3.0)
    assert alerts(dataclasses.replace(one, min_obstacle_m=None), LIM) == ()
    none = _line([], [ObstacleSample("o", (3.0, 0.0, 10.0))], absent=1)
    assert (none.vehicles_total, none.vehicles_ok, none.heard_edges) == (1, 0, 0)
    assert none.lambda2 is None and none.min_obstacle is None and none.max_closing is None
    assert none.lowest_height is None and none.nearest_ceiling is None


def test_a_lone_vehicle_with_lambda2_zero_is_no_disconnection():
    """The disconnection alert needs a graph of two vehicles at least; lambda2 at or below
    1e-9 is disconnected, above it connected."""
    base = _line([_v(1, 0.0), _v(2, 20.0)])
    assert alerts(dataclasses.replace(base, lambda2=0.0, vehicles_total=1), LIM) == ()
    assert [a.key for a in alerts(dataclasses.replace(base, lambda2=1e-9), LIM)] == ["lambda2"]
    assert alerts(dataclasses.replace(base, lambda2=2e-9), LIM) == ()
    assert alerts(dataclasses.replace(base, lambda2=0.0, vehicles_total=2), LIM)[0].text == \
        "heard graph disconnected (lambda2 = 0)"


def test_ok_and_hold_are_counted_in_id_order_whatever_the_input_order():
    """Samples given as 3, 1, 2: the closest pair 2-3 (10 m, vs 20 m for 1-2) is named
    (small id, large id); on hold: 3 and 1, listed 1, 3."""
    vs = [_v(3, 30.0, on_hold=True, ok=False), _v(1, 0.0, on_hold=True, ok=False), _v(2, 20.0)]
    line = _line(vs)
    assert line.min_pair == (2, 3) and line.min_pair_m == pytest.approx(10.0)
    assert line.on_hold == (1, 3) and (line.vehicles_total, line.vehicles_ok) == (3, 1)


def test_the_closest_pair_is_the_first_of_equal_distances():
    """1, 2, 3 at x = 0, 10, 20: 1-2 and 2-3 both at 10 m (1-3 at 20 m): 1-2 is named."""
    line = _line([_v(1, 0.0), _v(2, 10.0), _v(3, 20.0)])
    assert line.min_pair == (1, 2) and line.min_pair_m == pytest.approx(10.0)


def test_the_link_named_is_the_longest_initial_link_and_lost_at_Delta():
    """Initial links 1-2 and 2-3 (1-3 is not one, however long): 1, 2, 3 at x = 0, 30, 70:
    1-2 at 30 m, 2-3 at 40 m (1-3 at 70 m is ignored): 2-3 is named, margin
    (50 - 40)/50 = 0.2, none lost. At 50 m exactly (x3 = 80) 2-3 is lost (>= Delta)."""
    line = _line([_v(1, 0.0), _v(2, 30.0), _v(3, 70.0)])
    assert line.max_link == (2, 3) and line.max_link_m == pytest.approx(40.0)
    assert line.max_link_comm_m is None and line.lost_links == ()
    assert margins(line, LIM).link == pytest.approx(0.2)
    at = _line([_v(1, 0.0), _v(2, 30.0), _v(3, 80.0)])
    assert at.lost_links == ((2, 3),) and at.max_link_m == 50.0
    just = _line([_v(1, 0.0), _v(2, 30.0), _v(3, 79.99)])
    assert just.lost_links == ()
    keys = [a.key for a in alerts(at, LIM)]
    assert "lost:2-3" in keys and "link" in keys
    assert Alert("lost:2-3", "initial link 2-3 lost (>= Delta)") in alerts(at, LIM)


def test_initial_links_of_absent_vehicles_or_named_large_id_first():
    """A link to a vehicle not in the line is skipped; (3, 2) names the same link as (2, 3)."""
    lim = dataclasses.replace(LIM, linked=frozenset({(3, 2), (1, 9)}))
    line = _line([_v(1, 0.0), _v(2, 30.0), _v(3, 80.0)], lim=lim)
    assert line.max_link == (2, 3) and line.lost_links == ((2, 3),)
    lonely = _line([_v(1, 0.0), _v(2, 30.0)], lim=lim)
    assert lonely.max_link is None and lonely.lost_links == ()


def test_a_mixed_fleets_link_carries_its_own_Delta():
    """Vehicle 3 reaches 40 m: 2-3 at 36 m has margin (40 - 36)/40 = 0.1 and is named
    before 1-2 at 44 m (margin 0.12 of 50 m); its Delta_ij is in the line."""
    lim = dataclasses.replace(LIM, vehicle_comm_m=((3, 40.0),))
    line = _line([_v(1, 0.0), _v(2, 44.0), _v(3, 80.0)], lim=lim)
    assert line.max_link == (2, 3) and line.max_link_comm_m == 40.0
    assert margins(line, lim).link == pytest.approx(0.1)


# ------------------------------------------------------------------- obstacles

def test_obstacle_distance_is_to_the_surface_and_the_nearest_obstacle_wins():
    """Vehicle 1 at the origin, vehicle 2 at x = 20. Obstacle a (radius 2) at x = -10:
    surface 8 m from 1; obstacle b (radius 1) at x = 27: surface 6 m from 2. b is named;
    listed the other way round too. Two at an equal 8 m: the first listed is named."""
    a = ObstacleSample("a", (-10.0, 0.0, 10.0), radius_m=2.0)
    b = ObstacleSample("b", (27.0, 0.0, 10.0), radius_m=1.0)
    vs = [_v(1, 0.0), _v(2, 20.0)]
    for obs in ((a, b), (b, a)):
        line = _line(vs, obs)
        assert line.min_obstacle == (2, "b") and line.min_obstacle_m == pytest.approx(6.0)
    c = ObstacleSample("c", (29.0, 0.0, 10.0), radius_m=1.0)     # 8 m from 2
    assert _line(vs, (a, c)).min_obstacle == (1, "a")
    assert _line(vs, (c, a)).min_obstacle == (2, "c")


def test_closing_speed_is_the_rate_the_surface_distance_shrinks():
    """Obstacle at x = 10 moving at -3 m/s toward vehicle 1 (at rest at the origin):
    d/dt |p - p_o| = -3, a closing speed of 3 m/s. Vehicle 2, 10 m to the side, sees it
    close at 3 * (10 / sqrt(200)) = 2.1213 m/s. Receding (+3 m/s): -3 m/s for vehicle 1 and
    -2.1213 m/s for vehicle 2, the largest."""
    vs = [_v(1, 0.0), _v(2, 0.0, 10.0)]
    line = _line(vs, [ObstacleSample("o", (10.0, 0.0, 10.0), (-3.0, 0.0, 0.0))])
    assert line.max_closing == (1, "o") and line.max_closing_mps == pytest.approx(3.0)
    away = _line(vs, [ObstacleSample("o", (10.0, 0.0, 10.0), (3.0, 0.0, 0.0))])
    assert away.max_closing_mps == pytest.approx(-3.0 * 10.0 / 200 ** 0.5)
    assert away.closing_over is None
    # the vehicle moving toward a still obstacle closes the same way
    moving = _line([_v(1, 0.0, v_enu_mps=(4.0, 0.0, 0.0))], [ObstacleSample("o", (10.0, 0, 10.0))])
    assert moving.max_closing_mps == pytest.approx(4.0)


def test_closing_is_judged_only_within_detection_and_the_fastest_obstacle_wins():
    """Detection 30 m of the surface: an obstacle whose surface is 31 m away is not looked
    at, one at 29 m is; a vehicle at an obstacle's centre (no direction) is skipped. Of two
    closing obstacles the faster (5 m/s vs 2 m/s) is named, in either order."""
    far = ObstacleSample("far", (31.0, 0.0, 10.0), (-50.0, 0.0, 0.0))
    assert _line([_v(1, 0.0)], [far]).max_closing is None
    edge = ObstacleSample("edge", (30.0, 0.0, 10.0), (-50.0, 0.0, 0.0))
    assert _line([_v(1, 0.0)], [edge]).max_closing is None      # 30 m: not < 30
    near = ObstacleSample("near", (29.0, 0.0, 10.0), (-5.0, 0.0, 0.0))
    slow = ObstacleSample("slow", (-20.0, 0.0, 10.0), (2.0, 0.0, 0.0))
    for obs in ((near, slow), (slow, near)):
        line = _line([_v(1, 0.0)], obs)
        assert line.max_closing == (1, "near") and line.max_closing_mps == pytest.approx(5.0)
    inside = _line([_v(1, 0.0), _v(2, 29.0)], [ObstacleSample("c", (29.0, 0.0, 10.0),
                                                              (-1.0, 0.0, 0.0))])
    assert inside.max_closing == (1, "c") and inside.max_closing_mps == pytest.approx(1.0)


def test_closing_over_is_against_each_vehicles_own_guarantee():
    """Vehicle 1 guarantees delta_o against 2 m/s, vehicle 2 has no figure (the 30 m/s
    envelope). An obstacle closing on 1 at 3 m/s exceeds 1's guarantee by 1 m/s; one closing
    on 2 at 6 m/s (the fastest) is within 2's: the excess names vehicle 1. Exactly at the
    guarantee is not over it. Of two obstacles over, the larger excess is named."""
    vs = [_v(1, 0.0, guaranteed_obstacle_mps=2.0), _v(2, 0.0, 100.0)]
    o1 = ObstacleSample("o1", (-10.0, 0.0, 10.0), (3.0, 0.0, 0.0))
    o2 = ObstacleSample("o2", (0.0, 110.0, 10.0), (0.0, -6.0, 0.0))
    line = _line(vs, [o1, o2])
    assert line.max_closing == (2, "o2") and line.max_closing_mps == pytest.approx(6.0)
    assert line.closing_over == (1, "o1", pytest.approx(3.0), 2.0)
    text = {a.key: a.text for a in alerts(line, LIM)}["closing:o1"]
    assert text == "obstacle o1 closes on vehicle 1 at 3.0 m/s > the 2.0 m/s it guarantees " \
                   "delta_o against"
    at = _line(vs, [ObstacleSample("o1", (-10.0, 0.0, 10.0), (2.0, 0.0, 0.0))])
    assert at.closing_over is None
    o3 = ObstacleSample("o3", (10.0, 0.0, 10.0), (-4.5, 0.0, 0.0))   # 2.5 m/s over
    for obs in ((o1, o3), (o3, o1)):
        assert _line(vs, obs).closing_over == (1, "o3", pytest.approx(4.5), 2.0)
    fast = _line([_v(1, 0.0)], [ObstacleSample("x", (20.0, 0.0, 10.0), (-31.0, 0.0, 0.0))])
    assert fast.closing_over == (1, "x", pytest.approx(31.0), 30.0)     # the envelope


# ---------------------------------------------------------------------- heights

def test_lowest_and_highest_height_and_ties_name_the_smaller_id():
    """Heights above home 4, 9, 4, 9 (vehicles 1-4) and one unknown: lowest 4 m (vehicle 1),
    highest 9 m (vehicle 2): on equal heights the smaller id is named both ways."""
    hs = (4.0, 9.0, 4.0, 9.0, None)
    vs = [_v(k + 1, 20.0 * k, height_above_home_m=h) for k, h in enumerate(hs)]
    line = _line(vs)
    assert (line.lowest_height_m, line.lowest_height) == (4.0, 1)
    assert (line.highest_height_m, line.highest_height) == (9.0, 2)
    assert _line([_v(1, 0.0)]).lowest_height_m is None


def test_nearest_ceiling_is_the_least_relative_room_under_each_ones_own_ceiling():
    """Config ceiling 100 m. Vehicle 1 at 85 m under it: room 15 %. Vehicle 2 at 18 m
    under its own fence ceiling of 20 m: room 10 %, nearest, named with the fence's
    source. Vehicle 3 has no height. With no ceiling anywhere: None."""
    lim = dataclasses.replace(LIM, max_height_m=100.0)
    vs = [_v(1, 0.0, height_above_home_m=85.0),
          _v(2, 20.0, height_above_home_m=18.0, max_height_m=20.0, ceiling_source="FENCE_ALT_MAX"),
          _v(3, 40.0)]
    assert nearest_ceiling(vs, lim) == (2, 18.0, 20.0, "FENCE_ALT_MAX")
    assert nearest_ceiling(vs[:1], lim) == (1, 85.0, 100.0, "mission.max_height_m")
    assert nearest_ceiling(vs[:1], LIM) is None
    assert nearest_ceiling(vs[:1], dataclasses.replace(LIM, max_height_m=0.0)) is None
    assert _line(vs, lim=lim).nearest_ceiling == (2, 18.0, 20.0, "FENCE_ALT_MAX")
    # the later one only when it has less room
    same = [_v(1, 0.0, height_above_home_m=90.0), _v(2, 20.0, height_above_home_m=90.0)]
    assert nearest_ceiling(same, lim)[0] == 1


# ---------------------------------------------------------- margins and alerts

def test_margins_are_relative_to_their_bounds():
    """Pair 6 m: (6 - 5)/5 = 0.2; obstacle surface 7.5 m: (7.5 - 5)/5 = 0.5; link 40 m of
    50: 0.2; floor 2 m with the vehicle at 3 m: 0.5; ceiling 20 m at 15 m: 0.25."""
    lim = dataclasses.replace(LIM, min_height_m=2.0, linked=frozenset({(1, 2), (2, 3)}))
    vs = [_v(1, 0.0, height_above_home_m=3.0), _v(2, 6.0, height_above_home_m=15.0,
                                                  max_height_m=20.0, ceiling_source="FENCE_ALT_MAX"),
          _v(3, 46.0, height_above_home_m=5.0)]
    line = _line(vs, [ObstacleSample("o", (0.0, -8.5, 10.0), radius_m=1.0)], lim=lim)
    mg = margins(line, lim)
    assert mg.pair == pytest.approx(0.2) and mg.obstacle == pytest.approx(0.5)
    assert mg.link == pytest.approx(0.2) and mg.floor == pytest.approx(0.5)
    assert mg.ceiling == pytest.approx(0.25)
    assert margins(line, LIM).floor is None                          # no floor configured
    assert margins(line, dataclasses.replace(LIM, min_height_m=0.0)).floor is None
    empty = margins(_line([]), LIM)
    assert (empty.pair, empty.obstacle, empty.link, empty.ceiling) == (None,) * 4


def _keys(line, lim=LIM):
    return {a.key for a in alerts(line, lim)}


def test_each_alert_fires_strictly_below_its_fraction():
    """10 % of delta = 5 m: a pair at 5.5 m (margin exactly 10 %) raises nothing, at 5.49 m
    it does; the obstacle likewise at 5.5 m of its surface; a link at 45 m (10 % of 50 m)
    raises nothing, at 45.01 m it does; the floor (2 m): 2.21 m nothing, 2.19 m the alert;
    a 100 m ceiling: 90 m nothing, 90.01 m the alert."""
    lim = dataclasses.replace(LIM, linked=frozenset({(1, 2)}), min_height_m=2.0,
                              max_height_m=100.0)

    def two(d, h=20.0):
        return [_v(1, 0.0, height_above_home_m=h), _v(2, d, height_above_home_m=20.0)]
    assert "pair" not in _keys(_line(two(5.5), lim=lim), lim)
    assert "pair" in _keys(_line(two(5.49), lim=lim), lim)
    o = lambda s: [ObstacleSample("o", (0.0, -s - 1.0, 10.0), radius_m=1.0)]
    assert "obstacle" not in _keys(_line(two(20.0), o(5.5), lim=lim), lim)
    assert "obstacle" in _keys(_line(two(20.0), o(5.49), lim=lim), lim)
    assert "link" not in _keys(_line(two(45.0), lim=lim), lim)
    assert "link" in _keys(_line(two(45.01), lim=lim), lim)
    assert "floor" not in _keys(_line(two(20.0, 2.21), lim=lim), lim)
    assert "floor" in _keys(_line(two(20.0, 2.19), lim=lim), lim)
    assert "ceiling" not in _keys(_line(two(20.0, 90.0), lim=lim), lim)
    assert "ceiling" in _keys(_line(two(20.0, 90.01), lim=lim), lim)
    assert _keys(_line(two(20.0), lim=lim), lim) == set()


def test_alert_texts_name_who_how_close_and_the_bound():
    """The texts the operator reads, with the numbers of the line: pair 1-2 at 5.2 m
    (margin 4 %), vehicle 2 4.8 m from obstacle o's surface (-4 %), link 1-3 at 47 m (6 %),
    vehicle 1 2.1 m above home (floor 2 m: 5 %), vehicle 3 at 96 m under a 100 m ceiling
    (4 %)."""
    lim = dataclasses.replace(LIM, linked=frozenset({(1, 3)}), min_height_m=2.0,
                              max_height_m=100.0)
    vs = [_v(1, 0.0, height_above_home_m=2.1), _v(2, 5.2), _v(3, 47.0, height_above_home_m=96.0)]
    line = _line(vs, [ObstacleSample("o", (5.2, -5.8, 10.0), radius_m=1.0)], lim=lim)
    got = {a.key: a.text for a in alerts(line, lim)}
    assert got == {
        "pair": "pair 1-2 at 5.20 m: margin 4% of delta = 5 m (< 10%)",
        "obstacle": "vehicle 2 to obstacle o at 4.80 m: margin -4% of delta_o = 5 m",
        "link": "linked pair 1-3 at 47.00 m: margin 6% of Delta = 50 m",
        "floor": "vehicle 1 at 2.10 m above home: margin 5% of min_height_m = 2 m",
        "ceiling": "vehicle 3 at 96.00 m above home: margin 4% of its ceiling "
                   "mission.max_height_m = 100 m",
    }


def test_a_mixed_fleets_link_alert_names_its_own_Delta():
    """Vehicle 2 reaches 30 m: 1-2 at 28 m is 7 % from its 30 m (alert), which the alert
    names instead of the fleet's 50 m."""
    lim = dataclasses.replace(LIM, linked=frozenset({(1, 2)}), vehicle_comm_m=((2, 30.0),))
    text = {a.key: a.text for a in alerts(_line([_v(1, 0.0), _v(2, 28.0)], lim=lim), lim)}
    assert text["link"] == "linked pair 1-2 at 28.00 m: margin 7% of Delta = 30 m"


# ------------------------------------------------------------- the bus payload

def test_the_published_line_rounds_and_says_connected():
    """lambda2 to 6 decimals, distances to 3; connected iff lambda2 > 1e-9 (None, a single
    vehicle, is not a disconnection); the extras carry what SwarmHealth has no field for."""
    lim = dataclasses.replace(LIM, linked=frozenset({(1, 2)}), min_height_m=2.0,
                              max_height_m=100.0)
    line = _line([_v(1, 0.0, height_above_home_m=3.0), _v(2, 20.0004, on_hold=True)],
                 [ObstacleSample("o", (0.0, 7.12345, 10.0))], lim=lim)
    h = to_swarm_health(line, lim, alerts(line, lim))
    assert isinstance(h, SwarmHealth) and h.connected is True
    assert (h.t_s, h.vehicles_total, h.vehicles_ok) == (3.0, 2, 2)
    assert h.lambda2 == 2.0 and h.min_separation_m == 20.0
    assert h.min_obstacle_separation_m == 7.123
    x = health_extra(h)
    assert x["max_link_m"] == 20.0 and x["max_link"] == [1, 2] and x["min_pair"] == [1, 2]
    assert x["min_obstacle"] == [1, "o"] and x["heard_edges"] == 1 and x["on_hold"] == [2]
    assert x["lowest_height_m"] == 3.0 and x["lowest_height"] == 1 and x["min_height_m"] == 2.0
    assert x["highest_height_m"] == 3.0 and x["highest_height"] == 1
    assert x["max_height_m"] == 100.0 and x["nearest_ceiling"] == [1, 3.0, 100.0,
                                                                   "mission.max_height_m"]
    assert (x["delta_m"], x["comm_radius_m"], x["delta_o_m"], x["envelope_mps"]) == \
        (5.0, 50.0, 5.0, 30.0)
    assert x["max_link_comm_m"] is None and x["max_closing_mps"] == 0.0 and x["alerts"] == []
    assert "mission" not in x
    cut = dataclasses.replace(line, lambda2=0.0)
    assert to_swarm_health(cut, lim, ()).connected is False
    assert to_swarm_health(dataclasses.replace(line, lambda2=1e-9), lim, ()).connected is False
    assert to_swarm_health(dataclasses.replace(line, lambda2=2e-9), lim, ()).connected is True
    lone = _line([_v(1, 0.0)])
    h1 = to_swarm_health(lone, LIM, ())
    assert h1.connected is True and h1.lambda2 is None and h1.min_separation_m is None


def test_the_published_ceiling_is_the_nearest_vehicles_own():
    """A fence ceiling of 20 m on the vehicle nearest its ceiling is the one published;
    without a height under a ceiling, the config's (here none)."""
    vs = [_v(1, 0.0, height_above_home_m=18.0, max_height_m=20.0,
             ceiling_source="FENCE_ALT_MAX")]
    lim = dataclasses.replace(LIM, max_height_m=100.0)
    assert health_extra(to_swarm_health(_line(vs, lim=lim), lim, ()))["max_height_m"] == 20.0
    assert health_extra(to_swarm_health(_line([_v(1, 0.0)]), LIM, ()))["max_height_m"] is None


def test_the_published_mission_keeps_what_the_watch_shows():
    """The mission dict goes out with its display keys only (the centroid stays home)."""
    m = {"source": "route", "progress_m": 10.0, "length_m": 44.0, "loop": False,
         "reference_enu_m": [1.0, 2.0, 3.0], "tracking_error_m": 0.5,
         "altitude_error_max_m": None, "altitude_error_vehicle": None, "end_s": 12.0,
         "t_mission_s": 4.0, "centroid_enu_m": [9.0, 9.0, 9.0]}
    line = dataclasses.replace(_line([_v(1, 0.0), _v(2, 20.0)]), mission=m)
    x = health_extra(to_swarm_health(line, LIM, ()))
    assert x["mission"] == {k: v for k, v in m.items() if k != "centroid_enu_m"}


def test_the_published_text_fits_1024_bytes_keeping_the_first_alerts():
    """Forty long alerts do not fit the 1024-byte text: the last ones are dropped until it
    fits, the first ones kept in order."""
    line = _line([_v(1, 0.0), _v(2, 20.0)])
    found = tuple(Alert(f"k{k}", f"alert number {k:02d} " + "x" * 40) for k in range(40))
    h = to_swarm_health(line, LIM, found)
    kept = health_extra(h)["alerts"]
    assert len(h.text) <= 1024 and 0 < len(kept) < 40
    assert kept == [a.text for a in found[:len(kept)]]
    one_more = json.loads(h.text)
    one_more["alerts"].append(found[len(kept)].text)
    assert len(json.dumps(one_more, separators=(",", ":"))) > 1024


@pytest.mark.parametrize("text,want", [("", {}), ("not json", {}), ("[1, 2]", {}),
                                       ('{"a": 1}', {"a": 1})])
def test_health_extra_is_empty_unless_the_text_is_our_json_object(text, want):
    assert health_extra(SwarmHealth(0.0, 1, 1, text=text)) == want


# ------------------------------------------------------------- from the config

def _cfg(path, **mission):
    cfg = config.load(path)
    if mission:
        cfg = cfg.model_copy(update={"mission": cfg.mission.model_copy(update=mission)})
    return cfg


def _with_safety(cfg, **kw):
    ctrl = cfg.controller
    return cfg.model_copy(update={"controller": ctrl.model_copy(
        update={"safety": ctrl.safety.model_copy(update=kw)})})


def test_floor_barrier_and_envelope_follow_the_law_flown():
    """With the safety layer the floor barrier is max(margin_m, 1 m) above min_height_m and
    the envelope the measured 30 m/s; with the paper's law alone no barrier and 8 m/s; a
    configured mission.obstacle_envelope_mps wins."""
    cbf, paper = config.load("configs/paper-6dof.yaml"), config.load("configs/paper.yaml")
    assert floor_barrier_m(cbf) == 1.0                        # margin 0.3 < 1
    assert floor_barrier_m(_with_safety(cbf, margin_m=2.5)) == 2.5
    assert floor_barrier_m(paper) == 0.0
    assert obstacle_envelope_mps(cbf) == 30.0 and obstacle_envelope_mps(paper) == 8.0
    assert obstacle_envelope_mps(_cfg("configs/paper.yaml", obstacle_envelope_mps=12.0)) == 12.0


def test_limits_from_the_config():
    """paper-6dof: delta 5, Delta 50, delta_o 5, eps 0.1; detection the comm radius when
    not configured; min height 2 m, no ceiling; no mixed radios; d_o 15 m."""
    cfg = config.load("configs/paper-6dof.yaml")
    lim = limits_from_config(cfg, alert_fraction=0.25)
    assert (lim.delta_m, lim.comm_radius_m, lim.delta_o_m, lim.eps_m, lim.detection_m) == \
        (5.0, 50.0, 5.0, 0.1, 50.0)
    assert lim.linked == initial_links(cfg) and lim.linked and \
        all(a < b for a, b in lim.linked)
    assert (lim.alert_fraction, lim.envelope_mps, lim.min_height_m, lim.max_height_m) == \
        (0.25, 30.0, 2.0, None)
    assert (lim.vehicle_comm_m, lim.obstacle_active_m, lim.floor_barrier_m) == ((), 15.0, 1.0)
    assert limits_from_config(cfg, envelope_mps=7.0).envelope_mps == 7.0
    assert limits_from_config(cfg).alert_fraction == 0.1
    mixed = limits_from_config(config.load("configs/mixed-fleet.yaml"))
    assert dict(mixed.vehicle_comm_m) == {1: 50.0, 2: 50.0, 3: 50.0, 4: 35.0, 5: 35.0}
    capped = limits_from_config(_cfg("configs/paper-6dof.yaml", max_height_m=80.0))
    assert capped.max_height_m == 80.0


def test_the_published_text_is_compact_json_cut_at_exactly_1024_characters():
    """The extras go as compact JSON (no spaces after separators, to fit more in the 1024
    characters); an alert that brings the text to exactly 1024 characters is kept, one that
    brings it to 1025 is dropped."""
    line = _line([_v(1, 0.0), _v(2, 20.0)])
    bare = to_swarm_health(line, LIM, ()).text
    assert bare == json.dumps(json.loads(bare), separators=(",", ":"))
    room = 1024 - len(bare) - 2                  # the alert's text goes in with its quotes
    fits = to_swarm_health(line, LIM, (Alert("k", "x" * room),))
    assert len(fits.text) == 1024 and health_extra(fits)["alerts"] == ["x" * room]
    over = to_swarm_health(line, LIM, (Alert("k", "x" * (room + 1)),))
    assert health_extra(over)["alerts"] == [] and over.text == bare
    many = to_swarm_health(line, LIM, tuple(Alert(f"k{k}", f"a {k} " + "y" * 60)
                                            for k in range(30)))
    assert many.text == json.dumps(json.loads(many.text), separators=(",", ":"))


def test_the_published_lambda2_keeps_six_decimals():
    """The path of four vehicles 20 m apart, each hearing the next: lambda2 = 2 - sqrt(2)
    = 0.585786 (6 decimals)."""
    vs = [_v(k + 1, 20.0 * k, heard=frozenset({k + 2}) if k < 3 else frozenset())
          for k in range(4)]
    line = _line(vs)
    assert to_swarm_health(line, LIM, ()).lambda2 == 0.585786


def test_relative_room_decides_which_link_and_which_ceiling_is_nearest():
    """Relative, not absolute-times-bound: link 2-3 at 30 m of its 40 m (25 % left) vs 1-2
    at 40 m of 50 m (20 % left): 1-2 is named. Vehicle 1 at 10 m under a 20 m fence (50 %)
    vs vehicle 2 at 95 m under the 100 m config ceiling (5 %): vehicle 2."""
    lim = dataclasses.replace(LIM, vehicle_comm_m=((3, 40.0),))
    line = _line([_v(1, 0.0), _v(2, 40.0), _v(3, 70.0)], lim=lim)
    assert line.max_link == (1, 2) and line.max_link_comm_m == 50.0
    vs = [_v(1, 0.0, height_above_home_m=10.0, max_height_m=20.0, ceiling_source="FENCE_ALT_MAX"),
          _v(2, 20.0, height_above_home_m=95.0)]
    assert nearest_ceiling(vs, dataclasses.replace(LIM, max_height_m=100.0))[0] == 2


def test_the_floor_alert_fires_strictly_below_its_fraction():
    """A 5 m floor: 5.5 m above home is exactly 10 % (no alert), 5.49 m is below."""
    lim = dataclasses.replace(LIM, min_height_m=5.0)
    assert "floor" not in _keys(_line([_v(1, 0.0, height_above_home_m=5.5)], lim=lim), lim)
    assert "floor" in _keys(_line([_v(1, 0.0, height_above_home_m=5.49)], lim=lim), lim)


def test_closing_near_an_obstacles_centre_and_ties_between_obstacles():
    """A vehicle 0.5 m from a point obstacle closing at 2 m/s is judged (only a vehicle at
    the centre itself has no direction). Two obstacles closing equally fast (3 m/s): the
    first listed is named, for the fastest and for the excess over a guarantee. The
    excess is that of the vehicle it concerns (vehicle 2 guarantees 2 m/s, vehicle 1 the
    envelope)."""
    near = _line([_v(1, 0.0)], [ObstacleSample("p", (0.5, 0.0, 10.0), (-2.0, 0.0, 0.0))])
    assert near.max_closing == (1, "p") and near.max_closing_mps == pytest.approx(2.0)
    vs = [_v(1, 0.0, 100.0), _v(2, 0.0, guaranteed_obstacle_mps=2.0)]
    a = ObstacleSample("a", (-10.0, 0.0, 10.0), (3.0, 0.0, 0.0))
    b = ObstacleSample("b", (10.0, 0.0, 10.0), (-3.0, 0.0, 0.0))
    line = _line(vs, [a, b])
    assert line.max_closing == (2, "a") and line.closing_over == (2, "a", pytest.approx(3.0), 2.0)
    assert _line(vs, [b, a]).closing_over[1] == "b"
