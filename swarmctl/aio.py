"""Small asyncio helpers shared by the I/O edges."""
from __future__ import annotations

import asyncio
import signal
from dataclasses import dataclass, field


async def cancel_and_wait(task: asyncio.Task) -> None:
    """Cancel a task we own and wait until it has ended. Its CancelledError is
    swallowed unless the caller is itself being cancelled, which then propagates."""
    task.cancel()
    try:
        await task
    except asyncio.CancelledError:
        me = asyncio.current_task()
        if me is not None and me.cancelling():
            raise


async def wait_any(stop: asyncio.Event, other: asyncio.Event | None, timeout_s: float) -> None:
    """Until ``stop`` or ``other`` is set, or ``timeout_s`` has passed."""
    if other is None:
        # one event: no task per wait (agents poll with this many times a second)
        try:
            async with asyncio.timeout(timeout_s):
                await stop.wait()
        except TimeoutError:
            pass
        return
    waits = [asyncio.ensure_future(stop.wait()), asyncio.ensure_future(other.wait())]
    try:
        await asyncio.wait(waits, timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for w in waits:
            w.cancel()


@dataclass
class StopRequest:
    """A request to end a run or a monitor now (a signal handler sets it), and why."""

    event: asyncio.Event = field(default_factory=asyncio.Event)
    reason: str = ""

    def request(self, reason: str) -> None:
        if not self.event.is_set():
            self.reason = reason
            self.event.set()


def signal_of(req: StopRequest | None) -> signal.Signals | None:
    """The signal that set ``req`` (None: not set by a signal)."""
    if req is None or req.reason not in signal.Signals.__members__:
        return None
    return signal.Signals[req.reason]


def signal_stop_request(loop: asyncio.AbstractEventLoop) -> StopRequest:
    """A StopRequest set by SIGINT/SIGTERM (main thread only); a second signal
    falls back to the default action (the handlers are removed after the first)."""
    req = StopRequest()

    def on_signal(sig):
        for s in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(s)
        req.request(signal.Signals(sig).name)
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, on_signal, sig)
    return req
