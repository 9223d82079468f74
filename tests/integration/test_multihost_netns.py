"""A multi-host swarm rehearsed on one machine: every host is a Linux network
namespace, joined by veth pairs to one Ethernet bridge (a LAN), each with its
own addresses, loopback and Zenoh router (docs/deploy.md, "Rehearse it on one
machine").

    sim  10.77.0.1   sitl-bridge: the three autopilots, MAVLink TCP 5760/5770/5780
    a    10.77.0.11  router A + agents 1 and 2 (MAVLink to the sim host across the LAN)
    b    10.77.0.12  router B (connects to A) + agent 3
    op   10.77.0.13  router OP (connects to A and B) + the operator CLI

The agents are Zenoh clients (no `--listen`) of their own host's router, so group
A and group B hear each other only router to router. As peers without listeners
(what `swarmctl agent` opened before), agents 1 and 2 on router A did not hear each
other and never reached the formation.

What it checks:
- the formation is reached across the routers: the operator's `formation set
  --distance 30` from the operator's host is accepted by all three agents (both
  groups) and every pair ends within 0.5 m of 30 m by the autopilots' own
  positions (GLOBAL_POSITION_INT in the agents' tlogs, at the same vehicle time);
- router B is killed (SIGKILL) mid-flight: agent 3 then hears nobody, and the
  documented fail-safe (mission.on_all_neighbours_lost: hold) puts its vehicle in
  the autopilot's position hold, where it stays still (its tlog: the
  AUTO.LOITER heartbeat, speed below 0.3 m/s);
- group A keeps formation: 1 and 2 stay in formation, hearing each other, and
  their distance stays within 0.5 m of d_ij = 30 m for 12 s of vehicle time
  after the kill; no pair ever comes closer than delta;
- the operator on its own host still reaches group A through router A: a new
  `swarmctl status` there lists 1 and 2 in formation, and not 3.

Needs root and `ip netns` (CI runs as root); skipped with the reason otherwise.
Lockstep bridge (the pace is the slowest agent's, whatever the machine's load),
bounded in wall time; namespaces carry this process's pid and are removed with
every process in them, whatever happens.
"""
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from swarmctl import frames

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
CFG = "configs/paper-6dof.yaml"
ORIGIN = (47.397742, 8.545594, 488.0)
SWARMCTL = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
ADDR = {"sim": "10.77.0.1", "a": "10.77.0.11", "b": "10.77.0.12", "op": "10.77.0.13"}
ZPORT = 7447
D_NEW_M = 30.0          # the operator's new d_ij
TOL_M = 0.5
AFTER_KILL_S = 12.0     # vehicle time group A is watched after router B is gone
LOITER = (4 << 16) | (3 << 24)   # PX4 custom_mode of AUTO.LOITER (main mode 4, sub mode 3)


def _ip(*args, check=True):
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if check and r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r


