"""VehicleLink over real 127.0.0.1 UDP/TCP sockets against a scripted autopilot
(``FakeAutopilot``, tests/link/_fake_autopilot.py; the fixtures in conftest.py).
All waits are bounded.
"""
from __future__ import annotations

import asyncio
import os
import socket
import struct
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _fake_autopilot import (AP_PARAMS, HOME_ENU, ORIGIN, FakeAutopilot,  # noqa: E402
                             free_port)
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from swarmctl import frames, ports  # noqa: E402
from swarmctl.link import packets  # noqa: E402
from swarmctl.link.vehicle import (VehicleCommandError, VehicleConfigError,  # noqa: E402
                                   VehicleLink, VehicleLinkError)

pytestmark = pytest.mark.integration


def run(coro, timeout_s=25.0):
    async def main():
        return await asyncio.wait_for(coro, timeout_s)
    return asyncio.run(main())


def test_connect_streams_state_and_tlog_udp(udp_ardupilot, tmp_path):
    url, ap = udp_ardupilot
    tlog = tmp_path / "v3.tlog"

    async def body():
        async with VehicleLink(url, origin_lla=ORIGIN, tlog_path=tlog) as v:
            fl = await v.connect(timeout_s=5)
            assert fl.name == "ardupilot" and v.sysid == 3
            unanswered = {i: v.streams_hz[i] for i in (33, 31, 32, 0, 1, 245)
                          if v.stream_acks[i] is None}
            if unanswered:   # the test double's thread starved past the three tries: again
                await v.request_streams(unanswered)
            assert all(v.stream_acks[i] == 0 for i in (33, 31, 32, 0, 1, 245))
            s = await v.wait_until(lambda s: s.p_enu_m is not None and s.r_enu_flu is not None,
                                   3.0, "telemetry")
            await asyncio.sleep(1.2)  # one GCS heartbeat period
            return s, v.state, v.channel.counters
    s, s2, cnt = run(body())
    # GPS -> swarm frame: the fake vehicle sits at HOME_ENU around ORIGIN
    assert np.allclose(s.p_enu_m, HOME_ENU, atol=0.01)
    assert np.allclose(s.v_enu_mps, [-2.0, 1.0, 0.5])          # NED cm/s (100,-200,-50)
    # ATTITUDE_QUATERNION pitch -10 deg, NED yaw 0: thrust axis tilted 10 deg toward +North
    bz = s.r_enu_flu[:, 2]
    assert np.allclose(bz, [0.0, np.sin(np.radians(10)), np.cos(np.radians(10))], atol=1e-6)
    assert np.allclose(s.omega_flu_rps, [0.1, -0.2, -0.3])
    assert s2.link_age_s < 0.5 and not s2.link_lost and s2.mode == "STABILIZE"
    assert s2.time_boot_ms is not None and s2.landed_state == 1
    # the peer saw our GCS heartbeat (type GCS, autopilot INVALID), from 255/190
    hbs = ap.got("HEARTBEAT")
    assert hbs and all(h.type == 6 and h.autopilot == 8 for h in hbs)
    assert hbs[0].get_srcSystem() == 255 and hbs[0].get_srcComponent() == 190
    assert cnt.bad_frames == 0 and cnt.rx_msgs > 20
    # tlog: standard format, readable by pymavlink, with both directions
    log = mavutil.mavlink_connection(str(tlog))
    srcs = set()
    while (m := log.recv_match()) is not None:
        srcs.add((m.get_srcSystem(), m.get_type()))
    assert (3, "HEARTBEAT") in srcs and (255, "HEARTBEAT") in srcs and (255, "COMMAND_LONG") in srcs
    raw = tlog.read_bytes()
    usec = struct.unpack(">Q", raw[:8])[0]
    assert abs(usec * 1e-6 - time.time()) < 60 and raw[8] == 0xFD   # MAVLink 2 frame


def test_ardupilot_semantics_refusal_then_allowed(udp_ardupilot):
    url, ap = udp_ardupilot

    async def body():
        async with VehicleLink(url, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5)
            with pytest.raises(VehicleConfigError, match="GUID_OPTIONS"):
                await v.check_setpoint_semantics(allow_set=False)
            assert not ap.got("PARAM_SET")
            sem = await v.check_setpoint_semantics(allow_set=True)
            return sem, v.params
    sem, params = run(body())
    sets = {m.param_id: m.param_value for m in ap.got("PARAM_SET")}
    assert sets == {"GUID_OPTIONS": 8.0, "ATC_ANGLE_BOOST": 0.0}
    assert ap.params["GUID_OPTIONS"][0] == 8 and params["GUID_OPTIONS"] == 8
    assert sem.hover_thrust == pytest.approx(0.39) and not sem.angle_boost
    assert sem.setpoint_timeout_s == 3.0


