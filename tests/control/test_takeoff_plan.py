"""The take-off join (swarmctl/domain/takeoff.py), a pure function.

Facts checked: on the row of homes that `configs/takeoff-join.yaml` crosses, the
straight join (climb, then straight to the start point) brings two vehicles
within delta, and the layered plan keeps every pair at least delta + margin apart,
on its nominal timeline sampled here independently of the function and also when
every vehicle flies each leg at its own random speed after a random delay (only
the plan's waits order them): the separation does not depend on who is late. No
plan keeps a pair whose climb columns are closer than the pair's floor: refused
in one line naming the pair and the stage. Homes below the start points give the
vertical take-off of before (the trivial direct plan).
"""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.domain.takeoff import (JoinParams, JoinRefused, direct_plan, plan_from_config,
                                     plan_join, segment_distance)

ROW = np.array([[0.0, 0, 0], [8, 0, 0], [16, 0, 0], [24, 0, 0]])
CROSSED = np.array([[24.0, 15, 8], [16, 15, 8], [8, 15, 8], [0, 15, 8]])
P = JoinParams(delta_m=5.0, margin_m=2.0, speed_mps=3.0, climb_mps=1.5)


def pair_min(q):
    n = q.shape[-2]
    i, j = np.triu_indices(n, 1)
    return np.linalg.norm(q[..., i, :] - q[..., j, :], axis=-1).min()


def test_the_straight_join_of_a_crossed_row_passes_within_delta():
    plan, short = direct_plan(ROW, CROSSED, P)
    assert short > 0 and plan.min_separation_m < P.delta_m
    assert plan.sampled_min_m < P.delta_m          # as flown, not only in the worst case
    with pytest.raises(JoinRefused, match=r"take-off join \(direct\): vehicles \d and \d"):
        plan_join(ROW, CROSSED, P, kind="direct")


def test_the_layered_join_keeps_delta_plus_margin_on_its_timeline():
    plan = plan_join(ROW, CROSSED, P)
    assert plan.kind == "layered"
    gap = P.delta_m + P.margin_m
    assert plan.min_separation_m >= gap - 1e-9 and plan.sampled_min_m >= gap - 1e-9
    layers = np.sort(plan.waypoints_enu_m[1, :, 2])
    assert np.diff(layers) == pytest.approx(gap)
    # sampled here, finer than the function does
    t = np.arange(0.0, plan.t_stage_s[-1] + 0.01, 0.01)
    q = np.array([plan.position(x) for x in t])
    assert pair_min(q) >= gap - 1e-6
    assert q[0] == pytest.approx(ROW) and q[-1] == pytest.approx(CROSSED)


def fly_async(plan, rng, dt=0.1):
    """Every vehicle flies each leg at a random speed after a random delay, beginning
    stage k only when the vehicles of plan.waits[k][i] finished stage k - 1."""
    w, stages = plan.waypoints_enu_m, plan.stages
    n = w.shape[1]
    idx = np.arange(n)
    legs = w[1:] - w[:-1]                                    # (S, N, 3)
    length = np.linalg.norm(legs, axis=-1)
    unit = np.divide(legs, length[..., None], out=np.zeros_like(legs),
                     where=length[..., None] > 1e-9)
    k = np.zeros(n, int)                 # stage being flown (or waited for); S: arrived
    s = np.zeros(n)                      # metres along its leg
    started = np.zeros(n, bool)
    delay = rng.uniform(0, 3, (stages, n))
    speed = plan.leg_speed_mps * rng.uniform(0.2, 1.5, (stages, n))
    t_wait = np.zeros(n)
    worst = np.inf
    for _ in range(100000):
        if (k == stages).all():
            return worst
        kk = np.minimum(k, stages - 1)
        flying = k < stages
        t_wait += np.where(flying & ~started, dt, 0.0)
        for i in np.flatnonzero(flying & ~started & (t_wait >= delay[kk, idx])):
            started[i] = all(k[j] >= k[i] for j in plan.waits[k[i]][i])
        s = np.where(started, np.minimum(s + speed[kk, idx] * dt, length[kk, idx]), s)
        pos = np.where(flying[:, None], w[kk, idx] + unit[kk, idx] * s[:, None], w[-1])
        worst = min(worst, pair_min(pos))
        done = started & (s >= length[kk, idx])
        k, s = np.where(done, k + 1, k), np.where(done, 0.0, s)
        started, t_wait = started & ~done, np.where(done, 0.0, t_wait)
    raise AssertionError("the asynchronous join did not finish")


def test_the_layered_join_keeps_its_separation_whoever_is_late():
    plan = plan_join(ROW, CROSSED, P)
    rng = np.random.default_rng(7)
    for _ in range(6):
        assert fly_async(plan, rng) >= P.delta_m + P.margin_m - 1e-6


def test_without_its_waits_a_late_climber_is_met():
    """The waits are what orders the stages: with none, a slow climber meets a
    vehicle crossing at a lower layer (the check above fails without them)."""
    import dataclasses
    plan = plan_join(ROW, CROSSED, P)
    loose = dataclasses.replace(plan, waits=tuple(tuple(() for _ in w) for w in plan.waits))
    rng = np.random.default_rng(7)
    assert min(fly_async(loose, rng) for _ in range(6)) < P.delta_m


def test_stacked_climb_columns_are_refused_in_one_line():
    # 5.5 m apart on the ground but 4 m apart in height (a roof): the columns are
    # closer than the homes, no plan can climb both
    homes = np.array([[0.0, 0, 0], [5.5, 0, 4]])
    starts = np.array([[0.0, 20, 10], [12, 20, 10]])
    with pytest.raises(JoinRefused) as e:
        plan_join(homes, starts, P, ids=[7, 9])
    text = str(e.value)
    assert "\n" not in text and "vehicles 7 and 9" in text and "climb" in text


def test_homes_below_the_starts_are_the_vertical_take_off():
    plan = plan_join(CROSSED * [1, 1, 0], CROSSED, P)
    assert plan.kind == "direct" and plan.trivial and plan.stages == 2


def test_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(3)
    u = np.linspace(0, 1, 401)
    for _ in range(40):
        a0, a1, b0, b1 = rng.normal(0, 5, (4, 3))
        if rng.random() < 0.2:
            b1 = b0                                  # a point
        pa = a0 + u[:, None] * (a1 - a0)
        pb = b0 + u[:, None] * (b1 - b0)
        dense = np.linalg.norm(pa[:, None] - pb[None], axis=-1).min()
        got = segment_distance(a0, a1, b0, b1)
        assert got <= dense + 1e-9 and got == pytest.approx(dense, abs=0.05)


def test_the_config_plan_is_the_same_for_any_ground_below_the_starts():
    """Each agent computes the plan from the config; the ground under [E, N] homes
    changes only the climb's length, never a later leg nor the waits."""
    cfg = config.load("configs/takeoff-join.yaml")
    a, b = plan_from_config(cfg, 0.0), plan_from_config(cfg, 4.0)
    assert a.kind == b.kind == "layered" and a.waits == b.waits
    assert a.waypoints_enu_m[1:] == pytest.approx(b.waypoints_enu_m[1:])
    assert a.min_separation_m > cfg.geometry.min_separation_m
    straight, _ = direct_plan(cfg.home_positions(0.0), cfg.start_positions(), P)
    assert straight.sampled_min_m < cfg.geometry.min_separation_m
    assert plan_from_config(config.load("configs/paper.yaml"), -30.0) is None
