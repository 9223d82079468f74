"""Helpers of the bus tests: bounded asyncio runs, polling, meshed local peers."""
from __future__ import annotations

import asyncio
import time
from typing import Awaitable, Callable

from swarmctl.bus.session import free_tcp_port, local_peer_spec, open_session

WAIT_S = 10.0  # upper bound of any "until" loop; tests pass long before


def run(coro: Awaitable, timeout_s: float = 20.0):
    """Run ``coro`` on a fresh loop, bounded by ``timeout_s``."""
    async def bounded():
        async with asyncio.timeout(timeout_s) as cm:
            result = await coro
        if cm.expired():  # the cancel was swallowed somewhere: still a failure
            raise AssertionError(f"timed out after {timeout_s} s (cancellation swallowed)")
        return result
    return asyncio.run(bounded())


async def until(pred: Callable[[], bool], timeout_s: float = WAIT_S, step_s: float = 0.01,
                action: Callable[[], None] | None = None) -> None:
    """Poll ``pred`` (running ``action`` between polls) until true; fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        if action is not None:
            action()
        await asyncio.sleep(step_s)


def open_mesh(n: int):
    """``n`` peer sessions on 127.0.0.1 free ports, each connected to all earlier ones;
    returns them once every session sees the n-1 others."""
    ports = [free_tcp_port() for _ in range(n)]
    sessions = [open_session(local_peer_spec(ports[i], ports[:i])) for i in range(n)]
    deadline = time.monotonic() + WAIT_S
    while any(len(s.info.peers_zid()) < n - 1 for s in sessions):
        if time.monotonic() > deadline:
            for s in sessions:
                s.close()
            raise AssertionError("peers did not mesh")
        time.sleep(0.01)
    return sessions
