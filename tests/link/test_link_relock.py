"""A udpin link follows its autopilot to a new address once that autopilot was lost:
an autopilot (or the router in front of it) restarted on another source port is heard
and commanded again; while the autopilot is heard, nobody else takes its place."""
from __future__ import annotations

import asyncio

import pytest
from _fake_autopilot import AP_PARAMS, ORIGIN, FakeAutopilot, free_port

from swarmctl.link import packets
from swarmctl.link.vehicle import VehicleLink

pytestmark = pytest.mark.integration


def _autopilot(port: int, sysid: int = 3) -> FakeAutopilot:
    ap = FakeAutopilot(f"udpout:127.0.0.1:{port}", "ardupilot", sysid=sysid, params=AP_PARAMS)
    ap.start()
    return ap


def _run(coro, aps, timeout_s=30.0):
    """Run ``coro`` (bounded); the autopilots in ``aps`` are stopped after it."""
    async def main():
        return await asyncio.wait_for(coro, timeout_s)
    try:
        return asyncio.run(main())
    finally:
        for ap in aps:
            ap.stop.set()
            ap.join(2)


async def _until(pred, timeout_s: float, what: str) -> None:
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while not pred():
        assert loop.time() < end, what
        await asyncio.sleep(0.02)


def test_an_autopilot_restarted_on_another_port_is_heard_and_commanded_again():
    """The first autopilot stops (its socket closes); the link is declared lost. The
    same sysid comes back from a new socket (another source port): its HEARTBEAT
    re-locks the link, the link is regained, and a command reaches the new one and is
    acknowledged. With the lock kept for ever (as before) the new autopilot's datagrams
    were foreign: the link stayed lost and every command went to the dead address."""
    port = free_port()
    aps = [_autopilot(port)]

    async def body():
        async with VehicleLink(f"udpin:127.0.0.1:{port}", link_timeout_s=1.0,
                               origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5, request_streams=False)
            first_peer = v.channel.peer
            aps[0].stop.set()
            await asyncio.to_thread(aps[0].join, 2)
            await v.wait_until(lambda s: s.link_lost, 5.0, "link lost")
            aps.append(_autopilot(port))
            await v.wait_until(lambda s: not s.link_lost, 5.0, "link regained")
            res = await v.command(lambda c: packets.set_message_interval(
                v.sysid, v.compid, 33, 10.0, c), timeout_s=1.0, retries=2)
            return first_peer, v.channel.peer, v.channel.counters.relocks, res
    first_peer, peer, relocks, res = _run(body(), aps)
    assert peer != first_peer and relocks == 1
    assert res == 0                                   # MAV_RESULT_ACCEPTED, from the new one
    assert [m.command for m in aps[1].got("COMMAND_LONG")] == [511]
    assert 511 not in [m.command for m in aps[0].got("COMMAND_LONG")]


def test_while_the_autopilot_is_heard_another_address_cannot_take_its_place():
    """A second sender with the autopilot's sysid while the first still sends: its
    datagrams are foreign and spoofed, the peer stays, nothing is sent to it."""
    port = free_port()
    aps = [_autopilot(port)]

    async def body():
        async with VehicleLink(f"udpin:127.0.0.1:{port}", link_timeout_s=3.0,
                               origin_lla=ORIGIN) as v:
            await v.connect(timeout_s=5, request_streams=False)
            first_peer = v.channel.peer
            aps.append(_autopilot(port))
            c = v.channel.counters
            await _until(lambda: c.spoofed_frames >= 5, 5.0, "the impostor heard")
            await v.command(lambda ch: packets.set_message_interval(
                v.sysid, v.compid, 33, 10.0, ch), timeout_s=1.0, retries=2)
            return first_peer, v.channel.peer, c.relocks, v.state.link_lost
    first_peer, peer, relocks, lost = _run(body(), aps)
    assert peer == first_peer and relocks == 0 and not lost
    assert not aps[1].got("COMMAND_LONG")
    assert 511 in [m.command for m in aps[0].got("COMMAND_LONG")]
