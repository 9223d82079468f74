"""The bus codec's validation, rule by rule (swarmctl/bus/codec.py): every drop
reason (the counter key) and its detail (what the log names), each limit at its
edge (accepted on it, dropped just past it), every status field's type rule, and
the replay guard's memory. A receiver that took one bad field would fly on it."""
import json
import math
import struct

import pytest

from swarmctl.bus import codec, records
from swarmctl.bus.codec import DecodeError, DropReason as R, ObstacleState, ReplayGuard, VehicleState
from swarmctl.bus.records import VehicleStatus

ZERO = (0.0, 0.0, 0.0)


def _reason(fn, *args):
    with pytest.raises(DecodeError) as e:
        fn(*args)
    return e.value.reason, e.value.detail


def _state(**kw):
    f = dict(vehicle_id=3, seq=7, t_s=1.5, position_enu_m=(1.0, -2.0, 3.0),
             velocity_enu_mps=(0.5, 0.0, -0.5), sliding_s=(0.1, 0.2, 0.3), flags=5)
    f.update(kw)
    return VehicleState(**f)


@pytest.mark.parametrize("field,value,detail", [
    ("t_s", codec.TIME_LIMIT_S * 1.0000001, "t_s"),
    ("position_enu_m", (0.0, -codec.POS_LIMIT_M * 1.0000001, 0.0), "position"),
    ("velocity_enu_mps", (0.0, 0.0, codec.VEL_LIMIT_MPS + 1e-9), "velocity"),
    ("sliding_s", (-codec.SLIDING_LIMIT_MPS - 1e-9, 0.0, 0.0), "sliding")])
def test_each_limit_is_inclusive_and_named(field, value, detail):
    on = {"t_s": codec.TIME_LIMIT_S, "position_enu_m": (0.0, -codec.POS_LIMIT_M, 0.0),
          "velocity_enu_mps": (0.0, 0.0, codec.VEL_LIMIT_MPS),
          "sliding_s": (-codec.SLIDING_LIMIT_MPS, 0.0, 0.0)}[field]
    assert codec.decode_vehicle_state(codec.encode_vehicle_state(_state(**{field: on})))
    with pytest.raises(ValueError, match=f"invalid VehicleState: out_of_range: {detail}$"):
        codec.encode_vehicle_state(_state(**{field: value}))
    raw = bytearray(codec.encode_vehicle_state(_state()))
    off = {"t_s": 12, "position_enu_m": 20, "velocity_enu_mps": 44, "sliding_s": 68}[field]
    vals = value if isinstance(value, tuple) else (value,)
    struct.pack_into(f"<{len(vals)}d", raw, off, *vals)
    assert _reason(codec.decode_vehicle_state, bytes(raw)) == (R.OUT_OF_RANGE, detail)


@pytest.mark.parametrize("offset", [12, 20, 36, 44, 68, 84])
def test_a_nan_anywhere_is_non_finite(offset):
    raw = bytearray(codec.encode_vehicle_state(_state()))
    struct.pack_into("<d", raw, offset, math.nan)
    assert _reason(codec.decode_vehicle_state, bytes(raw)) == (R.NON_FINITE, "")
    with pytest.raises(ValueError, match="invalid VehicleState: non_finite$"):
        codec.encode_vehicle_state(_state(t_s=math.inf))


def test_header_rules_in_order_with_details():
    good = codec.encode_vehicle_state(_state())
    assert _reason(codec.decode_vehicle_state, good[:3]) == (R.TRUNCATED, "3 bytes")
    assert _reason(codec.decode_vehicle_state, b"SX" + good[2:]) == (R.BAD_MAGIC, "")
    assert _reason(codec.decode_vehicle_state, good[:2] + b"\x02" + good[3:]) == (
        R.BAD_VERSION, "2")
    assert _reason(codec.decode_vehicle_state, good[:3] + b"\x02" + good[4:]) == (
        R.BAD_KIND, "2")
    assert _reason(codec.decode_vehicle_state, good[:95]) == (R.TRUNCATED, "95 < 96")
    assert _reason(codec.decode_vehicle_state, good + b"\0") == (R.BAD_LENGTH, "97 > 96")
    assert _reason(codec.decode_vehicle_state, good, 4) == (R.ID_MISMATCH, "3 on key of 4")
    assert codec.decode_vehicle_state(bytearray(good), 3) == _state()      # any bytes-like


