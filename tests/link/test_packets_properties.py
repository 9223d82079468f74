"""Property tests (hypothesis): what the link builds (swarmctl/link/packets.py,
the flavours' parameter encoding) survives MAVLink 2 on the wire: packed by
pymavlink, parsed back, the fields are what was asked (to the wire's float32)."""
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from swarmctl.link import packets
from swarmctl.link.flavours import decode_param_value, encode_param_value

fast = settings(deadline=None, max_examples=100, suppress_health_check=[HealthCheck.too_slow])
sysid = st.integers(1, 255)
unit = st.floats(-1.0, 1.0)


def _wire(msg):
    """Pack as a MAVLink 2 frame and parse it back."""
    m = mav.MAVLink(None, srcSystem=250, srcComponent=191)
    data = msg.pack(m)
    rx = mav.MAVLink(None)
    out = rx.parse_buffer(data)
    assert out and len(out) == 1, out
    return out[0]


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


@fast
@given(sysid, st.tuples(unit, unit, unit, unit).filter(lambda q: sum(x * x for x in q) > 1e-3),
       st.floats(-0.5, 1.5), st.integers(0, 2**32 - 1))
def test_attitude_target_round_trips_a_unit_quaternion_and_a_clipped_thrust(target, q, thr, t_ms):
    msg = _wire(packets.set_attitude_target(target, 1, np.array(q), thr, time_boot_ms=t_ms))
    assert msg.get_type() == "SET_ATTITUDE_TARGET" and msg.target_system == target
    got = np.array(msg.q)
    want = np.array(q) / np.linalg.norm(q)
    assert abs(np.linalg.norm(got) - 1.0) < 1e-6                 # unit, as autopilots need
    assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-6   # same rotation
    assert msg.thrust == _f32(min(max(thr, 0.0), 1.0))
    assert msg.type_mask == packets.TYPEMASK_IGNORE_BODY_RATES and msg.time_boot_ms == t_ms


@fast
@given(sysid, st.integers(0, 65535), st.lists(st.floats(-1e6, 1e6), max_size=7),
       st.integers(0, 1000))
def test_command_long_round_trips_seven_params(target, command, params, confirmation):
    msg = _wire(packets.command_long(target, 1, command, tuple(params), confirmation))
    want = [_f32(p) for p in params] + [0.0] * (7 - len(params))
    got = [getattr(msg, f"param{k}") for k in range(1, 8)]
    assert got == want and msg.command == command and msg.confirmation == confirmation & 0xFF


@fast
@given(sysid, st.floats(-90, 90), st.floats(-180, 180), st.floats(-1e3, 1e4),
       st.floats(-math.pi, math.pi))
def test_position_target_round_trips_to_the_wire_resolution(target, lat, lon, alt, yaw):
    msg = _wire(packets.set_position_target_global_int(target, 1, lat, lon, alt, yaw))
    assert abs(msg.lat_int / 1e7 - lat) <= 0.5e-7 + 1e-12 and abs(msg.lon_int / 1e7 - lon) <= 0.5e-7 + 1e-12
    assert msg.alt == _f32(alt) and msg.yaw == _f32(yaw)
    assert msg.type_mask == packets.POSITION_TARGET_POSITION_YAW


INT_RANGES = {1: (0, 255), 2: (-128, 127), 3: (0, 65535), 4: (-32768, 32767),
              5: (0, 2**32 - 1), 6: (-2**31, 2**31 - 1)}


def _is_signalling_nan_bits(value: int, ptype: int) -> bool:
    """The 32 bits of a (u)int32 read as float32: a NaN with the quiet bit clear, which
    CPython's float conversion quiets (so it cannot travel in pymavlink's float)."""
    bits = value & 0xFFFFFFFF if ptype in (5, 6) else 0
    return (bits & 0x7F800000 == 0x7F800000 and bool(bits & 0x003FFFFF)
            and not bits & 0x00400000)


def test_an_integer_whose_bytes_are_a_signalling_nan_is_refused_not_changed():
    """-4194305 (0xFFBFFFFF) packed bytewise is a signalling NaN: as a Python float it
    became 0xFFFFFFFF, so PARAM_SET set -1 on a PX4 (found by the property test below)."""
    with pytest.raises(ValueError, match="signalling NaN"):
        encode_param_value(-4194305, 6, True)
    assert encode_param_value(-4194305, 6, False) == -4194305.0     # ArduPilot's C cast
    assert decode_param_value(encode_param_value(-4194304, 6, True), 6, True) == -4194304


@fast
@given(st.sampled_from(sorted(INT_RANGES)), st.data(), st.booleans(), st.text(
    "ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789", min_size=1, max_size=16))
def test_integer_params_survive_param_set_on_the_wire(ptype, data, bytewise, name):
    """PX4 packs an integer's bytes into the float (bytewise), ArduPilot casts; either
    way PARAM_SET -> wire -> decode gives the integer back (C cast: exactly while it
    fits float32's 24-bit mantissa)."""
    lo, hi = INT_RANGES[ptype]
    if not bytewise:
        lo, hi = max(lo, -2**24), min(hi, 2**24)
    value = data.draw(st.integers(lo, hi))
    if bytewise and _is_signalling_nan_bits(value, ptype):
        with pytest.raises(ValueError, match="signalling NaN"):
            encode_param_value(value, ptype, bytewise)   # refused: it would arrive changed
        return
    wire = encode_param_value(value, ptype, bytewise)
    msg = _wire(packets.param_set(1, 1, name, wire, ptype))
    pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    assert pid.rstrip("\0") == name and msg.param_type == ptype
    assert decode_param_value(msg.param_value, ptype, bytewise) == value


@fast
@given(st.floats(width=32, allow_nan=False, allow_infinity=False), st.booleans())
def test_real_params_survive_param_set_on_the_wire(value, bytewise):
    msg = _wire(packets.param_set(1, 1, "MPC_THR_HOVER", encode_param_value(value, 9, bytewise), 9))
    assert decode_param_value(msg.param_value, 9, bytewise) == value
