"""Small asyncio helpers shared by the I/O edges."""
from __future__ import annotations

import asyncio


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
