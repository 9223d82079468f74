"""Shared helpers: in-process bridges on memory links (deterministic), free ports."""
from __future__ import annotations

import socket
import sys
from pathlib import Path


from swarmctl import ports

sys.path.insert(0, str(Path(__file__).parent))

from mavclient import Client  # noqa: E402
from sitl_bridge import Bridge, PortSpec, VehicleSpec  # noqa: E402

FRAME_S = 0.02


def make_bridge(flavour="px4", n=1, ready_after_s=0.2, **spec_kw):
    specs = [VehicleSpec(id=i + 1, flavour=flavour, ports=PortSpec(None, None, None),
                         ready_after_s=ready_after_s, **spec_kw) for i in range(n)]
    bridge = Bridge(specs, lockstep=True)
    clients = [Client(bridge.attach_memory_link(s.id), s.id) for s in specs]
    return bridge, clients


def run_for(bridge, seconds, each_frame=None):
    """Step ``seconds`` of vehicle time, calling ``each_frame()`` before every frame."""
    for _ in range(int(round(seconds / FRAME_S))):
        if each_frame is not None:
            each_frame()
        bridge.step(FRAME_S)


def free_port(kind=socket.SOCK_DGRAM) -> int:
    return ports.free_port(kind)


def px4_offboard(bridge, c, thrust=0.7, q=(1.0, 0.0, 0.0, 0.0)):
    """Arm, stream for 1.2 s, switch to OFFBOARD (PX4's entry rule)."""
    run_for(bridge, 0.3)
    c.arm()
    run_for(bridge, 1.2, lambda: c.attitude_target(thrust=thrust, q=q))
    c.set_mode_px4_offboard()
    bridge.step(FRAME_S)
    assert c.last_ack(176) == 0
    assert bridge.vehicle(c.target).mode == "OFFBOARD"


def ardupilot_guided_armed(bridge, c, guid_options=None):
    run_for(bridge, 0.3)
    if guid_options is not None:
        c.param_set("GUID_OPTIONS", float(guid_options), 6)
    c.set_mode_ardupilot(4)
    c.arm()
    bridge.step(FRAME_S)
    assert c.last_ack(400) == 0 and bridge.vehicle(c.target).mode == "GUIDED"
