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


# ------------------------------------------------------------------ one fact per stage
def test_a_manual_clock_starts_at_zero_or_where_it_is_set_and_moves_by_hand():
    assert filters.ManualClock().now_s() == 0.0
    c = filters.ManualClock(3)
    assert c.now_s() == 3.0 and type(c.now_s()) is float
    assert c.advance(2) == 5.0 and c.now_s() == 5.0 and type(c.now_s()) is float


def test_the_detection_range_is_strict_too():
    """An obstacle centre at exactly the detection range is not detected (3-4-5)."""
    assert not within_detection_range((0, 0, 0), (3, 4, 0), 5.0)
    assert within_detection_range((0, 0, 0), (3, 4, 0), 5.0 + 1e-9)
    assert within_comm_range([0, 0, 0], [3, 4, 0], 5.0 + 1e-9)       # any 3-sequence


def test_link_params_take_their_closed_ranges_and_say_which_limit():
    for ok in (dict(loss_prob=0.0), dict(loss_prob=1.0), dict(latency_s=0.0, jitter_s=0.0)):
        LinkParams(**ok)
    for bad in (-1e-9, 1.0 + 1e-9):
        with pytest.raises(ValueError) as e:
            LinkParams(loss_prob=bad)
        assert str(e.value) == "loss_prob must be in [0, 1]"
    for bad in (dict(latency_s=-1e-9), dict(jitter_s=-1e-9)):
        with pytest.raises(ValueError) as e:
            LinkParams(**bad)
        assert str(e.value) == "latency_s and jitter_s must be >= 0"


def test_the_link_draws_one_uniform_for_loss_and_one_for_jitter_per_packet():
    """The documented draws: random() < loss_prob loses a packet (only drawn when
    loss_prob > 0), a kept one is delayed latency + uniform(0, jitter) (only drawn when
    jitter > 0): the same seed gives these exact delays."""
    import random

    m = LinkModel(LinkParams(latency_s=0.1, jitter_s=0.5, seed=9))
    ref = random.Random(9)
    assert [m.delay_or_drop() for _ in range(20)] == [0.1 + ref.uniform(0.0, 0.5)
                                                      for _ in range(20)]
    m = LinkModel(LinkParams(loss_prob=0.5, latency_s=0.2, jitter_s=0.3, seed=4))
    ref = random.Random(4)
    want = []
    for _ in range(40):
        want.append(None if ref.random() < 0.5 else 0.2 + ref.uniform(0.0, 0.3))
    assert [m.delay_or_drop() for _ in range(40)] == want
    assert None in want and any(w is not None for w in want)
    m = LinkModel(LinkParams(latency_s=0.25, seed=1))
    assert [m.delay_or_drop() for _ in range(3)] == [0.25, 0.25, 0.25]
    m = LinkModel(LinkParams(loss_prob=1.0, seed=1))
    assert [m.delay_or_drop() for _ in range(50)] == [None] * 50      # random() < 1 always


def test_neighbour_params_need_positive_ranges_and_timeout():
    msg = "comm_radius_m, detection_range_m and timeout_s must be > 0"
    for bad in (dict(comm_radius_m=0.0), dict(detection_range_m=0.0), dict(timeout_s=0.0),
                dict(comm_radius_m=-1.0)):
        kw = {"comm_radius_m": 1.0, "detection_range_m": 1.0, "timeout_s": 1.0, **bad}
        with pytest.raises(ValueError) as e:
            NeighbourParams(**kw)
        assert str(e.value) == msg
    p = NeighbourParams(1e-9, 1e-9, timeout_s=1e-9)
    assert (p.timeout_s, p.obstacle_timeout_s, p.replay_forget_s, p.plausibility) == (
        1e-9, None, 5.0, None)
    assert NeighbourParams(1.0, 1.0).timeout_s == 0.5
    assert p.link == LinkParams() and p.neighbour_comm_m is None
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError) as e:
            NeighbourParams(10.0, 20.0, neighbour_comm_m=((2, 5.0), (3, bad)))
        assert str(e.value) == "neighbour_comm_m: every Delta_j must be a finite number > 0"
    assert NeighbourParams(10.0, 20.0, neighbour_comm_m=((2, 1e-9),)).comm_radius_to(2) == 1e-9
    assert NeighbourParams(10.0, 20.0, neighbour_comm_m=()).comm_radius_to(2) == 10.0


