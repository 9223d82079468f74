"""The process's shared bus feed over a real Zenoh session: the agents of one process
(one session) hear exactly what their own rings would give them, but every state is
taken out of one ring and decoded once, however many of them listen to its cell."""
from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from swarmctl.bus import filters
from swarmctl.bus.cells import CellGrid
from swarmctl.bus.feed import StateFeed
from swarmctl.bus.filters import ManualClock, NeighbourParams
from swarmctl.bus.keys import cell_state_key
from swarmctl.bus.neighbours import NeighbourBus

from _bus_helpers import open_mesh, run, until

pytestmark = pytest.mark.integration

DELTA = 10.0
GRID = CellGrid(cell_m=CellGrid.default_cell_m(DELTA, 2.0), comm_radius_m=DELTA, margin_m=2.0)
PERIOD_S = 0.02


@pytest.fixture(scope="module")
def session():
    (s,) = open_mesh(1)
    yield s
    s.close()


def fly(session, swarm: str, feed: StateFeed | None, rounds: int = 60):
    """Three buses on ``session`` (4-5 m apart) fly diagonally at 11 m/s through several
    cells, publishing every period; returns (late pairs, counters, cells listened to)."""
    clock = ManualClock(0.0)
    offsets = np.array([[0.0, 0.0, 0.0], [4.0, 3.0, 0.0], [-3.0, 4.0, 1.0]])
    start, velocity = np.array([-20.0, -17.0, 5.0]), np.array([10.0, 5.0, 0.0])

    async def main():
        buses = [NeighbourBus(session, swarm, k + 1, NeighbourParams(DELTA, DELTA, 1.0), clock,
                              cells=GRID, feed=feed) for k in range(3)]
        late = []
        async with buses[0], buses[1], buses[2]:
            for bus, x in zip(buses, start + offsets):
                bus.set_own_position(tuple(x))
            await asyncio.sleep(0.05)
            for k in range(rounds):
                clock.advance(PERIOD_S)
                p = start + velocity * k * PERIOD_S + offsets
                sent = [bus.publish_own(clock.now_s(), tuple(p[a]), tuple(velocity))
                        for a, bus in enumerate(buses)]
                deadline = time.monotonic() + 0.25
                while True:
                    for bus in buses:
                        bus.process()
                    missing = [(a + 1, b + 1) for a, bus in enumerate(buses) for b in range(3)
                               if b != a and (bus.neighbours().get(b + 1) is None
                                              or bus.neighbours()[b + 1].state.seq < sent[b].seq)]
                    if not missing or time.monotonic() > deadline:
                        break
                    await asyncio.sleep(0.001)
                late += [(k, pair) for pair in missing]
                await asyncio.sleep(0.002)
            cells = [bus.cells for bus in buses]
            counters = [bus.counters.snapshot() for bus in buses]
            rings = None if feed is None else len(feed.ring_keys)
        return late, counters, cells, rings

    return run(main(), timeout_s=60)


def test_a_shared_feed_hears_what_own_rings_hear_and_decodes_each_state_once(session):
    """Crossing cells, every state reaches the two other agents within its period, with
    the feed as with each bus's own rings; with the feed the session holds two rings
    whatever the cells listened to, the process decodes each state once while handing it
    to several listeners, and nothing is dropped, as with own rings."""
    feed = StateFeed(session)
    late_feed, counters_feed, cells, rings = fly(session, "feed1", feed)
    late_own, counters_own, _, _ = fly(session, "feed2", None)
    assert late_feed == [] and late_own == []
    assert all(c for c in cells)                       # they listened to cells, not to all
    assert rings == 2              # every cell's states in one ring, the obstacles in another
    received = sum(c["received"] for c in counters_feed)
    assert feed.handed == received + sum(c["ignored_self"] for c in counters_feed)
    assert feed.decoded == 3 * 60                      # each state published decoded once
    assert feed.handed > feed.decoded                  # ... and handed to several agents
    for c in counters_feed + counters_own:
        assert c["dropped"] == {}                      # nothing lost, nothing out of range
    assert feed.keys == frozenset()                    # all left: every ring undeclared
    feed.close()


