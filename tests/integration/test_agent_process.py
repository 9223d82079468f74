"""`swarmctl agent` as a process against a `sitl-bridge` process (PX4 flavour,
MAVLink over UDP, Zenoh over TCP, the operator CLI as a third process).

- The arm gate: without `mission.auto_arm` the agent does not arm after
  preflight; it waits on the ground (phase landed) for the operator.
- The preflight names a Zenoh endpoint nobody listens on.
- The exit on SIGTERM leaves the vehicle safe: armed on the ground (by the
  operator's `arm`) -> the agent disarms it, seen as the autopilot's
  "Disarmed: command" (not its own auto-disarm, "Disarmed: landed");
  airborne (the operator's `takeoff`) -> the autopilot's position hold
  (AUTO.LOITER), still armed, in the last HEARTBEAT the agent received.

The bridge runs in real time; each wait is bounded in wall time.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmctl import ports

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
CFG = "configs/paper-6dof.yaml"
SWARMCTL = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
PX4_AUTO_LOITER = (4 << 16) | (3 << 24)
PX4_AUTO_TAKEOFF = (4 << 16) | (2 << 24)
ARDUCOPTER_GUIDED = 4
MAV_MODE_FLAG_SAFETY_ARMED = 128
GROUND_Z = -30.0


@pytest.fixture(scope="module")
def world(tmp_path_factory, udp_block):
    """A real-time PX4-flavoured bridge (3 vehicles, UDP only); yields its UDP base."""
    tmp = tmp_path_factory.mktemp("agentproc")
    udp, udp_local = udp_block(3), udp_block(3)
    swarm = f"ap{os.getpid()}"
    common = ["--set", "obstacles=[]", "--set", f"swarm.name={swarm}"]
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", CFG, "--udp-base", str(udp),
         "--udp-local-base", str(udp_local), "--no-tcp", *common],
        stdout=subprocess.DEVNULL, stderr=open(tmp / "bridge.log", "w"), cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    yield {"udp": udp, "tmp": tmp, "common": common, "swarm": swarm}
    bridge.send_signal(signal.SIGINT)
    try:
        bridge.wait(timeout=10)
    except subprocess.TimeoutExpired:
        bridge.kill()


def _free_tcp_block(n: int, step: int = 10) -> int:
    """A base port with base + step*k free for k < n (the bridge's TCP numbering)."""
    import socket
    for _ in range(50):
        base = ports.free_tcp_port()
        if base + step * (n - 1) >= 65536:
            continue
        socks = []
        try:
            for k in range(n):
                sk = socket.socket()
                socks.append(sk)
                sk.bind(("127.0.0.1", base + step * k))
            return base
        except OSError:
            continue
        finally:
            for sk in socks:
                sk.close()
    raise RuntimeError("no free TCP port block")


@pytest.fixture(scope="module")
def ap_world(tmp_path_factory):
    """A real-time ArduCopter-flavoured bridge (3 vehicles, TCP only)."""
    tmp = tmp_path_factory.mktemp("agentproc_ap")
    tcp = _free_tcp_block(3)
    swarm = f"apa{os.getpid()}"
    common = ["--set", "obstacles=[]", "--set", f"swarm.name={swarm}",
              *[a for k in range(3) for a in ("--set", f"vehicles.{k}.flavour=ardupilot")]]
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", CFG, "--tcp-base", str(tcp), "--no-udp", *common],
        stdout=subprocess.DEVNULL, stderr=open(tmp / "bridge.log", "w"), cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    t_end = time.monotonic() + 60          # an ArduPilot link is a TCP client: wait for the server
    while "serving 3 vehicles" not in (tmp / "bridge.log").read_text():
        assert bridge.poll() is None and time.monotonic() < t_end, (tmp / "bridge.log").read_text()
        time.sleep(0.1)
    yield {"tcp": tcp, "tmp": tmp, "common": common, "swarm": swarm}
    bridge.send_signal(signal.SIGINT)
    try:
        bridge.wait(timeout=10)
    except subprocess.TimeoutExpired:
        bridge.kill()


class UdpRelay:
    """A MAVLink radio between the bridge's vehicle ``vid`` and its agent: it takes
    the bridge's packets on the agent's usual port and forwards them to ``agent_port``
    (and the agent's back), or, while ``cut``, drops both ways. It decodes what the
    autopilot sends either way, so the test sees the vehicle while the agent cannot:
    ``seen`` holds (time_boot_ms, custom_mode, armed, relative_alt_m, cut)."""

    def __init__(self, world, vid: int):
        import socket
        import threading

        from pymavlink.dialects.v20 import common as mavlink2
        self.agent_port = ports.free_udp_port()
        self.cut = False
        self.seen: list[tuple] = []
        self._mav = mavlink2.MAVLink(None)
        self._mav.robust_parsing = True
        self._bridge_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._bridge_side.bind(("127.0.0.1", world["udp"] + vid - 1))
        self._agent_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._agent_side.bind(("127.0.0.1", 0))
        self._stop = threading.Event()
        self._alt = None
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _watch(self, data: bytes) -> None:
        for msg in self._mav.parse_buffer(data) or []:
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                self._alt = msg.relative_alt / 1000.0
                self._time = msg.time_boot_ms
            elif kind == "HEARTBEAT" and msg.autopilot != 8 and getattr(self, "_time", None):
                self.seen.append((self._time, msg.custom_mode,
                                  bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
                                  self._alt, self.cut))

    def _run(self) -> None:
        import select
        bridge_addr = None
        while not self._stop.is_set():
            ready, _, _ = select.select([self._bridge_side, self._agent_side], [], [], 0.05)
            for sk in ready:
                data, addr = sk.recvfrom(65536)
                if sk is self._bridge_side:
                    bridge_addr = addr
                    self._watch(data)
                    if not self.cut:
                        self._agent_side.sendto(data, ("127.0.0.1", self.agent_port))
                elif not self.cut and bridge_addr is not None:
                    self._bridge_side.sendto(data, bridge_addr)

    def vehicle_time_s(self) -> float:
        return self.seen[-1][0] / 1000.0 if self.seen else 0.0

    def close(self) -> None:
        self._stop.set()
        self._t.join(5)
        self._bridge_side.close()
        self._agent_side.close()


class AgentProc:
    def __init__(self, world, vid: int, zenoh=(), extra=(), mavlink=None):
        self.vid, self.world = vid, world
        self.port = ports.free_tcp_port()
        self.log = world["tmp"] / f"agent{vid}.log"
        self.tlog = world["tmp"] / f"agent{vid}.tlog"
        self.p = subprocess.Popen(
            SWARMCTL + ["agent", "--config", CFG, "--vehicle", str(vid),
                        "--mavlink", mavlink or (f"tcp:127.0.0.1:{world['tcp'] + 10 * (vid - 1)}"
                        if "tcp" in world else f"udpin:127.0.0.1:{world['udp'] + vid - 1}"),
                        "--listen", f"tcp/127.0.0.1:{self.port}", "--allow-param-set",
                        "--tlog", str(self.tlog), *[a for ep in zenoh for a in ("--zenoh", ep)],
                        *extra, *world["common"]],
            stdout=subprocess.DEVNULL, stderr=open(self.log, "w"), cwd=REPO,
            env={**os.environ, "PYTHONUNBUFFERED": "1"})

    def text(self) -> str:
        return self.log.read_text()

    def wait_log(self, needle: str, timeout_s: float) -> None:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if needle in self.text():
                return
            assert self.p.poll() is None, self.text()[-3000:]
            time.sleep(0.2)
        raise AssertionError(f"no {needle!r} in {timeout_s} s:\n{self.text()[-3000:]}")

    def cli(self, *args) -> subprocess.CompletedProcess:
        return subprocess.run(SWARMCTL + [*args, "--swarm", self.world["swarm"], "--zenoh",
                                          f"tcp/127.0.0.1:{self.port}"],
                              capture_output=True, text=True, timeout=60, cwd=REPO)

    def terminate(self) -> str:
        self.p.send_signal(signal.SIGTERM)
        try:
            self.p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.p.kill()
            raise
        return self.text()

    def close(self):
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()


def _from_autopilot(tlog: Path, vid: int, kind: str) -> list:
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog))
    out = []
    while (msg := m.recv_match(type=kind)) is not None:
        if msg.get_srcSystem() == vid:
            out.append(msg)
    return out


