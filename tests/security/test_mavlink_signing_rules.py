"""The bridge's signing rules, message by message (in-process memory links, deterministic).

What PX4 (mavlink_sign_control.cpp) and ArduPilot (GCS_Signing.cpp) do once a
key is set: unsigned frames are dropped except RADIO_STATUS (both),
ADSB_VEHICLE and COLLISION (PX4) and RADIO (ArduPilot); SETUP_SIGNING sets or,
with a blank key, clears the key, must itself pass the signature check when a
key is set, is taken from anyone while none is (trust on first use), and is
refused while armed. The signature check itself is the MAVLink C library's.
"""
from __future__ import annotations

import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from sitl_bridge import Bridge, PortSpec, VehicleSpec  # noqa: E402
from swarmctl.link import signing  # noqa: E402

KEY = bytes(range(1, 33))
NEW_KEY = bytes(range(33, 65))
FRAME_S = 0.02


def make(flavour: str, key: bytes | None):
    b = Bridge([VehicleSpec(id=1, flavour=flavour, ports=PortSpec(None, None, None),
                            ready_after_s=0.1, signing_key=key)], lockstep=True)
    link = b.attach_memory_link(1)
    for _ in range(10):
        b.step(FRAME_S)
    return b, link, b.vehicle(1)


def encoder(key: bytes | None, sysid: int = 245):
    e = mav.MAVLink(None, sysid, 190)
    if key is not None:
        e.signing.secret_key = key
        e.signing.sign_outgoing = True
        e.signing.timestamp = signing.timestamp_now()
    return e


def send(b, link, enc, msg):
    link.to_vehicle(msg.pack(enc))
    b.step(FRAME_S)


def arm(armed: bool):
    return mav.MAVLink_command_long_message(1, 1, 400, 0, 1.0 if armed else 0.0, 0, 0, 0, 0, 0, 0)


def setup(key: bytes):
    return mav.MAVLink_setup_signing_message(1, 1, list(key), 0 if not any(key) else
                                             signing.timestamp_now())


def radio_status():
    return mav.MAVLink_radio_status_message(200, 180, 90, 10, 5, 0, 0)


def adsb():
    return mav.MAVLink_adsb_vehicle_message(1234, 0, 0, 0, 0, 0, 0, 0, b"TEST", 0, 1, 0, 0)


@pytest.mark.parametrize("flavour,let_in,kept_out", [
    ("px4", (radio_status, adsb), ()),
    ("ardupilot", (radio_status,), (adsb,))])
def test_unsigned_allow_list_of_each_firmware(flavour, let_in, kept_out):
    """Unsigned RADIO_STATUS passes both firmwares' check, ADSB_VEHICLE only PX4's;
    an unsigned COMMAND_LONG passes neither."""
    b, link, v = make(flavour, KEY)
    plain = encoder(None)
    for build in let_in + kept_out + (lambda: arm(True),):
        send(b, link, plain, build())
    assert v.drops["signing_unsigned"] == len(kept_out) + 1
    assert not v.armed


def test_setup_signing_refused_while_armed_and_a_blank_key_needs_the_current_one():
    """Armed: a correctly signed SETUP_SIGNING with a new key is refused (the old key
    still works, STATUSTEXT says so). Disarmed: an unsigned blank SETUP_SIGNING is
    dropped (signing stays on); one signed with the current key turns signing off, after
    which an unsigned ARM is obeyed."""
    b, link, v = make("ardupilot", KEY)
    good, plain = encoder(KEY), encoder(None)
    send(b, link, good, mav.MAVLink_set_mode_message(1, 1, 4))   # GUIDED
    send(b, link, good, arm(True))
    assert v.armed
    send(b, link, good, setup(NEW_KEY))
    assert v.signing_key == KEY and v.drops["setup_signing_armed"] == 1
    dec = mav.MAVLink(None, 0, 0)
    texts = [m.text for m in dec.parse_buffer(link.drain()) or [] if m.get_type() == "STATUSTEXT"]
    assert "ERROR: Won't setup signing when armed" in texts
    send(b, link, good, arm(False))
    assert not v.armed
    send(b, link, plain, setup(bytes(32)))
    assert v.signing_key == KEY and v.drops["signing_unsigned"] == 1
    send(b, link, good, setup(bytes(32)))
    assert v.signing_key is None
    send(b, link, plain, arm(True))
    assert v.armed


