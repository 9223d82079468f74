"""What a user types, checked before anything is opened or sent
(swarmctl/cli/inputs.py): exact refusals at the edges (each names the option and
the bad value, the CLI prints it as one `swarmctl: error:` line, exit 2) and, with
hypothesis, that any text is either accepted as what it says or refused that way,
never another exception."""
import argparse
import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmctl.cli import inputs
from swarmctl.cli.errors import UsageError

fast = settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("text,ok", [
    ("tcp/127.0.0.1:1", True), ("tcp/127.0.0.1:65535", True), ("tcp/127.0.0.1:0", False),
    ("tcp/127.0.0.1:65536", False), ("udp/[::1]:7447", True), ("tls/host-a.b_c:7447", True),
    ("ws/h:80?x=1#y", True), ("quic/h:", False), ("tcp/:7447", False), ("tcp/", False),
    ("unixsock-stream//tmp/z.sock", True), ("serial//dev/ttyUSB0", True), ("vsock/1:2", True),
    ("tcp127.0.0.1:7447", False), (" tcp/h:1 ", True)])
def test_zenoh_endpoint_edges(text, ok):
    if ok:
        assert inputs.zenoh_endpoint(text) == text.strip()
    else:
        with pytest.raises(UsageError) as e:
            inputs.zenoh_endpoint(text, "--router")
        assert str(e.value).startswith(f"--router {text!r}: ")


def test_zenoh_refusals_say_which_rule():
    with pytest.raises(UsageError, match=r"^--zenoh 'tcp/h:0': port 0 is not in 1..65535$"):
        inputs.zenoh_endpoint("tcp/h:0")
    with pytest.raises(UsageError, match=r"^--zenoh 'bt/h:1': unknown protocol 'bt' \(tcp, udp, "
                                         r"tls, quic, ws, unixsock-stream, unixpipe, serial, "
                                         r"vsock\)$"):
        inputs.zenoh_endpoint("bt/h:1")
    with pytest.raises(UsageError, match=r"^--zenoh 'x': expected PROTOCOL/HOST:PORT, e.g. "
                                         r"tcp/127.0.0.1:7447$"):
        inputs.zenoh_endpoint("x")


@pytest.mark.parametrize("text,ok", [
    ("udpin:0.0.0.0:14540", True), ("udpout:h:1", True), ("udp:h:65535", True),
    ("udpbcast:h:1", True), ("tcp:h:5760", True), ("tcpin:h:5760", True),
    ("tcp:h:0", False), ("tcp:h:65536", False), ("tcp:h:", False), ("tcp::1", False),
    ("tcp:h:x", False), ("/dev/null", True), ("/dev/null,57600", True), ("COM3", True),
    ("com12,115200", True), ("/dev/no-such-tty", False), ("ttyUSB0", False), ("", False)])
def test_mavlink_url_edges(text, ok):
    if ok:
        assert inputs.mavlink_url(text) == text.strip()
    else:
        with pytest.raises(UsageError) as e:
            inputs.mavlink_url(text, "--link")
        assert str(e.value).startswith(f"--link {text!r}: ")


def test_mavlink_refusals_say_which_rule():
    with pytest.raises(UsageError, match=r"^--mavlink 'tcp:h:0': expected tcp:HOST:PORT "
                                         r"\(port 1..65535\)$"):
        inputs.mavlink_url("tcp:h:0")
    with pytest.raises(UsageError, match=r"no such serial device /dev/no-such-tty$"):
        inputs.mavlink_url("/dev/no-such-tty,57600")
    with pytest.raises(UsageError, match=r"^--mavlink 'x': expected udpin:HOST:PORT, "
                                         r"udpout:HOST:PORT, tcp:HOST:PORT or a serial device"):
        inputs.mavlink_url("x")


def test_numbers_at_their_edges():
    """The shared numeric type (every numeric option, tests/test_cli_numbers.py walks them)."""
    d = inputs.Number(0.0, 10.0, lo_open=True, unit="m")
    assert d("1e-9") == 1e-9 and d("10") == 10.0 and d(" 2 ") == 2.0
    for bad, why in (("x", "'x' is not a number"), ("nan", "'nan' is not a finite number"),
                     ("-inf", "'-inf' is not a finite number"),
                     ("0", "'0' is out of range: must be > 0 and <= 10 m"),
                     ("10.5", "'10.5' is out of range")):
        with pytest.raises(argparse.ArgumentTypeError, match=f"^{re.escape(why)}"):
            d(bad)
        with pytest.raises(UsageError, match=f"^--d: {re.escape(why)}"):
            d.check(bad, "--d")
    n = inputs.Number(1, 5, integer=True)
    assert n("3") == 3 and isinstance(n("3"), int) and n("1") == 1
    with pytest.raises(argparse.ArgumentTypeError, match="'2.5' is not an integer"):
        n("2.5")
    assert inputs.seconds_arg("0.5") == 0.5
    for bad, why in (("0", "must be > 0 and <= 3600 s"), ("inf", "not a finite number"),
                     ("s", "'s' is not a number")):
        with pytest.raises(argparse.ArgumentTypeError, match=why):
            inputs.seconds_arg(bad)


