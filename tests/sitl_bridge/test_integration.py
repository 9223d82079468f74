"""Independent clients against the bridge over real sockets (127.0.0.1, free ports).

MAVSDK 4.x (native, in-process), MAVProxy (headless subprocess) and a raw
pymavlink script (subprocess). Every wait is bounded.
"""
import asyncio
import json
import os
import shutil
import socket
import sys
import time
from pathlib import Path

import pytest

from bridge_helpers import free_port
from sitl_bridge import Bridge, PortSpec, VehicleSpec

pytestmark = pytest.mark.integration
HERE = Path(__file__).parent
VENV_BIN = Path(sys.executable).parent


def _mavproxy() -> str:
    """mavproxy.py next to this interpreter or on PATH. Not a declared dependency
    (`pip install --no-deps mavproxy`): skipped where it is missing, except in CI
    (CI set), where a missing MAVProxy fails the test instead of hiding it."""
    for found in (VENV_BIN / "mavproxy.py", shutil.which("mavproxy.py")):
        if found and Path(found).exists():
            return str(found)
    if os.environ.get("CI"):
        pytest.fail("MAVProxy not found next to the interpreter or on PATH (CI must run it)")
    pytest.skip("MAVProxy not installed (pip install --no-deps mavproxy)")


async def _until_vehicle_time(bridge, t_s: float, wall_timeout_s: float = 10.0) -> None:
    """Wait (bounded in wall time) until the bridge's vehicle clock reads t_s."""
    deadline = time.monotonic() + wall_timeout_s
    while bridge.t_s < t_s:
        assert time.monotonic() < deadline, f"vehicle time {bridge.t_s:.2f} s, waiting for {t_s:.2f}"
        await asyncio.sleep(0.01)


def test_mavsdk_arms_starts_offboard_attitude_and_the_vehicle_climbs():
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard.offboard import Attitude, OffboardAsync
    from mavsdk.asyncio.plugins.telemetry.telemetry import TelemetryAsync

    async def main():
        port = free_port()
        spec = VehicleSpec(id=1, flavour="px4", ready_after_s=0.5,
                           ports=PortSpec(("127.0.0.1", port), ("127.0.0.1", 0), None))
        async with Bridge([spec], speedup=1.0) as bridge:
            m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
            await m.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await m.first_autopilot(timeout_s=10)
            assert system is not None
            action, offboard, tel = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
            deadline = time.monotonic() + 5
            while bridge.t_s < 0.6 and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            await asyncio.wait_for(action.arm(), 5)
            await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.7))
            # a stream already running before start(): 1.3 s of the vehicle's time
            await _until_vehicle_time(bridge, bridge.t_s + 1.3)
            await asyncio.wait_for(offboard.start(), 5)
            z0 = bridge.truth()[1].p_enu_m[2]
            await _until_vehicle_time(bridge, bridge.t_s + 1.5)
            truth = bridge.truth()[1]
            pos = await asyncio.wait_for(tel.position(), 5)
            armed = await asyncio.wait_for(tel.armed(), 5)
            in_air = await asyncio.wait_for(tel.in_air(), 5)
            await asyncio.wait_for(offboard.stop(), 5)
            return z0, truth, pos, armed, in_air, bridge.stats()

    z0, truth, pos, armed, in_air, stats = asyncio.run(main())
    # still OFFBOARD: MAVSDK keeps the attitude stream going (AUTO.LOITER would be PX4's
    # offboard-loss failsafe, i.e. the stream stopped)
    assert truth.mode == "OFFBOARD" and truth.armed and armed and in_air
    assert truth.p_enu_m[2] > z0 + 1.0 and truth.v_enu_mps[2] > 1.0
    # MAVSDK's own view of the altitude agrees with the truth (GLOBAL_POSITION_INT)
    assert abs(pos.relative_altitude_m - truth.p_enu_m[2]) < 1.0
    assert stats["vehicles"][1]["dropped_total"] == 0


