"""Deadlines of a link's waits, measured on the link's clock.

A real autopilot's link runs on wall time. When the world is simulated in the
same process (``swarmctl run --lockstep``) the link's clock is the simulator's,
and the autopilot's own rules run on it: PX4 reports a new mode in its next
HEARTBEAT (1 Hz of vehicle time) and wants a second of setpoints before
OFFBOARD. A loaded host slows the world, so a wait of 15 s must mean 15 s of
vehicle time there, not the fraction of a vehicle second that 15 s of wall
time is at 0.06x. A simulated clock that stops still ends the wait: after
``WALL_CAP_FACTOR`` times the timeout of wall time.
"""
from __future__ import annotations

import asyncio
import time
from typing import Callable

WALL_CAP_FACTOR = 50.0      # a stalled simulated clock: the wait ends after 50x its timeout
PAUSE_POLL_S = 0.01         # how often a pause on a simulated clock looks at it (wall)


class Deadline:
    """``timeout_s`` from now on ``clock``; on a clock other than wall time also
    at most ``WALL_CAP_FACTOR * timeout_s`` of wall time."""

    def __init__(self, timeout_s: float, clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.monotonic):
        self.timeout_s = float(timeout_s)
        self._clock, self._wall = clock, wall
        self._t0, self._wall0 = clock(), wall()
        self._wall_cap_s = self.timeout_s * (1.0 if clock is wall else WALL_CAP_FACTOR)

    def left_s(self) -> float:
        """Seconds left on the link's clock (<= 0: expired, also by the wall cap)."""
        on_clock = self.timeout_s - (self._clock() - self._t0)
        if self._wall() - self._wall0 >= self._wall_cap_s:
            return min(on_clock, 0.0)
        return on_clock

    def expired(self) -> bool:
        return self.left_s() <= 0.0


async def pause(seconds: float, clock: Callable[[], float] = time.monotonic,
                wall: Callable[[], float] = time.monotonic) -> None:
    """Sleep ``seconds`` of the link's clock (a retry's pause: ArduPilot's EKF settles
    in vehicle time), at most ``seconds`` of wall time: a world faster than real time
    (a lockstep bridge while nobody streams) retries when its own time says so; a
    slower one retries more often in its time, never later than on a real link."""
    if clock is wall:
        await asyncio.sleep(seconds)
        return
    t_end, wall_end = clock() + seconds, wall() + seconds
    while clock() < t_end and (left := wall_end - wall()) > 0:
        await asyncio.sleep(min(PAUSE_POLL_S, left))
