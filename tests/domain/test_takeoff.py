"""The take-off join's pieces (swarmctl/domain/takeoff.py) on small cases worked by hand:
the segment distance in each of its branches, the legs' speeds and the stage times, the
nominal positions, each pair's floor, the direct and layered plans' waypoints, and the
refusals' text. delta 5 m + margin 2 m = 7 m, 3 m/s across, 1.5 m/s up and down."""
import math

import numpy as np
import pytest

from swarmctl import config
from swarmctl.domain.takeoff import (JoinParams, JoinRefused, direct_plan, layered_plan,
                                     params_from_config, plan_from_config, plan_join,
                                     segment_distance)

P = JoinParams(delta_m=5.0, margin_m=2.0, speed_mps=3.0, climb_mps=1.5)


@pytest.mark.parametrize("a0, a1, b0, b1, d", [
    ((0, 0, 0), (0, 0, 0), (3, 4, 0), (3, 4, 0), 5.0),              # two points
    ((0, 5, 0), (0, 5, 0), (-10, 0, 0), (10, 0, 0), 5.0),           # a point over a segment
    ((13, 4, 0), (13, 4, 0), (-10, 0, 0), (10, 0, 0), 5.0),         # beyond its end
    ((-13, 4, 0), (-13, 4, 0), (-10, 0, 0), (10, 0, 0), 5.0),       # before its start
    ((-10, 0, 0), (10, 0, 0), (0, 5, 0), (0, 5, 0), 5.0),           # a segment and a point
    ((-10, 0, 0), (10, 0, 0), (14, 3, 0), (14, 3, 0), 5.0),
    ((-10, 0, 0), (10, 0, 0), (-14, -3, 0), (-14, -3, 0), 5.0),
    ((0, 0, 0), (10, 0, 0), (2, 3, 0), (8, 3, 0), 3.0),             # parallel, overlapping
    ((0, 0, 0), (10, 0, 0), (12, 3, 0), (20, 3, 0), math.hypot(2, 3)),   # parallel, apart
    ((-5, 0, 0), (5, 0, 0), (0, -5, 2), (0, 5, 2), 2.0),            # skew, crossing
    ((0, 0, 0), (10, 0, 0), (3, 2, 0), (3, 6, 0), 2.0),             # b's nearest end: its start
    ((0, 0, 0), (10, 0, 0), (3, -6, 0), (3, -2, 0), 2.0),           # b's nearest end: its end
    ((0, 0, 0), (10, 0, 0), (15, -5, 1), (15, 5, 1), math.hypot(5, 1)),  # past a's end
    ((0, 0, 0), (10, 0, 0), (-4, 3, 0), (-4, 9, 0), 5.0),           # before a's start, t < 0
    ((0, 0, 0), (10, 0, 0), (14, 9, 0), (14, 3, 0), 5.0),           # past a's end, t > 1
])
def test_segment_distance_in_each_case(a0, a1, b0, b1, d):
    assert segment_distance(a0, a1, b0, b1) == pytest.approx(d, abs=1e-12)
    assert segment_distance(b0, b1, a0, a1) == pytest.approx(d, abs=1e-12)
    assert segment_distance(a1, a0, b1, b0) == pytest.approx(d, abs=1e-12)


HOMES = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
STARTS = np.array([[0.0, 12.0, 6.0], [20.0, 0.0, 3.0]])


