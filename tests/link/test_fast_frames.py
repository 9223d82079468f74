"""The whole-frame MAVLink 2 decoder gives what pymavlink's parser gives, or steps aside.

Fact checked: for every message of the common dialect, with random field values
(arrays, char strings, trimmed trailing zeros), random sysid/compid/seq, one or
several frames per buffer, signed or not, ``FrameDecoder.decode`` returns message
objects equal to ``MAVLink.parse_buffer``'s (type, every field, header, the raw
frame, payload slice, CRC, signed flag). Bytes pymavlink would count as bad (a
flipped CRC bit, garbage, MAVLink 1, a cut frame, reserved incompat flags, unknown
ids) make it return None, and ``MavlinkDecoder`` then counts them as before.
"""
import os
import random

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from swarmctl.link.fastwire import FrameDecoder  # noqa: E402
from swarmctl.link.wire import MavlinkDecoder  # noqa: E402

INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535),
              "int16_t": (-32768, 32767), "uint32_t": (0, 2**32 - 1),
              "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
              "int64_t": (-2**63, 2**63 - 1)}


def _value(rng, ftype):
    if ftype in INT_RANGES:
        lo, hi = INT_RANGES[ftype]
        return rng.choice([0, lo, hi, rng.randint(lo, hi)])
    if ftype == "uint8_t_mavlink_version":
        return 3
    x = rng.choice([0.0, 1.0, -2.5, rng.uniform(-1e6, 1e6)])
    return float(mavlink.struct.unpack("<f", mavlink.struct.pack("<f", x))[0])


def random_message(rng, cls):
    args = []
    for k, ftype in enumerate(cls.fieldtypes):        # declaration order
        n = cls.array_lengths[cls.orders[k]]           # array_lengths: wire order
        if ftype == "char":
            args.append(bytes(rng.choice(b"abcXYZ019_") for _ in range(rng.randint(0, n))))
        elif n:
            args.append([_value(rng, ftype) for _ in range(n)])
        else:
            args.append(_value(rng, ftype))
    return cls(*args)


def pack(rng, msg, key=None):
    enc = mavlink.MAVLink(None, rng.randint(1, 255), rng.randint(0, 255))
    enc.seq = rng.randint(0, 255)
    if key is not None:
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.link_id = rng.randint(0, 255)
        enc.signing.timestamp = rng.randint(1, 2**40)
    return msg.pack(enc)


def reference(data):
    p = mavlink.MAVLink(None, 0, 0)
    p.robust_parsing = True
    return p.parse_buffer(data) or []


def same(a, b):
    assert a.get_type() == b.get_type()
    assert a.to_dict() == b.to_dict()
    ha, hb = a.get_header(), b.get_header()
    assert (ha.msgId, ha.incompat_flags, ha.compat_flags, ha.mlen, ha.seq, ha.srcSystem,
            ha.srcComponent) == (hb.msgId, hb.incompat_flags, hb.compat_flags, hb.mlen, hb.seq,
                                 hb.srcSystem, hb.srcComponent)
    assert a.get_msgbuf() == b.get_msgbuf() and a.get_payload() == b.get_payload()
    assert a.get_crc() == b.get_crc() and a.get_signed() == b.get_signed()
    assert type(a.get_msgbuf()) is type(b.get_msgbuf())


CLASSES = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)


@pytest.mark.parametrize("signed", [False, True])
def test_every_common_message_decodes_as_pymavlink_decodes_it(signed):
    rng = random.Random(7 + signed)
    dec = FrameDecoder(mavlink)
    key = bytes(range(32)) if signed else None
    for cls in CLASSES:
        for _ in range(3):
            data = pack(rng, random_message(rng, cls), key)
            ref = reference(data)
            got = dec.decode(data)
            assert got is not None, cls.msgname
            assert len(got) == len(ref) == 1
            same(got[0], ref[0])


def test_several_frames_in_one_buffer_as_a_px4_datagram():
    rng = random.Random(3)
    dec = FrameDecoder(mavlink)
    for _ in range(50):
        msgs = [random_message(rng, rng.choice(CLASSES)) for _ in range(rng.randint(2, 8))]
        data = b"".join(pack(rng, m) for m in msgs)
        got, ref = dec.decode(data), reference(data)
        assert got is not None and len(got) == len(ref) == len(msgs)
        for a, b in zip(got, ref):
            same(a, b)


def _good():
    rng = random.Random(1)
    return pack(rng, mavlink.MAVLink_set_attitude_target_message(
        5, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.55))


