"""Formation reconfiguration (swarmctl/agent/reconfigure.py), pure: the d_ij table a
``formation_set`` asks for, its checks, and the blend to it.

Facts (the config and Assumption 2 with the safety layer, configs/paper-6dof.yaml:
Delta = 50 m, eps = 0.1 m, delta = 5 m, margin 0.3 m, so every d_ij > 5.4 m and a linked
pair's < 49.6 m; configs/mixed-fleet.yaml: vehicles 4 and 5 carry Delta_i = 35 m, so
Delta_ij = min(Delta_i, Delta_j) and a linked pair with one of them must stay below
49.6 - (50 - 35) = 34.6 m):
- exactly one of distance_m / pairs / shape / preset; pairs not named keep the table in
  force (the last accepted request's, else the config's); a shape's d_ij are the
  distances of its offsets, a preset's capped at Delta_ij;
- the linked pairs' distances must embed in R^3: triangle inequality (1e-6 relative
  slack for rounding), Gram matrix of the centred squared distances positive
  semidefinite of rank <= 3;
- the blend is the smoothstep 3x^2 - 2x^3 of (t - start) / duration, clamped to [0, 1];
- the timing: duration in [0, 3600] s (default 10), delay in [0, 600] s (default 1), or
  an absolute start no more than 0.5 s in the past.
"""
import itertools
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent import reconfigure as rc

CFG = config.load("configs/paper-6dof.yaml")          # 1, 2, 3 all linked, d_ij 40 m
MIXED = config.load("configs/mixed-fleet.yaml")
LO, _, HI, _ = config.holdable_distances(CFG)


def refused(fn, *a, match):
    with pytest.raises(rc.FormationError) as e:
        fn(*a)
    assert match in str(e.value), str(e.value)
    return str(e.value)


# --- names and numbers ----------------------------------------------------------
def test_a_pair_is_keyed_smaller_id_first():
    assert rc.pair_key(3, 1) == (1, 3) and rc.pair_key(1, 3) == (1, 3)
    k = rc.pair_key(np.int64(5), 2.0)
    assert k == (2, 5) and all(type(x) is int for x in k)


@pytest.mark.parametrize("name, key", [("1-2", (1, 2)), ("2-1", (1, 2)), (" 3 - 10 ", (3, 10))])
def test_pair_names_read_as_two_ids(name, key):
    assert rc.parse_pair_name(name) == key


@pytest.mark.parametrize("name, why", [
    ("1-2-3", "expected 'I-J'"), ("12", "expected 'I-J'"), ("a-2", "expected 'I-J'"),
    ("1-", "expected 'I-J'"), ("-1-2", "expected 'I-J'"), ("1-1", "cannot pair with itself")])
def test_bad_pair_names_are_refused(name, why):
    msg = refused(rc.parse_pair_name, name, match=why)
    assert msg.startswith(f"pair {name!r}: ")


@pytest.mark.parametrize("x", [True, "30", None, float("inf"), -float("inf"), float("nan"), [1]])
def test_only_finite_numbers_pass(x):
    msg = refused(rc._finite_number, x, "speed", match="speed must be a finite number")
    assert msg == f"speed must be a finite number, got {x!r}"


def test_finite_numbers_come_back_as_floats():
    assert rc._finite_number(3, "x") == 3.0 and type(rc._finite_number(3, "x")) is float
    assert rc._finite_number(-2.5, "x") == -2.5


def test_the_linked_pairs_of_a_mixed_fleet_are_its_initial_edges():
    assert rc.linked_pairs(MIXED) == {(1, 2), (1, 3), (1, 4), (2, 3), (2, 5)}


def test_config_distances_cover_every_pair_with_the_configs_values():
    d = rc.config_distances(MIXED)
    assert len(d) == 10
    assert d[(1, 2)] == 42.0 and d[(1, 4)] == 28.0 and d[(4, 5)] == 30.0


# --- distances_from_args --------------------------------------------------------
@pytest.mark.parametrize("args", [{}, {"distance_m": None}, {"distance_m": 30, "preset": {}},
                                  {"pairs": {"1-2": 30}, "shape": {}}])
def test_exactly_one_kind_of_table_is_asked_for(args):
    msg = refused(rc.distances_from_args, CFG, args, match="give exactly one of")
    assert msg == "give exactly one of distance_m, pairs, shape, preset"


def test_distance_m_sets_every_pair():
    assert rc.distances_from_args(CFG, {"distance_m": 30}) == {(1, 2): 30.0, (1, 3): 30.0,
                                                               (2, 3): 30.0}
    refused(rc.distances_from_args, CFG, {"distance_m": "30"}, match="distance_m must be")


def test_pairs_not_named_keep_the_table_in_force_else_the_configs():
    t = rc.distances_from_args(CFG, {"pairs": {"2-1": 30}})
    assert t == {(1, 2): 30.0, (1, 3): 40.0, (2, 3): 40.0}
    t = rc.distances_from_args(CFG, {"pairs": {"1-2": 30}},
                               {(1, 3): 35, (2, 3): 36.0, (7, 8): 1.0})
    assert t == {(1, 2): 30.0, (1, 3): 35.0, (2, 3): 36.0}        # (7, 8) is not a pair here
    assert all(type(v) is float for v in t.values())


