"""Real autopilots for tests and benchmarks: N PX4 SIH or ArduCopter SITL instances
(``../shared/sitl``), one ``swarmctl agent`` process per vehicle, the operator CLI, and
the truth: each autopilot's own GLOBAL_POSITION_INT and HEARTBEAT, read on a second
MAVLink link of its own (PX4: the GCS link to UDP 14550; ArduCopter: TCP 5762 + 10 i),
never from the agents.

The SITLs bind fixed ports: one swarm of them at a time on a machine.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SITL_DIR = Path(os.environ.get("SWARMCTL_SITL_DIR", REPO.parent / "shared" / "sitl"))
EARTH_R_M = 6378137.0
MSG_GLOBAL_POSITION_INT = 33
CMD_SET_MESSAGE_INTERVAL = 511


def sitl_missing_reason() -> str | None:
    """Why the real autopilots cannot be flown here (None: they can)."""
    for name in ("swarm.sh", "px4-sih.tar.gz", "arducopter.tar.gz"):
        if not (SITL_DIR / name).exists():
            return f"no real autopilot SITL: {SITL_DIR / name} is absent"
    return None


@dataclass
class Sample:
    t_wall_s: float
    t_boot_s: float
    p_enu_m: tuple
    v_enu_mps: tuple
    rel_alt_m: float


@dataclass
class VehicleTruth:
    samples: list = field(default_factory=list)
    armed: bool = False
    custom_mode: int = 0
    addr: tuple | None = None


class Truth:
    """Each autopilot's GLOBAL_POSITION_INT (20 Hz, asked for with SET_MESSAGE_INTERVAL)
    and HEARTBEAT, projected to ENU metres around the swarm origin, on a thread."""

    def __init__(self, flavour: str, n: int, origin_lla: tuple, rate_hz: float = 20.0,
                 tcp_base: int | None = None):
        self.flavour, self.n = flavour, n
        # PX4: the GCS link (UDP 14550); else TCP tcp_base + 10 i (ArduCopter: 5762)
        self.tcp_base = tcp_base if tcp_base is not None else (None if flavour == "px4" else 5762)
        self.lat0, self.lon0, self.alt0 = origin_lla
        self.interval_us = int(1e6 / rate_hz)
        self.vehicles = {i + 1: VehicleTruth() for i in range(n)}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> "Truth":
        if self.tcp_base is None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", 14550))
            sock.settimeout(0.2)
            self._threads.append(threading.Thread(target=self._udp, args=(sock,), daemon=True))
        else:
            for i in range(self.n):
                self._threads.append(threading.Thread(target=self._tcp,
                                                      args=(self.tcp_base + 10 * i,),
                                                      daemon=True))
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)

    # --- readers --------------------------------------------------------------------------
    def _ask_stream(self, parser, send) -> None:
        msg = parser.command_long_encode(0, 0, CMD_SET_MESSAGE_INTERVAL, 0,
                                         MSG_GLOBAL_POSITION_INT, self.interval_us, 0, 0, 0, 0, 0)
        send(msg.pack(parser))

    def _udp(self, sock) -> None:
        parsers, asked = {}, {}
        while not self._stop.is_set():
            try:
                data, addr = sock.recvfrom(4096)
            except socket.timeout:
                continue
            parser = parsers.setdefault(addr, mavlink.MAVLink(None, srcSystem=254,
                                                              srcComponent=190))
            if time.monotonic() - asked.get(addr, -10.0) > 5.0:
                asked[addr] = time.monotonic()
                self._ask_stream(parser, lambda b, a=addr: sock.sendto(b, a))
            self._feed(parser, data)
        sock.close()

    def _tcp(self, port: int) -> None:
        parser = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
        sock = None
        asked = -10.0
        while not self._stop.is_set():
            if sock is None:
                try:
                    sock = socket.create_connection(("127.0.0.1", port), timeout=0.5)
                    sock.settimeout(0.2)
                except OSError:
                    time.sleep(0.5)
                    continue
            if time.monotonic() - asked > 5.0:
                asked = time.monotonic()
                try:
                    self._ask_stream(parser, sock.sendall)
                except OSError:
                    sock = None
                    continue
            try:
                data = sock.recv(8192)
            except socket.timeout:
                continue
            except OSError:
                sock = None
                continue
            if not data:
                sock = None
                continue
            self._feed(parser, data)
        if sock is not None:
            sock.close()

    def _feed(self, parser, data: bytes) -> None:
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:       # a corrupt frame: the next one resynchronises
            return
        now = time.time()
        for m in msgs:
            vt = self.vehicles.get(m.get_srcSystem())
            if vt is None or m.get_srcComponent() != 1:
                continue
            kind = m.get_type()
            if kind == "GLOBAL_POSITION_INT":
                if m.lat == 0 and m.lon == 0:
                    continue
                lat, lon = math.radians(m.lat * 1e-7), math.radians(m.lon * 1e-7)
                n_m = (lat - math.radians(self.lat0)) * EARTH_R_M
                e_m = (lon - math.radians(self.lon0)) * EARTH_R_M * math.cos(math.radians(self.lat0))
                s = Sample(now, m.time_boot_ms / 1000.0, (e_m, n_m, m.alt * 1e-3 - self.alt0),
                           (m.vy / 100.0, m.vx / 100.0, -m.vz / 100.0), m.relative_alt * 1e-3)
                with self._lock:
                    vt.samples.append(s)
            elif kind == "HEARTBEAT":
                vt.armed = bool(m.base_mode & 128)
                vt.custom_mode = m.custom_mode

    # --- queries --------------------------------------------------------------------------
    def latest(self, vid: int) -> Sample | None:
        with self._lock:
            s = self.vehicles[vid].samples
            return s[-1] if s else None

    def since(self, vid: int, t_wall_s: float) -> list:
        with self._lock:
            return [s for s in self.vehicles[vid].samples if s.t_wall_s >= t_wall_s]

    def positions(self) -> dict | None:
        out = {}
        for vid in self.vehicles:
            s = self.latest(vid)
            if s is None or time.time() - s.t_wall_s > 1.0:
                return None
            out[vid] = s.p_enu_m
        return out

    def pair_distances(self) -> dict | None:
        p = self.positions()
        if p is None:
            return None
        ids = sorted(p)
        return {(a, b): math.dist(p[a], p[b]) for k, a in enumerate(ids) for b in ids[k + 1:]}


class Swarm:
    """N real autopilots started and stopped by ``swarm.sh`` (or, with ``bridge_config``,
    the built-in bridge emulating them in real time on the same offboard ports), one agent
    process per vehicle, and the truth beside them."""

    def __init__(self, flavour: str, workdir: Path, config_path: Path, homes_en_m: list,
                 origin_lla: tuple, home_alt_m: float, speed: float = 1.0,
                 extra_parm: str | None = None, bridge_config: Path | None = None):
        self.flavour, self.workdir, self.config_path = flavour, Path(workdir), Path(config_path)
        self.homes_en_m, self.origin_lla, self.home_alt_m = homes_en_m, origin_lla, home_alt_m
        self.speed, self.extra_parm = speed, extra_parm
        self.bridge_config = bridge_config
        self.n = len(homes_en_m)
        self.agents: dict[int, subprocess.Popen] = {}
        self.zenoh_ports: dict[int, int] = {}
        self.truth = Truth(flavour, self.n, origin_lla,
                           tcp_base=5760 if bridge_config is not None else None)
        self._logs: dict[int, object] = {}
        self._bridge: subprocess.Popen | None = None

    # --- lifecycle ------------------------------------------------------------------------
    def fixed_ports_busy(self) -> list:
        """The fixed ports of this flavour's SITL that something already holds (another
        swarm of real autopilots on this machine)."""
        if self.flavour == "px4":
            udp = [14550] + [18570 + i for i in range(self.n)] + [14580 + i for i in range(self.n)]
            tcp = []
        else:
            udp = [14550 + i for i in range(self.n)]
            tcp = [5760 + 10 * i for i in range(self.n)]
        busy = []
        for kind, ports in ((socket.SOCK_DGRAM, udp), (socket.SOCK_STREAM, tcp)):
            for port in ports:
                with socket.socket(socket.AF_INET, kind) as s:
                    try:
                        s.bind(("0.0.0.0", port))
                    except OSError:
                        busy.append(port)
        return busy

    def start_autopilots(self) -> None:
        if self.bridge_config is not None:
            self.workdir.mkdir(parents=True, exist_ok=True)
            self._bridge_log = open(self.workdir / "bridge.log", "w")
            self._bridge = subprocess.Popen(
                [sys.executable, "-m", "sitl_bridge.cli", str(self.bridge_config)],
                stdout=self._bridge_log, stderr=subprocess.STDOUT, cwd=self.workdir,
                start_new_session=True)
            self.truth.start()
            return
        busy = self.fixed_ports_busy()
        if busy:
            raise RuntimeError(f"ports {busy} are taken: another swarm of real autopilots runs "
                               f"on this machine (one at a time)")
        self.workdir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        if self.extra_parm:
            parm = self.workdir / "extra.parm"
            parm.write_text(self.extra_parm)
            env["EXTRA_PARM"] = str(parm)
        homes = " ".join(f"{e:g},{n:g}" for e, n in self.homes_en_m)
        lat, lon, _ = self.origin_lla
        # the instances inherit swarm.sh's stdout: a file, not a pipe that would never close
        with open(self.workdir / "swarm.out", "w") as out:
            subprocess.run(["bash", str(SITL_DIR / "swarm.sh"), self.flavour, str(self.workdir),
                            f"{lat},{lon},{self.home_alt_m}", homes, f"{self.speed:g}"],
                           check=True, env=env, stdout=out, stderr=subprocess.STDOUT,
                           stdin=subprocess.DEVNULL, timeout=120)
        self.truth.start()

    def mavlink_url(self, vid: int) -> str:
        i = vid - 1
        return (f"udpin:0.0.0.0:{14540 + i}" if self.flavour == "px4" or self.bridge_config
                else f"udpin:127.0.0.1:{14550 + i}")

    def start_agents(self, extra_args: tuple = ()) -> None:
        from swarmctl.ports import free_tcp_port
        for vid in range(1, self.n + 1):
            self.zenoh_ports[vid] = free_tcp_port()
        for vid in range(1, self.n + 1):
            self.start_agent(vid, extra_args)

    def start_agent(self, vid: int, extra_args: tuple = (), again: bool = False) -> None:
        """The agent process of vehicle ``vid`` (vehicles other than 1 connect to vehicle
        1's Zenoh endpoint). ``again``: a new agent after its first one ended, on a new
        endpoint of its own, its log appended to the first one's (the MAVLink log of
        the first run is kept beside: ``vehicle<id>-again.tlog``)."""
        from swarmctl.ports import free_tcp_port
        if again:
            self.zenoh_ports[vid] = free_tcp_port()
            self._logs[vid].close()
        tlog = self.workdir / f"vehicle{vid}{'-again' if again else ''}.tlog"
        args = [sys.executable, "-m", "swarmctl.cli.main", "agent", "--config",
                str(self.config_path), "--vehicle", str(vid), "--mavlink",
                self.mavlink_url(vid), "--listen", f"tcp/127.0.0.1:{self.zenoh_ports[vid]}",
                "--auto-arm", "--allow-param-set", "--tlog", str(tlog), *extra_args]
        if vid != 1:
            args += ["--zenoh", f"tcp/127.0.0.1:{self.zenoh_ports[1]}"]
        log = open(self.agent_log_path(vid), "a" if again else "w")
        self._logs[vid] = log
        self.agents[vid] = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                            cwd=self.workdir, start_new_session=True)

    def agent_log_path(self, vid: int) -> Path:
        return self.workdir / f"agent{vid}.log"

    def agent_log(self, vid: int) -> str:
        return self.agent_log_path(vid).read_text(errors="replace")

    def stop(self) -> None:
        for p in self.agents.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for p in self.agents.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
        for log in self._logs.values():
            log.close()
        self.truth.stop()
        if self._bridge is not None:
            self._bridge.send_signal(signal.SIGINT)
            try:
                self._bridge.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self._bridge.kill()
            self._bridge_log.close()
            return
        subprocess.run(["bash", str(SITL_DIR / "swarm.sh"), "stop", str(self.workdir)],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=30)
        # swarm.sh stops by pid file; a PX4 instance may leave children holding its ports
        time.sleep(1.0)
        subprocess.run(["pkill", "-f", str(self.workdir)], capture_output=True)

    # --- the operator ---------------------------------------------------------------------
    def operator(self, *args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
        """``swarmctl ARGS --config CFG --zenoh <vehicle 1's endpoint>``."""
        cmd = [sys.executable, "-m", "swarmctl.cli.main", *args, "--config",
               str(self.config_path), "--zenoh", f"tcp/127.0.0.1:{self.zenoh_ports[1]}"]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                              cwd=self.workdir)

    # --- waiting --------------------------------------------------------------------------
    def wait(self, what: str, cond, timeout_s: float, poll_s: float = 0.5):
        """Wait (bounded, wall time) until ``cond()`` is truthy; returns its value."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = cond()
            if got:
                return got
            dead = [v for v, p in self.agents.items() if p.poll() is not None]
            if dead:
                raise AssertionError(f"agent(s) {dead} exited while waiting for {what}:\n"
                                     + "\n".join(self.agent_log(v)[-3000:] for v in dead))
            time.sleep(poll_s)
        raise TimeoutError(f"{what}: not within {timeout_s:g} s; pairs {self.truth.pair_distances()}"
                           + "".join(f"\n--- agent {v}\n{self.agent_log(v)[-1500:]}"
                                     for v in self.agents))

    def wait_log(self, vid: int, pattern: str, timeout_s: float, after: int = 0) -> re.Match:
        """The first match of ``pattern`` in agent ``vid``'s log after offset ``after``."""
        rx = re.compile(pattern)
        return self.wait(f"agent {vid}: /{pattern}/",
                         lambda: rx.search(self.agent_log(vid), after), timeout_s)

    def log_size(self, vid: int) -> int:
        return len(self.agent_log(vid))


