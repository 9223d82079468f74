"""Pure receive pipeline (no Zenoh): range dropout, expiry, loss, latency, reorder."""
from __future__ import annotations

import pytest

from swarmctl.bus import codec, filters
from swarmctl.bus.codec import ObstacleState, VehicleState
from swarmctl.bus.filters import (LinkModel, LinkParams, ManualClock, NeighbourParams,
                                  NeighbourTable, within_comm_range, within_detection_range)
from swarmctl.bus.session import obstacle_key, state_key


def st(vid, seq, p, t=None):
    return VehicleState(vid, seq, float(seq) if t is None else t, p, (0.0, 0.0, 0.0))


def table(clock, **kw):
    p = dict(comm_radius_m=10.0, detection_range_m=20.0, timeout_s=0.5)
    p.update(kw)
    t = NeighbourTable("s1", 1, NeighbourParams(**p), clock)
    t.set_own_position((0.0, 0.0, 0.0))
    return t


def test_range_predicates_are_strict():
    assert within_comm_range((0, 0, 0), (6, 8, 0), 10.0 + 1e-9)
    assert not within_comm_range((0, 0, 0), (6, 8, 0), 10.0)      # exactly Delta: not heard
    assert within_detection_range((1, 1, 1), (1, 1, 2), 1.5)


def test_within_heard_beyond_dropped():
    c = ManualClock()
    t = table(c)
    assert t.offer_state(st(2, 0, (9.9, 0, 0))) is None
    assert t.offer_state(st(3, 0, (0, 10.1, 0))) == filters.OUT_OF_COMM_RANGE
    t.advance()
    assert list(t.neighbours()) == [2]


def test_range_uses_receivers_current_position():
    c = ManualClock()
    t = table(c)
    t.set_own_position((50.0, 0.0, 0.0))
    assert t.offer_state(st(2, 0, (9.9, 0, 0))) == filters.OUT_OF_COMM_RANGE
    t.set_own_position((5.0, 0.0, 0.0))
    assert t.offer_state(st(2, 1, (9.9, 0, 0))) is None


def test_own_position_unknown_drops():
    t = NeighbourTable("s1", 1, NeighbourParams(10.0, 10.0), ManualClock())
    assert t.offer_state(st(2, 0, (1, 0, 0))) == filters.OWN_POSITION_UNKNOWN


def test_expiry_after_timeout_of_silence():
    c = ManualClock()
    t = table(c, timeout_s=0.5)
    t.offer_state(st(2, 0, (5, 0, 0)))
    c.advance(0.4)
    assert t.offer_state(st(2, 1, (12, 0, 0))) == filters.OUT_OF_COMM_RANGE  # moved away
    t.advance()
    assert 2 in t.neighbours() and t.neighbours()[2].age_s == pytest.approx(0.4)
    c.advance(0.11)
    t.advance()
    assert t.neighbours() == {} and t.counters.expired == 1


def test_obstacles_by_detection_range_and_own_timeout():
    c = ManualClock()
    t = table(c, obstacle_timeout_s=2.0)
    near = ObstacleState("o1", 0, 0.0, (15, 0, 0), (0, 0, 0), 1.0)
    far = ObstacleState("o2", 0, 0.0, (25, 0, 0), (0, 0, 0), 1.0)
    assert t.ingest(obstacle_key("s1", "o1"), codec.encode_obstacle_state(near)) is None
    assert t.ingest(obstacle_key("s1", "o2"), codec.encode_obstacle_state(far)) \
        == filters.OUT_OF_DETECTION_RANGE
    c.advance(1.0)
    t.advance()
    assert list(t.obstacles()) == ["o1"]
    c.advance(1.1)
    t.advance()
    assert t.obstacles() == {}


def test_own_echo_and_wrong_swarm():
    t = table(ManualClock())
    data = codec.encode_vehicle_state(st(1, 0, (0, 0, 0)))
    assert t.ingest(state_key("s1", 1), data) is None
    assert t.counters.ignored_self == 1 and t.counters.received == 0
    data2 = codec.encode_vehicle_state(st(2, 0, (0, 0, 0)))
    assert t.ingest(state_key("other", 2), data2) == filters.WRONG_SWARM


