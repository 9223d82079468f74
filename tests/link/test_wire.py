"""The link's wire helpers (swarmctl/link/wire.py): bytes -> messages with bad input
counted, never raised; link URLs (``KIND:HOST:PORT?peer=HOST:PORT``) and addresses; which
HEARTBEAT a link locks onto; when an unsigned link beyond loopback is worth a warning."""
from __future__ import annotations

import os
import types

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl.link.wire import (MavlinkDecoder, async_kind, exposure_warning,  # noqa: E402
                                host_port, is_autopilot_heartbeat, parse_addr, split_url)


def frame(msg, sysid=3, compid=1, mavlink1=False) -> bytes:
    return msg.pack(mav.MAVLink(None, sysid, compid), force_mavlink1=mavlink1)


def hb(autopilot=3):
    """HEARTBEAT of a quadrotor (type 2) from ``autopilot`` (3 ArduPilot, 12 PX4, 8 none)."""
    return mav.MAVLink_heartbeat_message(2, autopilot, 0, 0, 3, 3)


def sys_status():
    return mav.MAVLink_sys_status_message(*([0] * 13))


def decoded(data: bytes):
    p = mav.MAVLink(None, 0, 0)
    p.robust_parsing = True
    (m,) = p.parse_buffer(data)
    return m


# --- MavlinkDecoder ----------------------------------------------------------------------
def test_whole_frames_decode_with_nothing_counted_bad():
    data = frame(hb()) + frame(sys_status(), 3, 1)
    msgs, bad = MavlinkDecoder(mav).decode(data, datagram=True)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "SYS_STATUS"] and bad == 0


def test_mavlink1_frames_go_through_the_parser_and_decode_too():
    """The fast path steps aside for MAVLink 1 (magic 0xFE): pymavlink decodes it."""
    msgs, bad = MavlinkDecoder(mav).decode(frame(hb(), mavlink1=True), datagram=True)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] and bad == 0
    assert msgs[0].get_srcSystem() == 3


def test_garbage_and_crc_errors_are_counted_once_each_and_left_out():
    good = frame(hb())
    broken = bytearray(frame(sys_status()))
    broken[-1] ^= 0xFF                                         # CRC no longer matches
    msgs, bad = MavlinkDecoder(mav).decode(b"\x01\x02\x03" + good + bytes(broken), False)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    assert bad == 2                                            # the garbage run, the bad CRC


def test_a_datagrams_cut_tail_is_dropped_not_glued_to_the_next_datagram():
    """UDP: a message never spans datagrams. A datagram ending in half a frame counts one
    bad frame, and the next datagram parses from its own first byte (the parser was
    emptied: its buffer, read position and expected length reset)."""
    dec = MavlinkDecoder(mav)
    whole, second = frame(hb()), frame(sys_status())
    msgs, bad = dec.decode(whole + second[:7], datagram=True)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] and bad == 1
    msgs, bad = dec.decode(second, datagram=True)
    assert [m.get_type() for m in msgs] == ["SYS_STATUS"] and bad == 0
    # a tail shorter than a header (2 bytes) is dropped the same way
    msgs, bad = dec.decode(whole + second[:2], datagram=True)
    assert len(msgs) == 1 and bad == 1
    msgs, bad = dec.decode(b"\xfd\x09", datagram=True)
    assert msgs == [] and bad == 1
    msgs, bad = dec.decode(whole, datagram=True)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] and bad == 0


def test_a_stream_keeps_a_cut_tail_for_the_next_read():
    """TCP/serial (datagram=False): half a frame waits for the rest; nothing is bad."""
    dec = MavlinkDecoder(mav)
    whole, second = frame(hb()), frame(sys_status())
    msgs, bad = dec.decode(whole + second[:7])
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] and bad == 0
    msgs, bad = dec.decode(second[7:])
    assert [m.get_type() for m in msgs] == ["SYS_STATUS"] and bad == 0