def test_u32_fields_and_the_sender_refusals():
    for kw in ({"vehicle_id": -1}, {"seq": 2**32}, {"flags": 2**32}, {"vehicle_id": 2**32}):
        with pytest.raises(ValueError, match="vehicle_id, seq and flags must fit u32"):
            codec.encode_vehicle_state(_state(**kw))
    top = _state(vehicle_id=2**32 - 1, seq=2**32 - 1, flags=2**32 - 1)
    assert codec.decode_vehicle_state(codec.encode_vehicle_state(top)) == top
    assert _state(position_enu_m=[1, 2, 3]).position_enu_m == (1.0, 2.0, 3.0)
    assert isinstance(_state(sliding_s=[1, 2, 3]).sliding_s[0], float)


def _obstacle(**kw):
    f = dict(obstacle_id="rock-1", seq=2, t_s=3.0, position_enu_m=(1.0, 2.0, 3.0),
             velocity_enu_mps=(0.0, 1.0, 0.0), radius_m=2.5)
    f.update(kw)
    return ObstacleState(**f)


def test_obstacle_rules():
    ob = _obstacle()
    raw = codec.encode_obstacle_state(ob)
    assert len(raw) == codec.OBSTACLE_STATE_SIZE and codec.decode_obstacle_state(raw) == ob
    assert codec.decode_obstacle_state(codec.encode_obstacle_state(_obstacle(radius_m=0.0)))
    assert codec.decode_obstacle_state(codec.encode_obstacle_state(
        _obstacle(radius_m=codec.RADIUS_LIMIT_M, obstacle_id="a" * 16)))
    for bad, why in (("a" * 17, "obstacle id must match"), ("", "obstacle id"),
                     ("x y", "obstacle id")):
        with pytest.raises(ValueError, match=why):
            codec.encode_obstacle_state(_obstacle(obstacle_id=bad))
    with pytest.raises(ValueError, match="seq must fit u32"):
        codec.encode_obstacle_state(_obstacle(seq=2**32))
    with pytest.raises(ValueError, match="invalid ObstacleState: out_of_range: radius$"):
        codec.encode_obstacle_state(_obstacle(radius_m=codec.RADIUS_LIMIT_M + 1e-9))
    with pytest.raises(ValueError, match="invalid ObstacleState: out_of_range: radius$"):
        codec.encode_obstacle_state(_obstacle(radius_m=-1e-9))
    with pytest.raises(ValueError, match="invalid ObstacleState: non_finite: radius$"):
        codec.encode_obstacle_state(_obstacle(radius_m=math.nan))
    with pytest.raises(ValueError, match="invalid ObstacleState: out_of_range: velocity$"):
        codec.encode_obstacle_state(_obstacle(velocity_enu_mps=(0.0, 201.0, 0.0)))
    b = bytearray(raw)
    struct.pack_into("<d", b, 80, math.inf)
    assert _reason(codec.decode_obstacle_state, bytes(b)) == (R.NON_FINITE, "radius")
    struct.pack_into("<d", b, 80, -1.0)
    assert _reason(codec.decode_obstacle_state, bytes(b)) == (R.OUT_OF_RANGE, "radius")
    b = bytearray(raw)
    b[4:20] = b"\xff" + b"\0" * 15
    assert _reason(codec.decode_obstacle_state, bytes(b)) == (R.BAD_FIELD, "obstacle id")
    b[4:20] = b"a b" + b"\0" * 13
    assert _reason(codec.decode_obstacle_state, bytes(b)) == (R.BAD_FIELD, "obstacle id")
    assert _reason(codec.decode_obstacle_state, raw, "other") == (
        R.ID_MISMATCH, "rock-1 on key of other")
    assert _reason(codec.decode_obstacle_state, codec.encode_vehicle_state(_state())) == (
        R.BAD_KIND, "1")
    assert ob.radius_m == 2.5 and isinstance(_obstacle(radius_m=2).radius_m, float)
    assert _obstacle(position_enu_m=[1, 2, 3]).position_enu_m == (1.0, 2.0, 3.0)
    assert _obstacle(velocity_enu_mps=[1, 2, 3]).velocity_enu_mps == (1.0, 2.0, 3.0)