def test_latency_delays_delivery_on_injected_clock():
    c = ManualClock(100.0)
    t = table(c, link=LinkParams(latency_s=0.2))
    t.offer_state(st(2, 0, (1, 0, 0)))
    t.advance()
    assert t.neighbours() == {} and t.pending_count() == 1
    c.advance(0.19)
    t.advance()
    assert t.neighbours() == {}
    c.advance(0.02)
    t.advance()
    assert t.neighbours()[2].heard_at_s == pytest.approx(100.21)


def test_jitter_reordering_keeps_newest():
    c = ManualClock()
    t = table(c, link=LinkParams(latency_s=0.1, jitter_s=0.5, seed=3), timeout_s=10.0)
    for k in range(50):
        t.offer_state(st(2, k, (1, 0, 0)))
    c.advance(1.0)
    t.advance()
    assert t.neighbours()[2].state.seq == 49
    n_reordered = t.counters.dropped[filters.REORDERED]
    assert n_reordered > 0 and t.counters.delivered + n_reordered == 50


def test_loss_is_seeded_and_about_right():
    params = LinkParams(loss_prob=0.3, seed=42)
    n = 2000
    m1, m2 = LinkModel(params), LinkModel(params)
    a = [m1.delay_or_drop() is None for _ in range(n)]
    b = [m2.delay_or_drop() is None for _ in range(n)]
    assert a == b
    assert 0.25 < sum(a) / n < 0.35
    t = table(ManualClock(), link=params)
    for k in range(n):
        t.offer_state(st(2, k, (1, 0, 0)))
    assert t.counters.dropped[filters.SIMULATED_LOSS] == sum(a)
    assert t.counters.delivered == n - sum(a)


def test_link_params_validated():
    with pytest.raises(ValueError):
        LinkParams(loss_prob=1.5)
    with pytest.raises(ValueError):
        LinkParams(latency_s=-1.0)


def test_restarted_sender_heard_again_after_silence():
    c = ManualClock()
    t = table(c, replay_forget_s=2.0, timeout_s=0.5)
    t.offer_state(st(2, 100, (1, 0, 0), t=5.0))
    c.advance(1.0)
    assert t.offer_state(st(2, 0, (1, 0, 0), t=6.0)) == codec.DropReason.SEQ_REPLAY
    c.advance(1.5)
    assert t.offer_state(st(2, 0, (1, 0, 0), t=7.5)) is None


def test_neighbour_arrays_and_counter_alias():
    t = table(ManualClock())
    t.offer_state(VehicleState(3, 0, 0.0, (1, 2, 3), (4, 5, 6), (7, 8, 9)))
    t.offer_state(st(2, 0, (0, 1, 0)))
    t.offer_state(st(4, 0, (0, 50, 0)))
    ids, p, v, s = filters.neighbour_arrays(t.neighbours())
    assert ids.tolist() == [2, 3] and p.shape == (2, 3)
    assert p[1].tolist() == [1, 2, 3] and v[1].tolist() == [4, 5, 6] and s[1].tolist() == [7, 8, 9]
    assert filters.neighbour_arrays({})[1].shape == (0, 3)
    assert t.counters.dropped_by_reason == {filters.OUT_OF_COMM_RANGE: 1}


def test_range_dropout_per_pair_in_a_mixed_fleet():
    """A mixed fleet: receiver 1 (Delta_1 = 10 m) hears neighbour j only within
    min(Delta_1, Delta_j), Delta_j looked up by j's id: 2 (10 m radio) at 8 m is heard,
    3 (6 m radio) at 8 m is not, 3 at 5.9 m is; an id not listed gets the receiver's own."""
    c = ManualClock()
    t = table(c, neighbour_comm_m=((1, 10.0), (2, 10.0), (3, 6.0)))
    assert t.params.comm_radius_to(3) == 6.0 and t.params.comm_radius_to(9) == 10.0
    assert t.offer_state(st(2, 0, (8.0, 0, 0))) is None
    assert t.offer_state(st(3, 0, (0, 8.0, 0))) == filters.OUT_OF_COMM_RANGE
    assert t.offer_state(st(4, 0, (0, 0, 9.0))) is None          # not listed: own 10 m
    t.advance()
    assert sorted(t.neighbours()) == [2, 4]
    assert t.offer_state(st(3, 1, (0, 5.9, 0))) is None
    t.advance()
    assert sorted(t.neighbours()) == [2, 3, 4]
    # a short own radio caps a long-range neighbour: min(6, 10)
    short = table(c, comm_radius_m=6.0, neighbour_comm_m=((2, 10.0),))
    assert short.offer_state(st(2, 0, (8.0, 0, 0))) == filters.OUT_OF_COMM_RANGE
    with pytest.raises(ValueError, match="neighbour_comm_m"):
        NeighbourParams(10.0, 20.0, neighbour_comm_m=((2, float("nan")),))


