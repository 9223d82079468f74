"""Codec: round trips, and every malformed kind dropped and counted by reason."""
from __future__ import annotations

import math
import struct

import pytest

from swarmctl.bus import codec, records
from swarmctl.bus.codec import DropReason, ObstacleState, VehicleState
from swarmctl.bus.filters import ManualClock, NeighbourParams, NeighbourTable
from swarmctl.bus.session import obstacle_key, state_key

ST = VehicleState(7, 41, 12.5, (1.0, -2.0, 30.0), (0.5, 0.25, -0.125), (0.01, 0.02, -0.03), 3)
OB = ObstacleState("tower-1", 4, 12.5, (100.0, 5.0, 0.0), (0.0, 1.0, 0.0), 7.5)


def test_vehicle_state_round_trip_is_exact_and_compact():
    data = codec.encode_vehicle_state(ST)
    assert len(data) == codec.VEHICLE_STATE_SIZE == 96
    assert data[:4] == b"SW\x01\x01"
    got = codec.decode_vehicle_state(data, expected_id=7)
    assert got == ST and hash(got) == hash(ST)
    # the decoder builds the instance without __post_init__: same field types as a
    # constructed one (tuples of floats), still frozen
    assert all(type(getattr(got, f)) is type(getattr(ST, f)) for f in
               ("vehicle_id", "seq", "t_s", "position_enu_m", "velocity_enu_mps", "sliding_s"))
    with pytest.raises(Exception):
        got.seq = 0


def test_obstacle_round_trip():
    data = codec.encode_obstacle_state(OB)
    assert len(data) == codec.OBSTACLE_STATE_SIZE
    assert codec.decode_obstacle_state(data, expected_id="tower-1") == OB


def test_json_round_trips():
    s = records.VehicleStatus(7, "flying", 3.0, "px4", "OFFBOARD", True, 2, 0.02, 0.1, "ok")
    assert records.decode_status(records.encode_status(s), expected_id=7) == s
    h = records.SwarmHealth(3.0, 5, 4, 0.8, 12.0, None, True, "one vehicle lost")
    assert records.decode_health(records.encode_health(h)) == h
    r = records.CommandRequest("takeoff", "abc123", {"alt_m": 30.0})
    assert records.decode_command(records.encode_command(r)) == r
    rep = records.CommandReply(False, "not armed", "takeoff", "abc123", 7, {"x": 1})
    assert records.decode_reply(records.encode_reply(rep)) == rep


@pytest.mark.parametrize("bad, reason", [
    (b'{"schema":"swarmctl.status","version":1', DropReason.BAD_JSON),
    (b'[1,2]', DropReason.BAD_JSON),
    (b'{"schema":"swarmctl.health","version":1}', DropReason.BAD_SCHEMA),
    (b'{"schema":"swarmctl.status","version":2}', DropReason.BAD_VERSION),
    (b'{"schema":"swarmctl.status","version":1,"vehicle_id":7,"state":"x","t_s":NaN}',
     DropReason.BAD_JSON),
    (b'{"schema":"swarmctl.status","version":1,"vehicle_id":"7","state":"x","t_s":1}',
     DropReason.BAD_FIELD),
    (b'{"schema":"swarmctl.status","version":1,"vehicle_id":7,"t_s":1}', DropReason.BAD_FIELD),
])
def test_json_malformed(bad, reason):
    with pytest.raises(codec.DecodeError) as e:
        records.decode_status(bad)
    assert e.value.reason == reason


def test_status_id_must_match_key():
    s = records.VehicleStatus(7, "idle", 1.0)
    with pytest.raises(codec.DecodeError) as e:
        records.decode_status(records.encode_status(s), expected_id=8)
    assert e.value.reason == DropReason.ID_MISMATCH


