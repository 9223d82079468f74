"""`swarmctl fleet` as a process: many vehicles' agents in one process with one batched
control step, against a `sitl-bridge` process (MAVLink UDP, Zenoh TCP on 127.0.0.1).

a mixed deployment, vehicles 1-2 in one fleet process (their formation steps batched)
and vehicle 3 as a `swarmctl agent` process on the same bus, reaches the formation's
d_ij (40 m), measured from the autopilots' own positions in the MAVLink logs: both
speak the same bus. (A fleet of all three is the same code with one block more; it is
left out to keep the suite's time: each flight is a separate lockstep world.)
"""
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from swarmctl import frames, ports

pytestmark = [pytest.mark.integration, pytest.mark.slow]
ORIGIN = (47.397742, 8.545594, 488.0)
CFG = "configs/paper-6dof.yaml"
COMMON = ["--set", "obstacles=[]"]
# seconds of formation: the paper's triangle without obstacles is within 0.5 m of d_ij
# after 12 s, 0.12 m after 20 s and 0.015 m after 30 s (in process), against the 0.5 m
# checked here
DURATION = "25"
# the lockstep bridge sends HEARTBEAT once a second of *vehicle* time: a loaded host that
# slows the world below 1/3 real time must not make 3 wall seconds without one a lost link
LINK_TIMEOUT = ["--link-timeout", "60"]


def _accepts(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        return True
    except OSError:
        return False


def _final_positions(tlog):
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog))
    last = None
    while (msg := m.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        last = msg
    return frames.lla_to_enu(last.lat * 1e-7, last.lon * 1e-7, last.alt * 1e-3, ORIGIN)


@pytest.mark.parametrize("fleet_ids", [(1, 2)])
def test_fleet_process_flies_the_formation_alone_or_beside_an_agent(tmp_path, fleet_ids):
    udp, udp_local = ports.free_udp_block(3), ports.free_udp_block(3)
    zenoh_port = ports.free_tcp_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", CFG, "--lockstep", "--udp-base", str(udp),
         "--udp-local-base", str(udp_local), "--no-tcp", *COMMON],
        stdout=subprocess.DEVNULL, stderr=open(tmp_path / "bridge.log", "w"), env=env)
    procs = []
    try:
        t_end = time.monotonic() + 120      # the autopilots up before their agents start
        while "serving 3 vehicles" not in (tmp_path / "bridge.log").read_text():
            assert bridge.poll() is None and time.monotonic() < t_end
            time.sleep(0.1)
        ids = ",".join(str(i) for i in fleet_ids)
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "swarmctl.cli.main", "fleet", "--config", CFG,
             "--vehicles", ids, "--mavlink-base", f"udpin:127.0.0.1:{{id+{udp - 1}}}",
             "--listen", f"tcp/127.0.0.1:{zenoh_port}", "--allow-param-set", "--auto-arm",
             "--duration", DURATION, "--tlog-dir", str(tmp_path), *LINK_TIMEOUT, *COMMON],
            stdout=subprocess.DEVNULL, stderr=open(tmp_path / "fleet.log", "w"), env=env))
        # the agent is a Zenoh client of the fleet's session (no --listen): it needs the
        # endpoint up when it starts (docs/deploy.md: start the router first)
        t_end = time.monotonic() + 120
        while not _accepts(zenoh_port):
            assert procs[0].poll() is None and time.monotonic() < t_end, "fleet not listening"
            time.sleep(0.1)
        for vid in sorted({1, 2, 3} - set(fleet_ids)):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "swarmctl.cli.main", "agent", "--config", CFG,
                 "--vehicle", str(vid), "--mavlink", f"udpin:127.0.0.1:{udp + vid - 1}",
                 "--zenoh", f"tcp/127.0.0.1:{zenoh_port}", "--allow-param-set", "--auto-arm",
                 "--duration", DURATION, "--tlog", str(tmp_path / f"vehicle{vid}.tlog"),
                 *LINK_TIMEOUT, *COMMON],
                stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"agent{vid}.log", "w"),
                env=env))
        deadline = time.monotonic() + 500
        for p in procs:
            p.wait(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        for p in procs + [bridge]:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs + [bridge]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    logs = {f.name: f.read_text()[-2000:] for f in tmp_path.glob("*.log")}
    assert [p.returncode for p in procs] == [0] * len(procs), logs
    text = "".join(f.read_text() for f in tmp_path.glob("*.log") if f.name != "bridge.log")
    assert f"fleet: {len(fleet_ids)} vehicles" in text, logs
    for vid in (1, 2, 3):
        assert f"vehicle {vid} formation: controller engaged" in text, logs
    for fault in ("-> hold", "-> land", "-> link_lost", "invariant_breach", "Traceback"):
        assert fault not in text, (fault, logs)
    p = np.array([_final_positions(tmp_path / f"vehicle{vid}.tlog") for vid in (1, 2, 3)])
    i, j = np.triu_indices(3, 1)
    d = np.linalg.norm(p[i] - p[j], axis=1)
    assert np.all(np.abs(d - 40.0) < 0.5), d      # converged to d_ij, seen through MAVLink only
