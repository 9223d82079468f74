"""The lockstep gate alone (sitl_bridge/clock.py), on stand-in vehicles: when the
next frame may run, given who streams and who has sent a setpoint since the last."""
from __future__ import annotations

import asyncio
import time

from sitl_bridge.clock import LockstepGate


class Streamer:
    def __init__(self):
        self.setpoints_since_frame = 0

    def is_streaming(self) -> bool:
        return True


def frame(vehicles):
    for v in vehicles:
        v.setpoints_since_frame = 0


def send(gate, v):
    """A setpoint reaches vehicle ``v`` (the bridge then notifies its gate)."""
    v.setpoints_since_frame += 1
    gate.notify()


def test_a_silent_client_costs_one_timeout_and_is_waited_for_again_once_it_sends():
    """Two streaming vehicles; b's agent stops. The first wait runs its whole timeout;
    the next frames run as soon as a has sent (b is not waited for per frame until it
    leaves the streaming set, 0.5 s of vehicle time later: 25 timeouts before). When b
    sends again it is waited for again. With both silent the wait is the whole timeout
    (the world does not run ahead of its clients)."""
    async def body():
        gate = LockstepGate(timeout_s=0.3, idle_s=0.001)
        a, b = Streamer(), Streamer()
        loop = asyncio.get_running_loop()
        waits = []
        for k in range(4):                       # b silent from the start
            frame((a, b))
            loop.call_later(0.01, send, gate, a)
            t0 = time.monotonic()
            await gate.wait((a, b))
            waits.append(time.monotonic() - t0)
        frame((a, b))
        b.setpoints_since_frame = 1              # b is back, a's setpoint comes late
        loop.call_later(0.05, send, gate, a)
        t0 = time.monotonic()
        await gate.wait((a, b))
        back = time.monotonic() - t0
        frame((a, b))
        loop.call_later(0.01, send, gate, a)
        t0 = time.monotonic()
        await gate.wait((a, b))                  # b is waited for again: a timeout
        b_waited = time.monotonic() - t0
        frame((a, b))
        t0 = time.monotonic()
        await gate.wait((a, b))                  # both silent (both missed now)
        none = time.monotonic() - t0
        return waits, back, b_waited, none, gate.timeouts
    waits, back, b_waited, none, timeouts = asyncio.run(body())
    assert waits[0] >= 0.28                      # the one timeout b costs
    assert all(w < 0.2 for w in waits[1:])       # then a's setpoint runs the frame
    assert 0.04 < back < 0.2                     # b sent: a is still waited for
    assert b_waited >= 0.28 and none >= 0.28
    assert timeouts == 3


def test_a_released_gate_no_longer_waits_for_its_clients():
    """At a run's end the agents stop answering: the frame after release() runs after
    idle_s, and a wait already in progress ends at once (without release the first
    such frame waited its whole timeout, and every later one too, all having missed)."""
    async def body():
        gate = LockstepGate(timeout_s=0.5, idle_s=0.001)
        a = Streamer()
        loop = asyncio.get_running_loop()
        frame((a,))
        loop.call_later(0.05, gate.release)
        t0 = time.monotonic()
        await gate.wait((a,))                    # in progress when released
        in_progress = time.monotonic() - t0
        waits = []
        for _ in range(3):
            frame((a,))
            t0 = time.monotonic()
            await gate.wait((a,))
            waits.append(time.monotonic() - t0)
        return in_progress, waits, gate.timeouts
    in_progress, waits, timeouts = asyncio.run(body())
    assert in_progress < 0.3 and max(waits) < 0.2 and timeouts == 0, (in_progress, waits)


def test_a_speed_cap_spaces_ready_frames_by_min_period_and_a_slow_client_is_not_delayed_more():
    """``min_period_s`` (``lockstep_max_speedup``): with the setpoint always there, frames
    still run no closer than min_period_s of wall time (20 frames of 0.02 s at 10x real
    time: 2 ms apart at least, 38 ms in all); without the cap they run at once. A client
    slower than the cap costs its own wait only: the cap adds nothing on top."""
    async def body(min_period_s, client_s=0.0):
        gate = LockstepGate(timeout_s=0.3, idle_s=0.001, min_period_s=min_period_s)
        a = Streamer()
        loop = asyncio.get_running_loop()
        starts = []
        for _ in range(20):
            frame((a,))
            if client_s:
                loop.call_later(client_s, send, gate, a)
            else:
                a.setpoints_since_frame = 1
            await gate.wait((a,))
            starts.append(time.monotonic())
        return [b - a for a, b in zip(starts, starts[1:])]

    capped = asyncio.run(body(0.002))
    assert min(capped) >= 0.002 - 1e-4 and sum(capped) >= 19 * 0.002 - 1e-3, capped
    free = asyncio.run(body(None))
    assert sum(free) < 19 * 0.002, free          # nothing else spaces them
    slow = asyncio.run(body(0.002, client_s=0.01))
    assert min(slow) >= 0.01 - 1e-3 and max(slow) < 0.01 + 0.002 + 0.05, slow
