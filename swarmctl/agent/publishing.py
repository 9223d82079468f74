"""What an agent tells the others besides its control loop's states: its own
state while it is not streaming setpoints (so neighbours never expire it) and
its status for operators and monitors."""
from __future__ import annotations

import asyncio
import time

from ..aio import wait_any
from ..bus.codec import FLAG_READY
from .lifecycle import Phase

# the longest wall-time gap between two statuses (a monitor's default stale time is 3 s)
STATUS_MAX_WALL_S = 1.5


async def state_publisher(agent, stop: asyncio.Event) -> None:
    """While the controller is not streaming (take-off, ready, hand-over to
    OFFBOARD/GUIDED, hold), keep telling neighbours where we are (s = 0),
    at the control rate of vehicle time, so they never expire us."""
    period = 1.0 / agent.cfg.controller.rate_hz
    last_t = -1e9
    seq = agent.link.position_seq
    while not stop.is_set() and not agent._done:
        if agent.engaged:   # the control loop publishes; do not wake on every message
            await wait_any(stop, None, 0.05)
            continue
        got = await agent._telemetry(stop, seq, 0.2)
        if got is None:
            await wait_any(stop, None, 0.05)
            continue
        st, seq = got
        t = st.time_boot_ms / 1000.0
        if not agent.engaged and t - last_t >= period - 1e-9:
            last_t = t
            flags = FLAG_READY if agent.phase in (Phase.READY, Phase.FORMATION) else 0
            agent.bus.publish_own(t, st.p_enu_m, st.v_enu_mps, flags=flags)


async def status_loop(agent, stop: asyncio.Event, period_s: float) -> None:
    """A status every ``period_s`` of the link's clock (per vehicle second when
    the world is simulated in-process: a slowed world does not pay for more
    statuses per vehicle second) and of wall time (nor does a sped-up one), and
    at least every STATUS_MAX_WALL_S of wall time, so a monitor on wall time
    never takes the agent for silent."""
    clock = agent.options.clock
    while not stop.is_set() and not agent._done:
        note_out_of_range(agent)
        agent._publish_status()
        t0, wall0 = clock(), time.monotonic()
        while not stop.is_set() and not agent._done:
            wall_left = STATUS_MAX_WALL_S - (time.monotonic() - wall0)
            if clock() - t0 >= period_s or wall_left <= 0:
                break
            await wait_any(stop, None, min(period_s, wall_left))


def note_out_of_range(agent) -> None:
    """Say once per field that an own state went beyond the bus codec's range (the bus
    mended or skipped it and counts it: status ``own_state_out_of_range``)."""
    bus = getattr(agent, "bus", None)
    if bus is None or not bus.own_out_of_range:
        return
    said = agent.__dict__.setdefault("_out_of_range_said", set())
    for name, n in sorted(bus.own_out_of_range.items()):
        if name not in said:
            said.add(name)
            what = ("clamped to the codec's range and sent" if name in ("velocity", "sliding")
                    else "that state not sent")
            agent._log("fault", f"own {name} beyond the bus codec's range ({n} so far): {what}; "
                                "flying on (counted in status own_state_out_of_range)")