def test_unknown_message_ids_are_returned_for_the_caller_to_judge():
    """A well-formed frame of an id outside the dialect (CRC extra unknown: pymavlink
    cannot check it) comes back as UNKNOWN_<id>, not as bad data."""
    enc = mav.MAVLink(None, 3, 1)
    m = mav.MAVLink_heartbeat_message(2, 3, 0, 0, 3, 3)
    data = bytearray(m.pack(enc))
    data[7:10] = (60000).to_bytes(3, "little")                 # msgid 60000: not in the dialect
    msgs, bad = MavlinkDecoder(mav).decode(bytes(data), datagram=True)
    assert [x.get_type() for x in msgs] == ["UNKNOWN_60000"] and bad == 0


def test_a_parser_exception_counts_one_bad_frame_and_the_next_bytes_parse_afresh():
    """pymavlink raises on a few malformed inputs even when robust: that read counts one
    bad frame, nothing is raised, and the parser is replaced (a half frame it held is
    gone; the following datagram decodes). A stand-in dialect whose parser raises on a
    marked input plays the malformed frame."""
    poison = b"\xfe\xfe\xfe"

    class RaisingMAVLink(mav.MAVLink):
        def parse_buffer(self, s):
            if bytes(s).startswith(poison):
                raise ValueError("malformed")
            return super().parse_buffer(s)
    dialect = types.SimpleNamespace(**{k: getattr(mav, k) for k in dir(mav)
                                       if not k.startswith("__")})
    dialect.MAVLink = RaisingMAVLink
    dec = MavlinkDecoder(dialect)
    whole, second = frame(hb()), frame(sys_status())
    assert dec.decode(second[:7])[1] == 0                      # a stream's half frame, held
    assert dec.decode(poison) == ([], 1)
    msgs, bad = dec.decode(whole)          # the new parser: no half frame in front of it
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"] and bad == 0


# --- URLs and addresses --------------------------------------------------------------------
@pytest.mark.parametrize("url, want", [
    ("udpin:0.0.0.0:14540", ("udpin:0.0.0.0:14540", {})),
    ("udpin:0.0.0.0:14540?peer=10.0.0.2:14580", ("udpin:0.0.0.0:14540", {"peer": "10.0.0.2:14580"})),
    ("udpin:0.0.0.0:14540?peer=a:1&peer=b:2", ("udpin:0.0.0.0:14540", {"peer": "b:2"})),
    ("udpin:0.0.0.0:14540?peer=h=x:1", ("udpin:0.0.0.0:14540", {"peer": "h=x:1"})),
    ("/dev/ttyUSB0", ("/dev/ttyUSB0", {})),
])
def test_split_url_takes_the_peer_option_off_the_url(url, want):
    """The options follow the first '?', separated by '&'; the value is what follows the
    key's first '='; a repeated option keeps its last value."""
    assert split_url(url) == want


@pytest.mark.parametrize("url", [
    "udpin:0.0.0.0:14540?", "udpin:0.0.0.0:14540?peer", "udpin:0.0.0.0:14540?peer=",
    "udpin:0.0.0.0:14540?baud=57600", "udpin:0.0.0.0:14540?peer=a:1&x=2",
    "udpin:0.0.0.0:14540?=a:1",
])
def test_split_url_refuses_unknown_or_empty_options_naming_them(url):
    with pytest.raises(ValueError, match="unknown option .*known: peer=HOST:PORT"):
        split_url(url)


@pytest.mark.parametrize("url, kind", [
    ("udpin:0.0.0.0:14540", "udpin"), ("udp:0.0.0.0:14540", "udpin"),
    ("udpout:127.0.0.1:14550", "udpout"), ("tcp:127.0.0.1:5760", "tcp"),
    ("tcpin:0.0.0.0:5760", None), ("udpbcast:192.168.1.255:14550", None),
    ("/dev/ttyUSB0", None), ("serial:/dev/ttyACM0", None), ("xudpin:0.0.0.0:1", None),
])
def test_async_kind_is_the_loop_transport_of_a_url(url, kind):
    """udpin/udp listen (udp: is pymavlink's spelling of udpin), udpout sends, tcp is a
    TCP client; every other kind is pymavlink's own connection (None)."""
    assert async_kind(url) == kind