class Lan:
    """Namespaces ``swmh<pid>-<host>`` on a bridge in a hub namespace, torn down
    with every process in them (first the ones started here, then any left)."""

    def __init__(self, hosts):
        tag = f"swmh{os.getpid()}"
        self.hub = f"{tag}-hub"
        self.ns = {h: f"{tag}-{h}" for h in hosts}
        self.procs: list[subprocess.Popen] = []

    def up(self):
        _ip("netns", "add", self.hub)
        _ip("-n", self.hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.hub, "link", "set", "br0", "up")
        for k, (host, ns) in enumerate(self.ns.items()):
            _ip("netns", "add", ns)
            _ip("-n", self.hub, "link", "add", f"v{k}", "type", "veth", "peer", "name", "eth0",
                "netns", ns)
            _ip("-n", self.hub, "link", "set", f"v{k}", "master", "br0", "up")
            _ip("-n", ns, "addr", "add", f"{ADDR[host]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")

    def start(self, host, args, log: Path, stdout: Path | None = None):
        p = subprocess.Popen(["ip", "netns", "exec", self.ns[host], *args],
                             stdout=open(stdout, "w") if stdout else subprocess.DEVNULL,
                             stderr=open(log, "w"), cwd=REPO,
                             env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.procs.append(p)
        return p

    def run(self, host, args, timeout_s=40.0):
        return subprocess.run(["ip", "netns", "exec", self.ns[host], *args], capture_output=True,
                              text=True, timeout=timeout_s, cwd=REPO)

    def down(self):
        for p in reversed(self.procs):          # agents first (they leave a safe state)
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        for ns in [*self.ns.values(), self.hub]:
            left = _ip("netns", "pids", ns, check=False).stdout.split()
            for pid in left:                    # started in our namespace, so ours
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _ip("netns", "del", ns, check=False)


@pytest.fixture
def lan():
    if os.geteuid() != 0:
        pytest.skip("needs root: network namespaces (ip netns add) are created for each host")
    if shutil.which("ip") is None:
        pytest.skip("needs iproute2's `ip` for network namespaces")
    net = Lan(["sim", "a", "b", "op"])
    try:
        net.up()
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        net.down()
        pytest.skip(f"network namespaces unavailable here: {exc}")
    try:
        yield net
    finally:
        net.down()


def _tlog(path: Path, vid: int):
    """({time_boot_ms: ENU position}, [(time_boot_ms of the next position, custom_mode)])
    of what autopilot ``vid`` sent (the heartbeat's mode dated by the position that follows)."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(path))
    pos, modes, mode = {}, [], None
    while (msg := m.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT"])) is not None:
        if msg.get_srcSystem() != vid:
            continue
        if msg.get_type() == "HEARTBEAT":
            mode = msg.custom_mode
        else:
            pos[msg.time_boot_ms] = np.array(frames.lla_to_enu(
                msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, ORIGIN))
            modes.append((msg.time_boot_ms, mode))
    return pos, modes


def _wait(pred, timeout_s, what, logs):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if (got := pred()):
            return got
        time.sleep(0.5)
    raise AssertionError(f"{what}: not in {timeout_s:g} s\n"
                         + "\n".join(f"--- {p.name}\n{p.read_text()[-1200:]}" for p in logs))


def _frames(path: Path) -> list[dict]:
    """The operator's `swarmctl watch --json` frames so far: {vehicle id: status}."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append({v["vehicle"]: v for v in json.loads(line)["vehicles"]})
        except (ValueError, KeyError):
            pass                                # a line still being written
    return out


def _pairs_at(st, d_m, tol_m):
    return all(st.get(v, {}).get("position_enu_m") and st[v]["speed_mps"] is not None
               and st[v]["speed_mps"] < 0.2 for v in (1, 2, 3)) and all(
        abs(math.dist(st[a]["position_enu_m"], st[b]["position_enu_m"]) - d_m) < tol_m
        for a, b in ((1, 2), (1, 3), (2, 3)))


def _warm_kernels():
    """One step of an agent's controller here first: its numba kernels are compiled and
    cached on disk (cache=True) before the agents load them. Compiled by three agent
    processes at once on engagement instead (a fresh clone, or kernels just edited), the
    first step took tens of seconds of a loaded machine, long enough for the autopilots'
    offboard-loss failsafe."""
    from swarmctl import config
    from swarmctl.agent.controller import AgentController, HeardNeighbour
    cfg = config.load(CFG, overrides=["obstacles=[]"])
    AgentController(cfg, 1).step(np.array([-40.0, -30.0, -26.0]), np.zeros(3), [HeardNeighbour(
        2, np.array([-15.0, -40.0, -25.0]), np.zeros(3), np.zeros(3))], [], 0.02,
        floor_z_m=-28.0)


def test_two_groups_on_two_routers_then_router_b_dies(lan, tmp_path):
    _warm_kernels()
    swarm = f"mh{os.getpid()}"
    common = ["--set", "obstacles=[]", "--set", f"swarm.name={swarm}",
              "--set", "mission.on_all_neighbours_lost=hold",
              # 1 s of vehicle time before a silent neighbour expires (0.5 s by default): in
              # lockstep a starved agent on a loaded machine stops vehicle time for others
              # only 0.1 s of wall time per frame, so 0.5 s can pass in a stall of 2.5 s
              "--set", "bus.neighbour_timeout_s=1.0",
              # start points 4-5 m above the ground: a short climb
              "--set", "vehicles.0.start_enu_m=[-40.0,-30.0,-26.0]",
              "--set", "vehicles.1.start_enu_m=[-15.0,-40.0,-25.0]",
              "--set", "vehicles.2.start_enu_m=[0.0,-40.0,-26.0]"]
    router = {h: f"tcp/{ADDR[h]}:{ZPORT}" for h in ("a", "b", "op")}
    py_router = [sys.executable, "-m", "swarmctl.bus.session"]
    lan.start("a", [*py_router, "--listen", router["a"]], tmp_path / "router-a.log")
    rb = lan.start("b", [*py_router, "--listen", router["b"], "--connect", router["a"]],
                   tmp_path / "router-b.log")
    lan.start("op", [*py_router, "--listen", router["op"], "--connect", router["a"],
                     "--connect", router["b"]], tmp_path / "router-op.log")
    for h in ("a", "b", "op"):                  # the agents (Zenoh clients) need their router up
        _wait(lambda: lan.run(h, ["bash", "-c", f"exec 3<>/dev/tcp/{ADDR[h]}/{ZPORT}"],
                              timeout_s=5).returncode == 0, 60, f"router {h}", logs=[])
    lan.start("sim", [sys.executable, "-m", "sitl_bridge.cli", CFG, "--lockstep",
                      "--host", ADDR["sim"], "--no-udp", "--status-every", "1", *common],
              tmp_path / "bridge.log")
    # stepping (its first frame compiles its kernels when their cache is cold: a minute of a
    # loaded machine, during which agents would give up waiting for a HEARTBEAT)
    _wait(lambda: any(int(n) >= 10 for n in re.findall(r"frames=(\d+)", (
        tmp_path / "bridge.log").read_text())), 150, "the bridge stepping", [tmp_path / "bridge.log"])
    group = {1: "a", 2: "a", 3: "b"}
    for vid, host in group.items():
        lan.start(host, SWARMCTL + [
            "agent", "--config", CFG, "--vehicle", str(vid),
            "--mavlink", f"tcp:{ADDR['sim']}:{5760 + 10 * (vid - 1)}", "--zenoh", router[host],
            "--allow-param-set", "--auto-arm", "--tlog", str(tmp_path / f"v{vid}.tlog"),
            # HEARTBEATs come at 1 Hz of vehicle time: a lockstep bridge slowed below 1/3 of
            # real time by a loaded machine spaces them more than the 3 wall seconds after
            # which the agent counts its autopilot link lost (and holds)
            "--link-timeout", "15", *common],
            tmp_path / f"agent{vid}.log")
    # the operator's view, from its own host through its router: one JSON frame a second
    watch = tmp_path / "watch.jsonl"
    lan.start("op", SWARMCTL + ["watch", "--json", "--interval", "1", "--duration", "400",
                                "--timeout", "120", "--swarm", swarm, "--zenoh", router["op"]],
              tmp_path / "watch.log", stdout=watch)
    logs = sorted(tmp_path.glob("*.log"))

    def last(pred):
        frames_ = _frames(watch)
        return frames_[-1] if frames_ and pred(frames_[-1]) else None

    def op(*args):
        return lan.run("op", SWARMCTL + [*args, "--swarm", swarm, "--zenoh", router["op"]])

    _wait(lambda: last(lambda st: all(st.get(v, {}).get("state") == "formation"
                                      for v in (1, 2, 3))), 150, "three agents in formation", logs)
    # both groups accept. The CLI addresses the vehicles whose status it heard within its
    # discovery (0.8 s of quiet): with vehicle time slowed by a loaded machine, statuses
    # (2 Hz of vehicle time) can be further apart, so a vehicle not addressed is asked again
    accepted = set()
    for _ in range(3):
        r = op("formation", "set", "--distance", f"{D_NEW_M:g}", "--duration", "4")
        assert r.returncode == 0, r.stdout + r.stderr
        accepted |= {v for v in (1, 2, 3) if f"vehicle {v}: formation_set: accepted" in r.stdout}
        if accepted == {1, 2, 3}:
            break
    assert accepted == {1, 2, 3}, r.stdout
    before = _wait(lambda: last(lambda st: _pairs_at(st, D_NEW_M, 0.15)), 120,
                   f"every pair at {D_NEW_M:g} m, at rest", logs)

    rb.send_signal(signal.SIGKILL)              # router B dies mid-flight
    rb.wait(timeout=5)
    t_kill = max(st["t_s"] for st in before.values())
    after = _wait(lambda: last(lambda st: all(st[v]["state"] == "formation" and st[v]["t_s"] >
                                              t_kill + AFTER_KILL_S for v in (1, 2))), 120,
                  "group A flying on after router B died", logs)
    assert after[3]["t_s"] < t_kill + 3.0, after[3]          # B's statuses stopped arriving
    assert after[1]["neighbours_heard"] == 1 and after[2]["neighbours_heard"] == 1, after
    r = op("status", "--json")                  # a new operator session reaches group A only
    assert r.returncode == 0, r.stdout + r.stderr
    seen = {row["vehicle"]: row["state"] for row in map(json.loads, r.stdout.splitlines())}
    assert seen == {1: "formation", 2: "formation"}, seen
    lan.down()                                   # agents stop: tlogs complete

    # the autopilots' truth
    agent3 = (tmp_path / "agent3.log").read_text()
    assert "vehicle 3 lifecycle: formation -> hold (all_neighbours_lost)" in agent3, agent3[-2000:]
    truth = {v: _tlog(tmp_path / f"v{v}.tlog", v) for v in (1, 2, 3)}
    pos = {v: truth[v][0] for v in (1, 2, 3)}
    common_t = sorted(set(pos[1]) & set(pos[2]) & set(pos[3]))
    kill_ms = t_kill * 1e3
    pre = [t for t in common_t if t <= kill_ms][-50:]
    assert len(pre) == 50
    for t in pre:                                # the formation set reached both groups
        for a, b in ((1, 2), (1, 3), (2, 3)):
            assert abs(np.linalg.norm(pos[a][t] - pos[b][t]) - D_NEW_M) < TOL_M, (t, a, b)
    post12 = [t for t in sorted(set(pos[1]) & set(pos[2]))
              if kill_ms < t <= kill_ms + AFTER_KILL_S * 1e3]
    assert len(post12) > AFTER_KILL_S * 10, len(post12)     # GLOBAL_POSITION_INT at >= 10 Hz
    d12 = [float(np.linalg.norm(pos[1][t] - pos[2][t])) for t in post12]
    assert max(abs(d - D_NEW_M) for d in d12) < TOL_M, (min(d12), max(d12))
    all_pairs = [float(np.linalg.norm(pos[a][t] - pos[b][t]))
                 for t in common_t for a, b in ((1, 2), (1, 3), (2, 3))]
    assert min(all_pairs) > 5.0                  # delta, never crossed
    # vehicle 3: in the autopilot's position hold soon after the kill, and still. "Soon" in
    # vehicle time: the neighbour timeout and the hold run on the agent's clock while the
    # lockstep world may run several times faster than the wall (t_kill, a status time,
    # is itself up to half a wall second old)
    modes = [(t, m) for t, m in truth[3][1] if t > kill_ms]
    t_hold = next((t for t, m in modes if m == LOITER), None)
    assert t_hold is not None and t_hold < kill_ms + 20_000, (t_hold, kill_ms)
    held = [(t, m) for t, m in modes if t >= t_hold + 1000]
    assert held and {m for _, m in held} == {LOITER}, {m for _, m in held}
    ts = [t for t, _ in held if t in pos[3]]
    v3 = [np.linalg.norm(pos[3][t1] - pos[3][t0]) / ((t1 - t0) * 1e-3)
          for t0, t1 in zip(ts[::10], ts[10::10])]
    assert v3 and max(v3) < 0.3, v3