def obstacle_t0_s(log_text: str, oid: str) -> float:
    """The vehicle time an agent's operator obstacle path starts at (its command reply)."""
    m = re.search(rf"obstacle {re.escape(oid)} (?:added|moved) at .*? from vehicle time "
                  r"([0-9.]+) s", log_text)
    if m is None:
        raise AssertionError(f"no obstacle {oid} in the agent's log")
    return float(m.group(1))


def closest_approach(samples: list, t0_s: float, start_enu_m, v_enu_mps) -> tuple:
    """(closest distance m, vehicle time s) between a vehicle's true positions and a
    constant-velocity obstacle whose path starts at vehicle time ``t0_s``."""
    best = (math.inf, math.nan)
    for s in samples:
        dt = s.t_boot_s - t0_s
        if dt < 0.0:
            continue
        o = [start_enu_m[k] + v_enu_mps[k] * dt for k in range(3)]
        d = math.dist(o, s.p_enu_m)
        if d < best[0]:
            best = (d, s.t_boot_s)
    return best


def unpacked_copy(flavour: str, dest: Path) -> None:
    """Unpack an autopilot next to ``dest`` (swarm.sh does it too when it is absent)."""
    name = "px4-sih.tar.gz" if flavour == "px4" else "arducopter.tar.gz"
    dest.mkdir(parents=True, exist_ok=True)
    shutil.unpack_archive(str(SITL_DIR / name), str(dest))