@pytest.mark.parametrize("url, want", [
    ("udpin:0.0.0.0:14540", ("0.0.0.0", 14540)),
    ("tcp:127.0.0.1:5760", ("127.0.0.1", 5760)),
    ("udpin:0.0.0.0:14540?peer=10.0.0.2:14580", ("0.0.0.0", 14540)),
    ("udpin:127.0.0.1:0", ("127.0.0.1", 0)),                   # any free port
    ("udpout:10.0.0.1:65535", ("10.0.0.1", 65535)),
])
def test_host_port_of_a_url(url, want):
    assert host_port(url) == want


@pytest.mark.parametrize("url", [
    "udpin:14540", "udpin::14540", "udpin:0.0.0.0:", "udpin:0.0.0.0:port",
    "udpin:0.0.0.0:65536", "udpin:0.0.0.0:-1",
])
def test_host_port_refuses_what_is_not_kind_host_port(url):
    with pytest.raises(ValueError, match="expected KIND:HOST:PORT"):
        host_port(url)


@pytest.mark.parametrize("text, want", [
    ("127.0.0.1:14580", ("127.0.0.1", 14580)),
    ("10.0.0.2:1", ("10.0.0.2", 1)),
    ("10.0.0.2:65535", ("10.0.0.2", 65535)),
    ("localhost:14580", ("127.0.0.1", 14580)),                 # a name is resolved
])
def test_parse_addr_gives_an_ipv4_address_and_port(text, want):
    assert parse_addr(text) == want


@pytest.mark.parametrize("text", ["127.0.0.1", ":14580", "127.0.0.1:", "127.0.0.1:0",
                                  "127.0.0.1:65536", "127.0.0.1:x"])
def test_parse_addr_refuses_a_port_outside_1_to_65535_naming_what(text):
    """Port 0 is no address to send to: the peer must name a real port."""
    with pytest.raises(ValueError, match=r"^peer .*expected HOST:PORT, e\.g\. 127\.0\.0\.1:14580"):
        parse_addr(text, "peer")


def test_parse_addr_names_an_unknown_host():
    with pytest.raises(ValueError, match=r"^address 'nosuchhost\.invalid:14580': unknown host "
                                         r"'nosuchhost\.invalid'$"):
        parse_addr("nosuchhost.invalid:14580")


# --- which HEARTBEAT is an autopilot's -----------------------------------------------------
@pytest.mark.parametrize("msg, sysid, compid, want_sysid, ok", [
    (hb(3), 3, 1, None, True),            # ArduPilot, any sysid
    (hb(12), 7, 1, None, True),           # PX4
    (hb(3), 3, 1, 3, True),               # of the sysid asked for
    (hb(3), 3, 1, 4, False),              # another vehicle's
    (hb(3), 3, 154, None, False),         # a gimbal's (component 154)
    (hb(3), 3, 0, None, False),           # component 0
    (hb(3), 0, 1, None, False),           # sysid 0 is no vehicle
    (hb(8), 3, 1, None, False),           # MAV_AUTOPILOT_INVALID: a GCS or onboard computer
    (hb(0), 3, 1, None, True),            # MAV_AUTOPILOT_GENERIC is an autopilot
    (sys_status(), 3, 1, None, False),    # not a HEARTBEAT
])
def test_the_link_locks_onto_an_autopilots_heartbeat_only(msg, sysid, compid, want_sysid, ok):
    """Component 1, not sysid 0, not MAV_AUTOPILOT_INVALID (8), of the given sysid."""
    assert is_autopilot_heartbeat(decoded(frame(msg, sysid, compid)), want_sysid) is ok