def test_agent_waits_on_the_ground_names_a_dead_endpoint_and_disarms_on_sigterm(world):
    dead = f"tcp/127.0.0.1:{ports.free_tcp_port()}"         # nobody listens there
    a = AgentProc(world, 1, zenoh=[dead])
    try:
        a.wait_log("preflight -> landed (preflight_ok)", 90)
        text = a.text()
        assert f"Zenoh endpoint {dead} unreachable (connection refused)" in text
        assert "mission.auto_arm is off" in text
        r = a.cli("status", "--json")
        assert r.returncode == 0, r.stderr
        row = json.loads(r.stdout.splitlines()[0])
        assert row["state"] == "landed" and row["armed"] is False     # it did not arm by itself
        r = a.cli("arm", "--vehicle", "1")
        assert r.returncode == 0 and "accepted" in r.stdout, r.stdout + r.stderr
        a.wait_log("command_done: armed", 30)
        text = a.terminate()
    finally:
        a.close()
    assert a.p.returncode == 128 + signal.SIGTERM, text[-2000:]
    assert text.strip().splitlines()[-1] == \
        "swarmctl agent: stopped by SIGTERM; vehicle 1: on the ground: disarmed"
    assert "arm -> takeoff" not in text
    texts = [m.text for m in _from_autopilot(a.tlog, 1, "STATUSTEXT")]
    assert "Disarmed: command" in texts and "Disarmed: landed" not in texts
    hb = _from_autopilot(a.tlog, 1, "HEARTBEAT")
    assert any(h.base_mode & MAV_MODE_FLAG_SAFETY_ARMED for h in hb)      # it was armed
    assert not hb[-1].base_mode & MAV_MODE_FLAG_SAFETY_ARMED              # and left disarmed


