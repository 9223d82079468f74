"""Packed telemetry payloads framed by the bridge's channel == pymavlink's own encoding."""
import numpy as np
import pytest

from sitl_bridge import packets as pk
from sitl_bridge.channel import MavlinkChannel, frame_v2

mav = pk.mavlink
# builder, pymavlink class, the message object pymavlink would build from the same row
CASES = [
    (pk.attitude, mav.MAVLink_attitude_message,
     lambda s, f, k: (s.time_boot_ms, *f[pk.F_EULER], *f[pk.F_OMEGA])),
    (pk.attitude_quaternion, mav.MAVLink_attitude_quaternion_message,
     lambda s, f, k: (s.time_boot_ms, *f[pk.F_Q], *f[pk.F_OMEGA], (0.0, 0.0, 0.0, 0.0))),
    (pk.local_position_ned, mav.MAVLink_local_position_ned_message,
     lambda s, f, k: (s.time_boot_ms, *f[pk.F_P_NED], *f[pk.F_V_NED])),
    (pk.global_position_int, mav.MAVLink_global_position_int_message,
     lambda s, f, k: (s.time_boot_ms, k[pk.I_LAT], k[pk.I_LON], k[pk.I_ALT], k[pk.I_REL_ALT],
                      *k[pk.I_V_NED], k[pk.I_HDG])),
]


def _snapshots(rng):
    f = rng.normal(0, 100, (6, pk.N_FLOAT_COLS))
    k = np.zeros((6, pk.N_INT_COLS), np.int64)
    k[:, pk.I_LAT] = rng.integers(-900000000, 900000000, 6)
    k[:, pk.I_LON] = rng.integers(-1800000000, 1800000000, 6)
    k[:, pk.I_ALT] = rng.integers(-10000, 5000000, 6)
    k[:, pk.I_REL_ALT] = rng.integers(-10000, 500000, 6)
    k[:, pk.I_V_NED] = rng.integers(-32767, 32768, (6, 3))
    k[:, pk.I_HDG] = rng.integers(0, 36000, 6)
    f[1], k[1] = 0.0, 0                      # all-zero tail: trimmed to one byte
    f[2, 10:] = 0.0                          # zero tail after the first fields
    k[2, 4:] = 0
    yield pk.TelemetrySnapshot(123456, 123456000, f.tolist(), k.tolist())
    yield pk.TelemetrySnapshot(0, 0, f.tolist(), k.tolist())


@pytest.mark.parametrize("builder, cls, fields", CASES)
def test_packed_frames_equal_pymavlink(builder, cls, fields):
    assert cls.ordered_fieldnames == cls.fieldnames   # what _packed relies on
    ref = mav.MAVLink(None, 7, 1)
    ch = MavlinkChannel(7)
    for s in _snapshots(np.random.default_rng(5)):
        for i in range(6):
            for seq in (0, 200, 255):
                ref.seq = ch._encoder.seq = seq
                msg = cls(*fields(s, s.floats[i], s.ints[i]))
                assert frame_v2(builder(s, i), seq, 7, 1) == msg.pack(ref)
                ch.encode(builder(s, i))
                assert ch.take_stream() == msg.pack(ref)


@pytest.mark.parametrize("builder, cls, fields", CASES)
def test_payload_builders_frame_to_the_same_bytes_as_pymavlink(builder, cls, fields):
    """The per-frame telemetry path (packets.PAYLOADS + MavlinkChannel.encode_payload)
    sends exactly pymavlink's frame of the same message, unsigned and signed."""
    crc_extra, payload = pk.PAYLOADS[cls.id]
    assert crc_extra == cls.crc_extra
    ref = mav.MAVLink(None, 7, 1)
    ch = MavlinkChannel(7)
    for s in _snapshots(np.random.default_rng(6)):
        for i in range(6):
            for seq in (0, 200, 255):
                ref.seq = ch._encoder.seq = seq
                msg = cls(*fields(s, s.floats[i], s.ints[i]))
                assert payload(s, i) == builder(s, i).payload
                ch.encode_payload(cls.id, crc_extra, payload(s, i))
                assert ch.take_stream() == msg.pack(ref)
    from swarmctl.link.signing import Signing
    key, clock = bytes(range(32)), (lambda: 1.7e9)
    ch.set_signing(Signing(key, link_id=3, clock=clock))
    ch.encode_payload(cls.id, crc_extra, payload(s, 0))
    rx = mav.MAVLink(None, 0, 0)           # pymavlink holding the key checks the signature
    rx.signing.secret_key = key
    (got,) = rx.parse_buffer(ch.take_stream())
    assert got.get_signed() and got.get_type() == cls.msgname, got
    (plain,) = mav.MAVLink(None, 0, 0).parse_buffer(cls(*fields(s, s.floats[0],
                                                              s.ints[0])).pack(ref))
    assert got.to_dict() == plain.to_dict()
