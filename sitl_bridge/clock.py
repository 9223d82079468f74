"""When the next control frame may run: real time (x speedup) or lockstep.

Real time: frame k runs at wall time ``t0 + k * frame_s / speedup``; a late
frame runs at once and counts as an overrun (``lag_s`` = how late). After
falling more than 1 s behind the schedule restarts (counted) instead of
bursting.

Lockstep: the next frame runs as soon as every vehicle that *is streaming*
setpoints (one within ``stream_window_s`` of vehicle time) has received a
setpoint newer than the last frame, or when ``lockstep_timeout_s`` of wall
time has passed (default 0.1 s: a stalled client never stalls the bridge; one
that let a wait run out is not waited for again until it sends).
While nobody streams, a frame runs every ``lockstep_idle_s`` of wall time
(default 20 ms: about real time). Every wait is bounded by the larger of the
two. ``min_period_s`` (``lockstep_max_speedup``): frames no closer than this in
wall time, so a lockstep world runs no faster than that many times real time (an
operator at a terminal, or a page, keeps up with it). See docs/bridge.md.
"""
from __future__ import annotations

import asyncio


class RealtimePacer:
    def __init__(self, frame_s: float, speedup: float):
        if not speedup > 0:
            raise ValueError("speedup must be > 0")
        self.period_s = frame_s / speedup
        self._t0: float | None = None
        self._k = 0
        self.overruns = 0
        self.resyncs = 0
        self.max_lag_s = 0.0
        self.lag_sum_s = 0.0

    async def wait(self) -> None:
        loop = asyncio.get_running_loop()
        now = loop.time()
        if self._t0 is None:
            self._t0, self._k = now, 0
        self._k += 1
        target = self._t0 + self._k * self.period_s
        delay = target - now
        if delay > 0:
            await asyncio.sleep(delay)
            return
        lag = -delay
        self.overruns += 1
        self.lag_sum_s += lag
        self.max_lag_s = max(self.max_lag_s, lag)
        if lag > 1.0:
            self.resyncs += 1
            self._t0, self._k = now, 0
        await asyncio.sleep(0)   # let I/O callbacks run


class LockstepGate:
    """``idle_s``: wall time per frame while no vehicle streams (pre-flight,
    take-off under the autopilot's own control); ``None``: ``timeout_s``.

    A streaming vehicle that let a wait run out is not waited for again until its
    next setpoint arrives (``missed``): a dead or stopped client costs the world
    one timeout, not one per frame until it leaves the streaming set, so the
    timeout can be long enough for a loaded host's slowest agent. When every
    streaming vehicle has missed, the wait runs its whole timeout: the world
    never runs ahead of its clients at frame-loop speed. ``release()``: the clients
    are done (a run's end); from then on every frame runs after ``idle_s``."""

    def __init__(self, timeout_s: float, idle_s: float | None = None,
                 min_period_s: float | None = None):
        self.timeout_s = timeout_s
        self.idle_s = timeout_s if idle_s is None else idle_s
        self.min_period_s = min_period_s
        self._last_frame_at: float | None = None
        self._event = asyncio.Event()
        self.timeouts = 0
        self._missed: set[int] = set()     # id() of the vehicles that let a wait run out
        self.released = False

    def notify(self) -> None:
        self._event.set()

    def release(self) -> None:
        self.released = True
        self._event.set()

    async def wait(self, vehicles) -> None:
        await self._wait_ready(vehicles)
        if self.min_period_s is None:
            return
        loop = asyncio.get_running_loop()
        if self._last_frame_at is not None:
            delay = self._last_frame_at + self.min_period_s - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
        self._last_frame_at = loop.time()

    async def _wait_ready(self, vehicles) -> None:
        if self.released:
            await asyncio.sleep(self.idle_s)
            return
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.timeout_s
        missed = self._missed
        while True:
            streaming = [v for v in vehicles if v.is_streaming()]
            for v in streaming:
                if v.setpoints_since_frame > 0:
                    missed.discard(id(v))
            waited = [v for v in streaming if id(v) not in missed] or streaming
            if streaming and all(v.setpoints_since_frame > 0 for v in waited):
                return
            idle_deadline = deadline - self.timeout_s + self.idle_s
            if not streaming and loop.time() >= idle_deadline:
                return
            remaining = (deadline if streaming else min(deadline, idle_deadline)) - loop.time()
            if remaining <= 0:
                if streaming:
                    self.timeouts += 1
                    missed.update(id(v) for v in waited if v.setpoints_since_frame == 0)
                return
            self._event.clear()
            try:
                await asyncio.wait_for(self._event.wait(), remaining)
            except TimeoutError:
                pass
            if self.released:
                return
