"""Bad operator input: one line on stderr, non-zero exit, never a traceback (no swarm needed)."""
import pytest

from swarmctl.bus.session import free_tcp_port

pytestmark = pytest.mark.integration


def _closed_endpoint():
    return f"tcp/127.0.0.1:{free_tcp_port()}"


CASES = [
    ("malformed number", ["formation", "set", "--distance", "thirty", "--swarm", "s"]),
    ("malformed vector", ["obstacle", "add", "b", "--position", "1,2", "--swarm", "s"]),
    ("negative needs =", ["obstacle", "add", "b", "--position", "-1,2,3", "--swarm", "s"]),
    ("nan", ["formation", "set", "--distance", "nan", "--swarm", "s"]),
    ("two formations", ["formation", "set", "--distance", "30", "--pair", "1-2=30"]),
    ("bad vehicle id", ["hold", "--vehicle", "one", "--swarm", "s"]),
    ("unknown option", ["status", "--colour"]),
    ("missing action", ["obstacle"]),
    ("no such swarm", ["status", "--swarm", "nosuchswarm"]),
    ("bad endpoint", ["status", "--swarm", "s", "--zenoh", "127.0.0.1"]),
    ("bad swarm name", ["status", "--swarm", "a/b", "--zenoh", "tcp/127.0.0.1:1"]),
]


@pytest.mark.parametrize("what,argv", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line(cli, what, argv):
    r = cli(*argv, timeout_s=30)
    _one_line(r)


def test_unreachable_swarm_is_one_line(cli):
    r = cli("land", "--swarm", "s", "--zenoh", _closed_endpoint(), "--timeout", "1", timeout_s=30)
    _one_line(r)
    assert "not reachable" in r.stderr


def _one_line(r):
    assert r.returncode != 0
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarmctl: error: "), r.stderr