def test_replay_guard_seq_time_and_forgetting():
    g = ReplayGuard(forget_after_s=5.0)
    assert g.forget_after_s == 5.0
    g.check(1, 10, 2.0, now_s=0.0)
    assert _reason(g.check, 1, 10, 3.0, 1.0) == (R.SEQ_REPLAY, "10 <= 10")
    assert _reason(g.check, 1, 11, 1.9, 1.0) == (R.TIME_BACKWARDS, "1.9 < 2.0")
    g.check(1, 11, 2.0, 1.0)                 # the same time is not backwards
    g.check(2, 0, 0.0, 1.0)                  # another sender has its own memory
    g.check(1, 12, 2.0, 6.0, record=False)   # checked only
    assert _reason(g.check, 1, 11, 2.0, 6.0) == (R.SEQ_REPLAY, "11 <= 11")
    g.check(1, 0, 0.0, 6.0 + 1e-9)           # silent just over 5 s: forgotten
    g.record(3, 5, 1.0, 0.0)
    assert _reason(g.check, 3, 5, 1.0, 5.0) == (R.SEQ_REPLAY, "5 <= 5")     # 5 s: remembered


def _status_dict(**kw):
    d = json.loads(records.encode_status(VehicleStatus(2, "formation", 1.0)))
    d.update(kw)
    return json.dumps(d).encode()


GOOD = {"position_enu_m": [1.0, 2, 3], "speed_mps": 0, "link_ages_s": {"1": 0.0, "3": 0.2},
        "height_above_home_m": -1.0, "floor_margin_m": None, "saturation_fraction": 1.0,
        "safety_active_fraction": 0.0, "hover_estimate": 1.0, "yaw_enu_rad": -3.0,
        "desired_m": {"1": 30.0}, "operator_obstacles": [
            {"id": "rock", "p_enu_m": [0, 0, 0], "v_enu_mps": None, "radius_m": 0.0},
            {"id": "b", "p_enu_m": [0, 0, 0], "v_enu_mps": [1, 1, 1], "radius_m": 1e4}],
        "recent_events": [{"n": 0, "t_s": 1.0, "kind": "lifecycle", "text": "x" * 1024}],
        "link_rejected": {"foreign": 3}, "bus_dropped": {}, "last_setpoint_age_s": None,
        "neighbours_heard": 0, "obstacles_heard": 2, "armed": False, "mode": "",
        "flavour": "px4", "text": "", "vehicle_id": 0}

BAD = [("vehicle_id", -1), ("vehicle_id", True), ("vehicle_id", 1.0), ("state", "a b"),
       ("state", 3), ("t_s", None), ("t_s", "1"), ("flavour", "x" * 65), ("mode", None),
       ("armed", 1), ("neighbours_heard", -1), ("last_setpoint_age_s", "x"),
       ("saturation_fraction", 1.01), ("saturation_fraction", -0.01), ("text", "x" * 1025),
       ("text", 5), ("position_enu_m", [1, 2]), ("position_enu_m", [1, 2, "3"]),
       ("position_enu_m", "abc"), ("position_enu_m", [1, 2, 3, 4]), ("speed_mps", -0.1),
       ("speed_mps", "1"), ("link_ages_s", {"a": 1.0}), ("link_ages_s", {"1": -1.0}),
       ("link_ages_s", {"12345678901": 1.0}), ("link_ages_s", {"1": "x"}), ("link_ages_s", []),
       ("link_ages_s", {str(k): 1.0 for k in range(1025)}),
       ("obstacles_heard", None), ("height_above_home_m", "x"), ("floor_margin_m", [1]),
       ("safety_active_fraction", 2), ("safety_active_fraction", None),
       ("hover_estimate", 1.5), ("hover_estimate", -0.1), ("hover_estimate", "x"),
       ("yaw_enu_rad", "x"), ("desired_m", {"1": 0.0}), ("desired_m", {"1": -1}),
       ("desired_m", {"x": 1.0}), ("desired_m", {"12345678901": 1.0}), ("desired_m", {"1": "a"}),
       ("desired_m", [1]), ("desired_m", {str(k): 1.0 for k in range(1025)}),
       ("operator_obstacles", {}), ("operator_obstacles", [1]),
       ("operator_obstacles", [{"id": 1, "p_enu_m": [0, 0, 0], "radius_m": 1}]),
       ("operator_obstacles", [{"id": "a b", "p_enu_m": [0, 0, 0], "radius_m": 1}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": None, "radius_m": 1}]),
       ("operator_obstacles", [{"id": "a", "radius_m": 1}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0], "radius_m": 1}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0, 0], "v_enu_mps": [0], "radius_m": 1}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0, 0], "radius_m": "1"}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0, 0], "radius_m": -1}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0, 0], "radius_m": 1e4 + 1}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0, 0]}]),
       ("operator_obstacles", [{"id": "a", "p_enu_m": [0, 0, 0], "radius_m": 1}] * 65),
       ("recent_events", {}), ("recent_events", [1]),
       ("recent_events", [{"n": -1, "t_s": 1, "kind": "k", "text": ""}]),
       ("recent_events", [{"n": 0, "t_s": None, "kind": "k", "text": ""}]),
       ("recent_events", [{"n": 0, "t_s": 1, "kind": "a b", "text": ""}]),
       ("recent_events", [{"n": 0, "t_s": 1, "kind": "k", "text": 1}]),
       ("recent_events", [{"n": 0, "t_s": 1, "kind": "k"}]),
       ("recent_events", [{"n": 0, "t_s": 1, "kind": "k", "text": ""}] * 17),
       ("link_rejected", {"a b": 1}), ("link_rejected", {"a": -1}), ("link_rejected", []),
       ("link_rejected", {f"k{i}": 1 for i in range(65)}), ("bus_dropped", {"a": 1.5})]