def test_ardupilot_guided_arm_retry_takeoff_attitude(udp_ardupilot):
    url, ap = udp_ardupilot
    ap.params["GUID_OPTIONS"] = (8, 6)

    async def body():
        async with VehicleLink(url, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5)
            sem = await v.check_setpoint_semantics(allow_set=False)
            assert sem.angle_boost   # ATC_ANGLE_BOOST=1 kept: pre-compensate
            await v.set_mode("GUIDED")
            assert v.state.mode == "GUIDED"
            await v.arm(timeout_s=5, retry_interval_s=0.2)   # refused twice with STATUSTEXT
            await v.takeoff(2.0, timeout_s=5)
            await v.enter_attitude_mode()
            r = frames.euler_zyx_to_rot(np.radians([0.0, 0.0, 90.0]))
            for _ in range(10):
                v.send_attitude_target(r_enu_flu=r, thrust_norm=0.4)
                await asyncio.sleep(0.02)
            await asyncio.sleep(0.2)
            await v.land()
            return v.state, list(v.statustext)
    st, texts = run(body())
    assert st.armed and st.rel_alt_m >= 1.8 and st.mode == "LAND"
    assert any("Need Position Estimate" in t for _, _, t in texts)
    arms = [m for m in ap.got("COMMAND_LONG") if m.command == 400]
    assert len(arms) == 3 and [m.confirmation for m in arms] == [0, 0, 0]
    sp = ap.got("SET_ATTITUDE_TARGET")
    assert len(sp) >= 10 and all(m.type_mask == 7 and m.target_system == 3 for m in sp)
    # enter_attitude_mode sends level + hover thrust (MOT_THST_HOVER) first
    assert sp[0].thrust == pytest.approx(0.39)
    assert sp[-1].thrust == pytest.approx(0.4)
    # level, nose north (ENU yaw 90) -> MAVLink q of NED yaw 0 = identity
    assert np.allclose(sp[-1].q, [1, 0, 0, 0], atol=1e-6)


def test_px4_tcp_bytewise_params_takeoff_offboard(tcp_px4):
    url, ap = tcp_px4

    async def body():
        async with VehicleLink(url, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5)
            assert v.flavour.name == "px4" and v.param_bytewise is True
            sem = await v.check_setpoint_semantics(allow_set=False)
            await v.takeoff(3.0, timeout_s=5)
            assert v.state.mode == "AUTO.TAKEOFF"
            await v.enter_attitude_mode()
            return sem, dict(v.params), v.state
    sem, params, st = run(body())
    assert params["COM_OBL_RC_ACT"] == 1 and isinstance(params["COM_OBL_RC_ACT"], int)
    assert sem.hover_thrust == 0.5 and sem.setpoint_timeout_s == 1.0
    tk = [m for m in ap.got("COMMAND_LONG") if m.command == 22][0]
    assert tk.param7 == pytest.approx(ORIGIN[2] + 3.0, abs=0.01)      # PX4: AMSL
    modes = [(m.param1, m.param2, m.param3) for m in ap.got("COMMAND_LONG") if m.command == 176]
    assert modes[-1] == (1.0, 6.0, 0.0)
    assert st.mode == "OFFBOARD" and ap.custom_mode == 6 << 16 and st.rel_alt_m >= 2.7
    assert len(ap.setpoint_times) >= 20


def test_connect_timeout_is_bounded_and_clear():
    port = free_port()

    async def body():
        async with VehicleLink(f"udpin:127.0.0.1:{port}") as v:
            t0 = time.monotonic()
            with pytest.raises(VehicleLinkError, match="no autopilot HEARTBEAT") as e:
                await v.connect(timeout_s=0.5)
            assert time.monotonic() - t0 < 1.5
            return str(e.value)
    msg = run(body())
    assert f"udpin:127.0.0.1:{port}" in msg and "none" in msg


def test_locks_onto_component_1_ignores_gimbal_and_wrong_sysid(udp_ardupilot):
    url, ap = udp_ardupilot

    async def body():
        async with VehicleLink(url, sysid=9) as v:
            with pytest.raises(VehicleLinkError, match="sysid 9") as e:
                await v.connect(timeout_s=0.5)
            assert "sys3/comp154" in str(e.value) and "sys3/comp1 " in str(e.value)
    run(body())