def test_the_counters_snapshot_is_every_count_by_name():
    c = filters.BusCounters()
    assert c.snapshot() == {"received": 0, "delivered": 0, "expired": 0, "ignored_self": 0,
                            "dropped": {}}
    c.received, c.delivered, c.expired, c.ignored_self = 5, 4, 3, 2
    c.drop("x")
    c.drop("x")
    snap = c.snapshot()
    assert snap == {"received": 5, "delivered": 4, "expired": 3, "ignored_self": 2,
                    "dropped": {"x": 2}}
    c.drop("y")
    assert snap["dropped"] == {"x": 2}           # a copy
    assert c.dropped_by_reason == {"x": 2, "y": 1}


def test_a_sample_is_decoded_once_into_its_key_and_state_or_reason():
    from swarmctl.bus.filters import decode_sample
    from swarmctl.bus.keys import cell_state_key, parse_key, status_key

    s2 = st(2, 3, (1.0, 2.0, 3.0))
    d = decode_sample(state_key("s1", 2), codec.encode_vehicle_state(s2))
    assert d == filters.DecodedSample(state_key("s1", 2), parse_key(state_key("s1", 2)), s2, None)
    key = cell_state_key("s1", (0, -1, 2), 2)
    d = decode_sample(key, codec.encode_vehicle_state(s2))
    assert (d.key, d.parsed.cell, d.item, d.error) == (key, (0, -1, 2), s2, None)
    ob = ObstacleState("o1", 1, 0.5, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 2.0)
    d = decode_sample(obstacle_key("s1", "o1"), codec.encode_obstacle_state(ob))
    assert (d.item, d.error) == (ob, None)
    # the key's id must be the payload's
    d = decode_sample(state_key("s1", 3), codec.encode_vehicle_state(s2))
    assert (d.item, d.error) == (None, codec.DropReason.ID_MISMATCH)
    d = decode_sample(obstacle_key("s1", "o2"), codec.encode_obstacle_state(ob))
    assert (d.item, d.error) == (None, codec.DropReason.ID_MISMATCH)
    # an obstacle key does not decode a vehicle state and vice versa
    d = decode_sample(obstacle_key("s1", "o1"), codec.encode_vehicle_state(s2))
    assert d.item is None and d.error == codec.DropReason.BAD_KIND
    d = decode_sample(state_key("s1", 2), b"\x00" * 3)
    assert (d.key, d.parsed, d.item, d.error) == (state_key("s1", 2), parse_key(state_key("s1", 2)),
                                                  None, codec.DropReason.TRUNCATED)
    # keys not of a state or an obstacle
    for k in ("nope/s1/vehicles/2/state", status_key("s1", 2)):
        d = decode_sample(k, codec.encode_vehicle_state(s2))
        assert (d.key, d.parsed, d.item, d.error) == (k, parse_key(k), None, codec.DropReason.BAD_KEY)


