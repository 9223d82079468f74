"""VehicleLink against the real SITL bridge (sitl_bridge), one test per flavour.

The bridge runs in-process (its embedding API) on real 127.0.0.1 sockets;
the link knows nothing of it. Each test: connect, params + semantics check,
arm (ArduPilot: refused until the emulated EKF is ready, retried), mode,
takeoff, attitude-target stream: the vehicle climbs under thrust > hover
and moves north under a 10 deg tilt toward north; the link's swarm-frame
state matches the bridge's ground truth.
"""
from __future__ import annotations

import asyncio
import socket

import numpy as np
import pytest

from swarmctl import frames
from swarmctl.ports import free_port as _free_port
from swarmctl.link.flavours import G_MPS2
from swarmctl.link.vehicle import VehicleConfigError, VehicleLink

import sitl_bridge.bridge as bridge_mod  # noqa: E402 (in-repo: a failed import is a failure)
import sitl_bridge.spec as spec_mod  # noqa: E402

pytestmark = pytest.mark.integration

ORIGIN = (47.397742, 8.545594, 488.0)
MASS_KG = 1.5   # sitl_bridge AirframeSpec default; the agent knows its airframe


def free_port(kind) -> int:
    return _free_port(kind)


def run(coro, timeout_s=40.0):
    async def main():
        return await asyncio.wait_for(coro, timeout_s)
    return asyncio.run(main())


async def stream(v: VehicleLink, r_enu_flu, f_enu_n, seconds: float, hz: float = 50.0):
    for _ in range(int(seconds * hz)):
        v.send_attitude_target(r_enu_flu=r_enu_flu,
                               thrust_norm=v.thrust_from_force(f_enu_n, MASS_KG, r_enu_flu))
        await asyncio.sleep(1.0 / hz)


def attitude_for_force(f_enu_n, yaw_enu_rad=np.pi / 2):
    """R_enu_flu whose body z is along F, nose toward yaw (ENU, pi/2 = north)."""
    z = np.asarray(f_enu_n, float) / np.linalg.norm(f_enu_n)
    x_c = np.array([np.cos(yaw_enu_rad), np.sin(yaw_enu_rad), 0.0])
    y = np.cross(z, x_c)
    y /= np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z])


async def fly(flavour: str, vid: int, home_enu, url_of, ports, allow_set: bool,
              params=None, refused_first: bool = False):
    spec = spec_mod.VehicleSpec(id=vid, flavour=flavour, home_enu_m=home_enu, ports=ports,
                                ready_after_s=2.5, params=params or {})
    bridge = bridge_mod.Bridge([spec], options=spec_mod.BridgeOptions(origin_lla=ORIGIN))
    async with bridge:
        async with VehicleLink(url_of(bridge), sysid=vid, origin_lla=ORIGIN) as v:
            fl = await v.connect(timeout_s=5)
            assert fl.name == flavour
            assert all(v.stream_acks[i] == 0 for i in (33, 31))
            if refused_first:
                with pytest.raises(VehicleConfigError, match="GUID_OPTIONS"):
                    await v.check_setpoint_semantics(allow_set=False)
            sem = await v.check_setpoint_semantics(allow_set=allow_set)
            st0 = await v.wait_until(lambda s: s.p_enu_m is not None and s.r_enu_flu is not None,
                                     3.0, "telemetry")
            truth0 = bridge.truth()[vid]
            await v.takeoff(4.0, timeout_s=15, arm_timeout_s=15)
            z_takeoff = v.state.p_enu_m[2]
            await v.enter_attitude_mode()
            up = np.array([0.0, 0.0, 1.3 * MASS_KG * G_MPS2])
            await stream(v, attitude_for_force(up), up, 1.5)
            st_climb = v.state
            truth_climb = bridge.truth()[vid]
            force_climb = np.linalg.norm(up)
            tilt = np.radians(10.0)
            f_tilt = MASS_KG * G_MPS2 / np.cos(tilt) * np.array([0.0, np.sin(tilt), np.cos(tilt)])
            r_tilt = attitude_for_force(f_tilt)
            await stream(v, r_tilt, f_tilt, 1.5)
            st_tilt = v.state
            truth_tilt = bridge.truth()[vid]
            stats = bridge.stats()["vehicles"][vid]
            await v.land()
            return dict(sem=sem, st0=st0, truth0=truth0, z_takeoff=z_takeoff, st_climb=st_climb,
                        truth_climb=truth_climb, force_climb=force_climb,
                        force_tilt=np.linalg.norm(f_tilt), st_tilt=st_tilt, truth_tilt=truth_tilt,
                        r_tilt=r_tilt, stats=stats, texts=[t for _, _, t in v.statustext],
                        params=dict(v.params), bad=v.channel.counters.bad_frames)