def test_direct_plan_climbs_then_flies_across():
    """Climb: 6 m and 3 m at 1.5 m/s, the stage lasts 4 s; transit: vehicle 0 flies 12 m at
    3 m/s (4 s), vehicle 1 has nothing left (a zero leg, counted as vertical). The pair's
    floor is min(20, |starts| = 23.5, 7) = 7 m; its worst distance 20 m (the climb)."""
    plan, short = direct_plan(HOMES, STARTS, P)
    assert plan.kind == "direct" and plan.stage_names == ("climb", "transit") and plan.stages == 2
    assert np.allclose(plan.waypoints_enu_m, [HOMES, [[0, 0, 6], [20, 0, 3]], STARTS])
    assert np.allclose(plan.t_stage_s, [0.0, 4.0, 8.0])
    assert np.allclose(plan.leg_speed_mps, [[1.5, 1.5], [3.0, 1.5]])
    assert plan.min_separation_m == pytest.approx(20.0) and short == pytest.approx(7.0 - 20.0)
    assert plan.closest == (0, 1, 0) and plan.sampled_min_m == pytest.approx(20.0)
    assert plan.waits == (((), ()), ((), ())) and not plan.trivial
    # nominal positions: at 2 s vehicle 1 is up (3 m at 1.5 m/s), vehicle 0 half way
    assert np.allclose(plan.position(2.0), [[0, 0, 3], [20, 0, 3]])
    assert np.allclose(plan.position(6.0), [[0, 6, 6], [20, 0, 3]])
    assert np.allclose(plan.position(100.0), STARTS) and np.allclose(plan.position(0.0), HOMES)
    q = plan.position(np.array([0.0, 2.0, 6.0]))
    assert q.shape == (3, 2, 3) and np.allclose(q[2], [[0, 6, 6], [20, 0, 3]])


def test_a_plan_keeps_each_pairs_floor_its_homes_or_its_starts():
    """Homes 4 m apart (closer than 7 m): the floor is 4 m, and a straight climb keeps it:
    accepted; one pair's floor by its starts (6 m apart) likewise."""
    homes = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    plan = plan_join(homes, homes + [0, 0, 10], P)
    assert plan.kind == "direct" and plan.trivial and plan.min_separation_m == pytest.approx(4.0)
    starts = np.array([[0.0, 30.0, 10.0], [6.0, 30.0, 10.0]])
    plan = plan_join(np.array([[0.0, 0.0, 0.0], [6.0, 0.0, 0.0]]) + [0, 0, 0], starts, P)
    assert plan.kind == "direct" and plan.min_separation_m == pytest.approx(6.0)


def test_layered_plan_stacks_by_start_height_and_descends_in_groups():
    """Starts at 5, 6 and 4 m: order 2, 0, 1; layers from the highest start 6 m: vehicle 2 at
    6, 0 at 13, 1 at 20 m. Descent groups in that order, apart by >= 7 m horizontally:
    {2, 0} (20 m apart), then {1} (3 m from vehicle 0's start)."""
    homes = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    starts = np.array([[0.0, 30.0, 5.0], [3.0, 30.0, 6.0], [20.0, 30.0, 4.0]])
    plan, short = layered_plan(homes, starts, P)
    assert plan.kind == "layered"
    assert plan.stage_names == ("climb", "transit", "descent 1", "descent 2")
    w = plan.waypoints_enu_m
    assert w.shape == (5, 3, 3)
    assert np.allclose(w[1], [[0, 0, 13], [10, 0, 20], [20, 0, 6]])
    assert np.allclose(w[2], [[0, 30, 13], [3, 30, 20], [20, 30, 6]])
    assert np.allclose(w[3], [[0, 30, 5], [3, 30, 20], [20, 30, 4]])
    assert np.allclose(w[4], starts)
    # the closest pair is 0 and 1 at their starts (sqrt 10 m, their own floor), in descent 2;
    # vehicle 1 descends there only once vehicle 0 is down
    assert short <= 1e-12 and plan.min_separation_m == pytest.approx(math.sqrt(10.0))
    assert plan.closest == (0, 1, 3) and plan.waits[3] == ((), (0,), ())
    assert plan.waits[:3] == (((), (), ()),) * 3
    # climb 20 m at 1.5 m/s, transit |(-7, 30)| m at 3 m/s (vehicle 1), descents 8 m and
    # 14 m at 1.5 m/s
    assert np.allclose(np.diff(plan.t_stage_s), [20 / 1.5, math.hypot(7, 30) / 3, 8 / 1.5,
                                                 14 / 1.5])