def test_encoder_refuses_what_receivers_would_drop():
    with pytest.raises(ValueError):
        codec.encode_vehicle_state(VehicleState(1, 0, 0.0, (math.nan, 0, 0), (0, 0, 0)))
    with pytest.raises(ValueError):
        codec.encode_vehicle_state(VehicleState(1, 0, 0.0, (0, 0, 0), (500.0, 0, 0)))
    with pytest.raises(ValueError):
        codec.encode_obstacle_state(ObstacleState("bad/id", 0, 0.0, (0, 0, 0), (0, 0, 0), 1.0))
    with pytest.raises(ValueError):
        codec.encode_obstacle_state(ObstacleState("o", 0, 0.0, (0, 0, 0), (0, 0, 0), -1.0))


def test_a_sender_mends_an_out_of_range_sliding_variable_or_velocity_and_names_it():
    """v_i beyond the codec's limit is clamped per component (a NaN component sent as 0);
    s_i of (8) beyond it (what a fleet fallen behind real time computed) is no value to
    fly on, clamped or not: it is dropped (zeros, FLAG_NO_SLIDING) and a receiver uses
    its own estimate (NaN). The position still tells the neighbours where it is."""
    lim_s, lim_v = codec.SLIDING_LIMIT_MPS, codec.VEL_LIMIT_MPS
    st = VehicleState(7, 3, 12.5, (1.0, -2.0, 30.0), (250.0, -0.5, math.nan),
                      (2.5 * lim_s, -0.5, 0.25), codec.FLAG_READY)
    sent, fixed = codec.sendable_vehicle_state(st)
    assert fixed == ("velocity", "sliding")
    assert sent.velocity_enu_mps == (lim_v, -0.5, 0.0)
    assert sent.sliding_s == (0.0, 0.0, 0.0)
    assert sent.flags == codec.FLAG_READY | codec.FLAG_NO_SLIDING
    assert (sent.vehicle_id, sent.seq, sent.t_s, sent.position_enu_m) == (7, 3, 12.5, (1.0, -2.0, 30.0))
    got = codec.decode_vehicle_state(codec.encode_vehicle_state(sent), expected_id=7)
    assert got == sent and all(math.isnan(x) for x in codec.heard_sliding(got))
    assert codec.sendable_vehicle_state(ST) == (ST, ())       # in range: as it is
    assert codec.heard_sliding(ST) == ST.sliding_s
    nan_s = VehicleState(7, 3, 12.5, (0, 0, 0), (0, 0, 0), (math.nan, 0.0, 0.0))
    assert codec.sendable_vehicle_state(nan_s)[1] == ("sliding",)


@pytest.mark.parametrize("t_s,p,field", [
    (math.nan, (0.0, 0.0, 0.0), "t_s"), (2 * codec.TIME_LIMIT_S, (0.0, 0.0, 0.0), "t_s"),
    (1.0, (math.inf, 0.0, 0.0), "position"), (1.0, (0.0, 0.0, -2 * codec.POS_LIMIT_M), "position")])
def test_a_state_without_a_usable_time_or_position_is_not_sent(t_s, p, field):
    """Where the vehicle is, or when, cannot be mended: nothing is sent (and named)."""
    assert codec.sendable_vehicle_state(VehicleState(7, 3, t_s, p, (0, 0, 0))) == (None, (field,))


def _raw_state(**kw) -> bytes:
    """A vehicle state packed without the encoder's checks."""
    f = dict(magic=b"SW", version=1, kind=1, vid=7, seq=1, t=1.0,
             p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), s=(0.0, 0.0, 0.0), flags=0)
    f.update(kw)
    return struct.pack("<2sBBIId3d3d3dI", f["magic"], f["version"], f["kind"], f["vid"], f["seq"],
                       f["t"], *f["p"], *f["v"], *f["s"], f["flags"])