def test_every_status_field_at_its_edges_is_accepted():
    st = records.decode_status(_status_dict(**GOOD))
    assert st.position_enu_m == (1.0, 2.0, 3.0) and st.recent_events[0]["text"] == "x" * 1024
    assert st.vehicle_id == 0 and st.operator_obstacles[1]["radius_m"] == 1e4
    ok = {**GOOD, "link_ages_s": {str(k): 0.0 for k in range(1024)},
          "desired_m": {"1234567890": 1e-9}, "recent_events": None,
          "operator_obstacles": [{"id": "a", "p_enu_m": [0, 0, 0], "radius_m": 1}] * 64,
          "link_rejected": {f"k{i}": 0 for i in range(64)}}
    assert records.decode_status(_status_dict(**ok)).recent_events is None


@pytest.mark.parametrize("field,value", BAD, ids=[f"{f}={str(v)[:20]}" for f, v in BAD])
def test_a_bad_status_field_is_dropped_and_named(field, value):
    assert _reason(records.decode_status, _status_dict(**{field: value})) == (R.BAD_FIELD, field)


def test_status_json_envelope():
    good = _status_dict()
    assert records.decode_status(good, 2).vehicle_id == 2
    assert _reason(records.decode_status, good, 5) == (R.ID_MISMATCH, "2 on key of 5")
    d = json.loads(good)
    assert _reason(records.decode_status, json.dumps({**d, "schema": "swarmctl.health"}).encode()) \
        == (R.BAD_SCHEMA, "expected swarmctl.status")
    assert _reason(records.decode_status, json.dumps({**d, "version": 2}).encode())[0] == R.BAD_VERSION
    no_version = {k: v for k, v in d.items() if k != "version"}
    assert _reason(records.decode_status, json.dumps(no_version).encode())[0] == R.BAD_VERSION
    assert _reason(records.decode_status, b"[1]") == (R.BAD_JSON, "not an object")
    assert _reason(records.decode_status, good.replace(b'"t_s": 1.0', b'"t_s": NaN'))[0] == R.BAD_JSON
    assert _reason(records.decode_status, good.replace(b'"t_s": 1.0', b'"t_s": Infinity'))[0] == \
        R.BAD_JSON
    assert _reason(records.decode_status, b"\xff")[0] == R.BAD_JSON
    big = b" " * (codec.JSON_MAX_BYTES + 1 - len(good)) + good
    assert _reason(records.decode_status, big) == (R.BAD_LENGTH, f"{codec.JSON_MAX_BYTES + 1} bytes")
    assert records.decode_status(big[1:]).vehicle_id == 2                   # exactly the limit
    missing = {k: v for k, v in d.items() if k != "state"}
    assert _reason(records.decode_status, json.dumps(missing).encode())[0] == R.BAD_FIELD
    assert records.decode_status(json.dumps({**d, "future_field": 1}).encode()).state == "formation"
    enc = records.encode_status(VehicleStatus(1, "hold", 2.0))
    assert enc.startswith(b'{"schema":"swarmctl.status","version":1,') and b" " not in enc
    with pytest.raises(ValueError):
        records.encode_status(VehicleStatus(1, "hold", math.nan))          # never NaN on the bus