def test_lost_link_and_bad_frames(udp_ardupilot):
    url, ap = udp_ardupilot
    port = int(url.rsplit(":", 1)[1])

    async def body():
        lost = []
        # the default 3 s: a loaded CI machine can starve the fake autopilot's heartbeat
        # thread alone (our loop on time) for more than a second
        async with VehicleLink(url, link_timeout_s=3.0, origin_lla=ORIGIN) as v:
            v.on_link_lost.append(lambda: lost.append(time.monotonic()))
            await v.connect(timeout_s=5)
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            good = mav.MAVLink_heartbeat_message(2, 3, 0, 0, 3, 3).pack(mav.MAVLink(None, 3, 1))
            bad = bytearray(good)
            bad[-1] ^= 0xFF                                    # CRC error
            for d in (b"\xfd\x09garbage-not-mavlink", bytes(bad), os.urandom(64)):
                ap.conn.write(d)                 # from the autopilot's own address: parsed
                s.sendto(d, ("127.0.0.1", port))  # from another one: not even parsed
            s.close()
            c = v.channel.counters           # wait for the datagrams to be read, not a fixed time
            deadline = time.monotonic() + 5.0
            while not (c.bad_frames >= 1 and c.foreign_datagrams == 3):
                assert time.monotonic() < deadline, c
                await asyncio.sleep(0.01)
            assert c.foreign_datagrams == 3
            # heartbeats still come through the bad frames (a loaded machine may have starved
            # the fake autopilot's thread past the timeout once already: count from here)
            await v.wait_until(lambda st: not st.link_lost, 5.0, "link up")
            n_lost = v.counters.link_lost_events
            assert len(lost) == n_lost
            ap.heartbeats_on = False
            await v.wait_until(lambda st: st.link_lost, 8.0, "link lost")
            assert len(lost) == n_lost + 1 and v.counters.link_lost_events == n_lost + 1
            with pytest.raises(VehicleLinkError):
                await v.wait_until(lambda st: st.armed, 1.0, "armed")
            ap.heartbeats_on = True
            await v.wait_until(lambda st: not st.link_lost, 5.0, "link regained")
            return [k for _, k, _ in v.events]
    kinds = run(body())
    assert "link_lost" in kinds and "link_regained" in kinds


def test_a_stall_of_our_own_loop_is_not_a_lost_link(udp_ardupilot):
    """A starved process: our loop stalls 2.5 s (past the 1.5 s link timeout) while the
    autopilot keeps sending HEARTBEATs and 50 Hz telemetry. The heartbeats wait in the
    socket behind the telemetry and asyncio reads one datagram per loop pass, so the
    watchdog, waking first, found the last heartbeat stale and declared the link lost
    (what ended one agent of a loaded CI run). It now reads the backlog first."""
    url, ap = udp_ardupilot

    async def body():
        async with VehicleLink(url, link_timeout_s=1.5, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5)
            await v.wait_until(lambda s: s.p_enu_m is not None, 3.0, "telemetry")
            await asyncio.sleep(0.5)
            time.sleep(2.5)                  # the stall: nothing of ours runs
            await asyncio.sleep(2.0)
            return v.counters.link_lost_events, v.state.link_lost
    assert run(body()) == (0, False)


async def _silence_until_lost(v, ap, stall_s: float = 0.0):
    """The peer stops its HEARTBEATs (our loop stalled ``stall_s`` first): (lost, seconds
    from the end of the stall until the link was declared lost), bounded by 8 s."""
    ap.heartbeats_on = False
    time.sleep(stall_s)
    t0 = time.monotonic()
    while not v.state.link_lost and time.monotonic() - t0 < 8.0:
        await asyncio.sleep(0.05)
    return v.state.link_lost, time.monotonic() - t0


def test_a_stall_that_also_stops_the_peer_restarts_the_link_timeout(udp_ardupilot):
    """A stall of the whole process (the autopilot's simulator shares it, or the host
    starved both): nothing was sent meanwhile, so no backlog waits in the socket, and
    the first HEARTBEAT comes a few hundred ms after our loop resumes (what lost a link
    of a loaded CI run during connect). The 1.5 s timeout starts again when our loop
    resumes; a peer that stays silent is still declared lost, one timeout later."""
    url, ap = udp_ardupilot

    async def body():
        async with VehicleLink(url, link_timeout_s=1.5, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5, request_streams=False)
            await asyncio.sleep(0.3)
            ap.heartbeats_on = False
            time.sleep(2.5)                  # the stall: neither side sends
            threading.Timer(0.4, lambda: setattr(ap, "heartbeats_on", True)).start()
            await asyncio.sleep(1.5)
            kept = v.counters.link_lost_events, v.state.link_lost
            # a stall, and the peer does not come back
            return (kept, *await _silence_until_lost(v, ap, stall_s=2.5))
    kept, lost, took = run(body())
    assert kept == (0, False)
    assert lost and 1.3 < took < 6.0     # one timeout after the stall (a loaded host: later)


