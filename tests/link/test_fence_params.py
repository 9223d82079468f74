"""The autopilot's own altitude fence, read with the setpoint parameters at connect
(swarmctl/link/flavours.py): ArduPilot's FENCE_ALT_MAX counts where the altitude bit of
FENCE_TYPE is set and the fence is on in flight (FENCE_ENABLE, or FENCE_AUTOENABLE from
take-off or arming: AC_Fence.cpp); PX4's GF_MAX_VER_DIST where it is non-zero and
GF_ACTION is not 0 (none: geofence_params.yaml). Read from the SITL bridge over real
127.0.0.1 MAVLink sockets, the link knowing nothing of it."""
from __future__ import annotations

import asyncio
import socket

import pytest

import sitl_bridge.bridge as bridge_mod
import sitl_bridge.spec as spec_mod
from swarmctl.link.flavours import ardupilot_fence_ceiling_m, px4_fence_ceiling_m
from swarmctl.link.vehicle import VehicleLink
from swarmctl.ports import free_port

ORIGIN = (47.397742, 8.545594, 488.0)


@pytest.mark.parametrize("params, ceiling", [
    ({}, None),                                                              # no fence read
    ({"FENCE_ENABLE": 0, "FENCE_TYPE": 7, "FENCE_ALT_MAX": 60.0}, None),     # the default: off
    ({"FENCE_ENABLE": 1, "FENCE_TYPE": 7, "FENCE_ALT_MAX": 60.0}, 60.0),
    ({"FENCE_ENABLE": 1, "FENCE_TYPE": 6, "FENCE_ALT_MAX": 60.0}, None),     # circle + polygon
    ({"FENCE_ENABLE": 0, "FENCE_AUTOENABLE": 3, "FENCE_TYPE": 1, "FENCE_ALT_MAX": 45.0}, 45.0),
    ({"FENCE_ENABLE": 1, "FENCE_TYPE": 1}, None),                           # ALT_MAX not read
])
def test_ardupilot_fence_counts_when_its_altitude_bit_is_on_in_flight(params, ceiling):
    assert ardupilot_fence_ceiling_m(params) == ceiling


@pytest.mark.parametrize("params, ceiling", [
    ({"GF_ACTION": 2, "GF_MAX_VER_DIST": 0.0}, None),          # 0: disabled
    ({"GF_ACTION": 0, "GF_MAX_VER_DIST": 80.0}, None),         # no action
    ({"GF_ACTION": 1, "GF_MAX_VER_DIST": 80.0}, 80.0),
    ({"GF_ACTION": 3, "GF_MAX_VER_DIST": 35.5}, 35.5),
    ({"GF_MAX_VER_DIST": 80.0}, None),
])
def test_px4_fence_counts_with_a_vertical_distance_and_an_action(params, ceiling):
    assert px4_fence_ceiling_m(params) == ceiling


async def _read(flavour: str, params: dict):
    vid = 5
    if flavour == "px4":
        port = free_port(socket.SOCK_DGRAM)
        ports = spec_mod.PortSpec(udp_remote=("127.0.0.1", port), udp_local=("127.0.0.1", 0),
                                  tcp_listen=None)
        url = f"udpin:127.0.0.1:{port}"
    else:
        port = free_port(socket.SOCK_STREAM)
        ports = spec_mod.PortSpec(udp_remote=None, udp_local=None, tcp_listen=("127.0.0.1", port))
        url = f"tcp:127.0.0.1:{port}"
    spec = spec_mod.VehicleSpec(id=vid, flavour=flavour, ports=ports, params=params)
    async with bridge_mod.Bridge([spec], options=spec_mod.BridgeOptions(origin_lla=ORIGIN)):
        async with VehicleLink(url, sysid=vid, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5)
            return await v.check_setpoint_semantics(allow_set=True)


@pytest.mark.integration
@pytest.mark.parametrize("flavour, params, ceiling, name", [
    ("ardupilot", {"FENCE_ENABLE": 1, "FENCE_TYPE": 1, "FENCE_ALT_MAX": 42.0}, 42.0,
     "FENCE_ALT_MAX"),
    ("ardupilot", {}, None, None),                  # ArduCopter's default: the fence off
    ("px4", {"GF_ACTION": 2, "GF_MAX_VER_DIST": 38.0}, 38.0, "GF_MAX_VER_DIST"),
    ("px4", {}, None, None),                        # PX4's default: GF_MAX_VER_DIST 0
])
def test_the_fence_is_read_over_mavlink_at_connect(flavour, params, ceiling, name):
    sem = asyncio.run(asyncio.wait_for(_read(flavour, params), 30.0))
    assert sem.fence_ceiling_m == ceiling and sem.fence_param == name
