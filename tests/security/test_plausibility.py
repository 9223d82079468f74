"""What is heard is plausible: the receive side drops states no airframe could produce.

Numbers are worked by hand here (v_max 15 m/s, margins 2 m and 1 m/s, 1 s of
delay slack) and fed to the pure NeighbourTable with a manual clock.
"""
from __future__ import annotations

import pytest

from swarmctl.bus import codec
from swarmctl.bus.codec import VehicleState
from swarmctl.bus.filters import ManualClock, NeighbourParams, NeighbourTable
from swarmctl.bus.plausibility import (IMPLAUSIBLE_JUMP, IMPLAUSIBLE_SPEED, STALE,
                                       PlausibilityParams)
from swarmctl.bus.keys import state_key

PP = PlausibilityParams(v_max_mps=15.0, margin_m=2.0, margin_mps=1.0, max_delay_s=1.0)


def table(pp=PP):
    clock = ManualClock(0.0)
    t = NeighbourTable("s", 1, NeighbourParams(comm_radius_m=1000.0, detection_range_m=100.0,
                                               timeout_s=5.0, plausibility=pp), clock)
    t.set_own_position((0.0, 0.0, 10.0))
    return t, clock


def offer(t, clock, now, seq, t_s, p, v=(0.0, 0.0, 0.0), vid=2):
    clock.t_s = now
    payload = codec.encode_vehicle_state(VehicleState(vid, seq, t_s, p, v))
    return t.ingest(state_key("s", vid), payload)


def test_speed_beyond_the_airframe_is_dropped():
    """|v| = 15 m/s (12, 9, 0) is within v_max; |v| = 16.16 m/s (12, 9, 6) exceeds
    v_max + 1 m/s = 16 and is dropped, counted as implausible_speed."""
    t, c = table()
    assert offer(t, c, 1.0, 1, 1.0, (10, 0, 10), (12, 9, 0)) is None
    assert offer(t, c, 1.1, 2, 1.1, (11, 1, 10), (12, 9, 6)) == IMPLAUSIBLE_SPEED
    assert t.counters.dropped[IMPLAUSIBLE_SPEED] == 1


def test_position_jump_beyond_v_max_dt_plus_margin_is_dropped():
    """0.1 s after (0, 0, 10) the bound is 15 * 0.1 + 2 = 3.5 m: (3, 1.5, 10) at 3.35 m
    is accepted; from there, 0.1 s later, (6, 3.5, 10) at 3.61 m is dropped; after 1 s
    of silence the bound is 17 m, so (15, 10, 10) at 14.7 m is accepted."""
    t, c = table()
    assert offer(t, c, 1.0, 1, 1.0, (0, 0, 10)) is None
    assert offer(t, c, 1.1, 2, 1.1, (3, 1.5, 10)) is None
    assert offer(t, c, 1.2, 3, 1.2, (6, 3.5, 10)) == IMPLAUSIBLE_JUMP
    assert offer(t, c, 2.1, 4, 2.1, (15, 10, 10)) is None
    t.advance()
    assert t.neighbours()[2].state.position_enu_m == (15.0, 10.0, 10.0)
    assert t.counters.dropped_by_reason == {IMPLAUSIBLE_JUMP: 1}


def test_stale_sample_is_dropped_whatever_the_sender_clock():
    """The sender's clock runs 1000 s ahead of the receiver's (another boot time), its
    samples usually arrive 0.05 s after they were taken: one arriving 0.9 s late (0.85 s
    beyond the usual) is kept, one 1.2 s late (1.15 s beyond) is stale."""
    t, c = table()
    assert offer(t, c, 1.05, 1, 1001.0, (0, 0, 10)) is None
    assert offer(t, c, 1.15, 2, 1001.1, (0.1, 0, 10)) is None
    assert offer(t, c, 2.1, 3, 1001.2, (0.2, 0, 10)) is None      # 0.9 s late
    assert offer(t, c, 3.5, 4, 1002.3, (0.3, 0, 10)) == STALE     # 1.2 s late
    assert t.counters.dropped_by_reason == {STALE: 1}


def test_replays_and_out_of_order_samples_are_dropped_by_reason():
    """The same seq again is a replay; a newer seq with an older time is out of order."""
    t, c = table()
    assert offer(t, c, 1.0, 5, 1.0, (0, 0, 10)) is None
    assert offer(t, c, 1.02, 5, 1.0, (0, 0, 10)) == codec.DropReason.SEQ_REPLAY
    assert offer(t, c, 1.04, 6, 0.9, (0, 0, 10)) == codec.DropReason.TIME_BACKWARDS
    assert offer(t, c, 1.06, 7, 1.06, (0.1, 0, 10)) is None


def test_a_forged_implausible_sample_does_not_lock_the_real_sender_out():
    """A forger publishes vehicle 2's state 50 m away with seq 10**6: dropped as a jump,
    and the real sender's next state (seq 11) is still accepted."""
    t, c = table()
    assert offer(t, c, 1.0, 10, 1.0, (0, 0, 10)) is None
    assert offer(t, c, 1.01, 10**6, 1.01, (50, 0, 10)) == IMPLAUSIBLE_JUMP
    assert offer(t, c, 1.02, 11, 1.02, (0.2, 0, 10)) is None


def test_per_vehicle_top_speed():
    """Vehicle 3 is a 5 m/s airframe: 7 m/s is implausible for it, not for vehicle 2."""
    t, c = table(PlausibilityParams(v_max_mps=15.0, v_max_by_id=((3, 5.0),)))
    assert offer(t, c, 1.0, 1, 1.0, (0, 0, 10), (7, 0, 0), vid=2) is None
    assert offer(t, c, 1.0, 1, 1.0, (5, 0, 10), (7, 0, 0), vid=3) == IMPLAUSIBLE_SPEED


def test_limits_are_validated():
    """NaN or a zero top speed are refused at construction."""
    with pytest.raises(ValueError):
        PlausibilityParams(v_max_mps=0.0)
    with pytest.raises(ValueError):
        PlausibilityParams(v_max_mps=10.0, margin_m=float("nan"))