def test_short_stalls_add_up_and_are_not_charged_to_the_autopilot(udp_ardupilot):
    """A throttled host runs the whole process in bursts: stalls of 0.7 s each (every
    watchdog pass under a second late) with a short run between, in which the peer
    sharing our process sends nothing either. The silence lasts 2.6 s, past the 1.5 s
    timeout, but our loop ran for well under 1.5 s of it: not a lost link (the stall
    rule alone declared it lost, as a loaded CI run did during connect). A peer that
    then stays silent is declared lost once our loop has run a timeout."""
    url, ap = udp_ardupilot

    async def body():
        async with VehicleLink(url, link_timeout_s=1.5, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5, request_streams=False)
            await asyncio.sleep(0.3)
            ap.heartbeats_on = False
            for _ in range(3):
                time.sleep(0.7)              # a burst of the host's throttling
                await asyncio.sleep(0.1)     # our loop runs; the peer does not send yet
            threading.Timer(0.3, lambda: setattr(ap, "heartbeats_on", True)).start()
            await asyncio.sleep(1.2)
            kept = v.counters.link_lost_events, v.state.link_lost
            return (kept, *await _silence_until_lost(v, ap))
    kept, lost, took = run(body())
    assert kept == (0, False)
    assert lost and 1.3 < took < 6.0


def test_mode_wait_is_on_the_links_clock(udp_ardupilot):
    """In lockstep the link's clock is the simulator's: on a world running at 0.1x
    real time the autopilot's HEARTBEAT with the new mode comes 3 s of wall time
    after the ACK, which is 0.3 s of the link's clock, inside a 1 s timeout. (On
    wall time, as before, the wait gave up after 1 s: what held five PX4 vehicles
    of the 100-vehicle lockstep run.) A real autopilot's link keeps wall time."""
    url, ap = udp_ardupilot
    ap.mode_report_delay_s = 3.0
    wall0 = time.monotonic()

    def slow_world() -> float:
        return 0.1 * (time.monotonic() - wall0)

    async def body(clock):
        async with VehicleLink(url, origin_lla=ORIGIN, clock=clock, link_timeout_s=1e6) as v:
            await v.connect(timeout_s=5)
            t0 = time.monotonic()
            await v.set_mode("GUIDED", timeout_s=1.0, retry_interval_s=0.2)
            return v.state.mode, time.monotonic() - t0
    mode, took = run(body(slow_world))
    assert mode == "GUIDED" and 2.5 < took < 6.0

    ap._pending_mode, ap.custom_mode = None, 0          # STABILIZE again
    async def on_wall_time():
        async with VehicleLink(url, origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5)
            t0 = time.monotonic()
            with pytest.raises(VehicleCommandError, match="within 1 s"):
                await v.set_mode("GUIDED", timeout_s=1.0, retry_interval_s=0.2)
            return time.monotonic() - t0
    assert run(on_wall_time()) < 2.5


def test_command_without_ack_raises_after_bounded_retries(udp_ardupilot):
    url, ap = udp_ardupilot

    async def body():
        async with VehicleLink(url) as v:
            await v.connect(timeout_s=5, request_streams=False)
            ap.handle = lambda m: None              # autopilot goes deaf to commands
            t0 = time.monotonic()
            with pytest.raises(VehicleCommandError, match="no COMMAND_ACK"):
                await v.command(lambda c: packets.arm(3, 1, confirmation=c),
                                timeout_s=0.2, retries=3)
            assert time.monotonic() - t0 < 1.5
    run(body())
    arms = [m.confirmation for m in ap.got("COMMAND_LONG") if m.command == 400]
    assert arms == [0, 1, 2]