@pytest.mark.parametrize("pairs, why", [
    ({}, "pairs must be a non-empty mapping"), ([("1-2", 30)], "pairs must be a non-empty"),
    ({"1-9": 30}, "pair 1-9: vehicle 9 is not in the swarm"),
    ({"0-1": 30}, "pair 0-1: vehicle 0 is not in the swarm"),
    ({"1-2": float("nan")}, "pairs[1-2] must be a finite number")])
def test_bad_pairs_are_refused(pairs, why):
    msg = refused(rc.distances_from_args, CFG, {"pairs": pairs}, match=why)
    assert msg.startswith(why)


def test_the_pairs_refusal_says_what_a_pair_is():
    assert refused(rc.distances_from_args, CFG, {"pairs": {}}, match="pairs") == \
        "pairs must be a non-empty mapping 'I-J' -> metres"


def test_a_shape_gives_the_distances_of_its_offsets():
    t = rc.distances_from_args(CFG, {"shape": {"1": [0, 0, 0], "2": [3, 4, 0],
                                               "3": (0, 0, 12)}})
    assert t == {(1, 2): 5.0, (1, 3): 12.0, (2, 3): 13.0}


@pytest.mark.parametrize("shape, why", [
    ([[0, 0, 0]] * 3, "shape must map vehicle id -> [x, y, z] offset"),
    ({"1": [0, 0, 0], "x": [1, 0, 0]}, "shape: vehicle x is not in the swarm"),
    ({"1": [0, 0, 0], "4": [1, 0, 0]}, "shape: vehicle 4 is not in the swarm"),
    ({"1": [0, 0], "2": [1, 0, 0], "3": [2, 0, 0]}, "shape[1]: expected [x, y, z]"),
    ({"1": "abc", "2": [1, 0, 0], "3": [2, 0, 0]}, "shape[1]: expected [x, y, z]"),
    ({"1": [0, 0, 0, 0], "2": [1, 0, 0], "3": [2, 0, 0]}, "shape[1]: expected [x, y, z]"),
    ({"1": [0, 0, None], "2": [1, 0, 0], "3": [2, 0, 0]}, "shape[1] must be a finite number"),
    ({"2": [1, 0, 0]}, "shape: no offset for vehicles [1, 3]")])
def test_bad_shapes_are_refused(shape, why):
    assert refused(rc.distances_from_args, CFG, {"shape": shape}, match=why).startswith(why)


def test_a_presets_distances_are_its_slots_capped_at_delta_ij():
    """A line of 5 spaced 20 m: slot distances 20 k; a pair beyond Delta_ij is at Delta_ij
    (1-5: 80 m apart, Delta_15 = min(50, 35) = 35 m; 1-4: 60 m, 35 m; 1-3: 40 m; 2-5: 60
    m, 35 m; 1-... with Delta 50 both: 50)."""
    t = rc.distances_from_args(MIXED, {"preset": {"type": "line", "spacing_m": 20}})
    assert t[(1, 2)] == pytest.approx(20.0) and t[(1, 3)] == pytest.approx(40.0)
    assert t[(1, 4)] == 35.0 and t[(1, 5)] == 35.0 and t[(2, 5)] == 35.0
    assert t[(2, 4)] == 35.0 and t[(3, 4)] == pytest.approx(20.0)
    t = rc.distances_from_args(MIXED, {"preset": {"type": "line", "spacing_m": 30}})
    assert t[(1, 3)] == 50.0                      # 60 m apart, both Delta_i 50 m


# --- presets --------------------------------------------------------------------
def test_preset_offsets_are_the_shapes_centred_and_turned_by_the_heading():
    off = rc.preset_offsets(CFG, {"type": "line", "spacing_m": 10})
    assert off.tolist() == [[-10, 0, 0], [0, 0, 0], [10, 0, 0]]
    off = rc.preset_offsets(CFG, {"type": "line", "spacing_m": 10, "heading_deg": 90})
    assert off == pytest.approx(np.array([[0, -10, 0], [0, 0, 0], [0, 10, 0]]), abs=1e-12)


@pytest.mark.parametrize("preset, why", [
    ("line", "preset must be a mapping {type, spacing_m[, heading_deg]}"),
    ({"type": "custom", "spacing_m": 10}, "preset type 'custom': expected one of "
                                          "line, ring, grid, wedge"),
    ({"type": "star", "spacing_m": 10}, "preset type 'star'"),
    ({"spacing_m": 10}, "preset type None"),
    ({"type": "ring"}, "preset spacing_m must be a finite number, got None"),
    ({"type": "ring", "spacing_m": 10, "heading_deg": "north"}, "preset heading_deg must be"),
    ({"type": "ring", "spacing_m": -10}, "shape ring: spacing_m must be a positive number")])
