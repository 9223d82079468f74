"""The live page's server (``web.server.LiveServer``) on its own loop in a thread, serving
a fixed snapshot on a loopback port, for the page tests that drive a browser at it."""
from __future__ import annotations

import asyncio
import threading

from swarmctl.web.server import LiveServer


class ServedSnapshot:
    """``LiveServer(snapshot, 127.0.0.1, a free port)`` running until :meth:`close`;
    ``.srv.url`` is the page."""

    def __init__(self, snapshot):
        self._snapshot = snapshot
        self.ready = threading.Event()
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_until_complete, args=(self._run(),),
                                       daemon=True)
        self.thread.start()
        assert self.ready.wait(10), "live server did not start"

    async def _run(self):
        self.srv = LiveServer(self._snapshot, "127.0.0.1", 0, hz=5.0)
        await self.srv.start()
        self.stop = asyncio.Event()
        self.ready.set()
        task = asyncio.create_task(self.srv.run())
        await self.stop.wait()
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)

    def close(self):
        self.loop.call_soon_threadsafe(self.stop.set)
        self.thread.join(10)