def test_layered_ties_in_start_height_keep_the_config_order():
    homes = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    starts = np.array([[10.0, 30.0, 5.0], [0.0, 30.0, 5.0]])
    plan, _ = layered_plan(homes, starts, P)
    assert np.allclose(plan.waypoints_enu_m[1, :, 2], [5.0, 12.0])
    assert plan.stage_names == ("climb", "transit", "descent 1")      # 10 m apart: one group


def test_plan_join_refuses_mismatched_or_non_finite_points():
    msg = "take-off join: homes and start points must be finite, one per vehicle"
    with pytest.raises(JoinRefused, match=msg):
        plan_join(HOMES, STARTS[:1], P)
    with pytest.raises(JoinRefused, match=msg):
        plan_join(HOMES, STARTS * [1, 1, np.nan], P)
    with pytest.raises(JoinRefused, match=msg):
        plan_join(np.where(HOMES == 20.0, np.inf, HOMES), STARTS, P)
    assert plan_join(HOMES.ravel(), STARTS.ravel().tolist(), P).waypoints_enu_m.shape == (3, 2, 3)


def test_a_refusal_names_the_pair_the_distance_and_the_stage():
    """Climb columns 5.5 m apart, homes 6.8 m apart (a roof 4 m up): the floor is 6.80 m;
    both plans climb the columns, so kind auto ends with the layered plan's refusal; ids
    default to 1..N."""
    homes = np.array([[0.0, 0.0, 0.0], [5.5, 0.0, 4.0]])
    starts = np.array([[0.0, 20.0, 10.0], [12.0, 20.0, 10.0]])
    with pytest.raises(JoinRefused) as exc:
        plan_join(homes, starts, P)
    assert str(exc.value) == (
        "vehicles: take-off join (layered): vehicles 1 and 2 would pass 5.50 m apart in its "
        "climb, less than 6.80 m (min_separation_m + mission.takeoff_margin_m, or their "
        "distance at the homes or start points)")
    with pytest.raises(JoinRefused, match=r"^vehicles: take-off join \(direct\): vehicles 7 and 9"):
        plan_join(homes, starts, P, kind="direct", ids=[7, 9])
    assert plan_join(HOMES, STARTS, P, kind="layered").kind == "layered"
    assert plan_join(HOMES, STARTS, P, kind="direct").kind == "direct"
    assert plan_join(HOMES, STARTS, P).kind == "direct"              # auto: direct first


def test_the_config_gives_the_join_its_parameters():
    """configs/takeoff-join.yaml: delta and mission.takeoff_* (defaults 2 m, 3 m/s, 1.5 m/s)."""
    cfg = config.load("configs/takeoff-join.yaml")
    p = params_from_config(cfg)
    m = cfg.mission
    assert p == JoinParams(cfg.geometry.min_separation_m, m.takeoff_margin_m,
                           m.takeoff_speed_mps, m.takeoff_climb_mps)
    cfg2 = config.load("configs/takeoff-join.yaml", overrides=[
        "mission.takeoff_margin_m=3", "mission.takeoff_speed_mps=4", "mission.takeoff_climb_mps=2"])
    assert params_from_config(cfg2) == JoinParams(cfg.geometry.min_separation_m, 3.0, 4.0, 2.0)
    with pytest.raises(JoinRefused, match=r"\(direct\)"):
        plan_from_config(cfg, 0.0, kind="direct")


def test_the_config_join_names_the_configs_vehicle_ids():
    """Vehicle ids 11, 12, 13 (not 1..N): a refusal names the vehicles as the config does."""
    cfg = config.load("configs/takeoff-join.yaml", overrides=[
        "vehicles.0.id=11", "vehicles.1.id=12", "vehicles.2.id=13"])
    with pytest.raises(JoinRefused, match=r"^vehicles: take-off join \(direct\): vehicles 11 and 12 "):
        plan_from_config(cfg, 0.0, kind="direct")