def test_bad_presets_are_refused(preset, why):
    assert refused(rc.preset_offsets, CFG, preset, match=why).startswith(why)


def test_a_custom_preset_is_refused_naming_the_types_a_preset_can_be():
    assert refused(rc.preset_offsets, CFG, {"type": "custom", "spacing_m": 1}, match="") == \
        "preset type 'custom': expected one of line, ring, grid, wedge"


def test_a_preset_edge_between_vehicles_not_linked_is_refused():
    """Line of 5 spaced 10 m: the first pair in id order within Delta_ij - eps but not an
    initial edge is 2-4 (20 m apart, Delta_24 = 35 m; 1-2, 1-3, 1-4, 2-3 are edges and 1-5
    is 40 m > 34.9 m apart)."""
    off = rc.preset_offsets(MIXED, {"type": "line", "spacing_m": 10})
    msg = refused(rc.check_preset_edges, MIXED, off, match="the shape puts 2 and 4 20.00 m apart")
    assert msg.endswith("within Delta, but they are not an initial edge (only initial edges "
                        "attract)")
    rc.check_preset_edges(CFG, rc.preset_offsets(CFG, {"type": "ring", "spacing_m": 30}))


def test_the_bound_of_a_linked_pair_with_a_short_range_vehicle_is_lowered_with_its_delta():
    assert rc._linked_bound_m(MIXED, HI, 1, 2) == pytest.approx(49.6)
    assert rc._linked_bound_m(MIXED, HI, 4, 1) == pytest.approx(34.6)
    assert rc._linked_bound_m(MIXED, 40.0, 2, 5) == pytest.approx(25.0)


def test_a_preset_that_stretches_a_linked_pair_past_its_bound_quotes_the_spacing():
    """Ring of 3 with side s: every pair s apart; linked, so s < 49.6 m."""
    off = rc.preset_offsets(CFG, {"type": "ring", "spacing_m": 49.6})
    msg = refused(rc.check_preset_links, CFG, off, {"type": "ring", "spacing_m": 49.6},
                  match="preset ring with spacing 49.6 m puts the linked pair 1-2 49.60 m "
                        "apart: it must be < 49.6 m = Delta - eps - safety.margin_m")
    assert msg.endswith("; give a smaller --spacing")
    off = rc.preset_offsets(CFG, {"type": "ring", "spacing_m": 49.59})
    rc.check_preset_links(CFG, off, {"type": "ring", "spacing_m": 49.59})


def test_a_preset_link_bound_is_the_pairs_own_in_a_mixed_fleet():
    """1-4 linked with Delta_14 = 35 m: a grid whose 1-4 slots are 34.6 m apart is refused."""
    off = np.zeros((5, 3))
    off[3] = [34.6, 0, 0]
    refused(rc.check_preset_links, MIXED, off, {"type": "grid", "spacing_m": 1},
            match="linked pair 1-4 34.60 m apart: it must be < 34.6 m")
    off[3] = [34.5, 0, 0]
    off[4] = [0, 24.9, 0]           # 2-5: 24.9 m, far below 34.6 m
    rc.check_preset_links(MIXED, off, {"type": "grid", "spacing_m": 1})


# --- check_distances ------------------------------------------------------------
def test_every_pair_must_be_strictly_beyond_the_closest_the_safety_layer_allows():
    t = {(1, 2): LO, (1, 3): 40.0, (2, 3): 40.0}
    msg = refused(rc.check_distances, CFG, t, match="d_1-2 = 5.4 m must be > 5.4 m = delta + eps")
    rc.check_distances(CFG, {(1, 2): LO + 1e-9, (1, 3): 40.0, (2, 3): 40.0})
    assert msg.startswith("d_1-2")


def test_a_linked_pair_must_stay_strictly_within_its_bound():
    t = {(1, 2): 40.0, (1, 3): 40.0, (2, 3): HI}
    msg = refused(rc.check_distances, CFG, t, match="d_2-3 = 49.6 m must be < 49.6 m = Delta")
    assert msg.endswith("for the linked pair 2-3")
    rc.check_distances(CFG, {(1, 2): 40.0, (1, 3): 40.0, (2, 3): HI - 1e-9})


def test_a_pair_not_linked_may_be_as_far_apart_as_it_likes_but_a_mixed_link_may_not():
    t = rc.config_distances(MIXED)
    t[(4, 5)] = 80.0                  # not linked: free
    rc.check_distances(MIXED, t)
    t[(1, 4)] = 34.6                  # linked, Delta_14 = 35 m: bound 34.6 m
    refused(rc.check_distances, MIXED, t, match="d_1-4 = 34.6 m must be < 34.6 m = ")


def test_check_distances_checks_realisability_of_the_linked_pairs():
    refused(rc.check_distances, CFG, {(1, 2): 10.0, (1, 3): 12.0, (2, 3): 30.0},
            match="triangle inequality")