def test_trust_on_first_use_then_only_the_key_holder_changes_it():
    """A vehicle without a key takes an unsigned SETUP_SIGNING and signs its telemetry
    from then on; a second, unsigned SETUP_SIGNING with another key is dropped."""
    b, link, v = make("px4", None)
    plain = encoder(None)
    send(b, link, plain, setup(KEY))
    assert v.signing_key == KEY
    link.drain()
    for _ in range(5):
        b.step(FRAME_S)
    frames = mav.MAVLink(None, 0, 0).parse_buffer(link.drain()) or []
    assert frames and all(signing.is_signed(m) for m in frames)
    send(b, link, plain, setup(NEW_KEY))
    assert v.signing_key == KEY and v.drops["signing_unsigned"] == 1


def test_signature_check_order_a_forged_future_timestamp_does_not_block_the_stream():
    """A frame with a wrong signature and a timestamp a day ahead, on the stream of a
    real sender, is dropped without moving that stream's timestamp: the real sender's
    next frame still passes (pymavlink's parser would have recorded the forged one)."""
    sg = signing.Signing(KEY)
    real = encoder(KEY)
    first = arm(True).pack(real)
    assert sg.check(first, 76, 245, 190) is None
    forger = encoder(NEW_KEY)
    forger.signing.timestamp = signing.timestamp_now(time.time() + 86400)
    forged = bytearray(arm(True).pack(forger))
    forged[-13] = first[-13]                      # same link id, same sysid/compid
    assert sg.check(bytes(forged), 76, 245, 190) == signing.BAD_SIGNATURE
    assert sg.check(arm(False).pack(real), 76, 245, 190) is None


def test_config_names_the_field_of_a_bad_key_file(tmp_path):
    """A key file of the wrong size, an all-zero key or a missing file are refused at load
    with the file and the field (vehicles.N.signing_key_file, vehicle id) in one line;
    a 64-hex-digit file relative to the config's folder is accepted."""
    import yaml

    from swarmctl import config
    tree = yaml.safe_load(open("configs/paper-6dof.yaml"))
    cfg_path = tmp_path / "swarm.yaml"
    for content, why in ((b"short", "this file has 5 bytes"), (bytes(32), "all-zero"),
                         (None, "cannot read")):
        if content is not None:
            (tmp_path / "v2.key").write_bytes(content)
        else:
            (tmp_path / "v2.key").unlink()
        tree["vehicles"][1]["signing_key_file"] = "v2.key"
        cfg_path.write_text(yaml.safe_dump(tree))
        with pytest.raises(config.ConfigError) as e:
            config.load(cfg_path)
        msg = str(e.value)
        assert "vehicles.1.signing_key_file (vehicle id 2)" in msg and why in msg, msg
    (tmp_path / "v2.key").write_text(KEY.hex() + "\n")
    cfg = config.load(cfg_path)
    assert signing.load_key(cfg.vehicles[1].signing_key_file) == KEY
    tree["vehicles"][1]["autopilot_addr"] = "10.0.0.2"
    cfg_path.write_text(yaml.safe_dump(tree))
    with pytest.raises(config.ConfigError, match="autopilot_addr"):
        config.load(cfg_path)


def test_status_line_carries_what_was_refused():
    """The agent's status (JSON on the bus) carries the link's and the bus' refusals by
    reason; a malformed count is refused by the decoder."""
    from swarmctl.bus import codec, records
    st = records.VehicleStatus(vehicle_id=1, state="formation", t_s=3.0,
                             link_rejected={"foreign_datagrams": 12, "unsigned": 3},
                             bus_dropped={"implausible_jump": 4})
    back = records.decode_status(records.encode_status(st))
    assert back.link_rejected == {"foreign_datagrams": 12, "unsigned": 3}
    assert back.bus_dropped == {"implausible_jump": 4}
    bad = records.encode_status(st).replace(b'"unsigned":3', b'"unsigned":-3')
    with pytest.raises(codec.DecodeError):
        records.decode_status(bad)


def test_an_exposed_unsigned_udpin_link_is_warned_about():
    """`swarmctl agent` warns when its udpin link listens beyond loopback without
    signing (taken by the first autopilot HEARTBEAT without a peer; believed unchecked
    with one); loopback, signed and client (tcp:) links get no warning."""
    from swarmctl.link.wire import exposure_warning
    assert "first sender" in exposure_warning("udpin:0.0.0.0:14540", signed=False)
    assert "believed unchecked" in exposure_warning("udpin:0.0.0.0:14540", False,
                                                    peer="10.0.0.2:14580")
    assert "believed unchecked" in exposure_warning("udpin:0.0.0.0:14540?peer=10.0.0.2:14580",
                                                    False)
    assert exposure_warning("udpin:127.0.0.1:14540", False) is None
    assert exposure_warning("udpin:0.0.0.0:14540", True) is None
    assert exposure_warning("tcp:192.0.2.1:5760", False) is None