def test_vectors_and_vehicle_lists():
    assert inputs.vec3(" 1, 2 ,3", "--position") == [1.0, 2.0, 3.0]
    with pytest.raises(UsageError, match=r"^--position: expected X,Y,Z, got '1,2'$"):
        inputs.vec3("1,2", "--position")
    assert inputs.vehicle_ids(None) is None and inputs.vehicle_ids([]) is None
    assert inputs.vehicle_ids(["1", "2,3"]) == [1, 2, 3] and inputs.vehicle_ids([4]) == [4]
    with pytest.raises(UsageError, match=r"^--vehicle '-1': expected a vehicle id \(integer\)$"):
        inputs.vehicle_ids(["2,-1"])


def test_zenoh_error_text_keeps_the_message_only():
    e = RuntimeError('ZError { msg: "Can not create a new TCP listener bound to tcp/1.2.3.4:5" '
                     'at /home/u/.cargo/x/src/a.rs:12. }\nmore')
    assert inputs.zenoh_error_text(e) == "Can not create a new TCP listener bound to tcp/1.2.3.4:5"
    assert inputs.zenoh_error_text(RuntimeError("bad at /b/c.rs:3.")) == "bad"
    assert inputs.zenoh_error_text(ValueError()) == "ValueError"


text = st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=40)


@fast
@given(text)
def test_any_text_is_an_input_or_one_usage_error(t):
    for check in (inputs.zenoh_endpoint, inputs.mavlink_url):
        try:
            out = check(t, "--opt")
        except UsageError as e:
            msg = str(e)
            assert msg.startswith(f"--opt {t!r}: ") and "\n" not in msg.replace(repr(t), "")
        else:
            assert out == t.strip()
    for kind in (inputs.DISTANCE, inputs.ALERT_FRACTION, inputs.VEHICLE_ID):
        try:
            x = kind.check(t, "--x")
        except UsageError as e:
            assert str(e).startswith("--x: ") and "\n" not in str(e).replace(repr(t), "")
        else:
            assert math.isfinite(x) and x == float(t) and kind.lo <= x <= kind.hi
    try:
        v = inputs.vec3(t, "--v")
    except UsageError as e:
        assert str(e).startswith("--v: ")
    else:
        assert len(v) == 3 and all(math.isfinite(c) for c in v)


def test_mavlink_udpin_peer_option_exactly():
    """`udpin:HOST:PORT?peer=HOST:PORT` names the autopilot's address (udpin/udp only);
    the refusals name the option, the bad value and the rule."""
    ok = "udpin:0.0.0.0:14540?peer=127.0.0.1:14580"
    assert inputs.mavlink_url(ok) == ok
    assert inputs.mavlink_url("udp:h:1?peer=127.0.0.1:2") == "udp:h:1?peer=127.0.0.1:2"
    for url, why in (
            ("udpin:0.0.0.0:14540?peer=127.0.0.1:0",
             "peer '127.0.0.1:0': expected HOST:PORT, e.g. 127.0.0.1:14580"),
            ("udpin:0.0.0.0:14540?peer=no-such-host.invalid:1",
             "peer 'no-such-host.invalid:1': unknown host 'no-such-host.invalid'"),
            ("udpin:0.0.0.0:14540?baud=1", "unknown option 'baud=1' (known: peer=HOST:PORT)"),
            ("tcp:h:5760?peer=127.0.0.1:2", "?peer= is for udpin links only"),
            ("udpout:h:5760?peer=127.0.0.1:2", "?peer= is for udpin links only")):
        with pytest.raises(UsageError) as e:
            inputs.mavlink_url(url, "--link")
        assert str(e.value).startswith(f"--link {url!r}: ") and str(e.value).endswith(why), \
            str(e.value)
    # the port is the last colon's (IPv6-ish hosts keep theirs)
    assert inputs.mavlink_url("udpin:::1:14540") == "udpin:::1:14540"
    with pytest.raises(UsageError, match=r"expected udpin:HOST:PORT"):
        inputs.mavlink_url("udpin:h:1:x")
    # a serial device: what is before the first comma, its baud after
    assert inputs.mavlink_url("/dev/null,57600,8") == "/dev/null,57600,8"
    assert inputs.mavlink_url("com3") == "com3" and inputs.mavlink_url("Com12,9600") == "Com12,9600"
    with pytest.raises(UsageError, match="expected udpin:HOST:PORT, udpout"):
        inputs.mavlink_url(":h:1")           # a separator without a link kind
    with pytest.raises(UsageError, match="no such serial device /dev/nope$"):
        inputs.mavlink_url("/dev/nope,1,2")


def test_zenoh_endpoint_metadata_and_separators():
    assert inputs.zenoh_endpoint("tcp/h:1?a=b?c#d") == "tcp/h:1?a=b?c#d"
    assert inputs.zenoh_endpoint("tcp/h:1#x?y") == "tcp/h:1#x?y"
    with pytest.raises(UsageError, match="expected PROTOCOL/HOST:PORT"):
        inputs.zenoh_endpoint("tcp/?x")                  # a separator, no address
    with pytest.raises(UsageError, match="expected PROTOCOL/HOST:PORT"):
        inputs.zenoh_endpoint("serial/?x")               # any protocol needs an address
    with pytest.raises(UsageError, match="expected PROTOCOL/HOST:PORT"):
        inputs.zenoh_endpoint("h:1")                     # an address, no separator
    assert inputs.vec3("1 ,2, 3", "--v") == [1.0, 2.0, 3.0]
    e = RuntimeError("timed out at /x/y.rs:3..  ")
    assert inputs.zenoh_error_text(e) == "timed out"
    assert inputs.zenoh_error_text(RuntimeError(". leading dot kept")) == ". leading dot kept"
    assert inputs.zenoh_error_text(RuntimeError("ends in X. ")) == "ends in X"
