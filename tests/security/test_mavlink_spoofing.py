"""The vehicle link accepts only its autopilot (real UDP sockets, the real SITL bridge).

The attack: while a udpin link flies a vehicle, a process on another UDP port
sends random bytes, HEARTBEATs claiming the vehicle's sysid and a false
GLOBAL_POSITION_INT. pymavlink's udpin answered every address that sent a
valid frame, so that process received the whole SET_ATTITUDE_TARGET stream and
its position became the vehicle's. The link now talks to one address.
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

from swarmctl.link.flavours import G_MPS2  # noqa: E402
from swarmctl.link.vehicle import VehicleLink  # noqa: E402
from swarmctl.ports import free_udp_port  # noqa: E402

bridge_mod = pytest.importorskip("sitl_bridge.bridge")
spec_mod = pytest.importorskip("sitl_bridge.spec")
pytestmark = pytest.mark.integration

ORIGIN = (47.397742, 8.545594, 488.0)
MASS_KG = 1.5   # sitl_bridge AirframeSpec default


class Spoofer:
    """Another process's socket: random bytes, HEARTBEATs of sysid 1 as an ArduPilot
    autopilot, and a GLOBAL_POSITION_INT 100 m above the swarm origin, at 20 Hz."""

    def __init__(self, target_port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.target = ("127.0.0.1", target_port)
        self.enc = mav.MAVLink(None, 1, 1)
        self.sent = 0
        self.received: list[bytes] = []

    async def run(self, seconds: float) -> None:
        lat, lon, alt = ORIGIN
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for frame in (os.urandom(40),
                          mav.MAVLink_heartbeat_message(2, 3, 129, 4, 4, 3).pack(self.enc),
                          mav.MAVLink_global_position_int_message(
                              1000, int(lat * 1e7), int(lon * 1e7), int((alt + 100) * 1000),
                              100000, 0, 0, 0, 0).pack(self.enc)):
                self.sock.sendto(frame, self.target)
                self.sent += 1
            self.drain()
            await asyncio.sleep(0.05)

    def drain(self) -> None:
        while True:
            try:
                self.received.append(self.sock.recv(65536))
            except BlockingIOError:
                return


def _bridge(agent_port: int, local_port: int = 0):
    spec = spec_mod.VehicleSpec(id=1, flavour="px4", ports=spec_mod.PortSpec(
        udp_remote=("127.0.0.1", agent_port), udp_local=("127.0.0.1", local_port),
        tcp_listen=None), ready_after_s=0.5)
    return bridge_mod.Bridge([spec], options=spec_mod.BridgeOptions(origin_lla=ORIGIN))


def _climb_attitude() -> np.ndarray:
    return np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # nose north


def test_spoofer_after_the_lock_gets_nothing_and_is_counted_while_the_vehicle_flies():
    """A udpin link locked to the bridge's address sends nothing to a second sender that
    claims sysid 1 (it receives 0 bytes over 4 s of take-off and setpoint stream), its
    datagrams are counted as foreign and its sysid-1 frames as spoofed, its false
    position (100 m up) never becomes the vehicle's, and the vehicle climbs as commanded."""
    port = free_udp_port()

    async def body():
        async with _bridge(port) as bridge:
            async with VehicleLink(f"udpin:127.0.0.1:{port}", sysid=1, origin_lla=ORIGIN) as v:
                await v.connect(timeout_s=5)
                await v.check_setpoint_semantics(allow_set=False)
                spoofer = Spoofer(port)
                attack = asyncio.create_task(spoofer.run(4.0))
                await v.takeoff(3.0, timeout_s=10, arm_timeout_s=10)
                await v.enter_attitude_mode()
                z0 = v.state.p_enu_m[2]
                up = np.array([0.0, 0.0, 1.3 * MASS_KG * G_MPS2])
                r = _climb_attitude()
                for _ in range(50):
                    v.send_attitude_target(r_enu_flu=r,
                                           thrust_norm=v.thrust_from_force(up, MASS_KG, r))
                    await asyncio.sleep(0.02)
                    assert v.state.p_enu_m[2] < 50.0        # never the spoofer's 100 m
                await attack
                spoofer.drain()
                truth = bridge.truth()[1]
                return v, spoofer, z0, truth
    v, spoofer, z0, truth = asyncio.run(asyncio.wait_for(body(), 40))
    c = v.channel.counters
    assert spoofer.sent > 100 and spoofer.received == []
    assert c.foreign_datagrams >= spoofer.sent * 0.9
    assert c.spoofed_frames >= 2 * (spoofer.sent // 3) * 0.9     # HEARTBEAT + GPI, sysid 1
    assert v.rejected_counts()["spoofed_frames"] == c.spoofed_frames
    assert v.flavour.name == "px4"                          # the spoofer claims ArduPilot
    assert v.state.p_enu_m[2] > z0 + 0.3 and v.state.v_enu_mps[2] > 0.3
    assert np.allclose(v.state.p_enu_m, truth.p_enu_m, atol=0.3)


def test_a_given_peer_wins_over_a_spoofer_that_speaks_first():
    """With ``?peer=`` naming the autopilot's address, a spoofer that sends autopilot
    HEARTBEATs of sysid 1 before the real autopilot is up is never taken as the vehicle:
    the link connects to the bridge (PX4, not the spoofer's ArduPilot) and the spoofer
    receives nothing, not even the link's own HEARTBEATs."""
    port, local = free_udp_port(), free_udp_port()

    async def body():
        async with VehicleLink(f"udpin:127.0.0.1:{port}?peer=127.0.0.1:{local}", sysid=1,
                               origin_lla=ORIGIN) as v:
            spoofer = Spoofer(port)
            await spoofer.run(0.6)
            attack = asyncio.create_task(spoofer.run(2.5))
            async with _bridge(port, local):
                await v.connect(timeout_s=5)
                await v.wait_until(lambda s: s.p_enu_m is not None, 3.0, "position")
                await attack
                spoofer.drain()
                return v, spoofer
    v, spoofer = asyncio.run(asyncio.wait_for(body(), 30))
    assert v.flavour.name == "px4" and v.sysid == 1
    assert spoofer.received == []
    assert v.channel.counters.foreign_datagrams >= spoofer.sent * 0.9
    assert abs(v.state.p_enu_m[2]) < 1.0