# --- exposure warning ----------------------------------------------------------------------
def test_an_unsigned_udpin_beyond_loopback_is_warned_about_naming_the_risk():
    w = exposure_warning("udpin:0.0.0.0:14540", signed=False)
    assert w == ("MAVLink link udpin:0.0.0.0:14540 listens beyond loopback without signing: "
                 "the first sender of an autopilot HEARTBEAT is taken as the vehicle; "
                 "set vehicles[].signing_key_file (docs/security.md)")
    w = exposure_warning("udp:10.0.0.1:14540", signed=False, peer="10.0.0.2:14580")
    assert w == ("MAVLink link udp:10.0.0.1:14540 listens beyond loopback without signing: "
                 "frames from the autopilot's address are believed unchecked; "
                 "set vehicles[].signing_key_file (docs/security.md)")
    w = exposure_warning("udpin:0.0.0.0:14540?peer=10.0.0.2:14580", signed=False)
    assert "frames from the autopilot's address are believed unchecked" in w


@pytest.mark.parametrize("url, signed", [
    ("udpin:0.0.0.0:14540", True),                     # signed: frames are checked
    ("udpin:127.0.0.1:14540", False), ("udpin:127.3.4.5:14540", False),   # loopback
    ("udpin:localhost:14540", False), ("udpin:::1:14540", False),
    ("udpout:10.0.0.2:14550", False),                  # we send first: no listener to take
    ("tcp:10.0.0.2:5760", False), ("/dev/ttyUSB0", False),
])
def test_no_warning_for_signed_loopback_or_non_listening_links(url, signed):
    assert exposure_warning(url, signed) is None


def test_a_datagram_ending_in_a_lone_magic_byte_drops_it_too():
    """One byte left in the parser (0xFD, the start of a frame that never comes) is a
    cut tail like any other: counted, and the next datagram parses from its first byte."""
    dec = MavlinkDecoder(mav)
    msgs, bad = dec.decode(frame(hb()) + b"\xfd", datagram=True)
    assert len(msgs) == 1 and bad == 1
    msgs, bad = dec.decode(frame(sys_status()), datagram=True)
    assert [m.get_type() for m in msgs] == ["SYS_STATUS"] and bad == 0


@pytest.mark.parametrize("held", [7, 1])
def test_a_stream_with_a_held_tail_is_parsed_as_pymavlink_parses_it(held):
    """TCP: while the parser holds part of a frame, the next read belongs to it even when
    that read is whole frames on its own: the result is pymavlink's for the stream (the
    held header -- SYS_STATUS's, or a lone 0xFD taking the next byte as its length --
    swallows the HEARTBEAT's bytes), not the HEARTBEAT alone."""
    whole, second = frame(hb()), frame(sys_status())
    dec = MavlinkDecoder(mav)
    ref = mav.MAVLink(None, 0, 0)
    ref.robust_parsing = True
    first = whole + second[:held]
    assert [m.get_type() for m in dec.decode(first)[0]] == ["HEARTBEAT"]
    ref.parse_buffer(first)
    got, bad = dec.decode(whole)
    want = ref.parse_buffer(whole) or []
    assert [m.get_type() for m in got] == [m.get_type() for m in want if m.get_type() != "BAD_DATA"]
    assert bad == sum(m.get_type() == "BAD_DATA" for m in want)
    assert [m.get_type() for m in want] != ["HEARTBEAT"]


def test_the_port_is_what_follows_the_last_colon():
    """An IPv6-style host keeps its colons: ``::1`` and port 14540 (the link itself then
    refuses the non-IPv4 host by name)."""
    assert host_port("udpin:::1:14540") == ("::1", 14540)
    with pytest.raises(ValueError, match=r"unknown host '::1'"):
        parse_addr("::1:14580")