def check_flight(res, home_enu):
    # swarm frame from GPS matches the bridge's truth (different homes, one frame)
    assert np.allclose(res["st0"].p_enu_m, res["truth0"].p_enu_m, atol=0.05)
    assert np.allclose(res["st0"].p_enu_m[:2], home_enu[:2], atol=0.05)
    assert res["z_takeoff"] > home_enu[2] + 3.5
    # climbs under 1.3 m g along the thrust axis
    assert res["st_climb"].p_enu_m[2] > res["z_takeoff"] + 0.5
    assert res["st_climb"].v_enu_mps[2] > 0.5
    assert np.allclose(res["st_climb"].p_enu_m, res["truth_climb"].p_enu_m, atol=0.3)
    # the thrust the autopilot really produced is the force asked for (hover
    # scaling, and angle-boost pre-compensation where it applies)
    assert res["truth_climb"].thrust_n == pytest.approx(res["force_climb"], rel=0.005)
    assert res["truth_tilt"].thrust_n == pytest.approx(res["force_tilt"], rel=0.005)
    # 10 deg toward +North: moves north; attitude read back = attitude sent
    assert res["st_tilt"].v_enu_mps[1] > 0.5
    assert res["truth_tilt"].v_enu_mps[1] > 0.5
    assert np.allclose(res["st_tilt"].r_enu_flu[:, 2], res["r_tilt"][:, 2], atol=0.03)
    e = np.degrees(frames.rot_to_euler_zyx(frames.rot_enu_flu_to_ned_frd(res["r_tilt"])))
    assert np.allclose(e, [0.0, -10.0, 0.0], atol=1e-6)
    assert res["stats"]["dropped_total"] == 0, res["stats"]["dropped"]
    assert res["bad"] == 0


def test_px4_bridge_over_udp():
    port = free_port(socket.SOCK_DGRAM)
    home = (12.0, -8.0, 0.0)
    ports = spec_mod.PortSpec(udp_remote=("127.0.0.1", port), udp_local=("127.0.0.1", 0),
                              tcp_listen=None)
    res = run(fly("px4", 2, home, lambda b: f"udpin:127.0.0.1:{port}", ports, allow_set=False))
    assert res["sem"].hover_thrust == pytest.approx(0.5) and not res["sem"].angle_boost
    assert isinstance(res["params"]["COM_OBL_RC_ACT"], int)
    assert res["st_climb"].mode == "OFFBOARD" and res["st_climb"].armed
    check_flight(res, np.array(home))


def test_ardupilot_bridge_over_tcp():
    port = free_port(socket.SOCK_STREAM)
    home = (-20.0, 15.0, 0.0)
    ports = spec_mod.PortSpec(udp_remote=None, udp_local=None, tcp_listen=("127.0.0.1", port))
    res = run(fly("ardupilot", 3, home, lambda b: f"tcp:127.0.0.1:{port}", ports,
                  allow_set=True, refused_first=True))
    assert res["params"]["GUID_OPTIONS"] == 8 and res["params"]["ATC_ANGLE_BOOST"] == 0
    assert res["sem"].hover_thrust == pytest.approx(0.39) and not res["sem"].angle_boost
    assert any("Need Position Estimate" in t for t in res["texts"])   # arm refused, retried
    assert res["st_climb"].mode == "GUIDED" and res["st_climb"].armed
    check_flight(res, np.array(home))


def test_ardupilot_bridge_angle_boost_kept_is_precompensated():
    """GUID_OPTIONS=8 preset, ATC_ANGLE_BOOST=1 left alone (no allow_set):
    the link pre-multiplies by cos(lean) and the produced thrust is still
    the force asked for."""
    port = free_port(socket.SOCK_STREAM)
    home = (5.0, 5.0, 0.0)
    ports = spec_mod.PortSpec(udp_remote=None, udp_local=None, tcp_listen=("127.0.0.1", port))
    res = run(fly("ardupilot", 4, home, lambda b: f"tcp:127.0.0.1:{port}", ports,
                  allow_set=False, params={"GUID_OPTIONS": 8}))
    assert res["sem"].angle_boost and res["params"]["ATC_ANGLE_BOOST"] == 1
    check_flight(res, np.array(home))