GOOD = _raw_state()
MALFORMED = [
    ("truncated", GOOD[:50], DropReason.TRUNCATED),
    ("truncated header", GOOD[:3], DropReason.TRUNCATED),
    ("too long", GOOD + b"\0", DropReason.BAD_LENGTH),
    ("bad magic", _raw_state(magic=b"XX"), DropReason.BAD_MAGIC),
    ("bad version", _raw_state(version=9), DropReason.BAD_VERSION),
    ("bad kind", _raw_state(kind=2), DropReason.BAD_KIND),
    ("nan position", _raw_state(p=(math.nan, 0.0, 0.0)), DropReason.NON_FINITE),
    ("inf velocity", _raw_state(v=(0.0, math.inf, 0.0)), DropReason.NON_FINITE),
    ("nan time", _raw_state(t=math.nan), DropReason.NON_FINITE),
    ("nan sliding", _raw_state(s=(0.0, 0.0, -math.inf)), DropReason.NON_FINITE),
    ("far position", _raw_state(p=(2.0e6, 0.0, 0.0)), DropReason.OUT_OF_RANGE),
    ("fast velocity", _raw_state(v=(0.0, 0.0, -250.0)), DropReason.OUT_OF_RANGE),
    ("huge sliding", _raw_state(s=(5.0e3, 0.0, 0.0)), DropReason.OUT_OF_RANGE),
    ("absurd time", _raw_state(t=1.0e12), DropReason.OUT_OF_RANGE),
    ("id not the key's", _raw_state(vid=8), DropReason.ID_MISMATCH),
]


@pytest.mark.parametrize("name, data, reason", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_decoder_raises_with_reason(name, data, reason):
    with pytest.raises(codec.DecodeError) as e:
        codec.decode_vehicle_state(data, expected_id=7)
    assert e.value.reason == reason


def _table() -> NeighbourTable:
    t = NeighbourTable("s1", own_id=1, params=NeighbourParams(1000.0, 1000.0, timeout_s=1.0),
                       clock=ManualClock(0.0))
    t.set_own_position((0.0, 0.0, 0.0))
    return t


def test_table_counts_every_malformed_kind_and_never_raises():
    t = _table()
    key = state_key("s1", 7)
    for _, data, _ in MALFORMED:
        assert t.ingest(key, data) is not None
    # replay guard: accept seq 5 at t 2.0, then replay it, then time backwards
    assert t.ingest(key, _raw_state(seq=5, t=2.0)) is None
    assert t.ingest(key, _raw_state(seq=5, t=2.0)) == DropReason.SEQ_REPLAY
    assert t.ingest(key, _raw_state(seq=4, t=2.5)) == DropReason.SEQ_REPLAY
    assert t.ingest(key, _raw_state(seq=6, t=1.5)) == DropReason.TIME_BACKWARDS
    assert t.ingest("swarmctl/s1/vehicles/x7/state", GOOD) == DropReason.BAD_KEY
    assert t.ingest("other/s1/vehicles/7/state", GOOD) == DropReason.BAD_KEY
    assert t.ingest(obstacle_key("s1", "o1"), GOOD) == DropReason.BAD_KIND  # a state on an obstacle key
    expected = {}
    for _, _, r in MALFORMED:
        expected[r] = expected.get(r, 0) + 1
    expected[DropReason.SEQ_REPLAY] = 2
    expected[DropReason.TIME_BACKWARDS] = 1
    expected[DropReason.BAD_KEY] = 2
    expected[DropReason.BAD_KIND] += 1
    assert dict(t.counters.dropped) == expected
    assert t.counters.delivered == 1
    assert t.counters.received == len(MALFORMED) + 4 + 2 + 1
    assert list(t.neighbours()) == [7]
    assert t.neighbours()[7].state.seq == 5      # nothing malformed was ever used


def test_obstacle_malformed_counted():
    t = _table()
    key = obstacle_key("s1", "tower-1")
    good = codec.encode_obstacle_state(OB)
    assert t.ingest(key, good[:-1]) == DropReason.TRUNCATED
    assert t.ingest(obstacle_key("s1", "other"), good) == DropReason.ID_MISMATCH
    bad_r = good[:-8] + struct.pack("<d", -1.0)
    assert t.ingest(key, bad_r) == DropReason.OUT_OF_RANGE
    nan_r = good[:-8] + struct.pack("<d", math.nan)
    assert t.ingest(key, nan_r) == DropReason.NON_FINITE
    assert t.ingest(key, good) is None
    assert t.ingest(key, good) == DropReason.SEQ_REPLAY
    assert list(t.obstacles()) == ["tower-1"]
