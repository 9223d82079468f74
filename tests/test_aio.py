"""swarmctl.aio: the bounded waits every agent loop polls with."""
from __future__ import annotations

import asyncio
import time

from swarmctl.aio import wait_any


def test_wait_any_ends_on_the_event_or_the_timeout_and_leaves_no_task_behind():
    async def body():
        stop, other = asyncio.Event(), asyncio.Event()
        t0 = time.monotonic()
        await wait_any(stop, None, 0.05)                 # timeout, nothing set
        waited = time.monotonic() - t0
        asyncio.get_running_loop().call_later(0.02, stop.set)
        t0 = time.monotonic()
        await wait_any(stop, None, 5.0)                  # the event ends it early
        early = time.monotonic() - t0
        stop.clear()
        asyncio.get_running_loop().call_later(0.02, other.set)
        t0 = time.monotonic()
        await wait_any(stop, other, 5.0)                 # either of two events
        either = time.monotonic() - t0
        await asyncio.sleep(0)
        left = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        return waited, early, either, left
    waited, early, either, left = asyncio.run(body())
    assert waited >= 0.045 and early < 2.0 and either < 2.0
    assert left == []      # the waits' helper tasks are cancelled and gone
