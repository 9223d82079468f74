"""Command queryables: accept / refuse with reason, all-agents fan-out,
bad requests, handler timeout, and clean timeouts when nobody answers."""
from __future__ import annotations

import asyncio

import pytest

from swarmctl.bus import records
from swarmctl.bus.records import CommandReply, CommandRequest
from swarmctl.bus.commands import request, request_command, serve_commands
from swarmctl.bus.session import cmd_key

from _bus_helpers import run

pytestmark = pytest.mark.integration


def make_handler(vid):
    async def handler(req: CommandRequest) -> CommandReply:
        if req.command == "takeoff":
            return CommandReply(True, f"climbing to {req.args.get('alt_m', 10)} m")
        if req.command == "slow":
            await asyncio.sleep(30)
        if req.command == "crash":
            raise RuntimeError("boom")
        return CommandReply(False, f"vehicle {vid} cannot {req.command} now")
    return handler


async def ask_until_served(sess, swarm, target, command, **kw):
    """Queryable declarations take a moment to propagate: retry (bounded)."""
    out = []

    async def attempt():
        out.append(await request_command(sess, swarm, target, command, **kw))

    for _ in range(200):
        await attempt()
        if out[-1].replies:
            return out[-1]
        await asyncio.sleep(0.02)
    raise AssertionError("no agent answered")


def test_accept_refuse_fanout_and_errors(mesh3):
    agent3, agent4, operator = mesh3

    async def main():
        async with serve_commands(agent3, "cmd1", make_handler(3), target=3,
                                  handler_timeout_s=0.3), \
                serve_commands(agent4, "cmd1", make_handler(4), target=4):
            ok = await ask_until_served(operator, "cmd1", 3, "takeoff", args={"alt_m": 30})
            assert ok.accepted and len(ok.replies) == 1
            rep = ok.replies[0]
            assert rep.target == 3 and rep.command == "takeoff" and "30" in rep.reason
            assert rep.request_id != ""

            no = await request_command(operator, "cmd1", 3, "flip")
            assert not no.accepted and no.replies[0].reason == "vehicle 3 cannot flip now"

            both = await ask_until_served(operator, "cmd1", 4, "takeoff")
            assert both.replies
            allv = await request_command(operator, "cmd1", "*", "takeoff")
            assert sorted(r.target for r in allv.replies) == [3, 4] and allv.accepted

            slow = await request_command(operator, "cmd1", 3, "slow", timeout_s=3.0)
            assert slow.replies[0].reason == "handler timeout" and not slow.accepted

            crash = await request_command(operator, "cmd1", 3, "crash")
            assert crash.replies[0].reason.startswith("handler error: RuntimeError")

            bad = await request(operator, cmd_key("cmd1", 3, "takeoff"), b"not json", 2.0)
            assert not bad.accepted and bad.replies[0].reason.startswith("bad request")

            odd = await request(operator, "swarmctl/cmd1/cmd/3/x.y",
                                records.encode_command(CommandRequest("x.y")), 2.0)
            assert not odd.accepted and odd.replies[0].reason.startswith("command in payload")

            mismatch = await request(operator, cmd_key("cmd1", 3, "takeoff"),
                                     records.encode_command(CommandRequest("land")), 2.0)
            assert "does not match" in mismatch.replies[0].reason

    run(main(), timeout_s=30.0)


def test_nobody_answers_returns_cleanly(mesh3):
    _, _, operator = mesh3

    async def main():
        out = await request_command(operator, "nobody-here", 3, "land", timeout_s=0.5)
        assert out.replies == () and not out.accepted

    run(main(), timeout_s=10.0)


def test_silent_queryable_times_out_cleanly(mesh3):
    agent, _, operator = mesh3
    held = []
    q = agent.declare_queryable(cmd_key("silent1", 3, "land"), held.append)  # never replies
    try:
        async def main():
            for _ in range(200):
                out = await request_command(operator, "silent1", 3, "land", timeout_s=0.5)
                if out.timed_out:
                    break
                await asyncio.sleep(0.02)
            assert out.timed_out and out.replies == () and not out.accepted
            assert held  # the query did reach the silent queryable

        run(main(), timeout_s=20.0)
    finally:
        q.undeclare()
        held.clear()


def test_resent_request_id_is_acted_on_once(mesh3):
    """An operator's resend (same request id) gets the first run's reply and the
    handler runs once, also when the resend arrives while the first is still being
    handled; a new id, or the same id for another command, runs again."""
    agent, _, operator = mesh3
    calls = []

    async def handler(req: CommandRequest) -> CommandReply:
        calls.append((req.command, req.request_id))
        if req.command == "hold":
            await asyncio.sleep(0.6)     # longer than the first querier waits
        return CommandReply(True, f"run {len(calls)}")

    async def main():
        async with serve_commands(agent, "dedupe1", handler, target=5):
            first = await ask_until_served(operator, "dedupe1", 5, "land", request_id="r1")
            n = len(calls)                     # ask_until_served may need a few tries
            again = await request_command(operator, "dedupe1", 5, "land", request_id="r1")
            assert again.replies[0].reason == first.replies[0].reason and len(calls) == n
            other = await request_command(operator, "dedupe1", 5, "land", request_id="r2")
            assert len(calls) == n + 1 and other.replies[0].reason == f"run {n + 1}"
            takeoff = await request_command(operator, "dedupe1", 5, "takeoff", request_id="r1")
            assert len(calls) == n + 2 and takeoff.accepted
            # in flight: the first querier gives up at 0.2 s, the resend waits for the run
            gone = await request_command(operator, "dedupe1", 5, "hold", request_id="h1",
                                         timeout_s=0.2)
            assert gone.replies == ()
            late = await request_command(operator, "dedupe1", 5, "hold", request_id="h1",
                                         timeout_s=2.0)
            assert late.accepted and [c for c in calls if c[0] == "hold"] == [("hold", "h1")]

    run(main(), timeout_s=30.0)