def test_a_refused_input_says_what_the_join_needs_in_one_line():
    with pytest.raises(JoinRefused) as exc:
        plan_join(HOMES, STARTS[:1], P)
    assert str(exc.value) == "take-off join: homes and start points must be finite, one per vehicle"


@pytest.mark.parametrize("a0, a1, b0, b1, d", [
    ((0, 0, 0), (0.5, 0, 0), (0.25, 0.3, 0), (0.25, 0.3, 0), 0.3),       # short segment, point
    ((0.25, 0.3, 0), (0.25, 0.3, 0), (0, 0, 0), (0.5, 0, 0), 0.3),       # point, short segment
    ((-0.2, 0, 0), (0.2, 0, 0), (0, -0.2, 0.1), (0, 0.2, 0.1), 0.1),     # short, crossing
    ((0, 0, 0), (0.5, 0, 0), (0.7, 0, 0), (0.9, 0, 0), 0.2),             # short, collinear
])
def test_segment_distance_of_segments_shorter_than_a_metre(a0, a1, b0, b1, d):
    """A segment is a point only when it is shorter than 1e-6 m: sub-metre legs (a
    vehicle's last adjustment) are segments, not their first point."""
    assert segment_distance(a0, a1, b0, b1) == pytest.approx(d, abs=1e-12)
    assert segment_distance(b0, b1, a0, a1) == pytest.approx(d, abs=1e-12)


def test_a_short_horizontal_leg_is_flown_at_the_transit_speed_and_timed_by_it():
    """A 0.5 m leg east (3 m/s) and a 0.6 m climb (1.5 m/s): the climb is the longer
    stage, 0.4 s; at 0.1 s the first vehicle is 0.3 m on, the other 0.15 m up; before the
    join starts both are at their homes."""
    homes = np.array([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0]])
    starts = np.array([[0.5, 0.0, 5.0], [20.0, 0.0, 5.6]])
    plan, short = direct_plan(homes, starts, P)
    assert short <= 0.0
    k = plan.stage_names.index("transit")
    assert plan.leg_speed_mps[k, 0] == 3.0
    assert plan.leg_speed_mps[0, 1] == 1.5
    np.testing.assert_allclose(plan.position(plan.t_stage_s[k] + 0.1)[0], [0.3, 0.0, 5.0])
    np.testing.assert_allclose(plan.position(0.1)[1], [20.0, 0.0, 5.15])
    np.testing.assert_allclose(plan.position(-1.0), homes)


def test_a_direct_plan_a_few_decimetres_short_is_not_taken():
    """Transit legs crossing in plan 5.7 m apart vertically (starts at 10 m and 15.7 m),
    floor 7 m: the direct plan falls 1.3 m short, so auto takes the layered one; with
    delta + margin 6 m it falls 0.3 m short and is refused just the same."""
    homes = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    starts = np.array([[20.0, 10.0, 10.0], [0.0, 10.0, 15.7]])
    for p in (P, JoinParams(delta_m=5.0, margin_m=1.0, speed_mps=3.0, climb_mps=1.5)):
        _, short = direct_plan(homes, starts, p)
        assert short == pytest.approx(p.delta_m + p.margin_m - 5.7)
        assert plan_join(homes, starts, p).kind == "layered"
        with pytest.raises(JoinRefused, match=r"would pass 5\.70 m apart in its transit"):
            plan_join(homes, starts, p, kind="direct")


def test_a_refusal_is_the_same_wherever_the_homes_are():
    """Each pair's floor is the distance between *its* homes (and starts): moving the
    whole scene 40 m east and 30 m north changes no number in the refusal."""
    homes = np.array([[0.0, 0.0, 0.0], [5.5, 0.0, 4.0]])
    starts = np.array([[0.0, 20.0, 10.0], [12.0, 20.0, 10.0]])
    shift = np.array([40.0, 30.0, 0.0])
    texts = []
    for off in (np.zeros(3), shift):
        with pytest.raises(JoinRefused) as exc:
            plan_join(homes + off, starts + off, P)
        texts.append(str(exc.value))
    assert texts[0] == texts[1] and "less than 6.80 m" in texts[0]


