"""MAVLink 2 signing between the agent's link and the SITL bridge, over real UDP sockets.

Signed frames carry a 13-byte block (link id, 48-bit timestamp in 10 us since
2015, 48 bits of SHA-256(key + frame)); a receiver holding the key drops
unsigned frames (bar the firmware's short allow-list), frames signed with
another key, and frames whose timestamp does not grow on their stream
(replays) or, on a new stream, is more than a minute old. The senders here
sign with pymavlink's own signing code, not the project's.
"""
from __future__ import annotations

import asyncio
import os
import socket
import time

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl.link.errors import VehicleLinkError  # noqa: E402
from swarmctl.link.flavours import G_MPS2  # noqa: E402
from swarmctl.link.signing import EPOCH_2015_UNIX_S  # noqa: E402
from swarmctl.link.vehicle import VehicleLink  # noqa: E402
from swarmctl.ports import free_udp_port  # noqa: E402

bridge_mod = pytest.importorskip("sitl_bridge.bridge")
spec_mod = pytest.importorskip("sitl_bridge.spec")
pytestmark = pytest.mark.integration

ORIGIN = (47.397742, 8.545594, 488.0)
MASS_KG = 1.5
KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))


def ts_of(unix_s: float) -> int:
    return int((unix_s - EPOCH_2015_UNIX_S) * 100_000)


def bridge_on(agent_port: int, key: bytes | None, flavour: str = "px4"):
    spec = spec_mod.VehicleSpec(id=1, flavour=flavour, signing_key=key, ready_after_s=0.3,
                                ports=spec_mod.PortSpec(udp_remote=("127.0.0.1", agent_port),
                                                        udp_local=("127.0.0.1", 0),
                                                        tcp_listen=None))
    return bridge_mod.Bridge([spec], options=spec_mod.BridgeOptions(origin_lla=ORIGIN))


