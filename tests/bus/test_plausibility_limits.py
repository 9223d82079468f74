"""The plausibility checks on their own (``Plausibility``, pure, receiver clock given):
each bound at its edge, with numbers exact in binary (v_max 4 m/s, margins 1 m and
1 m/s, 1 s of delay slack, drift 0.25 s/s where the drift is the point)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from swarmctl.bus.codec import VehicleState
from swarmctl.bus.plausibility import (IMPLAUSIBLE_JUMP, IMPLAUSIBLE_SPEED, STALE, Plausibility,
                                       PlausibilityParams, plausibility_from_config)

PP = PlausibilityParams(v_max_mps=4.0, margin_m=1.0, margin_mps=1.0, max_delay_s=1.0, drift=0.0)


def vs(t, p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), vid=2):
    return VehicleState(vid, 0, t, p, v)


def test_the_drop_reasons_are_named():
    assert (STALE, IMPLAUSIBLE_SPEED, IMPLAUSIBLE_JUMP) == (
        "stale", "implausible_speed", "implausible_jump")


def test_defaults_and_limits():
    """Defaults: 2 m, 1 m/s, 1 s, 1e-3 s/s; every limit finite and >= 0, the top speed > 0."""
    p = PlausibilityParams(v_max_mps=3.0)
    assert (p.margin_m, p.margin_mps, p.max_delay_s, p.drift, p.v_max_by_id) == (
        2.0, 1.0, 1.0, 1e-3, ())
    PlausibilityParams(v_max_mps=1e-9, margin_m=0.0, margin_mps=0.0, max_delay_s=0.0, drift=0.0,
                       v_max_by_id=((1, 0.0),))
    for bad in (dict(v_max_mps=0.0), dict(v_max_mps=-1.0), dict(v_max_mps=math.inf),
                dict(margin_m=-1e-9), dict(margin_mps=-1e-9), dict(max_delay_s=-1e-9),
                dict(drift=-1e-9), dict(margin_m=math.nan), dict(drift=math.inf),
                dict(v_max_by_id=((1, 2.0), (2, -1.0))), dict(v_max_by_id=((1, math.nan),))):
        with pytest.raises(ValueError) as e:
            PlausibilityParams(**{"v_max_mps": 3.0, **bad})
        assert str(e.value) == "plausibility limits must be finite, >= 0 (v_max_mps > 0)"


def test_from_config_takes_each_airframes_top_speed_and_the_bus_settings():
    frames = {1: 12.0, 2: 5.0, 3: 20.0}
    vehicles = [SimpleNamespace(id=i) for i in (2, 3, 1)]

    def cfg(on):
        return SimpleNamespace(
            bus=SimpleNamespace(plausibility=on, plausibility_margin_m=3.5, max_delay_s=0.75),
            vehicles=vehicles,
            airframe_of=lambda v: SimpleNamespace(max_speed_mps=frames[v.id]))
    assert plausibility_from_config(cfg(False)) is None
    assert plausibility_from_config(cfg(True)) == PlausibilityParams(
        v_max_mps=20.0, v_max_by_id=((2, 5.0), (3, 20.0), (1, 12.0)), margin_m=3.5,
        max_delay_s=0.75)


def test_speed_up_to_v_max_plus_margin_is_plausible():
    """|(3, 4, 0)| = 5 = 4 + 1 m/s: kept; any faster is dropped, first sample or not."""
    pl = Plausibility(PP, 5.0)
    assert pl.admit(vs(0.0, v=(3.0, 4.0, 0.0)), 0.0) is None
    assert pl.admit(vs(0.0, v=(3.0, 4.0, 0.25)), 0.0) == IMPLAUSIBLE_SPEED
    fresh = Plausibility(PP, 5.0)
    assert fresh.check(vs(0.0, v=(0.0, 0.0, -5.25)), 0.0) == IMPLAUSIBLE_SPEED
    assert fresh.check(vs(0.0, v=(0.0, 0.0, -5.0)), 0.0) is None


def test_per_sender_top_speed_bounds_its_speed_and_its_jumps():
    """Vehicle 3 flies 2 m/s: 3 m/s (= 2 + 1) is its limit, and in 0.5 s it may move
    2 * 0.5 + 1 = 2 m; vehicle 2 (the fleet's 4 m/s) may move 3 m."""
    pl = Plausibility(PlausibilityParams(v_max_mps=4.0, margin_m=1.0, drift=0.0,
                                         v_max_by_id=((3, 2.0),)), 5.0)
    assert pl.check(vs(0.0, v=(3.0, 0.0, 0.0), vid=3), 0.0) is None
    assert pl.check(vs(0.0, v=(3.25, 0.0, 0.0), vid=3), 0.0) == IMPLAUSIBLE_SPEED
    assert pl.check(vs(0.0, v=(5.0, 0.0, 0.0), vid=2), 0.0) is None
    for vid in (2, 3):
        assert pl.admit(vs(0.0, vid=vid), 0.0) is None
    assert pl.check(vs(0.5, (2.0, 0.0, 0.0), vid=3), 0.5) is None
    assert pl.check(vs(0.5, (2.25, 0.0, 0.0), vid=3), 0.5) == IMPLAUSIBLE_JUMP
    assert pl.check(vs(0.5, (3.0, 0.0, 0.0), vid=2), 0.5) is None
    assert pl.check(vs(0.5, (3.25, 0.0, 0.0), vid=2), 0.5) == IMPLAUSIBLE_JUMP


def test_a_jump_up_to_v_max_dt_plus_margin_is_plausible_and_time_never_shrinks_it():
    """From (0, 0, 0) at t = 0: at t = 0.5 the bound is 4 * 0.5 + 1 = 3 m (3 m kept,
    3.25 m dropped); a sample claiming an earlier time gets the margin only (1 m)."""
    pl = Plausibility(PP, 5.0)
    assert pl.admit(vs(0.0), 0.0) is None
    assert pl.check(vs(0.5, (0.0, 3.0, 0.0)), 0.5) is None
    assert pl.check(vs(0.5, (0.0, 0.0, 3.25)), 0.5) == IMPLAUSIBLE_JUMP
    assert pl.check(vs(-0.5, (1.0, 0.0, 0.0)), 0.0) is None
    assert pl.check(vs(-0.5, (1.25, 0.0, 0.0)), 0.0) == IMPLAUSIBLE_JUMP


def test_check_does_not_remember_and_record_or_admit_does():
    """``check`` leaves the memory as it was: a second check is judged against the last
    recorded state; ``admit`` records only what passed; ``record`` records."""
    pl = Plausibility(PP, 5.0)
    assert pl.check(vs(0.0), 0.0) is None            # nothing known: plausible, not recorded
    assert pl.check(vs(0.0, (100.0, 0.0, 0.0)), 0.0) is None
    pl.record(vs(0.0), 0.0)
    assert pl.check(vs(0.5, (3.0, 0.0, 0.0)), 0.5) is None
    assert pl.check(vs(1.0, (5.5, 0.0, 0.0)), 1.0) == IMPLAUSIBLE_JUMP   # bound 5 from (0, 0, 0)
    assert pl.admit(vs(1.0, (5.5, 0.0, 0.0)), 1.0) == IMPLAUSIBLE_JUMP
    assert pl.check(vs(1.0, (5.0, 0.0, 0.0)), 1.0) is None              # still from (0, 0, 0)
    assert pl.admit(vs(0.5, (3.0, 0.0, 0.0)), 0.5) is None
    assert pl.check(vs(1.0, (5.5, 0.0, 0.0)), 1.0) is None              # from (3, 0, 0): 2.5 <= 3


def test_a_sender_silent_longer_than_forget_after_is_judged_afresh():
    """Memory in force while now - last receive time <= forget_after_s (5 s)."""
    pl = Plausibility(PP, 5.0)
    assert pl.forget_after_s == 5.0
    pl.record(vs(0.0), 0.0)
    assert pl.check(vs(5.0, (100.0, 0.0, 0.0)), 5.0) == IMPLAUSIBLE_JUMP   # 100 > 4 * 5 + 1
    assert pl.check(vs(5.25, (100.0, 0.0, 0.0)), 5.25) is None
    pl.record(vs(5.25, (100.0, 0.0, 0.0)), 5.25)
    assert pl.check(vs(5.5, (102.0, 0.0, 0.0)), 5.5) is None            # from the new one
    assert pl.check(vs(5.5, (2.0, 0.0, 0.0)), 5.5) == IMPLAUSIBLE_JUMP


def test_stale_is_a_delay_beyond_the_smallest_seen_plus_max_delay():
    """First sample 0 s late: later ones may be up to 1 s late (exactly 1 s kept).
    The sender clock is of no concern: only differences of delays count."""
    pl = Plausibility(PP, 5.0)
    pl.record(vs(1000.0), 0.0)                           # its clock 1000 s ahead: delay -1000
    assert pl.check(vs(1001.0), 2.0) is None              # delay -999: 1 s beyond the smallest
    assert pl.check(vs(1000.75), 2.0) == STALE            # 1.25 s beyond
    # a stale sample is not judged for jumps (the reason is stale)
    assert pl.check(vs(1000.75, (100.0, 0.0, 0.0)), 2.0) == STALE


def test_the_drift_allowance_grows_with_the_time_since_the_last_sample():
    """drift 0.25 s/s: 4 s after the last accepted sample the delay may exceed the
    smallest by 1 + 0.25 * 4 = 2 s."""
    pp = PlausibilityParams(v_max_mps=4.0, margin_m=100.0, max_delay_s=1.0, drift=0.25)
    pl = Plausibility(pp, 50.0)
    pl.record(vs(0.0), 0.0)
    assert pl.check(vs(2.0), 4.0) is None
    assert pl.check(vs(1.75), 4.0) == STALE


def test_the_smallest_delay_is_remembered_with_its_drift():
    """After a sample 0 s late at receive time 0, one 2 s late at 4 s is recorded with
    min(2, 0 + 0.25 * 4) = 1 s as the smallest delay: at 4 s a delay of 2 s is then the
    limit (1 + 1), 2.25 s stale. A quicker one (0.5 s late) lowers it to 0.5 s."""
    pp = PlausibilityParams(v_max_mps=4.0, margin_m=100.0, max_delay_s=1.0, drift=0.25)
    pl = Plausibility(pp, 50.0)
    pl.record(vs(0.0), 0.0)
    pl.record(vs(2.0), 4.0)
    assert pl.check(vs(2.0), 4.0) is None
    assert pl.check(vs(1.75), 4.0) == STALE
    quick = Plausibility(pp, 50.0)
    quick.record(vs(0.0), 0.0)
    assert quick.admit(vs(3.5), 4.0) is None             # 0.5 s late: allowed 2 s
    assert quick.check(vs(2.5), 4.0) is None              # 1.5 = 0.5 + 1
    assert quick.check(vs(2.25), 4.0) == STALE
    # memory forgotten: the new sample's own delay is the smallest
    fresh = Plausibility(pp, 1.0)
    fresh.record(vs(0.0), 0.0)
    fresh.record(vs(7.0), 10.0)                          # 3 s late, memory of 0 s forgotten
    assert fresh.check(vs(6.0), 10.0) is None             # 4 = 3 + 1
    assert fresh.check(vs(5.75), 10.0) == STALE


def test_the_smallest_delay_drifts_from_the_last_receive_time():
    """Received at 0 s (0 s late), 4 s (2 s late) and 8 s (3 s late): the smallest delay
    is 0, then min(2, 0 + 0.25 * 4) = 1, then min(3, 1 + 0.25 * (8 - 4)) = 2 s; at 8 s a
    delay of 3 s is the limit, 3.25 s stale."""
    pp = PlausibilityParams(v_max_mps=4.0, margin_m=100.0, max_delay_s=1.0, drift=0.25)
    pl = Plausibility(pp, 50.0)
    pl.record(vs(0.0), 0.0)
    pl.record(vs(2.0), 4.0)
    pl.record(vs(5.0), 8.0)
    assert pl.check(vs(5.0), 8.0) is None
    assert pl.check(vs(4.75), 8.0) == STALE
