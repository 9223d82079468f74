"""`sitl-bridge` input errors: one line ``sitl-bridge: error: ...``, exit 2 for bad
arguments, 1 for a port that cannot be bound; never a traceback, never a hang
(every subprocess is bounded by a timeout)."""
import socket
import subprocess
import sys
from pathlib import Path

import pytest

CONFIG = str(Path(__file__).resolve().parents[2] / "configs" / "paper.yaml")
TIMEOUT_S = 60


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "sitl_bridge.cli", CONFIG, *args],
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("sitl-bridge: error: ") and "Traceback" not in stderr, stderr
    return lines[0]


@pytest.mark.parametrize("args, says", [
    (["--speedup", "0"], "--speedup"),                 # was a ZeroDivisionError traceback
    (["--speedup", "-2"], "--speedup"),
    (["--speedup", "inf"], "not a finite number"),
    (["--frame-s", "-1", "--duration", "1"], "--frame-s"),   # was a hang, time running backwards
    (["--frame-s", "0"], "--frame-s"),
    (["--frame-s", "nan"], "not a finite number"),
    (["--duration", "-1"], "--duration"),
    (["--duration", "0"], "--duration"),
    (["--status-every", "0"], "--status-every"),
    (["--udp-base", "0"], "--udp-base"),
    (["--tcp-base", "70000"], "--tcp-base"),
    (["--no-tcp", "--udp-base", "65535"], "above 65535"),   # vehicle 3 would get port 65537
    (["--no-udp", "--tcp-base", "65530"], "above 65535"),   # vehicle 3: 65550
    (["--speedup", "2", "--lockstep"], "not allowed with"),
    (["--lockstep", "--lockstep-timeout", "0"], "--lockstep-timeout"),
    (["--lockstep", "--lockstep-timeout", "nan"], "not a finite number"),
    (["--lockstep", "--lockstep-timeout", "61"], "--lockstep-timeout"),
])
def test_bad_numbers_give_one_line_and_exit_2(args, says):
    # "--duration 1" first (a later --duration wins): a regression ends instead of serving
    links = [] if "above 65535" in says else ["--no-tcp", "--no-udp"]
    r = run_cli("--duration", "1", *links, *args)
    assert r.returncode == 2
    assert says in one_error_line(r.stderr)


def test_udp_port_in_use_gives_one_line_naming_vehicle_and_port():
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    try:
        r = run_cli("--udp-local-base", str(port), "--no-tcp", "--duration", "1")
    finally:
        busy.close()
    assert r.returncode == 1
    line = one_error_line(r.stderr)
    assert f"vehicle 1: cannot bind UDP 127.0.0.1:{port}" in line and "in use" in line


def test_tcp_port_in_use_gives_one_line_naming_vehicle_and_port():
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:   # vehicle 2 listens on base + 10: vehicle 1 binds, vehicle 2 fails, 1 is closed again
        r = run_cli("--tcp-base", str(port - 10), "--no-udp", "--duration", "1")
    finally:
        busy.close()
    assert r.returncode == 1
    line = one_error_line(r.stderr)
    assert f"vehicle 2: cannot listen on TCP 127.0.0.1:{port}" in line and "in use" in line


@pytest.mark.parametrize("option, value", [("frame_s", -0.02), ("speedup", 0.0),
                                           ("speedup", float("nan")), ("physics_dt_s", 0.05),
                                           ("lockstep_timeout_s", 0.0),
                                           ("ingress_budget_per_frame", 0)])
def test_embedding_api_refuses_unusable_options_naming_the_field(option, value):
    from sitl_bridge import Bridge, PortSpec, VehicleSpec
    with pytest.raises(ValueError, match=option):
        Bridge([VehicleSpec(id=1, ports=PortSpec(None, None, None))], **{option: value})


@pytest.mark.parametrize("args, bound_s", [([], 0.1), (["--lockstep-timeout", "1.5"], 1.5)])
def test_the_lockstep_bound_given_is_the_bridges(monkeypatch, args, bound_s):
    """``--lockstep-timeout S``: the wall time a lockstep frame waits for the last
    streaming vehicle's setpoint is S (default the bridge's 0.1 s); a slow fleet of agents
    in another process can be given more so that its frames do not run on without it."""
    from sitl_bridge import cli
    served = []

    async def serve(bridge, duration_s, status_every_s):
        served.append(bridge)
    monkeypatch.setattr(cli, "_serve", serve)
    assert cli.main([CONFIG, "--lockstep", "--no-udp", "--no-tcp", *args]) == 0
    assert served[0].options.lockstep and served[0].options.lockstep_timeout_s == bound_s
