"""Three agents as three OS processes and the bridge as a fourth, talking only
over Zenoh TCP and MAVLink UDP on 127.0.0.1 (what a companion-computer
deployment looks like, with the bridge standing in for the autopilots)."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from swarmctl import frames, ports

pytestmark = [pytest.mark.integration, pytest.mark.slow]
ORIGIN = (47.397742, 8.545594, 488.0)
# seconds of formation: the paper's triangle without obstacles is within 0.5 m of d_ij
# after 12 s, 0.12 m after 20 s and 0.015 m after 30 s (in process), against the 0.5 m
# checked here
FORMATION_S = "25"


def _free_tcp():
    return ports.free_tcp_port()


def _final_positions(tlog):
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog))
    last = None
    while True:
        msg = m.recv_match(type="GLOBAL_POSITION_INT")
        if msg is None:
            break
        last = msg
    return frames.lla_to_enu(last.lat * 1e-7, last.lon * 1e-7, last.alt * 1e-3, ORIGIN)


def test_three_agent_processes_and_a_bridge_process_fly_the_formation(tmp_path):
    udp = ports.free_udp_block(3)
    udp_local = ports.free_udp_block(3)
    zenoh_ports = [_free_tcp() for _ in range(3)]
    cfg = "configs/paper-6dof.yaml"
    common = ["--set", "obstacles=[]"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sitl_bridge.cli", cfg, "--lockstep", "--udp-base", str(udp),
         "--udp-local-base", str(udp_local), "--no-tcp", *common],
        stdout=subprocess.DEVNULL, stderr=open(tmp_path / "bridge.log", "w"), env=env)
    agents = []
    try:
        for k, vid in enumerate((1, 2, 3)):
            connect = [] if k == 0 else ["--zenoh", f"tcp/127.0.0.1:{zenoh_ports[0]}"]
            agents.append(subprocess.Popen(
                [sys.executable, "-m", "swarmctl.cli.main", "agent", "--config", cfg,
                 "--vehicle", str(vid), "--mavlink", f"udpin:127.0.0.1:{udp + k}",
                 "--listen", f"tcp/127.0.0.1:{zenoh_ports[k]}", *connect, "--allow-param-set",
                 "--auto-arm",
                 "--duration", FORMATION_S, "--tlog", str(tmp_path / f"v{vid}.tlog"), *common],
                stdout=subprocess.DEVNULL, stderr=open(tmp_path / f"agent{vid}.log", "w"), env=env))
        deadline = time.monotonic() + 400
        for a in agents:
            a.wait(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        for p in agents + [bridge]:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in agents + [bridge]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    logs = {f.name: f.read_text()[-2000:] for f in tmp_path.glob("*.log")}
    assert [a.returncode for a in agents] == [0, 0, 0], logs
    for vid in (1, 2, 3):
        text = (tmp_path / f"agent{vid}.log").read_text()
        # each engaged with every neighbour ready (heard over Zenoh from the other
        # processes) and stayed in formation: no fault took it out
        assert f"vehicle {vid} lifecycle: ready -> formation (neighbours_ready)" in text, logs
        assert f"vehicle {vid} formation: controller engaged" in text, logs
        for fault in ("-> hold", "-> land", "-> link_lost", "invariant_breach", "Traceback"):
            assert fault not in text, (vid, fault, text[-2000:])
    p = np.array([_final_positions(tmp_path / f"v{vid}.tlog") for vid in (1, 2, 3)])
    i, j = np.triu_indices(3, 1)
    d = np.linalg.norm(p[i] - p[j], axis=1)
    assert np.all(np.abs(d - 40.0) < 0.5), d      # converged to d_ij, seen through MAVLink only