# --- check_realisable -----------------------------------------------------------
@pytest.mark.parametrize("table, text", [
    ({(1, 2): 30.0, (1, 3): 10.0, (2, 3): 12.0}, "d_1-2 = 30 m > d_1-3 + d_2-3 = 22 m"),
    ({(1, 2): 10.0, (1, 3): 30.0, (2, 3): 12.0}, "d_1-3 = 30 m > d_1-2 + d_3-2 = 22 m"),
    ({(1, 2): 10.0, (1, 3): 12.0, (2, 3): 30.0}, "d_2-3 = 30 m > d_2-1 + d_3-1 = 22 m"),
])
def test_each_side_of_a_linked_triangle_is_checked_and_named(table, text):
    msg = refused(rc.check_realisable, [3, 2, 1], table, match=text)
    assert msg == f"not realisable: {text} (triangle inequality)"


def test_the_triangle_inequality_allows_collinear_points_and_rounding_only():
    """d_12 = d_13 + d_23 is three points on a line; 1e-6 relative slack for rounding."""
    rc.check_realisable([1, 2, 3], {(1, 2): 22.0, (1, 3): 10.0, (2, 3): 12.0})
    rc.check_realisable([1, 2, 3], {(1, 2): 22.0 * (1 + 0.9e-6), (1, 3): 10.0, (2, 3): 12.0})
    refused(rc.check_realisable, [1, 2, 3], {(1, 2): 22.0 * (1 + 1.1e-6), (1, 3): 10.0,
                                            (2, 3): 12.0}, match="triangle inequality")


def test_a_triangle_with_a_pair_not_linked_is_not_checked():
    t = {(1, 2): 30.0, (1, 3): 10.0, (2, 3): 12.0}
    rc.check_realisable([1, 2, 3], t, linked={(1, 3), (2, 3)})
    refused(rc.check_realisable, [1, 2, 3], t, match="triangle")     # linked=None: all pairs


def _tetra(edge=10.0, ids=(1, 2, 3, 4)):
    return {rc.pair_key(a, b): edge for a, b in itertools.combinations(ids, 2)}


def test_four_points_must_make_a_euclidean_tetrahedron():
    rc.check_realisable([1, 2, 3, 4], _tetra())                     # regular tetrahedron
    bad = _tetra()
    bad[(1, 2)] = 19.9                     # every triangle holds; no tetrahedron has these
    msg = refused(rc.check_realisable, [1, 2, 3, 4], bad, match="not realisable in 3-D: the "
                                                                "distances are not Euclidean")
    assert "(Gram matrix eigenvalue -" in msg and msg.endswith(" < 0)")


def test_a_nearly_flat_tetrahedron_is_not_refused_for_rounding():
    """A square of side 10 (diagonals 10 sqrt 2): Euclidean, planar, one Gram eigenvalue 0;
    the eigenvalue of rounding is far within 1e-6 of the largest."""
    t = _tetra()
    t[(1, 3)] = t[(2, 4)] = 10.0 * math.sqrt(2.0)
    rc.check_realisable([1, 2, 3, 4], t)


def test_five_points_at_equal_distances_need_four_dimensions():
    five = [1, 2, 3, 4, 5]
    msg = refused(rc.check_realisable, five, _tetra(10.0, five), match="Gram rank > 3")
    assert msg == "not realisable in 3-D: the distances need 4 dimensions (Gram rank > 3)"


def test_without_every_pair_linked_each_linked_4_clique_is_checked():
    five = [1, 2, 3, 4, 5]
    t = _tetra(10.0, five)
    bad = dict(t)
    bad[(1, 2)] = 19.9
    clique = set(_tetra())                              # 1-2-3-4 linked, 5 hangs off 4
    refused(rc.check_realisable, five, bad, clique | {(4, 5)}, match="not Euclidean")
    rc.check_realisable(five, t, clique | {(4, 5)})     # the regular tetrahedron holds
    rc.check_realisable(five, bad, {(1, 2), (2, 3), (3, 4), (4, 5)})    # no 4-clique


def test_the_4_clique_check_stops_beyond_20_vehicles():
    """combinations of 4 out of N grows as N^4: only up to 20 vehicles."""
    for n, checked in ((20, True), (21, False)):
        ids = list(range(1, n + 1))
        t = {rc.pair_key(a, b): 50.0 for a, b in itertools.combinations(ids, 2)}
        t.update(_tetra())
        t[(1, 2)] = 19.9
        linked = set(_tetra()) | {(4, 5)}
        if checked:
            refused(rc.check_realisable, ids, t, linked, match="not Euclidean")
        else:
            rc.check_realisable(ids, t, linked)


def test_three_points_with_valid_triangles_need_no_gram_check():
    rc.check_realisable([1, 2, 3], {(1, 2): 3.0, (1, 3): 4.0, (2, 3): 5.0})