@pytest.mark.parametrize("what, data", [
    ("CRC bit flipped", _good()[:-1] + bytes([_good()[-1] ^ 1])),
    ("payload bit flipped", _good()[:12] + bytes([_good()[12] ^ 0x10]) + _good()[13:]),
    ("garbage before", b"\x00\x13" + _good()),
    ("garbage after", _good() + b"\x42"),
    ("cut short", _good()[:-3]),
    ("reserved incompat flag", _good()[:2] + b"\x02" + _good()[3:]),
    ("unknown id", _good()[:7] + b"\xff\xff\x00" + _good()[10:]),
    ("MAVLink 1", mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(
        mavlink.MAVLink(None, 1, 1), force_mavlink1=True)),
])
def test_what_pymavlink_would_count_as_bad_is_left_to_it(what, data):
    assert FrameDecoder(mavlink).decode(data) is None, what
    ours = MavlinkDecoder(mavlink).decode(data, datagram=True)
    ref = reference(data)
    want = [m for m in ref if m.get_type() != "BAD_DATA"]
    assert [m.get_type() for m in ours[0]] == [m.get_type() for m in want], what
    assert ours[1] >= (len(ref) - len(want)), what


def test_stream_with_a_frame_split_over_two_reads_still_decodes():
    """TCP: the parser keeps the first half; the fast path steps aside until it is empty."""
    rng = random.Random(5)
    frames = [pack(rng, random_message(rng, rng.choice(CLASSES))) for _ in range(3)]
    data = b"".join(frames)
    cut = len(frames[0]) + 4
    dec = MavlinkDecoder(mavlink)
    a, bad_a = dec.decode(data[:cut])
    b, bad_b = dec.decode(data[cut:])
    ref = reference(data)
    assert bad_a == bad_b == 0 and len(a) + len(b) == 3
    for x, y in zip(a + b, ref):
        same(x, y)


def test_a_setpoint_framed_from_its_payload_is_the_frame_pymavlink_packs():
    """SET_ATTITUDE_TARGET as the link sends it every frame (payload packed by the
    message's own struct, framed by ``frame_payload``) is byte for byte the frame
    pymavlink's ``MAVLink.send`` writes for the message object: random attitudes,
    thrusts (clipped to [0, 1]), both type masks, timestamps and sequence numbers."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    from swarmctl.link import packets as pk
    from swarmctl.link.fastwire import frame_payload

    class Sink:
        def write(self, buf):
            self.buf = bytes(buf)
    rng = random.Random(3)
    for _ in range(300):
        sink = Sink()
        enc = apm.MAVLink(sink, rng.randint(1, 255), rng.randint(0, 255))
        enc.seq = rng.randint(0, 255)
        q = [rng.uniform(-1, 1) for _ in range(4)]
        thrust = rng.choice([0.0, 1.0, -0.3, 1.7, rng.uniform(0, 1)])
        mask = rng.choice([pk.TYPEMASK_IGNORE_BODY_RATES, 0])
        ms = rng.randint(0, 2**33)
        target = (rng.randint(1, 255), rng.randint(0, 255))
        enc.send(pk.set_attitude_target(*target, q, thrust, mask, ms))
        mid, extra, payload = pk.set_attitude_target_payload(*target, q, thrust, mask, ms)
        assert frame_payload(mid, extra, payload, enc.seq - 1 & 0xFF, enc.srcSystem,
                             enc.srcComponent) == sink.buf


def test_the_link_frames_setpoints_itself_unless_it_signs(tmp_path):
    """``Channel.send_payload`` over a real UDP socket: unsigned, the datagram (and the
    tlog record) is the frame pymavlink packs, the channel's sequence numbers running on
    through ``send``; on a signing link the message goes through pymavlink, which signs
    it (incompat flag set, 13 bytes of signature)."""
    import asyncio
    import socket

    from pymavlink.dialects.v20 import ardupilotmega as apm

    from swarmctl.link import packets as pk
    from swarmctl.link.channel import Channel
    from swarmctl.link.signing import Signing

    args = (1, 1, [1.0, 0.0, 0.0, 0.0], 0.5, pk.TYPEMASK_IGNORE_BODY_RATES, 1234)

    def want(seq):
        class Sink:
            def write(self, buf):
                self.buf = bytes(buf)
        sink = Sink()
        enc = apm.MAVLink(sink, 255, 190)
        enc.seq = seq
        enc.send(pk.set_attitude_target(*args))
        return sink.buf

    async def fly(signing):
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(5.0)
        ch = Channel(f"udpout:127.0.0.1:{rx.getsockname()[1]}", signing=signing,
                     tlog_path=tmp_path / f"{signing is not None}.tlog")
        await ch.open(lambda msg: None)
        try:
            ch.send(pk.set_attitude_target(*args))
            ch.send_payload(*pk.set_attitude_target_payload(*args),
                            build=lambda: pk.set_attitude_target(*args))
            return [rx.recv(512) for _ in range(2)]
        finally:
            await ch.close()
            rx.close()
    first, framed = asyncio.run(fly(None))
    assert first == want(0) and framed == want(1)
    tlog = (tmp_path / "False.tlog").read_bytes()
    assert tlog.endswith(framed) and len(tlog) == 2 * (8 + len(framed))
    _, signed = asyncio.run(fly(Signing(bytes(range(32)), link_id=1)))
    assert signed[2] & 0x01 and len(signed) == len(framed) + 13


# --- the edges of the framing, pinned byte by byte ------------------------------------------
import types  # noqa: E402

from swarmctl.link import fastwire  # noqa: E402


def _dialect_copy(**over):
    """The common dialect as a namespace, some attributes replaced or (None) removed."""
    ns = {k: getattr(mavlink, k) for k in dir(mavlink) if not k.startswith("__")}
    for k, v in over.items():
        if v is None:
            ns.pop(k, None)
        else:
            ns[k] = v
    return types.SimpleNamespace(**ns)


def test_char_fields_keep_pymavlinks_raw_value_without_nul_padding():
    """A short PARAM_VALUE name arrives NUL-padded in the zero-extended payload: the message
    holds the raw field as pymavlink's decode does (b'AB', not b'AB' + NULs)."""
    enc = mavlink.MAVLink(None, 1, 1)
    data = mavlink.MAVLink_param_value_message(b"AB", 1.5, 9, 3, 2).pack(enc)
    (got,) = FrameDecoder(mavlink).decode(data)
    (ref,) = reference(data)
    assert got._param_id_raw == ref._param_id_raw == b"AB"
    assert got.param_id == "AB"