def test_the_own_position_is_three_finite_numbers():
    t = table(ManualClock())
    for bad in ((0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (0.0, float("nan"), 0.0),
                (float("inf"), 0.0, 0.0)):
        with pytest.raises(ValueError) as e:
            t.set_own_position(bad)
        assert str(e.value) == "own position must be 3 finite numbers"
    t.set_own_position([1, 2, 3])
    assert t._own_p == (1.0, 2.0, 3.0) and all(type(x) is float for x in t._own_p)


def test_own_echoes_are_ignored_under_any_key_and_never_received():
    """The own state key (echoed by the session), the own id under a cell key, and an
    own state offered decoded: each one ignored_self, none received or dropped."""
    from swarmctl.bus.filters import decode_sample
    from swarmctl.bus.keys import cell_state_key

    t = table(ManualClock())
    own = codec.encode_vehicle_state(st(1, 0, (0, 0, 0)))
    assert t.ingest(state_key("s1", 1), own) is None
    assert t.ingest(state_key("s1", 1), b"garbage") is None
    assert t.ingest(cell_state_key("s1", (0, 0, 0), 1), own) is None
    assert t.ingest_decoded(decode_sample(state_key("s1", 1), own)) is None
    assert t.offer_state(st(1, 5, (0, 0, 0))) is None
    assert (t.counters.ignored_self, t.counters.received, t.counters.dropped) == (5, 0, {})
    t.advance()
    assert t.neighbours() == {} and t.sent_t_s == {}


def test_each_sample_handed_in_is_received_once_and_dropped_by_its_reason():
    from swarmctl.bus.filters import decode_sample
    from swarmctl.bus.keys import status_key

    c = ManualClock()
    t = table(c)
    assert t.ingest(status_key("s1", 2), b"{}") == codec.DropReason.BAD_KEY
    assert t.ingest("x/y", b"") == codec.DropReason.BAD_KEY
    assert t.ingest(state_key("other", 2), codec.encode_vehicle_state(st(2, 0, (0, 0, 0)))) \
        == filters.WRONG_SWARM
    assert t.ingest(state_key("s1", 2), b"\x00") == codec.DropReason.TRUNCATED
    assert t.ingest_decoded(decode_sample(state_key("s1", 3),
                                          codec.encode_vehicle_state(st(2, 0, (0, 0, 0))))) \
        == codec.DropReason.ID_MISMATCH
    assert t.offer_state(st(2, 0, (1, 0, 0))) is None
    assert t.offer_obstacle(ObstacleState("o", 0, 0.0, (1, 0, 0), (0, 0, 0), 1.0)) is None
    t.note_overflow()
    assert t.counters.received == 8 and t.counters.delivered == 2
    assert t.counters.dropped_by_reason == {codec.DropReason.BAD_KEY: 2, filters.WRONG_SWARM: 1,
                                            codec.DropReason.TRUNCATED: 1,
                                            codec.DropReason.ID_MISMATCH: 1,
                                            filters.QUEUE_OVERFLOW: 1}
    assert t.sent_t_s == {}          # offered decoded states are not "sent" samples


def test_the_newest_sent_time_per_sender_is_kept_whatever_is_dropped_after():
    """sent_t_s: the newest vehicle time each sender sent, from every decoded state of
    ours (in range or not, replayed or not), never from obstacles, never moved back."""
    c = ManualClock()
    t = table(c)
    ing = lambda s: t.ingest(state_key("s1", s.vehicle_id), codec.encode_vehicle_state(s))  # noqa: E731
    ing(st(2, 0, (1, 0, 0), t=2.0))
    ing(st(2, 1, (100, 0, 0), t=3.0))          # beyond range: still sent
    ing(st(2, 2, (1, 0, 0), t=1.0))            # older: not moved back
    ing(st(3, 0, (1, 0, 0), t=-5.0))
    t.ingest(obstacle_key("s1", "o"), codec.encode_obstacle_state(
        ObstacleState("o", 0, 9.0, (1, 0, 0), (0, 0, 0), 1.0)))
    assert t.sent_t_s == {2: 3.0, 3: -5.0}
    many = table(ManualClock())
    from swarmctl.bus.filters import decode_sample
    many.ingest_decoded_many([decode_sample(state_key("s1", 2), codec.encode_vehicle_state(s))
                              for s in (st(2, 0, (1, 0, 0), t=2.0), st(2, 1, (100, 0, 0), t=3.0),
                                        st(2, 2, (1, 0, 0), t=1.0), st(3, 0, (1, 0, 0), t=-5.0))
                              if s.vehicle_id == 2] +
                             [decode_sample(state_key("s1", 3),
                                            codec.encode_vehicle_state(st(3, 0, (1, 0, 0), t=-5.0)))])
    assert many.sent_t_s == {2: 3.0, 3: -5.0}


def test_an_obstacle_at_exactly_the_detection_range_is_not_detected():
    t = table(ManualClock())                      # detection 20 m
    ob = lambda i, p: ObstacleState(i, 0, 0.0, p, (0, 0, 0), 1.0)  # noqa: E731
    assert t.offer_obstacle(ob("a", (12.0, 16.0, 0.0))) == filters.OUT_OF_DETECTION_RANGE
    assert t.offer_obstacle(ob("b", (12.0, 15.99, 0.0))) is None
    # obstacles are judged by the detection range, not Delta (10 m)
    assert t.offer_obstacle(ob("c", (0.0, 0.0, 19.0))) is None
    assert t.offer_obstacle(ob("d", (0.0, 0.0, 1.0))) is None
    no_pos = NeighbourTable("s1", 1, NeighbourParams(10.0, 20.0), ManualClock())
    assert no_pos.offer_obstacle(ob("a", (1, 0, 0))) == filters.OWN_POSITION_UNKNOWN
    t.advance()
    assert sorted(t.obstacles()) == ["b", "c", "d"]


def test_ages_of_heard_states_and_obstacles_are_now_minus_heard_at_sorted_by_id():
    c = ManualClock(10.0)
    t = table(c, timeout_s=5.0)
    ob = lambda i: ObstacleState(i, 0, 0.0, (1, 0, 0), (0, 0, 0), 1.0)  # noqa: E731
    t.offer_obstacle(ob("zz"))
    t.offer_state(st(3, 0, (1, 0, 0)))
    c.advance(1.5)
    t.offer_obstacle(ob("aa"))
    t.offer_state(st(2, 0, (1, 0, 0)))
    c.advance(0.5)
    obs = t.obstacles()
    assert list(obs) == ["aa", "zz"]
    assert obs["zz"] == filters.HeardObstacle(ob("zz"), 10.0, 2.0)
    assert obs["aa"] == filters.HeardObstacle(ob("aa"), 11.5, 0.5)
    nb = t.neighbours()
    assert list(nb) == [2, 3]
    assert nb[3] == filters.HeardState(st(3, 0, (1, 0, 0)), 10.0, 2.0)
    assert nb[2].age_s == 0.5 and nb[2].heard_at_s == 11.5
    assert t.latest_states() == [(2, st(2, 0, (1, 0, 0))), (3, st(3, 0, (1, 0, 0)))]
    assert sorted(t.heard_ids()) == [2, 3]


def test_expiry_keeps_an_entry_silent_exactly_timeout_and_obstacles_default_to_it():
    """Expired once now - heard_at > timeout (strictly); without obstacle_timeout_s
    obstacles expire after timeout_s as vehicles do."""
    c = ManualClock(0.0)
    t = table(c, timeout_s=0.5)
    t.offer_state(st(2, 0, (1, 0, 0)))
    t.offer_obstacle(ObstacleState("o", 0, 0.0, (1, 0, 0), (0, 0, 0), 1.0))
    c.advance(0.5)
    t.advance()
    assert list(t.neighbours()) == [2] and list(t.obstacles()) == ["o"]
    c.advance(0.001)
    t.advance()
    assert t.neighbours() == {} and t.obstacles() == {} and t.counters.expired == 2


def test_a_delayed_sample_is_delivered_when_due_not_before():
    c = ManualClock(0.0)
    t = table(c, link=LinkParams(latency_s=0.25))
    t.offer_state(st(2, 0, (1, 0, 0)))
    c.advance(0.125)
    t.offer_state(st(3, 0, (1, 0, 0)))
    assert t.pending_count() == 2
    c.t_s = 0.25                                   # the first one due exactly now
    t.advance()
    assert list(t.neighbours()) == [2] and t.pending_count() == 1
    assert t.neighbours()[2].heard_at_s == 0.25
    c.t_s = 0.375
    t.advance()
    assert sorted(t.neighbours()) == [2, 3] and t.pending_count() == 0
    assert t.counters.delivered == 2


def test_a_state_not_newer_than_the_one_heard_is_dropped_as_reordered():
    """(seq, t) ordering: an equal or older pair delivered after the newer one is
    dropped (only through the delay line: the replay guard stops them before)."""
    c = ManualClock()
    t = table(c, timeout_s=10.0)
    t._deliver(st(2, 5, (1, 0, 0), t=1.0), 0.0)
    t._deliver(st(2, 5, (2, 0, 0), t=1.0), 0.0)          # equal: not newer
    t._deliver(st(2, 4, (2, 0, 0), t=9.0), 0.0)
    assert t.latest_states()[0][1].position_enu_m == (1, 0, 0)
    t._deliver(st(2, 5, (3, 0, 0), t=1.5), 0.0)          # same seq, later time: newer
    assert t.latest_states()[0][1].position_enu_m == (3, 0, 0)
    ob = lambda s, x: ObstacleState("o", s, 0.0, (x, 0, 0), (0, 0, 0), 1.0)  # noqa: E731
    t._deliver(ob(2, 1.0), 0.0)
    t._deliver(ob(2, 2.0), 0.0)
    t._deliver(ob(3, 3.0), 0.0)
    assert t.obstacles()["o"].obstacle.position_enu_m == (3.0, 0, 0)
    assert t.counters.dropped_by_reason == {filters.REORDERED: 3}
    assert t.counters.delivered == 4


def test_neighbour_arrays_are_of_the_control_laws_shapes_and_types():
    import numpy as np

    ids, p, v, s = filters.neighbour_arrays({})
    assert ids.shape == (0,) and ids.dtype == np.dtype(int)
    assert p.shape == v.shape == s.shape == (0, 3)
    assert p is not v and v is not s and p is not s
    heard = {5: filters.HeardState(VehicleState(5, 0, 0.0, (1, 2, 3), (4, 5, 6), (7, 8, 9)), 0, 0),
             2: filters.HeardState(VehicleState(2, 0, 0.0, (0, 0, 1), (0, 1, 0), (1, 0, 0)), 0, 0)}
    ids, p, v, s = filters.neighbour_arrays(heard)
    assert ids.tolist() == [2, 5] and ids.dtype == np.dtype(int)
    assert p.tolist() == [[0, 0, 1], [1, 2, 3]] and v.tolist() == [[0, 1, 0], [4, 5, 6]]
    assert s.tolist() == [[1, 0, 0], [7, 8, 9]]


def test_a_packet_is_lost_when_its_draw_is_below_loss_prob_not_at_it():
    """P(lost) = loss_prob: lost iff U < p. A loss_prob equal to the seed's first draw
    keeps that packet; the draw just above it loses it. With loss but no jitter only the
    loss draws are made (one per packet)."""
    import math
    import random

    u = random.Random(5).random()
    assert LinkModel(LinkParams(loss_prob=u, seed=5)).delay_or_drop() == 0.0
    assert LinkModel(LinkParams(loss_prob=math.nextafter(u, 1.0), seed=5)).delay_or_drop() is None
    m = LinkModel(LinkParams(loss_prob=0.5, latency_s=0.125, seed=8))
    ref = random.Random(8)
    want = [None if ref.random() < 0.5 else 0.125 for _ in range(40)]
    assert [m.delay_or_drop() for _ in range(40)] == want


def test_samples_due_at_the_same_time_are_delivered_in_arrival_order():
    """Two states of one sender arriving in the same instant with the same latency are
    due together: the older (first) is delivered first, so both are delivered."""
    c = ManualClock()
    t = table(c, link=LinkParams(latency_s=0.25))
    t.offer_state(st(2, 0, (1, 0, 0), t=0.0))
    t.offer_state(st(2, 1, (2, 0, 0), t=0.0))
    t.offer_state(st(3, 0, (1, 0, 0), t=0.0))
    c.advance(0.25)
    t.advance()
    assert t.counters.delivered == 3 and t.counters.dropped_by_reason == {}
    assert t.neighbours()[2].state.seq == 1


def test_a_state_at_exactly_delta_is_dropped_on_every_path():
    """||p_i - p_j|| = 10 m = Delta (6-8-0): not heard, by offer, ingest or a drain."""
    from swarmctl.bus.filters import decode_sample

    at = st(2, 0, (6.0, 8.0, 0.0))
    t = table(ManualClock())
    assert t.offer_state(at) == filters.OUT_OF_COMM_RANGE
    assert t.ingest(state_key("s1", 2), codec.encode_vehicle_state(st(2, 1, (6.0, 8.0, 0.0)))) \
        == filters.OUT_OF_COMM_RANGE
    t.ingest_decoded_many([decode_sample(state_key("s1", 2), codec.encode_vehicle_state(
        st(2, 2, (6.0, 8.0, 0.0))))])
    mixed = table(ManualClock(), neighbour_comm_m=((2, 5.0),))
    mixed.ingest_decoded_many([decode_sample(state_key("s1", 2), codec.encode_vehicle_state(
        st(2, 0, (3.0, 4.0, 0.0))))])
    mixed.ingest_decoded_many([decode_sample(state_key("s1", 2), codec.encode_vehicle_state(
        st(2, 1, (3.0, 3.99, 0.0))))])
    assert t.counters.dropped_by_reason == {filters.OUT_OF_COMM_RANGE: 3}
    assert mixed.counters.dropped_by_reason == {filters.OUT_OF_COMM_RANGE: 1}
    mixed.advance()
    assert list(mixed.neighbours()) == [2]


def test_the_replay_guard_knows_a_sender_whichever_path_its_sample_took():
    """A state accepted by ``ingest_decoded`` and the same one again in a drain (or the
    other way round) is a replay: one memory per sender."""
    from swarmctl.bus.filters import decode_sample

    s5 = decode_sample(state_key("s1", 2), codec.encode_vehicle_state(st(2, 5, (1, 0, 0))))
    s6 = decode_sample(state_key("s1", 2), codec.encode_vehicle_state(st(2, 6, (1, 0, 0))))
    t = table(ManualClock())
    assert t.ingest_decoded(s5) is None
    t.ingest_decoded_many([s5])
    assert t.counters.dropped_by_reason == {codec.DropReason.SEQ_REPLAY: 1}
    t.ingest_decoded_many([s6])
    assert t.ingest_decoded(s6) == codec.DropReason.SEQ_REPLAY
    assert t.counters.delivered == 2


def test_obstacles_are_guarded_each_on_its_own():
    """The replay guard keeps one memory per obstacle id: o2's seq 0 after o1's seq 5
    is no replay; o1's seq 5 again is."""
    t = table(ManualClock())
    ob = lambda i, s: ObstacleState(i, s, 0.0, (1, 0, 0), (0, 0, 0), 1.0)  # noqa: E731
    assert t.offer_obstacle(ob("o1", 5)) is None
    assert t.offer_obstacle(ob("o2", 0)) is None
    assert t.offer_obstacle(ob("o1", 5)) == codec.DropReason.SEQ_REPLAY
    # a vehicle and an obstacle never share a memory
    assert t.offer_state(st(2, 0, (1, 0, 0))) is None


def test_a_drain_before_the_own_position_is_known_drops_each_state_as_such():
    from swarmctl.bus.filters import decode_sample

    t = NeighbourTable("s1", 1, NeighbourParams(10.0, 20.0), ManualClock())
    t.ingest_decoded_many([decode_sample(state_key("s1", v), codec.encode_vehicle_state(
        st(v, 0, (1, 0, 0), t=2.0))) for v in (2, 3)])
    assert t.counters.received == 2
    assert t.counters.dropped_by_reason == {filters.OWN_POSITION_UNKNOWN: 2}
    assert t.sent_t_s == {2: 2.0, 3: 2.0}