def test_the_gram_tolerance_is_relative_to_the_largest_eigenvalue_or_one():
    """Points in 4 dimensions along a tiny 4th axis: refused once that axis' eigenvalue is
    above 1e-6 x max(largest, 1)."""
    def table(h):
        pts = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                        [0.25, 0.25, 0.25, h]], float)
        return {rc.pair_key(a + 1, b + 1): float(np.linalg.norm(pts[a] - pts[b]))
                for a, b in itertools.combinations(range(5), 2)}
    # the 4th eigenvalue is about h^2 * 4/5: 1e-8 below, 1e-4 above the tolerance (~1e-6)
    rc._check_gram([1, 2, 3, 4, 5], table(1e-4))
    with pytest.raises(rc.FormationError, match="need 4 dimensions"):
        rc._check_gram([1, 2, 3, 4, 5], table(1e-2))


# --- heights ----------------------------------------------------------------------
def test_the_climb_range_is_relative_to_the_start_and_includes_it():
    assert rc.climb_range_m([0, 0, 10], [[0, 0, 5], [9, 9, 20]]) == (-5.0, 10.0)
    assert rc.climb_range_m([0, 0, 10], [[0, 0, 12], [0, 0, 15]]) == (0.0, 5.0)
    assert rc.climb_range_m([0, 0, 10], [[0, 0, 8]]) == (-2.0, 0.0)
    assert rc.climb_range_m([0, 0, 10], []) == (0.0, 0.0)


def test_a_route_down_to_the_floor_is_refused_at_it_and_not_above():
    """10 m above home, a route 7 m lower: 3 m; floor 3 m -> refused (at or below)."""
    why = rc.height_refusal(2, 10.0, -7.0, 0.0, 3.0, None)
    assert why == ("vehicle 2 would fly 3.0 m above home, at or below mission.min_height_m = "
                   "3 m (it is at 10.0 m, the route takes the formation 7.0 m lower)")
    assert rc.height_refusal(2, 10.0, -6.99, 0.0, 3.0, None) is None


def test_a_level_route_is_admitted_below_the_floor():
    """A vehicle still climbing to the formation (below the floor) may fly a level route."""
    assert rc.height_refusal(2, 1.0, 0.0, 0.0, 3.0, 30.0) is None
    assert rc.height_refusal(2, 1.0, -0.1, 0.0, 3.0, 30.0) is not None
    assert rc.height_refusal(2, 40.0, 0.0, 0.0, 3.0, 30.0) is None
    assert rc.height_refusal(2, 40.0, 0.0, 0.1, 3.0, 30.0) is not None


def test_a_route_up_to_the_ceiling_is_refused_at_it_and_not_below():
    why = rc.height_refusal(3, 20.0, 0.0, 10.0, 3.0, 30.0)
    assert why == ("vehicle 3 would fly 30.0 m above home, at or above mission.max_height_m = "
                   "30 m (it is at 20.0 m, the route takes the formation 10.0 m higher)")
    assert rc.height_refusal(3, 20.0, 0.0, 9.99, 3.0, 30.0) is None
    assert rc.height_refusal(3, 20.0, 0.0, 1000.0, 3.0, None) is None     # no ceiling


def test_an_unknown_height_admits_every_route():
    assert rc.height_refusal(1, None, -100.0, 100.0, 3.0, 30.0) is None


def test_the_floor_is_checked_before_the_ceiling():
    why = rc.height_refusal(1, 10.0, -8.0, 25.0, 3.0, 30.0)
    assert "min_height_m" in why


# --- the blend ------------------------------------------------------------------
@pytest.mark.parametrize("x, y", [(-1.0, 0.0), (0.0, 0.0), (0.25, 0.15625), (0.5, 0.5),
                                  (0.75, 0.84375), (1.0, 1.0), (3.0, 1.0)])
def test_smoothstep_is_3x2_minus_2x3_clamped(x, y):
    assert rc.smoothstep(x) == pytest.approx(y, abs=1e-15)


def test_a_schedule_blends_each_neighbour_from_its_value_to_the_new_one():
    s = rc.Schedule(10.0, 4.0, {2: 40.0, 3: 20.0}, {2: 30.0, 3: 30.0})
    assert s.desired_at(9.0) == {2: 40.0, 3: 20.0}
    assert s.desired_at(11.0) == {2: pytest.approx(40.0 - 10 * 0.15625),
                                  3: pytest.approx(20.0 + 10 * 0.15625)}
    assert s.desired_at(12.0) == {2: 35.0, 3: 25.0}
    assert s.desired_at(99.0) == {2: 30.0, 3: 30.0}
    assert not s.done(13.99) and s.done(14.0)


def test_a_zero_duration_schedule_steps_at_its_start():
    s = rc.Schedule(10.0, 0.0, {2: 40.0}, {2: 30.0})
    assert s.fraction(9.999) == 0.0 and s.fraction(10.0) == 1.0
    assert s.desired_at(10.0) == {2: 30.0}
    assert not s.done(9.999) and s.done(10.0)


def test_a_schedule_blends_the_slots_too():
    s = rc.Schedule(0.0, 2.0, {}, {}, slots_from={1: [0.0, 0.0, 0.0], 2: [10.0, 0, 0]},
                    slots_to={1: [4.0, 0.0, 0.0], 2: [10.0, 8, 0]})
    at = s.slots_at(1.0)
    assert set(at) == {1, 2}
    assert at[1].tolist() == [2.0, 0.0, 0.0] and at[2].tolist() == [10.0, 4.0, 0.0]
    assert s.slots_at(5.0)[2].tolist() == [10.0, 8.0, 0.0]
    assert rc.Schedule(0.0, 2.0, {}, {}).slots_at(1.0) is None