def test_a_dialect_without_the_c_crc_checks_with_pymavlinks_x25crc():
    """pymavlink without its C extension: the pure-Python CRC-16/MCRF4XX gives the same
    frames; a flipped CRC bit is still refused."""
    rng = random.Random(11)
    dec = FrameDecoder(_dialect_copy(mcrf4xx=None))
    for cls in CLASSES[:40]:
        data = pack(rng, random_message(rng, cls))
        (got,), (ref,) = dec.decode(data), reference(data)
        same(got, ref)
    bad = _good()[:-1] + bytes([_good()[-1] ^ 1])
    assert dec.decode(bad) is None


def test_frame_payload_with_the_pure_python_crc_is_the_same(monkeypatch):
    args = (82, mavlink.MAVLink_set_attitude_target_message.crc_extra, bytes(range(1, 40)), 9,
            3, 1)
    want = fastwire.frame_payload(*args)
    monkeypatch.setattr(fastwire, "_mcrf4xx", None)
    assert fastwire.frame_payload(*args) == want


def test_a_three_byte_message_id_is_framed_and_read_little_endian():
    """MAVLink 2 msgid is 24 bits, little-endian in header bytes 7..9: id 0x010005 (a
    stand-in dialect maps it to HEARTBEAT's class) frames as 05 00 01 and decodes back;
    read as 16 bits it would be id 5, unknown there."""
    hb = mavlink.MAVLink_heartbeat_message
    payload = hb.unpacker.pack(0, 2, 12, 0, 3, 3)          # custom_mode first (wire order)
    buf = fastwire.frame_payload(0x010005, hb.crc_extra, payload, 7, 3, 1)
    assert buf[7:10] == b"\x05\x00\x01"
    dec = FrameDecoder(_dialect_copy(mavlink_map={0x010005: hb}))
    (m,) = dec.decode(buf)
    assert m.get_header().msgId == 0x010005 and m.type == 2 and m.autopilot == 12


def test_trailing_zeros_are_trimmed_to_at_least_one_byte_and_nothing_else():
    """An all-zero payload keeps one byte (mlen 1); a payload ending in 'X' (0x58) keeps it."""
    buf = fastwire.frame_payload(0, 50, bytes(9), 0, 1, 1)
    assert buf[1] == 1 and len(buf) == 10 + 1 + 2
    buf = fastwire.frame_payload(0, 50, b"\x01\x02X\x00\x00", 0, 1, 1)
    assert buf[1] == 3 and buf[10:13] == b"\x01\x02X"


@pytest.mark.parametrize("what, data", [
    ("magic replaced", b"\x00" + _good()[1:]),
    ("MAVLink 1 magic", b"\xfe" + _good()[1:]),
    ("header cut", _good()[:5]),
    ("one byte", b"\xfd"),
    ("a good frame then a cut header", _good() + _good()[:6]),
])
def test_frames_without_the_v2_magic_or_a_whole_header_are_not_decoded_here(what, data):
    """The CRC does not cover the magic byte: a frame whose magic is not 0xFD is not a
    MAVLink 2 frame however good its CRC."""
    assert FrameDecoder(mavlink).decode(data) is None, what
