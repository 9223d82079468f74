"""The agent's status pacing (agent/publishing.py): per second of the link's
clock, never slower than STATUS_MAX_WALL_S of wall time. A one-module unit test:
the agent is a stand-in with the three things the loop reads."""
import asyncio
import time
from types import SimpleNamespace

from swarmctl.agent import publishing


def statuses_in(seconds_wall: float, clock_rate: float, period_s: float = 0.5) -> int:
    wall0 = time.monotonic()
    sent = []
    agent = SimpleNamespace(_done=False,
                            options=SimpleNamespace(clock=lambda: clock_rate * (time.monotonic() - wall0)))
    agent._publish_status = lambda: sent.append(time.monotonic())

    async def main():
        stop = asyncio.Event()
        task = asyncio.create_task(publishing.status_loop(agent, stop, period_s))
        await asyncio.sleep(seconds_wall)
        stop.set()
        await asyncio.wait_for(task, 5.0)
    asyncio.run(main())
    return len(sent)


def test_a_slowed_world_pays_for_statuses_per_vehicle_second_not_per_wall_second():
    # 0.1x: 3.2 s of wall is 0.32 s of vehicle time; the 2 Hz status of wall time sent 7,
    # per vehicle second it is the first one and the wall floor's (every 1.5 s)
    n = statuses_in(3.2, 0.1)
    assert 2 <= n <= 4, n
    assert publishing.STATUS_MAX_WALL_S < 3.0       # a monitor's default stale time


def test_real_time_keeps_the_configured_rate():
    n = statuses_in(3.2, 1.0)
    assert 6 <= n <= 8, n


def test_a_sped_up_world_is_not_paid_more_than_the_rate_of_wall_time():
    n = statuses_in(2.2, 10.0)
    assert 4 <= n <= 6, n
