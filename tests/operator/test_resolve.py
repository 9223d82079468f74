"""How the CLI finds a swarm: --zenoh, --run-dir, or the one live run of that name."""
import argparse
import json

import pytest

from swarmctl.bus import run_files
from swarmctl.cli import discovery as op
from swarmctl.cli.main import UsageError


def _args(**kw):
    base = dict(swarm=None, config=None, zenoh=[], run_dir=None)
    return argparse.Namespace(**{**base, **kw})


@pytest.fixture
def rundir(tmp_path, monkeypatch):
    # the writer (bus/run_files.py, `swarmctl run`) and the reader (cli/discovery.py)
    monkeypatch.setattr(op, "runtime_dir", lambda: tmp_path / "rt")
    monkeypatch.setattr(run_files, "runtime_dir", lambda: tmp_path / "rt")
    return tmp_path


def test_pointer_and_out_file_then_resolution(rundir):
    out = rundir / "out"
    ptr, out_file = op.write_endpoint_files("alpha", "tcp/127.0.0.1:7001", out)
    assert json.loads(out_file.read_text())["connect"] == ["tcp/127.0.0.1:7001"]
    assert op.resolve(_args(swarm="alpha")) == ("alpha", ["tcp/127.0.0.1:7001"])
    assert op.resolve(_args()) == ("alpha", ["tcp/127.0.0.1:7001"])          # the only live run
    assert op.resolve(_args(run_dir=str(out))) == ("alpha", ["tcp/127.0.0.1:7001"])
    assert op.resolve(_args(swarm="x", zenoh=["tcp/h:1"])) == ("x", ["tcp/h:1"])
    with pytest.raises(UsageError, match="not beta"):
        op.resolve(_args(swarm="beta", run_dir=str(out)))
    with pytest.raises(UsageError, match="swarm beta: no running"):
        op.resolve(_args(swarm="beta"))


def test_two_live_runs_of_one_name_are_refused(rundir):
    op.write_endpoint_files("alpha", "tcp/127.0.0.1:7001", None)
    op.write_endpoint_files("alpha", "tcp/127.0.0.1:7002", None)
    with pytest.raises(UsageError, match="several runs"):
        op.resolve(_args(swarm="alpha"))


def test_dead_runs_are_forgotten(rundir):
    rt = rundir / "rt"
    rt.mkdir()
    (rt / "alpha.1.2.json").write_text(json.dumps(
        {"swarm": "alpha", "connect": ["tcp/127.0.0.1:1"], "pid": 2**22 + 12345}))
    with pytest.raises(UsageError, match="no running"):
        op.resolve(_args(swarm="alpha"))
    assert not (rt / "alpha.1.2.json").exists()


def test_the_runs_vehicles_come_from_its_endpoint_file(rundir):
    """What operator commands wait for: the vehicle ids `swarmctl run` writes beside
    its endpoint (--run-dir, or the one live run); none with --zenoh."""
    out = rundir / "out"
    op.write_endpoint_files("alpha", "tcp/127.0.0.1:7001", out, (1, 2, 3))
    assert op.run_vehicles(_args(run_dir=str(out))) == (1, 2, 3)
    assert op.run_vehicles(_args(swarm="alpha")) == (1, 2, 3)
    assert op.run_vehicles(_args(swarm="alpha", zenoh=["tcp/h:1"])) == ()
    (out / "zenoh.json").write_text(json.dumps({"swarm": "alpha", "vehicles": [1, "x", True, -2]}))
    assert op.run_vehicles(_args(run_dir=str(out))) == (1,)
