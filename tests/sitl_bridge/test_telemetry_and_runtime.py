"""Telemetry frames/homes/rates/time, commands, multi-vehicle, obstacles, lockstep, CLI."""
import asyncio
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from bridge_helpers import FRAME_S, free_port, px4_offboard, run_for
from mavclient import Client, mavlink
from sitl_bridge import Bridge, PortSpec, VehicleSpec
from swarmctl import frames

ORIGIN = (47.397742, 8.545594, 488.0)


def test_global_and_local_position_use_each_vehicles_own_home():
    specs = [VehicleSpec(id=1, home_enu_m=(0.0, 0.0, 0.0), ports=PortSpec(None, None, None)),
             VehicleSpec(id=2, home_enu_m=(300.0, -200.0, 0.0), start_enu_m=(310.0, -180.0, 0.0),
                         ports=PortSpec(None, None, None))]
    bridge = Bridge(specs, lockstep=True)
    cs = [Client(bridge.attach_memory_link(i), i) for i in (1, 2)]
    cs[1].send(mavlink.MAVLink_command_long_message(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
    bridge.step(FRAME_S)
    assert cs[1].last_ack(512) == 4 and not cs[1].of_type("HOME_POSITION")   # no home yet
    run_for(bridge, 2.0)                     # the emulated EKF is ready (ready_after_s): home set
    cs[1].send(mavlink.MAVLink_command_long_message(2, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
    run_for(bridge, 0.2)
    gp = cs[1].of_type("GLOBAL_POSITION_INT")[-1]
    lla = frames.enu_to_lla(np.array([310.0, -180.0, 0.0]), ORIGIN)
    assert gp.lat == round(lla[0] * 1e7) and gp.lon == round(lla[1] * 1e7)
    assert gp.alt == pytest.approx(lla[2] * 1000, abs=2) and gp.relative_alt == pytest.approx(0, abs=2)
    lp = cs[1].of_type("LOCAL_POSITION_NED")[-1]
    # relative to its own home: 20 m north, 10 m east (tangent plane 360 m away: < 1 cm off)
    assert (lp.x, lp.y, lp.z) == pytest.approx((20.0, 10.0, 0.0), abs=0.01)
    home = cs[1].of_type("HOME_POSITION")[-1]
    hl = frames.enu_to_lla(np.array([300.0, -200.0, 0.0]), ORIGIN)
    assert home.latitude == round(hl[0] * 1e7) and home.longitude == round(hl[1] * 1e7)
    lp1 = cs[0].of_type("LOCAL_POSITION_NED")[-1]
    assert (lp1.x, lp1.y, lp1.z) == pytest.approx((0, 0, 0), abs=1e-6)


def test_attitude_telemetry_is_ned_frd_and_time_is_vehicle_boot_time(px4):
    bridge, (c,) = px4
    roll = np.radians(10.0)
    q = tuple(frames.rot_to_quat(frames.euler_zyx_to_rot(np.array([roll, 0.0, 0.0]))))
    px4_offboard(bridge, c, thrust=0.6, q=q)
    run_for(bridge, 1.0, lambda: c.attitude_target(thrust=0.6, q=q))
    att = c.of_type("ATTITUDE")[-1]
    assert att.roll == pytest.approx(roll, abs=0.01) and att.yaw == pytest.approx(0.0, abs=0.01)
    aq = c.of_type("ATTITUDE_QUATERNION")[-1]
    assert np.allclose([aq.q1, aq.q2, aq.q3, aq.q4], q, atol=0.005)
    # right roll (FRD) moves the vehicle east
    assert bridge.truth()[1].v_enu_mps[0] > 0.2
    at = c.of_type("ATTITUDE_TARGET")[-1]
    assert np.allclose(at.q, q, atol=1e-6) and at.thrust == pytest.approx(0.6)
    assert aq.time_boot_ms == round(bridge.t_s * 1000)


def test_set_message_interval_changes_rates_and_unknown_commands_are_unsupported(px4):
    bridge, (c,) = px4
    c.command(511, 30.0, 200000.0)       # ATTITUDE at 5 Hz
    c.command(511, 33.0, -1.0)           # GLOBAL_POSITION_INT off
    c.command(511, 12345.0, 1000.0)      # not a streamable message
    c.command(511, 0.0, -1.0)            # HEARTBEAT cannot be switched off
    c.command(31010)                     # nobody knows this command
    bridge.step(FRAME_S)
    acks = [(m.command, m.result) for m in c.of_type("COMMAND_ACK")]
    # ACCEPTED x2, DENIED x2, UNSUPPORTED
    assert acks == [(511, 0), (511, 0), (511, 2), (511, 2), (31010, 3)]
    c.clear()
    run_for(bridge, 2.0)
    assert 9 <= len(c.of_type("ATTITUDE")) <= 11
    assert len(c.of_type("GLOBAL_POSITION_INT")) == 0
    assert len(c.of_type("HEARTBEAT")) == 2


def test_timesync_replies_with_vehicle_time(px4):
    bridge, (c,) = px4
    run_for(bridge, 1.0)
    c.send(mavlink.MAVLink_timesync_message(0, 123456789))
    bridge.step(FRAME_S)
    ts = [m for m in c.of_type("TIMESYNC") if m.ts1 == 123456789][-1]
    assert ts.tc1 == pytest.approx(1.0e9, abs=0.05e9)


def test_several_vehicles_fly_independently_and_obstacles_move():
    from sitl_bridge.obstacles import ConstantVelocity, Obstacle
    specs = [VehicleSpec(id=i, flavour=f, home_enu_m=(10.0 * i, 0.0, 0.0), ready_after_s=0.2,
                         ports=PortSpec(None, None, None))
             for i, f in [(1, "px4"), (2, "ardupilot"), (3, "px4")]]
    obstacles = [Obstacle("o1", ConstantVelocity((0.0, 0.0, 5.0), (1.0, 0.0, 0.0)), 2.0)]
    bridge = Bridge(specs, obstacles, lockstep=True)
    cs = {i: Client(bridge.attach_memory_link(i), i) for i in (1, 2, 3)}
    px4_offboard(bridge, cs[1], thrust=0.7)
    run_for(bridge, 2.0, lambda: cs[1].attitude_target(thrust=0.7))
    t = bridge.truth()
    assert t[1].p_enu_m[2] > 1.0 and t[2].on_ground and t[3].on_ground and not t[3].armed
    assert [m.get_srcSystem() for m in cs[2].of_type("HEARTBEAT")][-1] == 2
    ob = bridge.obstacle_states()
    assert ob.ids == ["o1"] and ob.p_enu_m[0] == pytest.approx([bridge.t_s, 0.0, 5.0])
    assert bridge.obstacle_states(10.0).p_enu_m[0][0] == pytest.approx(10.0)


def test_lockstep_over_udp_advances_one_frame_per_setpoint_round():
    """Lockstep run(): a streaming client, not the wall clock, paces the frames."""
    async def main():
        port = free_port()
        spec = VehicleSpec(id=1, ready_after_s=0.0,
                           ports=PortSpec(("127.0.0.1", port), ("127.0.0.1", 0), None))
        bridge = Bridge([spec], lockstep=True, lockstep_timeout_s=0.5)
        async with bridge:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", port))
            sock.setblocking(False)
            enc = mavlink.MAVLink(None, 245, 190)
            addr = bridge.ports(1)["udp_local"]

            def sp():
                b = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, (1, 0, 0, 0), 0, 0, 0,
                                                                0.2).pack(enc)
                sock.sendto(b, addr)
            sp()
            await asyncio.sleep(0.05)
            f0, w0 = bridge.frames_done, time.monotonic()
            for _ in range(100):          # 100 setpoints, sent as fast as the bridge takes them
                n = bridge.frames_done
                sp()
                deadline = time.monotonic() + 2.0
                while bridge.frames_done == n and time.monotonic() < deadline:
                    await asyncio.sleep(0.0005)
            frames_run, wall = bridge.frames_done - f0, time.monotonic() - w0
            sock.close()
            return frames_run, wall, bridge.stats()

    frames_run, wall, stats = asyncio.run(main())
    assert 99 <= frames_run <= 102            # one frame per setpoint, not per wall time
    assert stats["lockstep_timeouts"] <= 2
    assert stats["t_s"] >= 2.0


def test_cli_serves_a_config_and_answers_mavlink(tmp_path):
    cfg = tmp_path / "two.yaml"
    cfg.write_text(open(os.path.join(os.path.dirname(__file__), "../../configs/paper-6dof.yaml"))
                   .read())
    udp, tcp = free_port(), free_port(socket.SOCK_STREAM)
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", str(cfg), "--speedup", "2", "--duration", "6",
         "--udp-base", str(udp), "--udp-local-base", "0", "--tcp-base", str(tcp), "--no-udp"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30      # a loaded host takes seconds to import and bind
        s = None
        while time.monotonic() < deadline:
            try:
                s = socket.create_connection(("127.0.0.1", tcp), timeout=1)
                break
            except OSError:
                time.sleep(0.1)
        assert s is not None, "bridge TCP port never opened"
        dec = mavlink.MAVLink(None, 0, 0)
        dec.robust_parsing = True
        s.settimeout(1.0)
        hb = None
        while hb is None and time.monotonic() < deadline:
            try:
                data = s.recv(4096)
            except socket.timeout:
                continue
            for m in dec.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    hb = m
        s.close()
        assert hb is not None and hb.get_srcSystem() == 1 and hb.autopilot == 12
    finally:
        proc.terminate()
        out = proc.communicate(timeout=10)[0].decode()
    assert "serving 3 vehicles" in out


def test_home_given_as_lat_lon_alt_is_where_the_vehicle_reports_itself():
    home = (47.398, 8.546, 500.0)
    enu = frames.lla_to_enu(*home, ORIGIN)           # 12 m above the origin: ground there
    bridge = Bridge([VehicleSpec(id=7, home_lla=home, ports=PortSpec(None, None, None))],
                    lockstep=True, ground_z_m=float(enu[2]))
    c = Client(bridge.attach_memory_link(7), 7)
    run_for(bridge, 0.1)
    gp = c.of_type("GLOBAL_POSITION_INT")[-1]
    assert gp.lat == round(home[0] * 1e7) and gp.lon == round(home[1] * 1e7)
    assert gp.alt == pytest.approx(500_000, abs=2) and gp.relative_alt == pytest.approx(0, abs=2)
    assert bridge.truth()[7].on_ground
    assert np.allclose(bridge.truth()[7].p_enu_m, enu, atol=1e-6)


def test_lockstep_without_streaming_vehicles_runs_at_the_idle_period():
    async def main():
        bridge = Bridge([VehicleSpec(id=1, ports=PortSpec(None, None, None))], lockstep=True,
                        lockstep_idle_s=0.005)
        async with bridge:
            w0 = time.monotonic()
            await asyncio.sleep(0.5)
            return bridge.frames_done, time.monotonic() - w0

    frames_run, wall = asyncio.run(main())
    # ~one frame per 5 ms of wall time (not one per 100 ms lockstep timeout)
    assert frames_run > 0.4 * wall / 0.005
