"""Property tests (hypothesis) of the bus codec (swarmctl/bus/codec.py).

- Every valid state survives encode -> decode bit for bit (the receiver sees
  exactly what was sent, NaN-free floats compared exactly).
- Whatever bytes arrive, a decoder returns a valid record or raises
  ``DecodeError`` (dropped and counted by reason); never another exception,
  and what it accepts re-encodes to the very same bytes (one meaning per packet).
- An encoder refuses (``ValueError``) what receivers would drop.
"""
import math
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmctl.bus import codec, records
from swarmctl.bus.codec import DecodeError, ObstacleState, VehicleState
from swarmctl.bus.records import CommandRequest

# a shared 2-core CI: 100 examples a property, no per-example deadline
fast = settings(deadline=None, max_examples=100, suppress_health_check=[HealthCheck.too_slow])
ID_CHARS = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-"

u32 = st.integers(0, 2**32 - 1)
pos = st.floats(-codec.POS_LIMIT_M, codec.POS_LIMIT_M)
vel = st.floats(-codec.VEL_LIMIT_MPS, codec.VEL_LIMIT_MPS)
sld = st.floats(-codec.SLIDING_LIMIT_MPS, codec.SLIDING_LIMIT_MPS)
tim = st.floats(-codec.TIME_LIMIT_S, codec.TIME_LIMIT_S)
vec = lambda x: st.tuples(x, x, x)                                   # noqa: E731
any_float = st.floats(allow_nan=True, allow_infinity=True)
oid = st.text(ID_CHARS, min_size=1, max_size=16)

states = st.builds(VehicleState, u32, u32, tim, vec(pos), vec(vel), vec(sld), u32)
obstacles = st.builds(ObstacleState, oid, u32, tim, vec(pos), vec(vel),
                      st.floats(0.0, codec.RADIUS_LIMIT_M))


def _same(a: float, b: float) -> bool:
    return struct.pack("<d", a) == struct.pack("<d", b)


@fast
@given(states)
def test_vehicle_state_round_trips_bit_for_bit(s):
    data = codec.encode_vehicle_state(s)
    assert len(data) == codec.VEHICLE_STATE_SIZE
    back = codec.decode_vehicle_state(data, expected_id=s.vehicle_id)
    assert (back.vehicle_id, back.seq, back.flags) == (s.vehicle_id, s.seq, s.flags)
    got = (back.t_s, *back.position_enu_m, *back.velocity_enu_mps, *back.sliding_s)
    want = (s.t_s, *s.position_enu_m, *s.velocity_enu_mps, *s.sliding_s)
    assert all(_same(a, b) for a, b in zip(got, want))


@fast
@given(obstacles)
def test_obstacle_state_round_trips_bit_for_bit(o):
    back = codec.decode_obstacle_state(codec.encode_obstacle_state(o), expected_id=o.obstacle_id)
    assert back.obstacle_id == o.obstacle_id and back.seq == o.seq
    got = (back.t_s, *back.position_enu_m, *back.velocity_enu_mps, back.radius_m)
    want = (o.t_s, *o.position_enu_m, *o.velocity_enu_mps, o.radius_m)
    assert all(_same(a, b) for a, b in zip(got, want))


@fast
@given(st.builds(VehicleState, u32, u32, any_float, vec(any_float), vec(any_float),
                 vec(any_float), u32))
def test_an_invalid_vehicle_state_is_refused_by_the_sender(s):
    numbers = (s.t_s, *s.position_enu_m, *s.velocity_enu_mps, *s.sliding_s)
    valid = (all(math.isfinite(x) for x in numbers) and abs(s.t_s) <= codec.TIME_LIMIT_S
             and all(abs(x) <= codec.POS_LIMIT_M for x in s.position_enu_m)
             and all(abs(x) <= codec.VEL_LIMIT_MPS for x in s.velocity_enu_mps)
             and all(abs(x) <= codec.SLIDING_LIMIT_MPS for x in s.sliding_s))
    try:
        data = codec.encode_vehicle_state(s)
    except ValueError:
        assert not valid
    else:
        assert valid and codec.decode_vehicle_state(data) == s


def _decoders():
    return [codec.decode_vehicle_state, codec.decode_obstacle_state, records.decode_status,
            records.decode_health, records.decode_command, records.decode_reply]


def _reencode(rec):
    enc = {VehicleState: codec.encode_vehicle_state, ObstacleState: codec.encode_obstacle_state}
    return enc[type(rec)](rec) if type(rec) in enc else None


@fast
@given(st.binary(max_size=200))
def test_any_bytes_decode_to_a_valid_record_or_a_decode_error(data):
    for decode in _decoders():
        try:
            rec = decode(data)
        except DecodeError as e:
            assert e.reason                       # dropped with a reason to count
        else:
            again = _reencode(rec)
            assert again is None or again == data


@fast
@given(states, st.data())
def test_a_corrupted_state_is_dropped_or_means_what_it_says(s, data):
    """Bytes of a valid packet overwritten at random: the decoder drops it with a
    reason or accepts a packet that re-encodes to exactly those bytes."""
    raw = bytearray(codec.encode_vehicle_state(s))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw)))
    for blob in (bytes(raw), bytes(raw[:cut])):
        try:
            rec = codec.decode_vehicle_state(blob)
        except DecodeError:
            continue
        assert codec.encode_vehicle_state(rec) == blob


json_scalar = st.one_of(st.none(), st.booleans(), st.integers(-2**53, 2**53),
                        st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=20))
json_value = st.recursive(json_scalar, lambda c: st.one_of(
    st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=4)), max_leaves=10)
word = st.text(ID_CHARS + ".:", max_size=64)


@fast
@given(st.builds(CommandRequest, st.text(ID_CHARS + ".:", min_size=1, max_size=64), word,
                 st.dictionaries(st.text(max_size=8), json_value, max_size=5), word))
def test_command_request_round_trips(req):
    assert records.decode_command(records.encode_command(req)) == req


@fast
@given(st.dictionaries(st.sampled_from(["schema", "version", "command", "request_id", "args",
                                        "sender", "x"]), json_value, max_size=7))
def test_any_json_object_is_a_command_or_a_decode_error(d):
    import json
    try:
        raw = json.dumps(d).encode()
    except ValueError:
        return
    try:
        req = records.decode_command(raw)
    except DecodeError as e:
        assert e.reason
    else:
        assert isinstance(req.command, str) and req.command and isinstance(req.args, dict)