def test_a_single_vehicle_joins_with_nobody_to_keep_apart_from():
    plan = plan_join([[0.0, 0.0, 0.0]], [[5.0, 5.0, 10.0]], P)
    assert plan.kind == "direct" and plan.min_separation_m == math.inf
    assert plan.sampled_min_m == math.inf


@pytest.mark.parametrize("towards, t_min_s", [(False, 0.0), (True, 10.0)])
def test_the_sampled_minimum_covers_the_timeline_from_its_start_to_its_end(towards, t_min_s):
    """Two vehicles level at their start heights flying 30 m apart from / towards each
    other along x at 3 m/s for 10 s: they are closest (7 m) at the start or at the end,
    and the sampled minimum (every 0.05 s, both ends included) finds exactly that."""
    a, b = np.array([[0.0, 0.0, 5.0], [7.0, 0.0, 5.0]]), np.array([[-30.0, 0.0, 5.0],
                                                                  [37.0, 0.0, 5.0]])
    homes, starts = (b, a) if towards else (a, b)
    plan = plan_join(homes, starts, P)
    assert plan.t_stage_s[-1] == pytest.approx(10.0)
    assert plan.sampled_min_m == pytest.approx(7.0, abs=1e-9)
    q = plan.position(t_min_s)
    assert np.linalg.norm(q[0] - q[1]) == pytest.approx(7.0)


def test_the_sampled_minimum_finds_a_pass_between_whole_seconds():
    """Opposite legs 7 m apart that pass at t = 31/6 s: sampled every 0.05 s the minimum
    is within 1 mm of 7 m (at whole seconds it would be 7.07 m)."""
    homes = np.array([[0.0, 0.0, 5.0], [31.0, 7.0, 5.0]])
    starts = np.array([[31.0, 0.0, 5.0], [0.0, 7.0, 5.0]])
    plan = plan_join(homes, starts, P)
    assert plan.sampled_min_m == pytest.approx(7.0, abs=1e-3)


def test_start_columns_exactly_delta_plus_margin_apart_descend_together():
    """Starts 7.0 m apart horizontally (= delta + margin) at one height: one descent
    group, the bound included."""
    homes = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    starts = np.array([[0.0, 30.0, 5.0], [7.0, 30.0, 5.0]])
    plan, _ = layered_plan(homes, starts, P)
    assert plan.stage_names == ("climb", "transit", "descent 1")


def test_integer_points_are_taken_as_the_metres_they_are():
    """Homes and starts given as integers plan as the same floats: the layers (7.5 m
    apart with a 2.5 m margin) and a start 5.6 m up keep their fractions."""
    p = JoinParams(delta_m=5.0, margin_m=2.5, speed_mps=3.0, climb_mps=1.5)
    homes_i = [[0, 0, 0], [20, 0, 0]]
    for kind, starts_i in (("direct", [[0, 30, 5], [20, 30, 6]]),
                           ("layered", [[20, 30, 5], [0, 30, 6]])):
        as_int = plan_join(homes_i, starts_i, p, kind=kind)
        as_float = plan_join(np.array(homes_i, float), np.array(starts_i, float), p, kind=kind)
        np.testing.assert_array_equal(as_int.waypoints_enu_m, as_float.waypoints_enu_m)
    plan = plan_join(homes_i, [[0.0, 30.0, 5.6], [20.0, 30.0, 6.0]], p, kind="direct")
    assert plan.waypoints_enu_m[1, 0, 2] == 5.6
    layered = plan_join(homes_i, [[20, 30, 5], [0, 30, 6]], p, kind="layered")
    assert layered.waypoints_enu_m[1, :, 2].tolist() == [6.0, 13.5]