def test_each_listener_filters_the_shared_sample_on_its_own(session):
    """One decoded state, two listeners: the one within Delta delivers it, the one 30 m
    away drops it as out of range, and its sender's own bus ignores its echo; a payload
    that does not decode is one decode and one counted drop for each listener."""
    feed = StateFeed(session)
    clock = ManualClock(0.0)
    params = NeighbourParams(DELTA, DELTA, 1.0)

    async def main():
        near = NeighbourBus(session, "feed3", 1, params, clock, feed=feed)
        far = NeighbourBus(session, "feed3", 2, params, clock, feed=feed)
        sender = NeighbourBus(session, "feed3", 3, params, clock, feed=feed)
        async with near, far, sender:
            near.set_own_position((0.0, 0.0, 5.0))
            far.set_own_position((30.0, 0.0, 5.0))
            clock.advance(0.02)
            sender.publish_own(clock.now_s(), (3.0, 0.0, 5.0), (0.0, 0.0, 0.0))
            await until(lambda: near.neighbours().get(3) is not None, action=near.process)
            far.process()
            decoded_one = feed.decoded
            session.put("swarmctl/feed3/vehicles/9/state", b"\x00" * 7)
            await until(lambda: all(b.counters.dropped for b in (near, far, sender)),
                        action=near.process)
            return ([b.counters.snapshot() for b in (near, far, sender)],
                    decoded_one, feed.decoded)

    (near_c, far_c, sender_c), decoded_one, decoded_all = run(main())
    assert decoded_one == 1 and decoded_all == 2
    assert near_c["delivered"] == 1 and far_c["delivered"] == 0
    assert far_c["dropped"].get(filters.OUT_OF_COMM_RANGE) == 1
    assert sender_c["ignored_self"] == 1 and sender_c["delivered"] == 0
    bad = [r for r in near_c["dropped"] if r != filters.OUT_OF_COMM_RANGE]
    assert len(bad) == 1 and all(c["dropped"].get(bad[0]) == 1 for c in (near_c, far_c, sender_c))


def test_leaving_a_cell_still_hears_what_arrived_before(session):
    """A state waiting in the feed's ring when its last listener leaves the cell still
    reaches the listener (the feed drains before it lets go, as a bus's own ring does); a
    state from a cell nobody listens to is taken out but neither decoded nor handed."""
    feed = StateFeed(session)
    clock = ManualClock(0.0)

    async def main():
        bus = NeighbourBus(session, "feed4", 1, NeighbourParams(DELTA, 100.0, 1.0), clock,
                           cells=GRID, feed=feed, tick_s=3600.0)     # no pump: we drain
        async with bus:
            bus.set_own_position((1.0, 1.0, 5.0))
            here = GRID.cell_of((1.0, 1.0, 5.0))
            keys_before = feed.keys
            clock.advance(0.02)
            from swarmctl.bus.codec import VehicleState, encode_vehicle_state
            st = VehicleState(2, 0, clock.now_s(), (2.0, 1.0, 5.0), (0.0, 0.0, 0.0),
                              (0.0, 0.0, 0.0), 0)
            session.put(cell_state_key("feed4", here, 2), encode_vehicle_state(st))
            nobody = (here[0] + 5, here[1], here[2])         # a cell nobody listens to
            session.put(cell_state_key("feed4", nobody, 3), encode_vehicle_state(
                VehicleState(3, 0, clock.now_s(), (5 * GRID.cell_m, 1.0, 5.0), (0.0, 0.0, 0.0),
                             (0.0, 0.0, 0.0), 0)))
            await asyncio.sleep(0.05)                        # in the ring, not drained yet
            bus.set_own_position((10 * GRID.cell_m, 1.0, 5.0))   # far away: every cell left
            heard = bus.neighbours().get(2)
            return keys_before, feed.keys, heard, bus.counters.snapshot(), feed

    keys_before, keys_after, heard, counters, feed = run(main())
    assert feed.unrouted == 1 and feed.decoded == 1     # the far cell's state: not decoded
    cells_before = {k for k in keys_before if "/cells/" in k}     # (the obstacles key stays)
    assert cells_before and not (cells_before & keys_after)
    # drained as the cell was left, so judged at the new position (out of range): received
    assert counters["received"] == 1 and heard is None
    assert counters["dropped"] == {filters.OUT_OF_COMM_RANGE: 1}
