"""What a command refuses before it starts, through the real CLI (subprocesses): a second
writer into the `--out` of a live `swarmctl run` (run, sim and monitor alike: they would
interleave events.jsonl and overwrite report, summary and zenoh.json), an `--out` that
cannot be written, a `run --http` on a busy port (refused before the swarm is announced),
an agent whose UDP port is taken. Each is one line naming the option or the address."""
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmctl.ports import free_tcp_port

pytestmark = [pytest.mark.integration]
REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]


def _cli(*args, timeout_s=120.0):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout_s, cwd=REPO)


def _one_line(r):
    err = r.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


@pytest.mark.slow
def test_a_second_writer_into_a_live_out_is_refused_naming_the_directory_and_pid(tmp_path):
    out = tmp_path / "live"
    first = subprocess.Popen(CLI + ["run", "configs/paper-6dof.yaml", "--out", str(out),
                                    "--duration", "600", "--set", "obstacles=[]"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        t_end = time.monotonic() + 120.0
        while not (out / "zenoh.json").exists():
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < t_end, "the first run never announced itself"
            time.sleep(0.1)
        for argv in (["run", "configs/paper-6dof.yaml", "--out", out, "--duration", "5"],
                     ["sim", "configs/paper.yaml", "--out", out, "--duration", "1"],
                     ["monitor", "--config", "configs/paper-6dof.yaml", "--out", out,
                      "--listen", f"tcp/127.0.0.1:{free_tcp_port()}", "--duration", "1"]):
            r = _cli(*argv)
            assert r.returncode == 2, (argv, r.stdout, r.stderr)
            err = _one_line(r)
            assert f"--out {out}: swarmctl run (pid {first.pid}) is writing there now" in err, err
        assert (out / "zenoh.json").exists()          # the live run's own files untouched
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=180)
    assert not (out / ".lock").exists()               # released at its end


def test_a_lock_left_by_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "stale"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / ".lock").write_text(f"{dead.pid} swarmctl run\n")    # its flock died with it
    r = _cli("sim", "configs/paper.yaml", "--out", out, "--duration", "1")
    assert r.returncode == 0, r.stderr
    assert (out / "report.md").exists() and not (out / ".lock").exists()


def test_an_out_that_cannot_be_written_names_the_option_and_the_path(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for argv in (["sim", "configs/paper.yaml", "--duration", "1"],
                 ["run", "configs/paper-6dof.yaml", "--duration", "1"]):
        r = _cli(*argv, "--out", blocker / "out")
        assert r.returncode == 2, r.stderr
        assert _one_line(r) == (f"swarmctl: error: --out {blocker / 'out'}: cannot create the "
                                f"directory: Not a directory")


def test_run_http_on_a_busy_port_is_refused_before_the_swarm_is_announced(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = _cli("run", "configs/paper-6dof.yaml", "--out", tmp_path / "out",
                 "--http", f"127.0.0.1:{port}")
    assert r.returncode == 2
    assert _one_line(r) == (f"swarmctl: error: --http 127.0.0.1:{port}: cannot serve the live "
                            f"page there: Address already in use")
    assert "zenoh" not in r.stdout and not (tmp_path / "out").exists()


def test_an_agent_whose_udp_port_is_taken_names_the_address():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        r = _cli("agent", "--config", "configs/paper-6dof.yaml", "--vehicle", "1",
                 "--mavlink", f"udpin:127.0.0.1:{port}", timeout_s=60)
    assert r.returncode == 2
    err = _one_line(r)
    assert (f"udpin:127.0.0.1:{port}: cannot listen for the autopilot on UDP 127.0.0.1:{port}: "
            f"Address already in use") in err, err