def test_health_command_and_reply_field_rules():
    h = records.SwarmHealth(1.0, 3, 2, lambda2=None, connected=False, text="t")
    assert records.decode_health(records.encode_health(h)) == h
    d = json.loads(records.encode_health(h))
    for field, value in (("vehicles_total", -1), ("lambda2", "x"), ("connected", 0),
                         ("t_s", None), ("vehicles_ok", 1.5), ("text", 1)):
        bad = json.dumps({**d, field: value}).encode()
        assert _reason(records.decode_health, bad) == (R.BAD_FIELD, field)
    req = records.CommandRequest("land", "r1", {"a": 1}, "op")
    assert records.decode_command(records.encode_command(req)) == req
    d = json.loads(records.encode_command(req))
    for field, value in (("command", ""), ("command", "a b"), ("request_id", "a b"),
                         ("args", []), ("sender", None)):
        assert _reason(records.decode_command, json.dumps({**d, field: value}).encode()) == (
            R.BAD_FIELD, field)
    rep = records.CommandReply(True, "ok", "land", "r1", 3)
    assert records.decode_reply(records.encode_reply(rep)) == rep
    d = json.loads(records.encode_reply(rep))
    for field, value in (("accepted", "yes"), ("reason", 5), ("target", "a b"), ("target", -1)):
        assert _reason(records.decode_reply, json.dumps({**d, field: value}).encode()) == (
            R.BAD_FIELD, field)


def test_edges_the_first_pass_left_open():
    """Limits exactly at their maxima, the messages anchored, details a log can use."""
    header_only = codec.encode_vehicle_state(_state())[:4]
    assert _reason(codec.decode_vehicle_state, header_only) == (R.TRUNCATED, "4 < 96")
    edge = {**GOOD, "link_ages_s": {"1234567890": 0.0},
            "desired_m": {str(k): 1.0 for k in range(1024)},
            "recent_events": [{"n": 0, "t_s": 1.0, "kind": "k", "text": ""}] * 16,
            "safety_active_fraction": 1.0, "hover_estimate": 0.0}
    st = records.decode_status(_status_dict(**edge))
    assert len(st.desired_m) == 1024 and len(st.recent_events) == 16
    # a missing optional field does not end the checks of the fields after it
    d = json.loads(_status_dict(mode=5))
    del d["flavour"]
    assert _reason(records.decode_status, json.dumps(d).encode()) == (R.BAD_FIELD, "mode")
    # the dataclass' own refusal is the detail (cut at 80 characters)
    d = json.loads(_status_dict())
    for k in ("vehicle_id", "state", "t_s"):
        del d[k]
    why, detail = _reason(records.decode_status, json.dumps(d).encode())
    assert why == R.BAD_FIELD and len(detail) == 80 and detail.startswith("VehicleStatus.__init__")
    why, detail = _reason(records.decode_status, b'{"t_s": NaN}')
    assert (why, detail) == (R.BAD_JSON, "NaN")
    long_error = b"{" + b" " * 9998 + b"x"          # column 10000: an 82-character message
    why, detail = _reason(records.decode_status, long_error)
    assert why == R.BAD_JSON and detail == (
        "Expecting property name enclosed in double quotes: line 1 column 10000 (char 9999)")[:80]
    h = json.loads(records.encode_health(records.SwarmHealth(1.0, 3, 3)))
    assert _reason(records.decode_health, json.dumps({**h, "min_obstacle_separation_m": "x"}).encode()
                   ) == (R.BAD_FIELD, "min_obstacle_separation_m")
    rep = json.loads(records.encode_reply(records.CommandReply(True, "ok", "land", "r", 3)))
    assert records.decode_reply(json.dumps({**rep, "target": "monitor"}).encode()).target == "monitor"
    with pytest.raises(ValueError, match=r"^seq must fit u32$"):
        codec.encode_obstacle_state(_obstacle(seq=-1))
    assert codec.decode_obstacle_state(codec.encode_obstacle_state(_obstacle(seq=0))).seq == 0
    with pytest.raises(ValueError, match=r"^vehicle_id, seq and flags must fit u32$"):
        codec.encode_vehicle_state(_state(seq=-1))
    # an id ending in a letter the NUL padding is not (only NULs are stripped)
    assert codec.decode_obstacle_state(codec.encode_obstacle_state(
        _obstacle(obstacle_id="rockX"))).obstacle_id == "rockX"
    assert _state(velocity_enu_mps=[1, 2, 3]).velocity_enu_mps == (1.0, 2.0, 3.0)
    assert ReplayGuard().forget_after_s == 5.0                 # docs/bus.md: 5 s by default
    g = ReplayGuard()
    g.check(1, 10, 1.0, 0.0)
    g.forget(1)                                                # a sender known to restart
    g.forget(99)                                               # one never heard: nothing to do
    g.check(1, 0, 0.0, 0.1)
    assert _reason(g.check, 1, 0, 0.0, 0.2) == (R.SEQ_REPLAY, "0 <= 0")