class Sender:
    """A ground station of its own on another UDP port, signing with pymavlink
    (``key=None``: unsigned)."""

    def __init__(self, dest, key: bytes | None, sysid: int = 250, timestamp: int | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.dest = dest
        self.mav = mav.MAVLink(None, sysid, 190)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 7
            self.mav.signing.timestamp = ts_of(time.time()) if timestamp is None else timestamp
        self.received = 0

    def frame(self, msg) -> bytes:
        return msg.pack(self.mav)

    def send(self, raw: bytes) -> None:
        self.sock.sendto(raw, self.dest)
        while True:
            try:
                self.sock.recv(65536)
                self.received += 1
            except BlockingIOError:
                return


def arm_cmd(arm: bool):
    return mav.MAVLink_command_long_message(1, 1, 400, 0, 1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)


async def wait_for(cond, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        await asyncio.sleep(0.02)
    return cond()


def test_signed_link_and_bridge_fly_and_every_frame_is_signed():
    """Agent link and PX4-flavoured bridge share a key: the link connects, arms, takes off
    and climbs under 1.3 m g of thrust as unsigned; every frame it accepted from the
    autopilot was signed and checked (none let in unsigned), and neither side rejected any."""
    port = free_udp_port()

    async def body():
        async with bridge_on(port, KEY) as bridge:
            async with VehicleLink(f"udpin:127.0.0.1:{port}", sysid=1, origin_lla=ORIGIN,
                                   signing_key=KEY) as v:
                await v.connect(timeout_s=5)
                await v.check_setpoint_semantics(allow_set=False)
                await v.takeoff(3.0, timeout_s=10, arm_timeout_s=10)
                await v.enter_attitude_mode()
                z0 = v.state.p_enu_m[2]
                up = np.array([0.0, 0.0, 1.3 * MASS_KG * G_MPS2])
                r = np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
                for _ in range(50):
                    v.send_attitude_target(r_enu_flu=r,
                                           thrust_norm=v.thrust_from_force(up, MASS_KG, r))
                    await asyncio.sleep(0.02)
                return v, z0, bridge.stats()["vehicles"][1]
    v, z0, stats = asyncio.run(asyncio.wait_for(body(), 40))
    sg = v.channel.signing
    assert v.state.p_enu_m[2] > z0 + 0.3 and v.state.mode == "OFFBOARD"
    assert sg.accepted_signed == v.channel.counters.rx_msgs > 200
    assert sg.accepted_unsigned == 0 and v.rejected_counts() == {}
    assert not any(k.startswith("signing_") for k in stats["dropped"]), stats["dropped"]


def test_bridge_rejects_unsigned_wrong_key_replayed_and_old_commands():
    """A keyed bridge vehicle (ArduPilot flavour, answering on UDP) does not arm on an
    unsigned ARM command, nor on one signed with another key, nor on one signed with
    the right key but a timestamp two minutes old on a new stream; it arms on a freshly
    signed one, disarms on a signed DISARM, and a replay of the captured ARM frame does
    not arm it again. Each refusal is a drop by its reason; refused senders are not
    answered (no COMMAND_ACK comes back) and do not take over its telemetry."""
    port = free_udp_port()

    async def body():
        async with bridge_on(port, KEY, "ardupilot") as bridge:
            dest = tuple(bridge.ports(1)["udp_local"])
            veh = bridge.vehicle(1)
            await asyncio.sleep(0.5)                         # the emulated EKF is ready
            unsigned = Sender(dest, None)
            wrong = Sender(dest, OTHER_KEY, sysid=251)
            old = Sender(dest, KEY, sysid=252, timestamp=ts_of(time.time() - 120))
            for s in (unsigned, wrong, old):
                for _ in range(5):
                    s.send(s.frame(arm_cmd(True)))
                    await asyncio.sleep(0.05)
            await asyncio.sleep(0.2)
            refused_armed = veh.armed
            drops = dict(veh.drops)
            good = Sender(dest, KEY, sysid=253)
            arm_frame = good.frame(arm_cmd(True))
            good.send(arm_frame)
            armed = await wait_for(lambda: veh.armed, 2.0)
            good.send(good.frame(arm_cmd(False)))
            disarmed = await wait_for(lambda: not veh.armed, 2.0)
            good.send(arm_frame)                              # the replay
            await asyncio.sleep(0.3)
            return (refused_armed, drops, armed, disarmed, veh.armed, dict(veh.drops),
                    [unsigned.received, wrong.received, old.received], good.received)
    refused_armed, drops, armed, disarmed, rearmed, drops_after, refused_rx, good_rx = \
        asyncio.run(asyncio.wait_for(body(), 30))
    assert not refused_armed
    assert drops.get("signing_unsigned", 0) >= 5
    assert drops.get("signing_bad_signature", 0) >= 5
    assert drops.get("signing_old_timestamp", 0) >= 5
    assert armed and disarmed and not rearmed
    assert drops_after.get("signing_replayed", 0) == 1
    assert refused_rx == [0, 0, 0] and good_rx > 0


def test_link_refuses_an_unsigned_autopilot_and_provisions_one_with_setup_signing():
    """A link with a key does not take an autopilot that does not sign: no HEARTBEAT is
    accepted, connect fails and the unsigned frames are counted. With provisioning the
    same link sends SETUP_SIGNING: the bridge vehicle takes the key, signs from then on,
    and the link connects and accepts only signed frames afterwards."""
    port = free_udp_port()

    async def body():
        async with bridge_on(port, None) as bridge:
            async with VehicleLink(f"udpin:127.0.0.1:{port}", sysid=1, origin_lla=ORIGIN,
                                   signing_key=KEY) as v:
                with pytest.raises(VehicleLinkError, match="no autopilot HEARTBEAT"):
                    await v.connect(timeout_s=2.0)
                refused = v.rejected_counts()
        port2 = free_udp_port()
        async with bridge_on(port2, None) as bridge:
            async with VehicleLink(f"udpin:127.0.0.1:{port2}", sysid=1, origin_lla=ORIGIN,
                                   signing_key=KEY, provision_signing=True) as v:
                await v.connect(timeout_s=5)
                key_on_vehicle = bridge.vehicle(1).signing_key
                n0 = v.channel.signing.accepted_signed
                await v.wait_until(lambda s: s.p_enu_m is not None, 2.0, "position")
                await asyncio.sleep(0.3)
                return (refused, key_on_vehicle, v.channel.signing.accepted_signed - n0,
                        v.channel.signing.allow_unsigned)
    refused, key_on_vehicle, signed_after, still_open = asyncio.run(asyncio.wait_for(body(), 30))
    assert refused.get("unsigned", 0) > 3
    assert key_on_vehicle == KEY
    assert signed_after > 10 and not still_open


def test_signed_link_over_tcp_to_an_ardupilot_vehicle():
    """The same over TCP to the ArduPilot flavour (its SITL's transport): the link
    connects, reads parameters, switches to GUIDED and arms, all signed both ways."""
    from swarmctl.ports import free_tcp_port
    port = free_tcp_port()
    spec = spec_mod.VehicleSpec(id=1, flavour="ardupilot", signing_key=KEY, ready_after_s=0.3,
                                ports=spec_mod.PortSpec(udp_remote=None, udp_local=None,
                                                        tcp_listen=("127.0.0.1", port)))

    async def body():
        async with bridge_mod.Bridge([spec], options=spec_mod.BridgeOptions(origin_lla=ORIGIN)):
            async with VehicleLink(f"tcp:127.0.0.1:{port}", sysid=1, origin_lla=ORIGIN,
                                   signing_key=KEY) as v:
                await v.connect(timeout_s=5)
                await v.check_setpoint_semantics(allow_set=True)
                await v.enter_attitude_mode()
                await v.arm(timeout_s=10)
                return v
    v = asyncio.run(asyncio.wait_for(body(), 30))
    sg = v.channel.signing
    assert v.state.armed and v.state.mode == "GUIDED"
    assert sg.accepted_signed == v.channel.counters.rx_msgs > 50 and v.rejected_counts() == {}
