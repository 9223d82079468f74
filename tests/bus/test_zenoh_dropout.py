"""Range dropout, expiry, loss and latency over real Zenoh sessions
(three peers in this process, tcp on 127.0.0.1 free ports)."""
from __future__ import annotations

import asyncio

import pytest

from swarmctl.bus import filters
from swarmctl.bus.filters import LinkModel, LinkParams, ManualClock, NeighbourParams
from swarmctl.bus.neighbours import NeighbourBus, ObstaclePublisher

from _bus_helpers import run, until

pytestmark = pytest.mark.integration

ZERO = (0.0, 0.0, 0.0)


def params(**kw):
    p = dict(comm_radius_m=10.0, detection_range_m=30.0, timeout_s=0.5)
    p.update(kw)
    return NeighbourParams(**p)


def test_beyond_delta_not_heard_within_heard_then_expires(mesh3):
    a_sess, b_sess, c_sess = mesh3
    clock = ManualClock(0.0)

    async def main():
        async with NeighbourBus(a_sess, "drop1", 1, params(), clock) as a, \
                NeighbourBus(b_sess, "drop1", 2, params()) as b, \
                NeighbourBus(c_sess, "drop1", 3, params()) as c:
            a.set_own_position(ZERO)
            t = [0.0]

            def both_publish():
                t[0] += 0.01
                b.publish_own(t[0], (6.0, 0.0, 0.0), ZERO)    # 6 m  < Delta = 10 m
                c.publish_own(t[0], (0.0, 0.0, 14.0), ZERO)   # 14 m > Delta

            await until(lambda: 2 in a.neighbours()
                        and a.counters.dropped[filters.OUT_OF_COMM_RANGE] >= 5,
                        action=both_publish)
            # the last publication of each has arrived (newest sent time, before any filter):
            # nothing still in flight can land after the clock moves
            await until(lambda: a.table.sent_t_s.get(2) == t[0] and a.table.sent_t_s.get(3) == t[0],
                        action=a.process)
            assert set(a.neighbours()) == {2}               # 3 was sent, never heard
            assert a.neighbours()[2].state.position_enu_m == (6.0, 0.0, 0.0)

            # B flies beyond Delta: its states are now dropped, the old one ages out
            clock.advance(0.3)
            dropped0 = a.counters.dropped[filters.OUT_OF_COMM_RANGE]

            def b_away():
                t[0] += 0.01
                b.publish_own(t[0], (10.5, 0.0, 0.0), ZERO)

            await until(lambda: a.counters.dropped[filters.OUT_OF_COMM_RANGE] >= dropped0 + 5,
                        action=b_away)
            a.process()
            assert 2 in a.neighbours()                      # not yet: 0.3 s < timeout 0.5 s
            clock.advance(0.25)
            a.process()
            assert a.neighbours() == {}
            assert a.counters.expired == 1

    run(main())


def test_thirty_percent_loss_seeded(mesh3):
    a_sess, b_sess, _ = mesh3
    link = LinkParams(loss_prob=0.3, seed=1234)

    async def main():
        async with NeighbourBus(a_sess, "loss1", 1, params(link=link)) as a, \
                NeighbourBus(b_sess, "loss1", 2, params()) as b:
            a.set_own_position(ZERO)
            k = [0]

            def one():
                k[0] += 1
                b.publish_own(k[0] * 0.01, (1.0, 0.0, 0.0), ZERO)

            await until(lambda: a.counters.received >= 1, action=one)   # route is up
            sent_before = k[0]
            for _ in range(400):
                one()
                await asyncio.sleep(0.001)                   # paced: DROP congestion control
            await until(lambda: a.counters.received >= 300)
            await asyncio.sleep(0.1)
            a.process()
            lost = a.counters.dropped[filters.SIMULATED_LOSS]
            kept = a.counters.delivered
            n = lost + kept
            assert n == a.counters.received - sum(
                v for r, v in a.counters.dropped.items() if r != filters.SIMULATED_LOSS)
            assert n >= 300 and k[0] - sent_before == 400
            # deterministic given the number that reached the link stage
            model = LinkModel(link)
            assert lost == sum(model.delay_or_drop() is None for _ in range(n))
            assert 0.2 < lost / n < 0.4

    run(main())


def test_latency_delays_delivery_on_injected_clock(mesh3):
    a_sess, b_sess, _ = mesh3
    clock = ManualClock(50.0)

    async def main():
        async with NeighbourBus(a_sess, "lat1", 1, params(link=LinkParams(latency_s=0.25),
                                                         timeout_s=5.0), clock) as a, \
                NeighbourBus(b_sess, "lat1", 2, params()) as b:
            a.set_own_position(ZERO)
            seq = [0]

            def one():
                seq[0] += 1
                b.publish_own(float(seq[0]), (1.0, 0.0, 0.0), ZERO)

            await until(lambda: a.table.pending_count() >= 1, action=one)
            await asyncio.sleep(0.05)          # wall time passes, injected clock does not
            a.process()
            assert a.neighbours() == {}
            clock.advance(0.2)
            a.process()
            assert a.neighbours() == {}
            clock.advance(0.06)
            a.process()
            heard = a.neighbours()[2]
            assert heard.heard_at_s == pytest.approx(50.26)

    run(main())