def _hold_flight(flavour: str, ports, url: str, vid: int, hold_s: float = 20.0):
    """Take off, fly attitude targets (moving north and climbing), then hold() and
    send nothing for ``hold_s`` of vehicle time (no pilot, no companion setpoints)."""
    async def main():
        spec = spec_mod.VehicleSpec(id=vid, flavour=flavour, ports=ports, ready_after_s=1.0,
                                    params={"GUID_OPTIONS": 8} if flavour == "ardupilot" else {})
        bridge = bridge_mod.Bridge([spec], options=spec_mod.BridgeOptions(origin_lla=ORIGIN),
                                   speedup=5.0)
        async with bridge:
            async with VehicleLink(url, sysid=vid, origin_lla=ORIGIN) as v:
                await v.connect(timeout_s=5)
                await v.check_setpoint_semantics(allow_set=True)
                await v.takeoff(6.0, timeout_s=20, arm_timeout_s=15)
                await v.enter_attitude_mode()
                tilt = np.radians(8.0)
                f = 1.1 * MASS_KG * G_MPS2 / np.cos(tilt) * np.array([0.0, np.sin(tilt),
                                                                     np.cos(tilt)])
                await stream(v, attitude_for_force(f), f, 1.0, hz=50.0)
                moving = bridge.truth()[vid]
                await v.hold()
                at_hold = bridge.truth()[vid]
                t_hold = bridge.t_s
                while bridge.t_s < t_hold + hold_s:
                    await asyncio.sleep(0.05)
                return (moving, at_hold, bridge.truth()[vid], v.state.mode,
                        bridge.stats()["vehicles"][vid])
    return run(main(), timeout_s=60.0)


def _yaw_enu_rad(truth) -> float:
    return float(np.arctan2(truth.r_enu_flu[1, 0], truth.r_enu_flu[0, 0]))


def _to_segment_m(p, a, b) -> float:
    """Distance from point p to the segment a-b."""
    ab = b - a
    x = float(np.clip((p - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + x * ab)))


def _heading_error_deg(a, b) -> float:
    return abs(np.degrees(np.remainder(_yaw_enu_rad(a) - _yaw_enu_rad(b) + np.pi, 2 * np.pi)
                          - np.pi))


def test_ardupilot_hold_keeps_the_vehicle_in_place_without_a_pilot():
    """ArduCopter: LOITER would take the climb rate from the (idle, throttle-low)
    RC stick and descend at PILOT_SPEED_UP, 2.5 m/s: 50 m in 20 s, i.e. land and
    disarm. hold() stays in GUIDED with a position target: the vehicle stops
    and flies back to the point where hold() was called, and stays there, armed."""
    port = free_port(socket.SOCK_STREAM)
    ports = spec_mod.PortSpec(udp_remote=None, udp_local=None, tcp_listen=("127.0.0.1", port))
    moving, at_hold, end, mode, stats = _hold_flight("ardupilot", ports,
                                                     f"tcp:127.0.0.1:{port}", 5)
    assert moving.v_enu_mps[1] > 0.5 and moving.v_enu_mps[2] > 0.3      # was moving
    assert end.mode == "GUIDED" and mode == "GUIDED" and end.armed and not end.on_ground
    # back at (and holding) the point where hold() was called, in spite of its speed then
    assert np.linalg.norm(end.p_enu_m - moving.p_enu_m) < 0.3
    assert np.linalg.norm(end.v_enu_mps) < 0.05
    # on the heading it had (north: the position target carries it; ArduCopter turns to
    # a target's yaw), not one the target got wrong
    assert _heading_error_deg(moving, at_hold) < 1.0 and _heading_error_deg(end, at_hold) < 1.0
    assert stats["dropped_total"] == 0, stats["dropped"]


def test_px4_hold_keeps_the_vehicle_in_place():
    """PX4 AUTO.LOITER (the navigator's own hold): the vehicle, moving north and climbing
    when hold() is called, stops, and 20 s later is where it was when its mode switched,
    horizontally and vertically, on the heading it had, at rest, armed."""
    port = free_port(socket.SOCK_DGRAM)
    ports = spec_mod.PortSpec(udp_remote=("127.0.0.1", port), udp_local=("127.0.0.1", 0),
                              tcp_listen=None)
    moving, at_hold, end, mode, stats = _hold_flight("px4", ports, f"udpin:127.0.0.1:{port}", 6)
    assert moving.v_enu_mps[1] > 0.5 and moving.v_enu_mps[2] > 0.3      # was moving
    assert end.mode == "AUTO.LOITER" and mode == "AUTO.LOITER" and end.armed
    assert not end.on_ground
    # where it was when the autopilot switched: between the call (moving) and its return
    # (at_hold; the mode ACK's round trip, 2-3 m at 5 m/s), not flown on or drifting off
    assert _to_segment_m(end.p_enu_m, moving.p_enu_m, at_hold.p_enu_m) < 0.3
    assert _heading_error_deg(end, at_hold) < 1.0
    assert np.linalg.norm(end.v_enu_mps) < 0.05
    assert stats["dropped_total"] == 0, stats["dropped"]