def test_a_forged_sample_from_beyond_range_cannot_lock_the_sender_out():
    """Range dropout is the radio: a sample from beyond Delta never reached the receiver,
    so it leaves the replay guard as it was. A forger far away claiming vehicle 2 with a
    huge sequence number (first heard of 2: nothing to call it implausible against) must
    not make the real vehicle 2, in range, a replay from then on."""
    c = ManualClock()
    plaus = filters.PlausibilityParams(v_max_mps=15.0)
    t = table(c, plausibility=plaus)
    assert t.offer_state(st(2, 10**6, (500.0, 0, 0), t=0.0)) == filters.OUT_OF_COMM_RANGE
    c.advance(0.1)
    assert t.offer_state(st(2, 1, (5.0, 0, 0), t=0.1)) is None
    t.advance()
    assert list(t.neighbours()) == [2]


def test_a_drains_samples_handed_together_are_judged_as_one_by_one():
    """``ingest_decoded_many`` (a feed hands a receiver a drain's samples together, and
    drops those beyond range without the per-sample calls) leaves the table exactly as
    one ``ingest_decoded`` per sample: the same heard states and obstacles, the same
    counters by reason, the same newest sent times (what the lockstep wait reads).
    Random samples, flat and per-cell keys: in and beyond range, own echoes, another
    swarm, undecodable
    payloads, replays, a mixed fleet's per-neighbour Delta, obstacles."""
    import random
    from swarmctl.bus.codec import encode_obstacle_state, encode_vehicle_state
    from swarmctl.bus.filters import decode_sample
    from swarmctl.bus.keys import cell_state_key

    rng = random.Random(7)
    samples, seq = [], {}
    for _ in range(400):
        vid = rng.choice([1, 2, 3, 4, 5])
        swarm = "s1" if rng.random() > 0.05 else "other"
        p = (rng.uniform(-15, 15), rng.uniform(-15, 15), 0.0)
        seq[vid] = seq.get(vid, 0) + rng.choice([1, 1, 1, 0, -1])     # some replays
        t = 0.01 * len(samples)
        payload = encode_vehicle_state(VehicleState(vid, max(seq[vid], 0), t, p, (0.0, 0.0, 0.0)))
        if rng.random() < 0.03:
            payload = payload[:5]
        key = (state_key(swarm, vid) if rng.random() < 0.5 else      # flat or spatial layout
               cell_state_key(swarm, (rng.randint(-1, 1), 0, 0), vid))
        samples.append(decode_sample(key, payload))
        if rng.random() < 0.1:
            ob = ObstacleState("o1", len(samples), t, (rng.uniform(-30, 30), 0.0, 0.0),
                               (0.0, 0.0, 0.0), 1.0)
            samples.append(decode_sample(obstacle_key("s1", "o1"), encode_obstacle_state(ob)))

    def tables():
        c = ManualClock()
        return c, table(c, plausibility=filters.PlausibilityParams(v_max_mps=1e4),
                        neighbour_comm_m=((3, 6.0),))

    (c1, one), (c2, many) = tables(), tables()
    for k in range(0, len(samples), 25):          # drains of 25 samples, the clock moving
        for s in samples[k:k + 25]:
            one.ingest_decoded(s)
        many.ingest_decoded_many(samples[k:k + 25])
        c1.advance(0.25), c2.advance(0.25)
        one.advance(), many.advance()
        assert one.counters.snapshot() == many.counters.snapshot()
        assert one.sent_t_s == many.sent_t_s
        assert one.neighbours() == many.neighbours() and one.obstacles() == many.obstacles()
    assert one.counters.dropped[filters.OUT_OF_COMM_RANGE] > 50 and one.counters.delivered > 50
