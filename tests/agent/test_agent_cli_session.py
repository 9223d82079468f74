"""`swarmctl agent`'s Zenoh session and link options, up to the moment it opens the
session (nothing connects: `open_session` is replaced to record the spec and stop).

- Without `--listen` and with somewhere to connect (`--zenoh`, or `bus.router`) the
  agent is a Zenoh *client*: a router forwards everything for its clients, while two
  peers without listeners on one router were measured not to hear each other
  (tests/integration/test_multihost_netns.py, docs/deploy.md). With `--listen` it stays
  a peer (the mesh of docs/attach.md), and with neither a lone peer.
- `--link-timeout` outside (0, 600] s or not finite is one line naming the option,
  exit 2, before any session is opened.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from swarmctl.bus import session as bus_session
from swarmctl.cli.main import main
from swarmctl.ports import free_tcp_port

ROOT = Path(__file__).resolve().parents[2]
CFG = str(ROOT / "configs/paper-6dof.yaml")


class _Stop(Exception):
    pass


@pytest.fixture
def opened(monkeypatch):
    specs = []

    def fake_open(spec):
        specs.append(spec)
        raise _Stop("recorded")
    monkeypatch.setattr(bus_session, "open_session", fake_open)
    return specs


def _agent(*extra):
    return main(["agent", "--config", CFG, "--vehicle", "1", "--mavlink",
                 "udpin:127.0.0.1:14999", *extra])


@pytest.mark.parametrize("extra,mode", [
    (lambda p: ["--zenoh", f"tcp/127.0.0.1:{p}"], "client"),
    (lambda p: ["--set", f"bus.router=tcp/127.0.0.1:{p}"], "client"),
    (lambda p: ["--zenoh", f"tcp/127.0.0.1:{p}", "--listen", f"tcp/127.0.0.1:{free_tcp_port()}"],
     "peer"),
    (lambda p: [], "peer"),
], ids=["zenoh-no-listen", "bus-router-no-listen", "zenoh-and-listen", "nothing"])
def test_session_mode(opened, extra, mode, capsys):
    rc = _agent(*extra(free_tcp_port()))
    assert rc == 2 and len(opened) == 1, capsys.readouterr().err   # stopped at the open
    assert opened[0].mode == mode, opened[0]


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "601"])
def test_bad_link_timeout_is_one_line(opened, value, capsys):
    rc = _agent("--link-timeout", value)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and opened == [], err
    assert len(err) == 1 and "--link-timeout" in err[0], err


def test_a_refused_take_off_join_closes_the_session(monkeypatch, tmp_path, capsys):
    """The take-off join is refused when the agent is built, after its session is
    open: one line, exit 2, and the session closed (it was left open before)."""
    import yaml
    cfg = yaml.safe_load(Path(CFG).read_text())
    # 5.5 m apart on the ground but 4 m apart in height (a roof): the climb columns
    # are closer than the homes, no join keeps the separation
    cfg["vehicles"][0].update(home_enu_m=[0.0, 0.0, 0.0], start_enu_m=[0.0, 20.0, 10.0])
    cfg["vehicles"][1].update(home_enu_m=[5.5, 0.0, 4.0], start_enu_m=[12.0, 20.0, 10.0])
    cfg["vehicles"][2]["start_enu_m"] = [6.0, 40.0, 10.0]      # keeps the graph connected
    path = tmp_path / "stacked.yaml"
    path.write_text(yaml.safe_dump(cfg))
    closed = []

    class Session:
        def close(self):
            closed.append(True)
    monkeypatch.setattr(bus_session, "open_session", lambda spec: Session())
    rc = main(["agent", "--config", str(path), "--vehicle", "1", "--mavlink",
               "udpin:127.0.0.1:14999"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "take-off join" in err[0], err
    assert closed == [True]
