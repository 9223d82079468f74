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