# --- timing ---------------------------------------------------------------------
def test_timing_defaults_to_a_10_s_blend_1_s_after_receipt():
    assert rc.timing_from_args({}, 100.0) == (101.0, 10.0)
    assert rc.timing_from_args({"delay_s": 0, "duration_s": 0}, 100.0) == (100.0, 0.0)
    assert rc.timing_from_args({"delay_s": 600, "duration_s": 3600}, 100.0) == (700.0, 3600.0)


@pytest.mark.parametrize("args, why", [
    ({"duration_s": -0.001}, "duration_s must be in [0, 3600] s"),
    ({"duration_s": 3600.001}, "duration_s must be in [0, 3600] s"),
    ({"duration_s": "10"}, "duration_s must be a finite number"),
    ({"delay_s": -0.001}, "delay_s must be in [0, 600] s"),
    ({"delay_s": 600.001}, "delay_s must be in [0, 600] s"),
    ({"delay_s": float("nan")}, "delay_s must be a finite number"),
    ({"delay_s": 1, "start_s": 101}, "give start_s or delay_s, not both"),
    ({"start_s": "101"}, "start_s must be a finite number"),
    ({"start_s": 99.49}, "start_s = 99.49 s is in the past (vehicle time 100.00 s)")])
def test_timing_refusals(args, why):
    assert refused(rc.timing_from_args, args, 100.0, match=why).startswith(why)


def test_an_absolute_start_up_to_half_a_second_late_starts_now():
    assert rc.timing_from_args({"start_s": 99.5}, 100.0) == (100.0, 10.0)
    assert rc.timing_from_args({"start_s": 120.0, "delay_s": None}, 100.0) == (120.0, 10.0)
    assert rc.timing_from_args({"delay_s": 2.0, "start_s": None}, 100.0) == (102.0, 10.0)


# --- plan -------------------------------------------------------------------------
def test_a_plan_blends_this_vehicles_neighbours_from_what_is_in_force():
    sched, table = rc.plan(CFG, 2, {"distance_m": 30, "delay_s": 0.5, "duration_s": 4}, 10.0,
                           {1: 41, 3: 39.0})
    assert table == {(1, 2): 30.0, (1, 3): 30.0, (2, 3): 30.0}
    assert (sched.start_s, sched.duration_s) == (10.5, 4.0)
    assert sched.from_m == {1: 41.0, 3: 39.0} and sched.to_m == {1: 30.0, 3: 30.0}
    assert type(sched.from_m[1]) is float
    assert sched.table_m == table and sched.table_m is not table
    assert sched.slots_to is None and sched.slots_from is None and not sched.drop_slots


def test_a_plan_keeps_the_pairs_a_pairs_request_does_not_name():
    sched, table = rc.plan(CFG, 1, {"pairs": {"1-2": 30}}, 0.0, {2: 40.0, 3: 40.0},
                           table_in_force={(1, 3): 35.0, (1, 2): 40.0, (2, 3): 40.0})
    assert table == {(1, 2): 30.0, (1, 3): 35.0, (2, 3): 40.0}
    assert sched.to_m == {2: 30.0, 3: 35.0}


def test_a_plan_refuses_what_is_not_a_mapping():
    assert refused(rc.plan, CFG, 1, [("distance_m", 30)], 0.0, {}, match="args") == \
        "args must be a mapping"


def test_distances_without_a_layout_drop_the_slots_in_force():
    slots = {1: [0, 0, 0], 2: [1, 0, 0], 3: [2, 0, 0]}
    sched, _ = rc.plan(CFG, 1, {"distance_m": 30}, 0.0, {2: 40.0, 3: 40.0}, slots)
    assert sched.drop_slots and sched.slots_to is None
    sched, _ = rc.plan(CFG, 1, {"distance_m": 30}, 0.0, {2: 40.0, 3: 40.0}, None)
    assert sched.drop_slots is False


def test_a_preset_blends_the_slots_from_those_in_force_to_its_own():
    slots = {1: [0, 0, 0], 2: [1, 0, 0], 3: [2, 0, 0]}
    sched, table = rc.plan(CFG, 1, {"preset": {"type": "line", "spacing_m": 20}}, 0.0,
                           {2: 40.0, 3: 40.0}, slots)
    assert table == {(1, 2): 20.0, (1, 3): 40.0, (2, 3): 20.0}
    assert {k: v.tolist() for k, v in sched.slots_to.items()} == {
        1: [-20, 0, 0], 2: [0, 0, 0], 3: [20, 0, 0]}
    assert {k: v.tolist() for k, v in sched.slots_from.items()} == slots
    assert all(v.dtype == np.float64 for v in sched.slots_from.values())    # ints in, floats
    assert sched.drop_slots is False
    # without slots in force: no slot blend
    sched, _ = rc.plan(CFG, 1, {"preset": {"type": "line", "spacing_m": 20}}, 0.0,
                       {2: 40.0, 3: 40.0})
    assert sched.slots_to is None


