"""An operator broadcast reaches every vehicle the config names, not only those whose
status happened to arrive within the discovery's settle time; a named vehicle that
never answers is reported ("no answer", exit 1), never silently skipped.

Real Zenoh sessions on loopback: two agents' command servers and status publishers,
and the operator's `Connection`."""
from __future__ import annotations

import asyncio
import time

import pytest

from swarmctl.bus.records import CommandReply, VehicleStatus, encode_status
from swarmctl.bus.commands import serve_commands
from swarmctl.bus.keys import status_key
from swarmctl.bus.session import SessionSpec, local_endpoint, open_session
from swarmctl.cli.send import Connection, report_replies
from swarmctl.ports import free_tcp_port

pytestmark = pytest.mark.integration

SWARM = "expect1"
LATE_S = 1.6          # vehicle 2's first status: well after the 0.8 s settle


def _accept(req):
    return CommandReply(True, "hold -> hold")


async def _agent(session, vid: int, first_status_s: float, stop: asyncio.Event):
    async with serve_commands(session, SWARM, _accept, target=vid):
        await asyncio.sleep(first_status_s)
        while not stop.is_set():
            session.put(status_key(SWARM, vid),
                        encode_status(VehicleStatus(vid, "formation", time.monotonic())))
            await asyncio.sleep(0.2)


def _fly(expected: tuple[int, ...]):
    port = free_tcp_port()
    hub = open_session(SessionSpec(listen=(local_endpoint(port),)))
    # peers listening too, as `swarmctl run`'s agents: a peer does not route between
    # others, the operator's session reaches each agent directly (gossip)
    agents = [open_session(SessionSpec(listen=(local_endpoint(free_tcp_port()),),
                                       connect=(local_endpoint(port),))) for _ in range(2)]

    async def main():
        stop = asyncio.Event()
        tasks = [asyncio.create_task(_agent(agents[0], 1, 0.0, stop)),
                 asyncio.create_task(_agent(agents[1], 2, LATE_S, stop))]
        try:
            async with asyncio.timeout(30):
                async with Connection(SWARM, [local_endpoint(port)], 4.0,
                                      expected=expected) as c:
                    return await c.command("hold", {}, None)
        finally:
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)
    try:
        return asyncio.run(main())
    finally:
        for s in agents + [hub]:
            s.close()


def test_broadcast_waits_for_each_configured_vehicle_and_names_the_silent_one(capsys):
    results = _fly(expected=(1, 2, 3))
    by_id = dict(results)
    assert sorted(by_id) == [1, 2, 3]
    assert by_id[1] is not None and by_id[1].accepted
    assert by_id[2] is not None and by_id[2].accepted      # its status came after the settle
    assert by_id[3] is None                                 # never there: reported, not skipped
    assert report_replies("hold", results) == 1
    assert "vehicle 3: hold: no answer" in capsys.readouterr().out


def test_without_a_config_discovery_settles_on_what_it_heard():
    results = dict(_fly(expected=()))
    assert 1 in results and 3 not in results
