"""Deadline: a wait's timeout on the link's clock, bounded in wall time."""
from swarmctl.link.deadline import WALL_CAP_FACTOR, Deadline


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_timeout_counts_the_links_clock_not_wall_time():
    sim, wall = Clock(), Clock()
    d = Deadline(2.0, sim, wall)
    wall.t += 10.0                  # the world ran at 0.1x: 1 s of its time in 10 s of ours
    sim.t += 1.0
    assert d.left_s() == 1.0 and not d.expired()
    sim.t += 1.0
    assert d.expired()


def test_a_stalled_simulated_clock_still_ends_the_wait():
    sim, wall = Clock(), Clock()
    d = Deadline(2.0, sim, wall)
    wall.t += 2.0 * WALL_CAP_FACTOR - 0.01
    assert not d.expired()
    wall.t += 0.02
    assert d.expired() and d.left_s() == 0.0


def test_on_wall_time_the_timeout_is_the_wall_timeout():
    wall = Clock()
    d = Deadline(2.0, wall, wall)
    wall.t += 2.0
    assert d.expired()


def _pause_wall_s(seconds, clock):
    import asyncio
    import time

    from swarmctl.link.deadline import pause

    async def main():
        t0 = time.monotonic()
        await pause(seconds, clock)
        return time.monotonic() - t0
    return asyncio.run(main())


def test_a_retry_pause_on_a_simulated_clock_ends_when_its_time_has_passed():
    """A world running 10x real time (a lockstep bridge while nobody streams): 1 s of its
    time passes in 0.1 s of ours, and the pause ends then, not after 1 s of wall time
    (an arm refused until the emulated EKF is ready was retried 9 vehicle seconds later)."""
    import time
    w0 = time.monotonic()
    took = _pause_wall_s(1.0, lambda: 10.0 * (time.monotonic() - w0))
    assert 0.09 <= took < 0.6, took


def test_a_retry_pause_is_never_longer_than_its_wall_time():
    """A stopped (or slow) simulated clock: the pause still ends after its seconds of
    wall time, as on a real link; on wall time it is a plain sleep."""
    import time
    took = _pause_wall_s(0.3, lambda: 5.0)
    assert 0.29 <= took < 0.9, took
    assert 0.29 <= _pause_wall_s(0.3, time.monotonic) < 0.9