def test_a_preset_is_checked_on_its_own_distances_then_its_edges():
    refused(rc.plan, CFG, 1, {"preset": {"type": "line", "spacing_m": 30}}, 0.0,
            {2: 40.0, 3: 40.0}, match="preset line with spacing 30 m puts the linked pair 1-3 "
                                      "60.00 m apart")
    refused(rc.plan, MIXED, 1, {"preset": {"type": "line", "spacing_m": 10}}, 0.0,
            {v: 30.0 for v in (2, 3, 4, 5)}, match="the shape puts 2 and 4")


def test_a_shape_request_makes_its_centred_offsets_the_new_slots():
    slots = {1: [0, 0, 0], 2: [1, 0, 0], 3: [2, 0, 0]}
    shape = {"1": [0, 0, 0], "2": [30, 0, 0], "3": [15, 21, 3]}
    sched, table = rc.plan(CFG, 3, {"shape": shape}, 0.0, {1: 40.0, 2: 40.0}, slots)
    assert {k: v.tolist() for k, v in sched.slots_to.items()} == {
        1: [-15, -7, -1], 2: [15, -7, -1], 3: [0, 14, 2]}
    assert table[(1, 2)] == 30.0 and sched.to_m[1] == pytest.approx(math.hypot(15, 21, 3))


def test_a_shape_keyed_by_integer_ids_is_read_too():
    """The CLI sends JSON (string keys); a caller in Python may key by int."""
    slots = {1: [0, 0, 0], 2: [1, 0, 0], 3: [2, 0, 0]}
    shape = {1: [0, 0, 0], 2: [30, 0, 0], 3: [15, 21, 0]}
    with pytest.raises(rc.FormationError, match="shape: vehicle"):
        rc.distances_from_args(CFG, {"shape": {"a": [0, 0, 0]}})
    args = {"shape": {str(k): v for k, v in shape.items()}}
    s1, _ = rc.plan(CFG, 1, args, 0.0, {2: 40.0, 3: 40.0}, slots)
    mixed = {"shape": {"1": [0, 0, 0], 2: [30, 0, 0], "3": [15, 21, 0]}}
    s2, _ = rc.plan(CFG, 1, mixed, 0.0, {2: 40.0, 3: 40.0}, slots)
    assert all(np.array_equal(s1.slots_to[k], s2.slots_to[k]) for k in (1, 2, 3))


# --- the agent's schedule ---------------------------------------------------------
class Controller:
    def __init__(self):
        self.desired_override_m, self.slots_set = None, []

    def desired_m(self, other):
        return {2: 41.0, 3: 42.0}[other]

    def set_slots(self, slots):
        self.slots_set.append(slots)


def _agent():
    return NS(cfg=CFG, vehicle_id=1, tick_hooks=[], controller=Controller())


def test_without_a_schedule_the_controllers_d_ij_are_in_force():
    a = _agent()
    assert rc.current_desired(a, 5.0) == {2: 41.0, 3: 42.0}
    assert rc.table_in_force(a) is None


def test_an_installed_schedule_is_in_force_and_ticked_once_per_step():
    a = _agent()
    s1 = rc.Schedule(0.0, 2.0, {2: 40.0, 3: 40.0}, {2: 30.0, 3: 20.0}, table_m={(1, 2): 30.0})
    rc.install(a, s1)
    s2 = rc.Schedule(0.0, 2.0, {2: 40.0, 3: 40.0}, {2: 20.0, 3: 20.0}, table_m={(1, 2): 20.0})
    rc.install(a, s2)
    assert len(a.tick_hooks) == 1 and a._formation_schedule is s2
    assert rc.table_in_force(a) == {(1, 2): 20.0}
    assert rc.current_desired(a, 1.0) == {2: 30.0, 3: 30.0}
    a.tick_hooks[0](a, 1.0)
    assert a.controller.desired_override_m == {2: 30.0, 3: 30.0}
    assert a.controller.slots_set == []                # no slots to blend, none to drop


def test_the_tick_blends_the_slots_or_drops_them_at_the_start():
    a = _agent()
    rc.install(a, rc.Schedule(0.0, 2.0, {2: 40.0}, {2: 30.0}, {2: [0.0, 0, 0]},
                              {2: [2.0, 0, 0]}))
    a.tick_hooks[0](a, 1.0)
    assert a.controller.slots_set[-1][2].tolist() == [1.0, 0.0, 0.0]
    a = _agent()
    rc.install(a, rc.Schedule(5.0, 2.0, {2: 40.0}, {2: 30.0}, drop_slots=True))
    a.tick_hooks[0](a, 4.99)
    assert a.controller.slots_set == []
    a.tick_hooks[0](a, 5.0)
    assert a.controller.slots_set == [None]