def test_serial_device_path_via_pty():
    """A device path + baud (like /dev/ttyUSB0) goes through pymavlink's serial
    port: a pseudo-terminal stands in for the USB adapter."""
    import pty
    import select
    import tty
    master, slave = pty.openpty()
    tty.setraw(slave)
    dev = os.ttyname(slave)
    enc = mav.MAVLink(None, srcSystem=7, srcComponent=1)
    dec = mav.MAVLink(None)
    stop = threading.Event()
    got = []

    def peer():
        t_hb = 0.0
        while not stop.is_set():
            if time.monotonic() - t_hb > 0.1:
                t_hb = time.monotonic()
                os.write(master, mav.MAVLink_heartbeat_message(2, 3, 1, 4, 3, 3).pack(enc))
            if select.select([master], [], [], 0.02)[0]:
                for m in dec.parse_buffer(os.read(master, 4096)) or []:
                    got.append(m)
                    if m.get_type() == "COMMAND_LONG":
                        os.write(master, mav.MAVLink_command_ack_message(m.command, 0).pack(enc))
    th = threading.Thread(target=peer, daemon=True)
    th.start()

    async def body():
        async with VehicleLink(dev, baud=57600) as v:
            await v.connect(timeout_s=5, request_streams=False)
            res = await v.command(lambda c: packets.set_message_interval(7, 1, 33, 10, c))
            return v.flavour.name, v.state.mode, res
    try:
        name, mode, res = run(body(), timeout_s=10)
    finally:
        stop.set()
        th.join(2)
        os.close(master)
        os.close(slave)
    assert (name, mode, res) == ("ardupilot", "GUIDED", 0)
    assert any(m.get_type() == "HEARTBEAT" and m.type == 6 for m in got)


def test_probe_reports_refusal_and_ready(udp_ardupilot):
    import io

    from swarmctl.link.probe import probe
    url, ap = udp_ardupilot
    out = io.StringIO()
    assert run(probe(url, seconds=0.5, timeout_s=5, out=out)) == 2
    assert "REFUSED" in out.getvalue() and "GUID_OPTIONS" in out.getvalue()
    out = io.StringIO()
    assert run(probe(url, seconds=0.5, timeout_s=5, allow_set=True, out=out)) == 0
    assert "hover 0.390" in out.getvalue() and ap.params["GUID_OPTIONS"][0] == 8


def test_probe_exit_code_1_when_no_autopilot_answers(tmp_path):
    """`swarmctl probe` exits 1 when nothing speaks MAVLink on the URL within its
    timeout (2: the autopilot refuses the setpoint semantics, 0: ready), naming it."""
    import io

    from swarmctl.link.probe import probe
    url = f"udpin:127.0.0.1:{ports.free_udp_port()}"        # nobody sends there
    out = io.StringIO()
    assert run(probe(url, seconds=0.5, timeout_s=0.5, out=out)) == 1
    assert out.getvalue().startswith("link: ") and "HEARTBEAT" in out.getvalue()


def test_tcp_autopilot_restart_reconnects():
    """A TCP autopilot that goes away (SITL restart) is lost, then found again."""
    port = free_port(socket.SOCK_STREAM)
    ap = FakeAutopilot(f"tcpin:127.0.0.1:{port}", "ardupilot", sysid=5, params=AP_PARAMS)
    ap.start()
    aps = [ap]

    async def body():
        async with VehicleLink(f"tcp:127.0.0.1:{port}", link_timeout_s=0.5) as v:
            v.channel.reconnect_s = 0.2
            await v.connect(timeout_s=5, request_streams=False)
            ap.stop.set()
            await asyncio.to_thread(ap.join, 2)
            await v.wait_until(lambda s: s.link_lost, 3.0, "link lost")
            ap2 = FakeAutopilot(f"tcpin:127.0.0.1:{port}", "ardupilot", sysid=5, params=AP_PARAMS)
            aps.append(ap2)
            ap2.start()
            await v.wait_until(lambda s: not s.link_lost, 5.0, "link regained")
            got = await v.read_params(["MOT_THST_HOVER"])
            return v.channel.reconnects, got
    try:
        n, got = run(body())
    finally:
        for a in aps:
            a.stop.set()
            a.join(2)
    assert n >= 1 and got == {"MOT_THST_HOVER": pytest.approx(0.39)}


def test_udpout_link_to_a_listening_autopilot_speaks_first():
    """udpout: the autopilot (udpin) knows nobody until it hears us; our GCS
    HEARTBEAT goes out before connect() has seen the vehicle, so it answers."""
    port = free_port()
    ap = FakeAutopilot(f"udpin:127.0.0.1:{port}", "ardupilot", sysid=4, params=AP_PARAMS)
    ap.start()

    async def body():
        async with VehicleLink(f"udpout:127.0.0.1:{port}", origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5, request_streams=False)
            return v.sysid, v.flavour.name
    try:
        assert run(body()) == (4, "ardupilot")
    finally:
        ap.stop.set()
        ap.join(2)