def _take_off_and_climb(a, vid: int) -> dict:
    """The operator's `takeoff` on the landed agent, then wait (bounded) until its status
    shows it 3 m above the ground; that status row."""
    a.wait_log("preflight -> landed (preflight_ok)", 90)
    r = a.cli("takeoff", "--vehicle", str(vid))
    assert r.returncode == 0 and "accepted: landed -> arm" in r.stdout, r.stdout + r.stderr
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end:
        r = a.cli("status", "--json")
        rows = [json.loads(x) for x in r.stdout.splitlines()] if r.returncode == 0 else []
        if rows and rows[0]["position_enu_m"] and rows[0]["position_enu_m"][2] > GROUND_Z + 3:
            return rows[0]
        time.sleep(0.2)
    raise AssertionError(f"vehicle {vid} did not climb:\n{a.text()[-3000:]}")


def test_agent_loses_its_link_on_wall_time_holds_when_back_and_on_sigterm(world):
    """Vehicle 2 climbing (AUTO.TAKEOFF by the operator's `takeoff`) through a relay
    (a radio the test can cut). The link cut: the agent's process hears nothing, its
    vehicle clock stops, so only its own wall clock can time the silence: after
    link_timeout_s (3 s) without HEARTBEAT it logs takeoff -> link_lost; meanwhile
    the autopilot, which the relay still hears, goes on with its take-off by itself
    (armed, climbing, AUTO.TAKEOFF then AUTO.LOITER: NAV_DLL_ACT 0, no data-link
    failsafe). The link back: the agent holds it (link_lost -> hold, AUTO.LOITER).
    Then SIGTERM: airborne, so the agent leaves it in the autopilot's position hold."""
    relay = UdpRelay(world, 2)
    a = AgentProc(world, 2, mavlink=f"udpin:127.0.0.1:{relay.agent_port}")
    try:
        row = _take_off_and_climb(a, 2)
        assert row["state"] == "takeoff" and row["mode"] == "AUTO.TAKEOFF"
        relay.cut = True
        t_cut = relay.vehicle_time_s()
        a.wait_log("vehicle 2 lifecycle: takeoff -> link_lost (link_lost)", 20)
        t_lost = relay.vehicle_time_s()
        relay.cut = False
        a.wait_log("vehicle 2 lifecycle: link_lost -> hold (link_back)", 20)
        t_end = time.monotonic() + 20
        while relay.seen[-1][1] != PX4_AUTO_LOITER or relay.seen[-1][4]:
            assert time.monotonic() < t_end, relay.seen[-1]
            time.sleep(0.1)
        text = a.terminate()
    finally:
        a.close()
        relay.close()
    # silent for its link timeout (3 s of the real-time vehicle's clock), not much more
    assert 3.0 - 0.3 <= t_lost - t_cut < 3.0 + 2.0, (t_cut, t_lost)
    during = [s for s in relay.seen if s[4]]
    assert during and all(armed for _, _, armed, _, _ in during)        # its own take-off
    assert {mode for _, mode, *_ in during} <= {PX4_AUTO_TAKEOFF, PX4_AUTO_LOITER}
    assert during[-1][3] > during[0][3]                                # still climbing
    assert "-> land (" not in text                                      # no landing asked
    assert a.p.returncode == 128 + signal.SIGTERM, text[-2000:]
    assert "vehicle 2: airborne: position hold (AUTO.LOITER)" in text.strip().splitlines()[-1]
    hb = _from_autopilot(a.tlog, 2, "HEARTBEAT")
    assert hb[-1].custom_mode == PX4_AUTO_LOITER
    assert hb[-1].base_mode & MAV_MODE_FLAG_SAFETY_ARMED