def test_obstacles_within_detection_range(mesh3):
    a_sess, b_sess, _ = mesh3

    async def main():
        pub = ObstaclePublisher(b_sess, "obs1")
        try:
            async with NeighbourBus(a_sess, "obs1", 1, params()) as a:
                a.set_own_position(ZERO)

                def both():
                    pub.publish("near", 0.0, (20.0, 0.0, 0.0), ZERO, 2.0)
                    pub.publish("far", 0.0, (40.0, 0.0, 0.0), ZERO, 2.0)

                await until(lambda: "near" in a.obstacles()
                            and a.counters.dropped[filters.OUT_OF_DETECTION_RANGE] >= 3,
                            action=both)
                assert list(a.obstacles()) == ["near"]
                assert a.obstacles()["near"].obstacle.radius_m == 2.0
        finally:
            pub.close()

    run(main())


def test_queue_overflow_dropped_and_counted(mesh3):
    a_sess, b_sess, _ = mesh3

    async def main():
        async with NeighbourBus(a_sess, "ovf1", 1, params(), queue_max=4) as a, \
                NeighbourBus(b_sess, "ovf1", 2, params()) as b:
            a.set_own_position(ZERO)
            k = [0]

            def one():
                k[0] += 1
                b.publish_own(k[0] * 0.01, (1.0, 0.0, 0.0), ZERO)

            await until(lambda: 2 in a.neighbours(), action=one)
            # block the loop so samples pile up in the bounded ring
            for _ in range(50):
                one()
            import time
            time.sleep(0.3)
            await until(lambda: a.counters.dropped[filters.QUEUE_OVERFLOW] > 0)
            assert a.counters.dropped[filters.QUEUE_OVERFLOW] <= 50

    run(main())


def test_mixed_fleet_range_dropout_per_pair(mesh3):
    """Real sessions, a mixed fleet: 1 and 2 carry 10 m radios, 3 a 6 m one. All three 8 m
    from each other's positions as published: 1 hears 2 (min(10, 10) = 10 m) and not 3
    (min(10, 6) = 6 m), and 3 hears neither of them (its own 6 m)."""
    a_sess, b_sess, c_sess = mesh3
    radii = ((1, 10.0), (2, 10.0), (3, 6.0))

    async def main():
        async with NeighbourBus(a_sess, "mixed1", 1, params(neighbour_comm_m=radii)) as a, \
                NeighbourBus(b_sess, "mixed1", 2, params(neighbour_comm_m=radii)) as b, \
                NeighbourBus(c_sess, "mixed1", 3, params(comm_radius_m=6.0,
                                                         neighbour_comm_m=radii)) as c:
            a.set_own_position(ZERO)
            c.set_own_position((0.0, 8.0, 0.0))
            t = [0.0]

            def all_publish():
                t[0] += 0.01
                a.publish_own(t[0], ZERO, ZERO)
                b.publish_own(t[0], (8.0, 0.0, 0.0), ZERO)
                c.publish_own(t[0], (0.0, 8.0, 0.0), ZERO)

            await until(lambda: 2 in a.neighbours()
                        and a.counters.dropped[filters.OUT_OF_COMM_RANGE] >= 5
                        and c.counters.dropped[filters.OUT_OF_COMM_RANGE] >= 10,
                        action=all_publish)
            await until(lambda: all(x.table.sent_t_s.get(k) == t[0]
                                    for x, ks in ((a, (2, 3)), (c, (1, 2))) for k in ks),
                        action=lambda: (a.process(), c.process()))
            assert set(a.neighbours()) == {2}
            assert c.neighbours() == {}

    run(main())


def test_the_pump_backs_off_while_the_agent_drains_and_takes_over_when_it_stops(mesh3):
    """A control loop drains its bus before every step. On a slowed fleet its frames are
    tens to hundreds of ms apart (here 30 ms, then 150 ms); the pump must not drain between
    them every 10 ms tick (for 100 agents, thousands of drains a second for nothing): at
    most once per PUMP_BACKOFF_MAX_S while the agent drains. Once the loop has stopped
    draining, the pump drains on its own again, so a neighbour is still heard without
    anyone calling process()."""
    a_sess, b_sess, _ = mesh3

    async def main():
        async with NeighbourBus(a_sess, "pump1", 1, params(timeout_s=5.0), tick_s=0.01) as a, \
                NeighbourBus(b_sess, "pump1", 2, params(timeout_s=5.0), tick_s=0.01) as b:
            a.set_own_position(ZERO)
            drains = []
            for frame_s in (0.03, 0.15):                          # the agent's loop
                n0, t0 = a.pump_drains, asyncio.get_running_loop().time()
                while asyncio.get_running_loop().time() - t0 < 1.5:
                    a.process()
                    await asyncio.sleep(frame_s)
                drains.append(a.pump_drains - n0)
            b.publish_own(1.0, (3.0, 0.0, 0.0), ZERO)                 # nobody drains now
            await until(lambda: a.neighbours().get(2) is not None, timeout_s=4.0)
            return drains, a.pump_drains - sum(drains)
    (fast, slow), after = run(main())
    assert fast <= 2                                  # the tick rule drained ~100 times
    assert slow <= 1.5 / 0.15 + 1        # one per 150 ms frame gap (every 10 ms tick: ~75)
    assert after >= 1                                 # and took over once the loop stopped