def test_mavsdk_standard_offboard_sequence_unchanged_arms_starts_at_once_and_climbs():
    """MAVSDK's offboard example as users write it: wait for the position health
    (as its examples do), arm(), one set_attitude(), start() at once. PX4 accepts
    this (offboard is available while the last setpoint is younger than
    COM_OF_LOSS_T) and SIH climbed 29.5 m in 6 s at thrust 0.8; the bridge's
    airframe hovers at 0.5, so 0.8 gives (0.8/0.5 - 1) g ~ 5.9 m/s^2 up."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard.offboard import Attitude, OffboardAsync
    from mavsdk.asyncio.plugins.telemetry.telemetry import TelemetryAsync

    async def main():
        port = free_port()
        spec = VehicleSpec(id=1, flavour="px4",     # default ready_after_s (emulated EKF)
                           ports=PortSpec(("127.0.0.1", port), ("127.0.0.1", 0), None))
        async with Bridge([spec], speedup=1.0) as bridge:
            m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
            await m.add_any_connection(f"udpin://0.0.0.0:{port}")
            system = await m.first_autopilot(timeout_s=10)
            assert system is not None
            action, offboard, tel = ActionAsync(system), OffboardAsync(system), TelemetryAsync(system)
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                h = await asyncio.wait_for(tel.health(), 5)
                if h.is_global_position_ok and h.is_home_position_ok and h.is_armable:
                    break
                await asyncio.sleep(0.1)
            await asyncio.wait_for(action.arm(), 5)
            await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.8))
            await asyncio.wait_for(offboard.start(), 5)
            t_start, z0 = bridge.t_s, bridge.truth()[1].p_enu_m[2]
            deadline = time.monotonic() + 10
            while bridge.t_s < t_start + 3.0 and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            truth, dt = bridge.truth()[1], bridge.t_s - t_start
            await asyncio.wait_for(offboard.stop(), 5)
            return truth, dt, z0, bridge.stats()

    truth, dt, z0, stats = asyncio.run(main())
    assert truth.mode == "OFFBOARD" and truth.armed
    assert dt >= 3.0 and truth.p_enu_m[2] - z0 > 10.0 and truth.v_enu_mps[2] > 5.0
    assert stats["vehicles"][1]["dropped_total"] == 0


async def _mavproxy_until_parameters(port, tmp_path, *args, timeout_s=40.0):
    """MAVProxy on tcp:127.0.0.1:port (daemon, no GUI) until it has received the parameters
    (bounded); its output lines."""
    proc = await asyncio.create_subprocess_exec(
        _mavproxy(), f"--master=tcp:127.0.0.1:{port}", "--daemon",
        "--non-interactive", *args, "--state-basedir", str(tmp_path),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT, cwd=tmp_path)
    lines = []
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = await asyncio.wait_for(proc.stdout.readline(), 1.0)
            except TimeoutError:
                continue
            if not line:
                break
            lines.append(line.decode(errors="replace").rstrip())
            if "Received" in lines[-1] and "parameters" in lines[-1]:
                break
    finally:
        proc.terminate()
        try:
            await asyncio.wait_for(proc.wait(), 10)
        except TimeoutError:
            proc.kill()
            await proc.wait()
    return lines


def test_mavproxy_sees_the_vehicle_online_and_downloads_all_parameters(tmp_path):
    _mavproxy()

    async def main():
        port = free_port(socket.SOCK_STREAM)
        spec = VehicleSpec(id=3, flavour="ardupilot",
                           ports=PortSpec(None, None, ("127.0.0.1", port)))
        async with Bridge([spec], speedup=1.0) as bridge:
            lines = await _mavproxy_until_parameters(port, tmp_path)
            return lines, len(bridge.vehicle(3).params)

    lines, n_params = asyncio.run(main())
    text = "\n".join(lines)
    assert "online system 3" in text, text
    assert f"Received {n_params} parameters" in text, text
    parm = list(tmp_path.rglob("mav*.parm"))
    assert parm and "GUID_OPTIONS" in parm[0].read_text()


def test_mavproxy_on_ardupilot_downloads_home_as_the_mission_and_sees_no_fence_breach(tmp_path):
    """MAVProxy's `wp list` / `fence list` get ArduPilot's answers (mission = home
    only, no fence); its fence module reads SYS_STATUS's GEOFENCE health bit,
    which ArduPilot sets when no fence failed: no "fence breach"."""
    _mavproxy()

    async def main():
        port = free_port(socket.SOCK_STREAM)
        spec = VehicleSpec(id=1, flavour="ardupilot",
                           ports=PortSpec(None, None, ("127.0.0.1", port)))
        async with Bridge([spec], speedup=1.0):
            # the waypoints are asked first, so they come before the parameters
            lines = await _mavproxy_until_parameters(port, tmp_path, "--cmd", "wp list; fence list")
            return lines

    text = "\n".join(asyncio.run(main()))
    assert "online system 1" in text and "Saved 1 waypoints" in text, text
    assert "Requesting 0 fence items" in text, text
    assert "fence breach" not in text, text


def test_raw_pymavlink_script_flies_ardupilot_guided_with_thrust_option():
    async def main():
        port = free_port(socket.SOCK_STREAM)
        spec = VehicleSpec(id=2, flavour="ardupilot", ready_after_s=1.0,
                           ports=PortSpec(None, None, ("127.0.0.1", port)))
        async with Bridge([spec], speedup=1.0) as bridge:
            proc = await asyncio.create_subprocess_exec(
                sys.executable, str(HERE / "pymavlink_guided_climb.py"), f"tcp:127.0.0.1:{port}",
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
            try:
                out, err = await asyncio.wait_for(proc.communicate(), 40)
            except TimeoutError:
                proc.kill()
                raise
            return out.decode(), err.decode(), bridge.truth()[2], bridge.vehicle(2)

    out, err, truth, v = asyncio.run(main())
    assert out.strip(), err
    r = json.loads(out.strip().splitlines()[-1])
    assert r["autopilot"] == 3 and r["sysid"] == 2 and r["guid_options"] == 8.0 and r["armed"]
    assert r["mode"] == "GUIDED" and v.params["GUID_OPTIONS"] == 8
    # thrust 0.6 > MOT_THST_HOVER 0.39 in thrust mode: a climb seen by the client itself
    assert r["n_pos"] > 50 and r["alt_last_m"] > r["alt_first_m"] + 2.0
    assert truth.p_enu_m[2] > 2.0
