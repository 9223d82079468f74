"""The spatial bus over real Zenoh sessions (three peers in this process, tcp on 127.0.0.1):
vehicles crossing cell boundaries are heard without a gap, far ones are never received."""
from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest
import zenoh

from swarmctl.bus import filters
from swarmctl.bus.cells import CellGrid
from swarmctl.bus.filters import ManualClock, NeighbourParams
from swarmctl.bus.keys import every_state_key, parse_key
from swarmctl.bus.neighbours import NeighbourBus

from _bus_helpers import run

pytestmark = pytest.mark.integration

DELTA = 10.0
GRID = CellGrid(cell_m=CellGrid.default_cell_m(DELTA, 2.0), comm_radius_m=DELTA, margin_m=2.0)
PERIOD_S = 0.02          # publish period (vehicle time)
WALL_PERIOD_S = 0.01     # at least this much wall time per period
ARRIVAL_S = 0.25         # wall bound for a sample published this period to arrive


def test_formation_crossing_cells_is_heard_every_period_and_monitor_hears_all(mesh3):
    """Three vehicles 5 m apart fly diagonally at 11 m/s across several 14 m cells (each
    publishing from its cell, each re-subscribing as it moves): every state each one publishes
    reaches the two others within the period it was sent, so no neighbour is missed at a cell
    boundary (no gap beyond one period); a wildcard subscriber over every cell hears all three
    on their cell keys."""
    sessions = mesh3
    clock = ManualClock(0.0)
    offsets = np.array([[0.0, 0.0, 0.0], [4.0, 3.0, 0.0], [-3.0, 4.0, 1.0]])
    start, velocity = np.array([-20.0, -17.0, 5.0]), np.array([10.0, 5.0, 0.0])
    rounds = 160                                      # 3.2 s of vehicle time, 35 m
    monitor_keys: set = set()

    async def main():
        mon = sessions[0].declare_subscriber(every_state_key("cells1"),
                                             zenoh.handlers.RingChannel(4096))
        buses = [NeighbourBus(s, "cells1", k + 1, NeighbourParams(DELTA, DELTA, 1.0), clock,
                              cells=GRID) for k, s in enumerate(sessions)]
        missed, crossings = [], set()
        async with buses[0], buses[1], buses[2]:
            for bus, x in zip(buses, start + offsets):
                bus.set_own_position(tuple(x))   # first cells: as an agent does before take-off
            await asyncio.sleep(0.1)               # ... they reach the peers
            for k in range(rounds):
                wall0 = time.monotonic()
                clock.advance(PERIOD_S)
                p = start + velocity * k * PERIOD_S + offsets
                sent = [bus.publish_own(clock.now_s(), tuple(p[a]), tuple(velocity))
                        for a, bus in enumerate(buses)]
                crossings.update(GRID.cell_of(x) for x in p)
                deadline = time.monotonic() + ARRIVAL_S
                while True:
                    for bus in buses:
                        bus.process()
                    late = [(a + 1, b + 1) for a, bus in enumerate(buses) for b in range(3)
                            if b != a and (bus.neighbours().get(b + 1) is None
                                           or bus.neighbours()[b + 1].state.seq < sent[b].seq)]
                    if not late or time.monotonic() > deadline:
                        break
                    await asyncio.sleep(0.001)
                missed += [(k, pair) for pair in late]
                await asyncio.sleep(max(0.0, WALL_PERIOD_S - (time.monotonic() - wall0)))
            await asyncio.sleep(0.05)
            while (sample := mon.try_recv()) is not None:
                monitor_keys.add(str(sample.key_expr))
            counters = [bus.counters for bus in buses]
            resubs = [bus.resubscriptions for bus in buses]
        mon.undeclare()
        return missed, crossings, counters, resubs

    missed, crossings, counters, resubs = run(main(), timeout_s=60)
    assert len(crossings) >= 6                      # the formation flew through >= 6 cells
    assert min(resubs) >= 9                         # each bus re-subscribed on the way
    assert missed == []
    assert all(c.dropped.get(filters.OUT_OF_COMM_RANGE, 0) == 0 for c in counters)
    heard = {(parse_key(k).ident, parse_key(k).cell is not None) for k in monitor_keys}
    assert {i for i, _ in heard} == {"1", "2", "3"} and all(cell for _, cell in heard)


def test_vehicles_beyond_the_cells_are_never_received(mesh3):
    """A vehicle 3 cells away publishes 50 states: the spatial receiver's link carries none
    of them (nothing received, not even to be dropped as out of range), while a bus without
    cells receives and range-drops them (Zenoh's puts are best effort, so the flat bus's
    count proves delivery once it has most of them; a loaded machine lost one)."""
    a_sess, b_sess, c_sess = mesh3
    clock = ManualClock(0.0)
    far = (3 * GRID.cell_m + 1.0, 1.0, 1.0)

    async def main():
        async with NeighbourBus(a_sess, "cells2", 1, NeighbourParams(DELTA, DELTA, 1.0), clock,
                                cells=GRID) as spatial, \
                NeighbourBus(b_sess, "cells2", 2, NeighbourParams(DELTA, DELTA, 1.0),
                             clock) as flat, \
                NeighbourBus(c_sess, "cells2", 3, NeighbourParams(DELTA, DELTA, 1.0), clock,
                             cells=GRID) as sender:
            spatial.set_own_position((1.0, 1.0, 1.0))
            flat.set_own_position((1.0, 1.0, 1.0))
            await asyncio.sleep(0.1)               # the cell subscriptions reach the peers
            for k in range(50):
                clock.advance(PERIOD_S)
                sender.publish_own(clock.now_s(), far, (0.0, 0.0, 0.0))
                await asyncio.sleep(0.002)
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                flat.process()
                if flat.counters.dropped.get(filters.OUT_OF_COMM_RANGE, 0) == 50:
                    break
                await asyncio.sleep(0.01)
            await asyncio.sleep(0.05)
            spatial.process()
            flat.process()
            return (spatial.counters.received, len(spatial.cells), flat.counters.received,
                    flat.counters.dropped.get(filters.OUT_OF_COMM_RANGE, 0))

    received, n_cells, flat_received, flat_dropped = run(main())
    assert flat_received >= 40 and flat_dropped == flat_received   # the far states did flow
    assert received == 0 and 0 < n_cells <= 27
