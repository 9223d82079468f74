"""However `swarmctl run` ends, what was flown is written, one line says why, and
the run's Zenoh pointers are gone.

Ends tried: the wall-time bound before the duration (`--max-wall 5
--duration 60`), SIGTERM to a running `swarmctl run` process, and an agent
that fails in flight (in process). Each run is short (lockstep, a few seconds
of wall time) and every wait is bounded.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmctl.run.swarm import RunFailed

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
SWARMCTL = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
FLOWN = ("report.md", "summary.json", "timeseries.csv", "events.jsonl",
         "vehicle1.tlog", "vehicle2.tlog", "vehicle3.tlog")


def _run_cmd(out: Path, *extra) -> list:
    return SWARMCTL + ["run", "configs/paper-6dof.yaml", "--out", str(out), "--set", "obstacles=[]",
                       "--set", f"swarm.name=end{os.getpid()}", *extra]


def _env(tmp_path: Path) -> dict:
    # the per-run pointer goes to $TMPDIR/swarmctl-$UID: a directory of this test's own
    return {**os.environ, "TMPDIR": str(tmp_path / "tmp"), "PYTHONUNBUFFERED": "1"}


def _pointers(tmp_path: Path) -> list:
    d = tmp_path / "tmp" / f"swarmctl-{os.getuid()}"
    return sorted(d.glob("*.json")) if d.is_dir() else []


def _check_written(out: Path) -> None:
    missing = [name for name in FLOWN if not (out / name).is_file()]
    assert not missing, f"not written: {missing}"
    assert all((out / f"vehicle{k}.tlog").stat().st_size > 10_000 for k in (1, 2, 3))
    assert not (out / "zenoh.json").exists()       # it pointed at a run that is gone


def _one_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def test_wall_time_bound_before_the_duration_writes_the_flight(tmp_path):
    (tmp_path / "tmp").mkdir()
    out = tmp_path / "out"
    r = subprocess.run(_run_cmd(out, "--duration", "60", "--max-wall", "5"), capture_output=True,
                       text=True, timeout=180, cwd=REPO, env=_env(tmp_path))
    assert r.returncode == 1, r.stdout + r.stderr
    line = _one_line(r.stderr)
    assert line.startswith("swarmctl run: ended: wall-time bound of 5 s reached"), line
    assert "report.md" in line
    _check_written(out)
    assert _pointers(tmp_path) == []


def test_sigterm_ends_the_run_with_its_data_and_the_reason(tmp_path):
    (tmp_path / "tmp").mkdir()
    out = tmp_path / "out"
    p = subprocess.Popen(_run_cmd(out, "--duration", "600"), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=REPO, env=_env(tmp_path))
    try:
        deadline = time.monotonic() + 120
        # live: the pointer is there; a few seconds of flight to record
        while not (out / "zenoh.json").exists() and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.2)
        assert (out / "zenoh.json").exists() and len(_pointers(tmp_path)) == 1
        time.sleep(4.0)
        p.send_signal(signal.SIGTERM)
        stdout, stderr = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 128 + signal.SIGTERM, stdout + stderr
    line = _one_line(stderr)
    assert line.startswith("swarmctl run: ended: stopped by SIGTERM at vehicle time"), line
    _check_written(out)
    assert _pointers(tmp_path) == []


def test_a_failing_agent_ends_the_run_with_its_data_and_names_the_exception(fly, tmp_path):
    out = tmp_path / "out"

    def hook(t, bridge, agents):
        if t >= 2.0 and not agents[0].tick_hooks:
            def broken(*a, **kw):
                raise ZeroDivisionError("injected fault in the control step")
            # run by the agent's control tick, whether its step is its own or batched
            agents[0].tick_hooks.append(broken)

    with pytest.raises(RunFailed) as e:
        fly("configs/paper-6dof.yaml", 30.0, overrides=["obstacles=[]"], out_dir=out, hooks=hook)
    text = str(e.value)
    assert text.startswith("run failed: agent of vehicle 1: ZeroDivisionError: injected fault")
    assert "TaskGroup" not in text and "\n" not in text
    _check_written(out)
    res = e.value.result
    assert res.end_reason == "error" and res.summary is not None
    assert res.summary["sim_time_s"] >= 1.9          # the two seconds flown are in the report