# --- the survivors' cases -------------------------------------------------------------
def test_a_preset_pair_is_capped_at_the_smaller_delta_of_the_two():
    """Vehicle 1 with Delta_1 = 45 m: a line spaced 25 m puts 1 and 3 50 m apart, capped at
    Delta_13 = min(45, 50) = 45 m."""
    cfg = config.load("configs/paper-6dof.yaml", overrides=["vehicles.0.comm_radius_m=45"])
    t = rc.distances_from_args(cfg, {"preset": {"type": "line", "spacing_m": 25}})
    assert t == {(1, 2): 25.0, (1, 3): 45.0, (2, 3): 25.0}


def test_a_shape_edge_is_within_delta_ij_minus_eps():
    """3 and 4 (not linked) 34.95 m apart: beyond Delta_34 - eps = 34.9 m, no edge; the
    others 100 m apart."""
    off = np.array([[0.0, 0, 0], [100, 0, 0], [200, 0, 0], [200, 34.95, 0], [400, 0, 0]])
    rc.check_preset_edges(MIXED, off)
    off[3, 1] = 34.85
    refused(rc.check_preset_edges, MIXED, off, match="the shape puts 3 and 4 34.85 m apart")


def test_every_linked_triangle_is_checked_not_only_up_to_an_unlinked_one():
    """1-2-3 not all linked (1-3 missing), 2-3-4 linked and impossible."""
    t = {(1, 2): 10.0, (1, 3): 10.0, (1, 4): 10.0, (2, 3): 30.0, (2, 4): 10.0, (3, 4): 12.0}
    refused(rc.check_realisable, [1, 2, 3, 4], t, {(1, 2), (2, 3), (2, 4), (3, 4)},
            match="d_2-3 = 30 m > d_2-4 + d_3-4 = 22 m")


def test_the_triangle_slack_is_strict():
    """d_12 exactly (d_13 + d_23)(1 + 1e-6) is within the rounding slack."""
    x = 22.0 + 1e-6 * 22.0
    rc.check_realisable([1, 2, 3], {(1, 2): x, (1, 3): 10.0, (2, 3): 12.0})


def test_the_gram_check_of_three_points_needs_no_fourth_eigenvalue():
    rc._check_gram([1, 2, 3], {(1, 2): 3.0, (1, 3): 4.0, (2, 3): 5.0})


def _lifted(scale, h):
    """Four points at the axes (scaled per axis) and a fifth lifted h into a 4th dimension:
    the centred Gram matrix's 4th eigenvalue is 0.8 h^2 (the 4th coordinates' centred sum
    of squares h^2 (1 - 1/5))."""
    pts = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                    [0.25, 0.25, 0.25, 0]], float)
    pts[:, :3] *= scale
    pts[4, 3] = h
    return {rc.pair_key(a + 1, b + 1): float(np.linalg.norm(pts[a] - pts[b]))
            for a, b in itertools.combinations(range(5), 2)}


@pytest.mark.parametrize("scale, h, refused_", [
    # small points (largest eigenvalue < 1/3): tolerance 1e-6; 0.8 h^2 = 5.1e-7 below it
    ((0.3, 0.3, 0.3), 0.8e-3, False),
    # unit points (largest 1): 0.8 h^2 = 1.5e-6 above 1e-6
    ((1, 1, 1), 1.37e-3, True),
    # large points (largest ~ 100): tolerance ~1e-4; 8e-7 is rounding
    ((10, 10, 10), 1e-3, False),
    # stretched: largest ~ 100s, the second ~ 1: the tolerance follows the largest
    ((20, 1, 1), 3.5e-3, False),
])
def test_the_gram_rank_tolerance_is_1e_6_of_the_largest_eigenvalue_at_least_1e_6(scale, h,
                                                                                  refused_):
    t = _lifted(np.array(scale, float), h)
    if refused_:
        with pytest.raises(rc.FormationError, match="need 4 dimensions"):
            rc._check_gram([1, 2, 3, 4, 5], t)
    else:
        rc._check_gram([1, 2, 3, 4, 5], t)


def test_the_refusal_quotes_the_negative_eigenvalue():
    """The square-with-long-diagonal tetrahedron: G = -1/2 J D^2 J, its smallest eigenvalue."""
    t = _tetra()
    t[(1, 2)] = 19.9
    ids = [1, 2, 3, 4]
    d2 = np.array([[0.0 if a == b else t[rc.pair_key(a, b)] ** 2 for b in ids] for a in ids])
    j = np.eye(4) - 0.25
    low = float(np.linalg.eigvalsh(-0.5 * j @ d2 @ j).min())
    msg = refused(rc.check_realisable, ids, t, match="not Euclidean")
    assert f"(Gram matrix eigenvalue {low:.3g} < 0)" in msg


def test_a_short_blend_is_smooth_too():
    """duration 0.5 s: half-way at 0.25 s (smoothstep(0.5) = 0.5), not a step."""
    s = rc.Schedule(10.0, 0.5, {2: 40.0}, {2: 30.0})
    assert s.fraction(10.25) == pytest.approx(0.5) and s.desired_at(10.25) == {2: 35.0}
