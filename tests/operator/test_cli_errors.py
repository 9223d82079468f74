"""Bad operator input: one line on stderr naming the bad value, exit code exactly 2,
and nothing sent to the swarm.

The CLI runs as a subprocess against a stand-in swarm on loopback (a Zenoh peer
publishing three vehicles' status lines at the start points of
configs/paper-6dof.yaml and a command queryable that records every query it gets
and accepts it). Every refusal must leave that record empty; the valid command
at the end shows the record is not empty by construction.
"""
import threading
import time

import pytest
import zenoh

from swarmctl import config
from swarmctl import monitor as mon
from swarmctl.bus import records
from swarmctl.bus.records import CommandReply, VehicleStatus
from swarmctl.bus.session import SessionSpec, free_tcp_port, open_session

pytestmark = pytest.mark.integration

CFG6 = "configs/paper-6dof.yaml"
START = {v.id: v.start_enu_m for v in config.load(CFG6).vehicles}   # delta_o = 5 m there
HEALTH_DELTA_O_M = 7.0    # the stand-in's health line: what a CLI without --config goes by


class StandIn:
    """Three vehicles' status lines and a health line (delta_o 7 m); records every
    command query and accepts it."""

    def __init__(self, swarm: str):
        self.swarm, self.endpoint = swarm, f"tcp/127.0.0.1:{free_tcp_port()}"
        self.queries: list[str] = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.session = open_session(SessionSpec(listen=(self.endpoint,)))
        self.qable = self.session.declare_queryable(f"swarmctl/{swarm}/cmd/**", self._on_query)
        self.thread = threading.Thread(target=self._publish, daemon=True)
        self.thread.start()

    def _on_query(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        with self.lock:
            self.queries.append(key)
        req = records.decode_command(query.payload.to_bytes())
        target, command = key.split("/")[-2:]
        for vid in (START if target == "*" else [int(target)]):
            query.reply(f"swarmctl/{self.swarm}/cmd/{vid}/{command}", records.encode_reply(
                CommandReply(True, "ok", command, req.request_id, vid)))

    def _publish(self) -> None:
        t_end = time.monotonic() + 600.0          # bounded even if teardown never runs
        lim = mon.Limits(5.0, 50.0, HEALTH_DELTA_O_M, 0.1, 50.0)
        line = mon.health_line(10.0, [mon.VehicleSample(v, tuple(p)) for v, p in START.items()],
                               [], lim)
        health = records.encode_health(mon.to_swarm_health(line, lim, ()))
        while not self.stop.is_set() and time.monotonic() < t_end:
            self.session.put(f"swarmctl/{self.swarm}/health", health)
            for vid, p in START.items():
                st = VehicleStatus(vid, "formation", 10.0, "px4", "OFFBOARD", True, 2, 0.0, 0.0,
                                   position_enu_m=tuple(p))
                self.session.put(f"swarmctl/{self.swarm}/vehicles/{vid}/status",
                                 records.encode_status(st))
            self.stop.wait(0.2)

    def sent(self) -> list[str]:
        with self.lock:
            return list(self.queries)

    def close(self):
        self.stop.set()
        self.thread.join(5.0)
        self.qable.undeclare()
        self.session.close()


@pytest.fixture(scope="module")
def swarm():
    s = StandIn(f"errs{free_tcp_port()}")
    yield s
    s.close()


LONG = "x" * 33
# (what, argv, text the one line must contain); "@" = this swarm's --swarm/--zenoh
CASES = [
    ("malformed number", ["formation", "set", "--distance", "thirty", "@"], "'thirty'"),
    ("nan", ["formation", "set", "--distance", "nan", "@"], "'nan' is not a finite number"),
    ("malformed vector", ["obstacle", "add", "b", "--position", "1,2", "@"], "'1,2'"),
    # a point may start with '-' (no '=' needed): a malformed one is named as typed
    ("malformed negative vector", ["obstacle", "add", "b", "--position", "-1,2", "@"],
     "expected X,Y,Z, got '-1,2'"),
    ("two formations", ["formation", "set", "--distance", "30", "--pair", "1-2=30", "@"],
     "exactly one of --distance, --pair, --shape"),
    ("pair without I-J", ["formation", "set", "--pair", "12=30", "@"], "'12=30'"),
    ("pair with itself", ["formation", "set", "--pair", "1-1=30", "@"], "'1-1'"),
    ("pair negative", ["formation", "set", "--pair", "1-2=-3", "@"], "'-3' is out of range: must be > 0"),
    ("pair unknown vehicle", ["formation", "set", "--pair", "1-7=30", "@"], "vehicle 7 is not"),
    ("pair unknown in config", ["formation", "set", "--pair", "1-7=30", "--config", CFG6, "@"],
     "vehicle 7 is not in configs/paper-6dof.yaml"),
    ("shape misses a vehicle", ["formation", "set", "--shape", "1=0,0,0", "--shape", "2=30,0,0",
                                "@"], "no offset for vehicles 3"),
    ("duration 0 is a step", ["formation", "set", "--distance", "30", "--duration", "0", "@"],
     "argument --duration: '0' is out of range: must be > 0"),
    ("position and waypoints", ["obstacle", "add", "b", "--position", "0,0,0", "--waypoints",
                                "1,2,3;4,5,6", "@"], "--position or --waypoints, not both"),
    ("one waypoint", ["obstacle", "add", "b", "--waypoints", "1,2,3", "@"], "'1,2,3'"),
    ("velocity with waypoints", ["obstacle", "add", "b", "--waypoints", "1,2,3;4,5,6",
                                 "--velocity", "1,0,0", "@"], "--velocity goes with --position"),
    ("move with nothing", ["obstacle", "move", "rock", "@"], "move rock: give --position"),
    ("obstacle on a vehicle", ["obstacle", "add", "b", "--position=" + ",".join(
        str(x + 1.0) for x in START[1]), "--config", CFG6, "@"],
     "from vehicle 1, inside delta_o = 5 m"),
    ("obstacle near a vehicle, delta_o from the health line", [
        "obstacle", "add", "b", "--position=" + ",".join(str(x + 6.0 * (k == 0)) for k, x in
                                                          enumerate(START[2])), "@"],
     "starts 6.00 m from vehicle 2, inside delta_o = 7 m"),
    ("bad vehicle id", ["hold", "--vehicle", "one", "@"], "'one'"),
    ("unknown vehicle", ["hold", "--vehicle", "9", "@"], "unknown vehicle 9"),
    ("negative hold", ["stop", "--hold", "-1", "@"], "argument --hold: '-1' is out of range: must be >= 0"),
    ("watch for no time", ["watch", "--duration", "-2", "@"], "argument --duration: '-2' is out of range: must be > 0"),
    ("alert fraction", ["watch", "--alert-fraction", "11", "@"], "'11' is out of range: must be >= 0 and <= 10"),
    ("negative timeout", ["status", "--timeout", "-1", "@"], "argument --timeout: '-1' is out of range: must be > 0"),
    ("unknown option", ["status", "--colour", "@"], "--colour"),
    ("missing action", ["obstacle"], "action"),
    ("garbage endpoint, no swarm", ["status", "--zenoh", "garbage"], "--zenoh 'garbage'"),
    ("endpoint without protocol", ["status", "--swarm", "s", "--zenoh", "127.0.0.1"],
     "'127.0.0.1'"),
    ("bad swarm name", ["status", "--swarm", "a/b", "--zenoh", "tcp/127.0.0.1:1"], "'a/b'"),
    ("swarm name longer than a config's", ["status", "--swarm", LONG, "--zenoh",
                                           "tcp/127.0.0.1:1"], f"'{LONG}' is not"),
    ("no such swarm", ["status", "--swarm", "nosuchswarm", "--timeout", "1"],
     "swarm nosuchswarm: no running"),
]


def _argv(argv, swarm):
    out = []
    for a in argv:
        out += ["--swarm", swarm.swarm, "--zenoh", swarm.endpoint] if a == "@" else [a]
    return out


@pytest.mark.parametrize("what,argv,needle", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_sent(cli, swarm, what, argv, needle):
    before = len(swarm.sent())
    r = cli(*_argv(argv, swarm), timeout_s=60)
    _one_line(r, needle)
    assert swarm.sent()[before:] == [], "a refused command reached the swarm"


def test_refused_connection_names_the_endpoint(cli):
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    r = cli("land", "--swarm", "s", "--zenoh", ep, "--timeout", "1", timeout_s=30)
    _one_line(r, f"cannot connect to {ep}: connection refused")


def test_valid_command_reaches_the_stand_in(cli, swarm):
    """The control: the same stand-in records a command that is fine."""
    before = len(swarm.sent())
    r = cli("formation", "set", "--distance", "30", *_argv(["@"], swarm), timeout_s=60)
    assert r.returncode == 0, r.stderr
    assert swarm.sent()[before:] == [f"swarmctl/{swarm.swarm}/cmd/*/formation_set"]
    assert r.stdout.count("formation_set: accepted") == 3


def _one_line(r, needle):
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarmctl: error: "), r.stderr
    assert needle in lines[0], lines[0]
    assert r.returncode == 2, (r.returncode, r.stderr)


def test_agents_refuse_malformed_args_from_any_client_before_their_handler():
    """A client other than the CLI (raw query, no request_command check) meets the same
    argument rules at the agent: refused as a bad request, the handler never runs."""
    import asyncio

    from swarmctl.bus.records import CommandRequest
    from swarmctl.bus.commands import CommandArgsError, request, request_command, serve_commands
    from swarmctl.bus.keys import cmd_key

    swarm, ep = f"raw{free_tcp_port()}", f"tcp/127.0.0.1:{free_tcp_port()}"
    handled = []

    async def go():
        agent = open_session(SessionSpec(listen=(ep,)))
        client = open_session(SessionSpec(connect=(ep,)))
        try:
            async with serve_commands(agent, swarm, lambda req: handled.append(req) or
                                      CommandReply(True, "done"), target=1):
                bad = CommandRequest("formation_set", "r1", {"distance_m": 30, "duration_s": 0})
                for _ in range(50):             # until the queryable is reachable
                    out = await request(client, cmd_key(swarm, 1, "formation_set"),
                                        records.encode_command(bad), timeout_s=1.0)
                    if out.replies:
                        break
                    await asyncio.sleep(0.1)
                (rep,) = out.replies
                assert not rep.accepted and rep.reason == "bad request: duration_s = 0 must be > 0"
                with pytest.raises(CommandArgsError):      # the client side refuses to send it
                    await request_command(client, swarm, 1, "formation_set", bad.args)
                ok = await request_command(client, swarm, 1, "formation_set",
                                           {"distance_m": 30, "duration_s": 5})
                assert ok.accepted
        finally:
            client.close()
            agent.close()
    asyncio.run(go())
    assert [r.args for r in handled] == [{"distance_m": 30, "duration_s": 5}]
