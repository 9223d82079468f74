"""Lockstep runs: ``NeighbourBus.wait_for_frame`` over real Zenoh sessions.

The fact checked: an agent of a lockstep run steps on neighbour states at most
``lag_frames`` frames old (here 1: the previous frame), however late Zenoh
delivers them on wall time (the world's
clock waits for the agents, so a late delivery must not age a neighbour by
seconds of vehicle time and expire it); a neighbour that stopped sending costs
no wait, and the wait is bounded.
"""
from __future__ import annotations

import asyncio
import time

import pytest

from swarmctl.bus.filters import ManualClock, NeighbourParams
from swarmctl.bus.neighbours import NeighbourBus

from _bus_helpers import run, until

pytestmark = pytest.mark.integration

ZERO = (0.0, 0.0, 0.0)
DT = 0.02


def params():
    return NeighbourParams(comm_radius_m=50.0, detection_range_m=60.0, timeout_s=0.5)


def test_waits_for_the_previous_frame_then_stops_waiting_for_a_silent_sender(mesh3):
    a_sess, b_sess, _ = mesh3

    async def main():
        async with NeighbourBus(a_sess, "sync1", 1, params(), ManualClock(1.0)) as a, \
                NeighbourBus(b_sess, "sync1", 2, params()) as b:
            a.set_own_position(ZERO)
            def frame_k_minus_1():                                # 0.98 s, until a hears it
                b.publish_own(0.98, (5.0, 0.0, 0.0), ZERO)        # (the first puts of a new
                a.process()                                       # publisher may be missed)
            await until(lambda: 2 in a.neighbours(), action=frame_k_minus_1)

            # frame k+1 = 1.02 s: b's 1.00 s state is late; it arrives 0.15 s (wall) later
            async def late():
                await asyncio.sleep(0.15)
                b.publish_own(1.00, (6.0, 0.0, 0.0), ZERO)
            sender = asyncio.ensure_future(late())
            w0 = time.monotonic()
            assert await a.wait_for_frame(1.02, DT, 5.0, lag_frames=1)
            waited = time.monotonic() - w0
            await sender
            assert waited >= 0.14                                 # it did wait for it
            assert a.neighbours()[2].state.t_s == pytest.approx(1.00)

            # the default tolerates a few frames of lag (a skipped step is no reason to wait):
            # 1.00 at 1.06 s is three frames old, inside its five
            w0 = time.monotonic()
            assert await a.wait_for_frame(1.06, DT, 5.0)
            assert time.monotonic() - w0 < 1.0
            # b falls silent: at 1.04 s its newest (1.00) is two frames old -> one bounded wait
            w0 = time.monotonic()
            assert not await a.wait_for_frame(1.04, DT, 0.1, lag_frames=1)
            assert 0.09 <= time.monotonic() - w0 < 2.0
            # one frame later it is no longer expected: no wait at all
            w0 = time.monotonic()
            assert await a.wait_for_frame(1.06, DT, 5.0, lag_frames=1)
            assert time.monotonic() - w0 < 1.0

    run(main())