def test_auto_arm_without_neighbours_holds_at_the_start_point_with_the_reason(world):
    """--auto-arm: it takes off by itself; at its start point (4 m up, a short climb)
    it hears none of its initial neighbours (its only endpoint is dead) within
    mission.ready_timeout_s: it does not start the formation alone, it holds
    (the fault policy's reason, not 'neighbours_ready')."""
    dead = f"tcp/127.0.0.1:{ports.free_tcp_port()}"
    w = {**world, "common": world["common"] + [
        "--set", "mission.ready_timeout_s=2", "--set", "vehicles.2.start_enu_m=[0.0,-40.0,-26.0]"]}
    a = AgentProc(w, 3, zenoh=[dead], extra=["--auto-arm"])
    try:
        a.wait_log("ready -> hold (all_neighbours_lost)", 120)
        text = a.terminate()
    finally:
        a.close()
    assert f"Zenoh endpoint {dead} unreachable" in text
    assert "preflight -> arm (preflight_ok)" in text and "arm -> takeoff (armed)" in text
    assert "no neighbour of [1, 2] heard in 2 s: not starting the formation alone" in text
    assert "-> formation" not in text and "neighbours_ready" not in text
    assert a.p.returncode == 128 + signal.SIGTERM, text[-2000:]
    assert "vehicle 3: airborne: position hold (AUTO.LOITER)" in text.strip().splitlines()[-1]


def test_agent_holds_an_airborne_arducopter_in_guided_on_sigterm(ap_world):
    """ArduCopter: the hold without a pilot is GUIDED with a position target (its
    LOITER would follow the idle throttle stick down); the agent's exit uses it."""
    a = AgentProc(ap_world, 1)
    try:
        _take_off_and_climb(a, 1)
        text = a.terminate()
    finally:
        a.close()
    assert a.p.returncode == 128 + signal.SIGTERM, text[-2000:]
    assert "vehicle 1: airborne: position hold (GUIDED)" in text.strip().splitlines()[-1]
    hb = _from_autopilot(a.tlog, 1, "HEARTBEAT")
    assert hb[-1].custom_mode == ARDUCOPTER_GUIDED and hb[-1].base_mode & MAV_MODE_FLAG_SAFETY_ARMED
