"""One vehicle's end of the bus (``NeighbourBus``) on one in-process Zenoh session (a
session delivers its own puts to its own subscribers: no other peer, no port of
another process), one fact per test: what is sent and counted, the cells listened to
and published in, the lockstep wait's bounds (fed through the table, times exact in
binary), a session lost under the bus, and the obstacle publisher."""
from __future__ import annotations

import asyncio
import logging
from types import SimpleNamespace

import pytest
import zenoh
from _bus_helpers import open_mesh, run, until

from swarmctl.bus import codec
from swarmctl.bus import neighbours as N
from swarmctl.bus.cells import CellGrid
from swarmctl.bus.codec import VehicleState
from swarmctl.bus.feed import StateFeed
from swarmctl.bus.filters import ManualClock, NeighbourParams
from swarmctl.bus.keys import state_key
from swarmctl.bus.neighbours import NeighbourBus, ObstaclePublisher
from swarmctl.bus.records import VehicleStatus
from swarmctl.bus.session import (
    all_cell_states_key,
    all_obstacles_key,
    all_states_key,
    cell_state_key,
    cell_states_key,
    obstacle_key,
    status_key,
)

ZERO = (0.0, 0.0, 0.0)
GRID = CellGrid(cell_m=12.0, comm_radius_m=10.0, margin_m=1.0)


@pytest.fixture(scope="module")
def session():
    (s,) = open_mesh(1)
    yield s
    s.close()


def params(**kw):
    return NeighbourParams(**{"comm_radius_m": 50.0, "detection_range_m": 60.0,
                              "timeout_s": 100.0, **kw})


def test_the_bus_defaults_and_its_feed_on_its_own_session(session):
    bus = NeighbourBus(session, "n0", 3, params())
    assert (bus.own_id, bus.queue_max, bus.tick_s, bus._seq) == (3, 1024, 0.01, 0)
    assert bus.cells == frozenset() and bus.resubscriptions == 0 and bus.pump_drains == 0
    assert not bus.session_lost and bus.unsent == 0 and bus.own_out_of_range == {}
    assert N.STATE_PUBLISHERS_KEPT == 4 and N.PUMP_BACKOFF_MAX_S == 0.1 and N.OWNER_ACTIVE_S == 1.0
    other = SimpleNamespace(session=object())
    with pytest.raises(ValueError) as e:
        NeighbourBus(session, "n0", 3, params(), feed=other)
    assert str(e.value) == "a NeighbourBus's feed must be on its own session"


def test_a_bus_sends_only_its_own_states_and_only_once_entered(session):
    async def main():
        bus = NeighbourBus(session, "n1", 1, params())
        msg = "publish_state needs an entered bus and our own vehicle id"
        with pytest.raises(ValueError) as e:
            bus.publish_own(0.0, ZERO, ZERO)
        assert str(e.value) == msg
        with pytest.raises(ValueError) as e:
            bus.publish_status(VehicleStatus(1, 0.0, "idle"))
        assert str(e.value) == "publish_status needs an entered bus and our own vehicle id"
        async with bus:
            with pytest.raises(ValueError) as e:
                bus.publish_state(VehicleState(2, 0, 0.0, ZERO, ZERO))
            assert str(e.value) == msg
            with pytest.raises(ValueError) as e:
                bus.publish_status(VehicleStatus(2, 0.0, "idle"))
            assert str(e.value) == "publish_status needs an entered bus and our own vehicle id"
            bus.publish_status(VehicleStatus(1, 0.0, "idle"))
        with pytest.raises(ValueError):
            bus.publish_own(0.0, ZERO, ZERO)             # left: not entered any more
    run(main())


def test_own_states_are_numbered_from_first_seq_and_heard_by_a_neighbour(session):
    """seq of publish_own: first_seq, then one more each; a state published with a
    higher seq moves the count on past it. A second bus on the session hears each."""
    async def main():
        clock = ManualClock(0.0)
        async with NeighbourBus(session, "n2", 1, params(), clock, first_seq=7) as a, \
                NeighbourBus(session, "n2", 2, params(), clock) as b:
            b.set_own_position(ZERO)
            s = a.publish_own(1, (1.0, 2.0, 3.0), (0.5, 0.0, 0.0), (0.25, 0.0, 0.0), flags=0)
            assert s == VehicleState(1, 7, 1.0, (1.0, 2.0, 3.0), (0.5, 0.0, 0.0), (0.25, 0.0, 0.0))
            assert type(s.t_s) is float
            assert a.publish_own(2.0, (1.0, 2.0, 3.0), ZERO).seq == 8
            a.publish_state(VehicleState(1, 20, 3.0, (1.0, 2.0, 3.0), ZERO))
            assert a.publish_own(4.0, (1.0, 2.0, 3.0), ZERO).seq == 21
            a.publish_state(VehicleState(1, 5, 5.0, (1.0, 2.0, 3.0), ZERO))   # lower: no step back
            assert a.publish_own(6.0, (1.0, 2.0, 3.0), ZERO).seq == 22
            await until(lambda: b.neighbours().get(1) is not None
                        and b.neighbours()[1].state.seq == 22, action=b.process)
            assert b.neighbours()[1].state.position_enu_m == (1.0, 2.0, 3.0)
            assert b.latest_states()[0][0] == 1 and list(b.heard_ids()) == [1]
            assert b.counters is b.table.counters and b.obstacles() == {}
            assert a.table._own_p == (1.0, 2.0, 3.0)      # publishing sets the own position
    run(main())


def test_an_own_state_out_of_the_codecs_range_is_mended_or_not_sent_and_counted(session):
    async def main():
        async with NeighbourBus(session, "n3", 1, params()) as a:
            a.publish_own(1e12, ZERO, ZERO)                    # t_s: not sent
            assert a.own_out_of_range == {"t_s": 1}
            assert a._seq == 0                                 # nothing sent, no seq used
            a.publish_own(1.0, (5.0, 0.0, 0.0), (1e6, 0.0, 0.0))   # velocity: clamped, sent
            assert a.own_out_of_range == {"t_s": 1, "velocity": 1}
            assert a._seq == 1 and a.table._own_p == (5.0, 0.0, 0.0)
    run(main())


def test_the_spatial_bus_listens_to_the_cells_near_it_and_publishes_in_its_own(session):
    """Cells of 12 m, Delta 10 m, margin 1 m: at (6, 6, 6) the cube of half-side 11 m
    meets cells -1..1 per axis (27); moving one cell east adds the 9 of x = 2 and, past
    the keep cube, drops the 9 of x = -1. Publishers of the last 4 cells stay declared."""
    async def main():
        clock = ManualClock(0.0)
        async with NeighbourBus(session, "n4", 1, params(), clock, cells=GRID) as a, \
                NeighbourBus(session, "n4", 2, params(), clock, cells=GRID) as b:
            a.set_own_position((6.0, 6.0, 6.0))
            assert a.cells == {(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1)
                               for z in (-1, 0, 1)}
            assert a.resubscriptions == 27
            a.set_own_position((6.5, 6.0, 6.0))                # same cells: nothing changes
            assert a.resubscriptions == 27
            a.set_own_position((18.0, 6.0, 6.0))
            assert {c[0] for c in a.cells} == {0, 1, 2} and len(a.cells) == 27
            assert a.resubscriptions == 27 + 18
            for k in range(6):                                 # b through 6 cells, eastwards
                b.publish_own(float(k), (6.0 + 12.0 * k, 6.0, 6.0), ZERO)
                assert list(b._cell_pubs)[-1] == (k, 0, 0)
                assert len(b._cell_pubs) == min(k + 1, 4)
            assert list(b._cell_pubs) == [(2, 0, 0), (3, 0, 0), (4, 0, 0), (5, 0, 0)]
            b.publish_own(6.0, (6.0 + 12.0 * 3, 6.0, 6.0), ZERO)   # back in a kept cell
            assert list(b._cell_pubs) == [(2, 0, 0), (4, 0, 0), (5, 0, 0), (3, 0, 0)]
            b.publish_own(7.0, (18.0, 6.0, 6.0), ZERO)             # in a's cells, 0 m apart
            await until(lambda: 2 in a.neighbours(), action=a.process)
            assert a.neighbours()[2].state.seq == 7
        assert a.cells == frozenset() and a._cell_pubs == {} and b._cell_pubs == {}
        assert a._cellset.cells == set()                   # re-entered, it starts afresh
    run(main())


def test_the_spatial_bus_moves_its_cells_only_while_entered(session):
    async def main():
        a = NeighbourBus(session, "n5", 1, params(), cells=GRID)
        a.set_own_position((6.0, 6.0, 6.0))                # not entered: no subscription
        assert a.cells == frozenset() and a.resubscriptions == 0
        async with a:
            a.set_own_position((6.0, 6.0, 6.0))
            assert len(a.cells) == 27
    run(main())


def test_the_lockstep_wait_waits_only_for_a_heard_neighbour_between_the_two_bounds(session):
    """Frame t = 10 s, period 0.25 s, lag 1 frame: a neighbour whose newest sent state is
    older than t - 1.5 periods (9.625 s) but not older than t - 2.5 periods (9.375 s) is
    waited for (until the bound: False); one at 9.625 s or newer, or older than 9.375 s
    (it stopped sending), is not (True at once)."""
    async def main():
        clock = ManualClock(10.0)
        async with NeighbourBus(session, "n6", 1, params(), clock) as a:
            a.set_own_position(ZERO)

            async def wait_with(newest):
                a.table.sent_t_s[2] = newest
                return await a.wait_for_frame(10.0, 0.25, 0.05, lag_frames=1)
            assert await a.wait_for_frame(10.0, 0.25, 0.05, lag_frames=1)   # nobody heard
            a.table.ingest(state_key("n6", 2), codec.encode_vehicle_state(
                VehicleState(2, 0, 9.0, (1.0, 0.0, 0.0), ZERO)))
            a.table.advance()
            assert list(a.heard_ids()) == [2]
            assert await wait_with(9.625) is True
            assert await wait_with(9.75) is True
            assert await wait_with(9.5) is False
            assert await wait_with(9.375) is False
            assert await wait_with(9.25) is True
            # the default lag is 5 frames: 9.5 s at 10 s is 2 frames old, not waited for;
            # 8.5 s (6 frames old) is, down to t - 10.5 periods (7.375 s)
            a.table.sent_t_s[2] = 9.5
            assert await a.wait_for_frame(10.0, 0.25, 0.05) is True
            a.table.sent_t_s[2] = 8.5
            assert await a.wait_for_frame(10.0, 0.25, 0.05) is False
            a.table.sent_t_s[2] = 7.375
            assert await a.wait_for_frame(10.0, 0.25, 0.05) is False
            a.table.sent_t_s[2] = 7.25
            assert await a.wait_for_frame(10.0, 0.25, 0.05) is True
            # a sender not heard (beyond Delta, expired) is not waited for
            a.table.sent_t_s[3] = 9.5
            assert await a.wait_for_frame(10.0, 0.25, 0.05, lag_frames=1) is True
    run(main())


def test_a_full_ring_counts_one_overflow_per_drain(session):
    """A ring of 4: a drain that takes 4 samples may have lost older ones (one
    queue_overflow); a drain of fewer counts none."""
    async def main():
        clock = ManualClock(0.0)
        async with NeighbourBus(session, "n7", 1, params(), clock, queue_max=4,
                                subscribe_obstacles=False, tick_s=1e3) as a, \
                NeighbourBus(session, "n7", 2, params(), clock) as b:
            a.set_own_position(ZERO)
            await until(lambda: 2 in a.neighbours(), action=lambda: (
                b.publish_own(clock.advance(0.01), (1.0, 0.0, 0.0), ZERO), a.process()))
            a.counters.dropped.clear()
            for _ in range(10):
                b.publish_own(clock.advance(0.01), (1.0, 0.0, 0.0), ZERO)
            await asyncio.sleep(0.2)          # lets the 10 samples reach the ring (4 kept)
            a.process()
            assert a.counters.dropped_by_reason.get("queue_overflow") == 1
            a.process()                        # an empty ring: nothing more
            assert a.counters.dropped_by_reason.get("queue_overflow") == 1
    run(main())


def test_a_session_closed_under_the_bus_is_lost_counted_and_never_raised():
    """After its session is closed: publishing counts unsent states, status and
    processing do not raise, the cells stop moving, and what was heard expires."""
    (s,) = open_mesh(1)

    async def main():
        clock = ManualClock(0.0)
        async with NeighbourBus(s, "n8", 1, params(timeout_s=1.0), clock, cells=GRID) as a:
            a.set_own_position((6.0, 6.0, 6.0))
            a.table.ingest(state_key("n8", 2), codec.encode_vehicle_state(
                VehicleState(2, 0, 0.0, (7.0, 6.0, 6.0), ZERO)))
            a.process()
            assert list(a.heard_ids()) == [2]
            s.close()
            a.publish_own(0.5, (6.0, 6.0, 6.0), ZERO)
            assert a.session_lost and a.unsent == 1
            a.publish_own(0.6, (6.0, 6.0, 6.0), ZERO)
            assert a.unsent == 2 and a._seq == 2
            a.publish_status(VehicleStatus(1, 0.6, "idle"))
            before = a.resubscriptions
            a.set_own_position((100.0, 6.0, 6.0))
            assert a.resubscriptions == before
            clock.advance(1.5)
            a.process()
            assert a.neighbours() == {}
    run(main())


def test_the_pump_drains_when_nobody_else_does(session):
    async def main():
        clock = ManualClock(0.0)
        async with NeighbourBus(session, "n9", 1, params(), clock, tick_s=0.01) as a:
            await until(lambda: a.pump_drains >= 2)
    run(main())


def test_obstacles_are_numbered_per_id_and_heard(session):
    async def main():
        clock = ManualClock(0.0)
        pub = ObstaclePublisher(session, "n10")
        async with NeighbourBus(session, "n10", 1, params(), clock) as a:
            a.set_own_position(ZERO)
            o = pub.publish("rock", 1, (5.0, 0.0, 0.0), ZERO, 2.0)
            assert o == codec.ObstacleState("rock", 0, 1.0, (5.0, 0.0, 0.0), ZERO, 2.0)
            assert type(o.t_s) is float
            assert pub.publish("rock", 2.0, (5.0, 0.0, 0.0), ZERO, 2.0).seq == 1
            assert pub.publish("tree", 2.0, (6.0, 0.0, 0.0), ZERO, 1.0).seq == 0
            assert pub.publish("rock", 3.0, (5.0, 0.0, 0.0), ZERO, 2.0).seq == 2
            assert sorted(pub._pubs) == ["rock", "tree"]

            def again():
                pub.publish("rock", clock.advance(0.01), (5.0, 0.0, 0.0), ZERO, 2.0)
                a.process()
            await until(lambda: "rock" in a.obstacles(), action=again)
        pub.close()
        assert pub._pubs == {}
        pub.close()
    run(main())


def test_the_threadsafe_sink_hands_key_and_bytes_to_the_loop_and_survives_its_close():
    got = []
    sample = SimpleNamespace(key_expr="a/b", payload=SimpleNamespace(to_bytes=lambda: b"xy"))

    async def main():
        sink = N.threadsafe_sink(asyncio.get_running_loop(), lambda k, d: got.append((k, d)))
        sink(sample)
        await asyncio.sleep(0)
        return sink
    sink = asyncio.run(main())
    assert got == [("a/b", b"xy")]
    sink(sample)                                  # its loop is closed: discarded
    assert got == [("a/b", b"xy")]


# ---------------------------------------------------------------- declarations

class _Recorder:
    """The session, recording what is declared on it (key and options) and handing out
    the real publishers and subscribers."""

    def __init__(self, s):
        self.s, self.pubs, self.subs, self.pub_objs = s, [], [], []

    def declare_publisher(self, key, **kw):
        self.pubs.append((key, kw))
        pub = self.s.declare_publisher(key, **kw)
        self.pub_objs.append(pub)
        return pub

    def declare_subscriber(self, key, *handler):
        self.subs.append((key, handler))
        return self.s.declare_subscriber(key, *handler)


STATE_OPTS = {"congestion_control": zenoh.CongestionControl.DROP,
              "priority": zenoh.Priority.DATA_HIGH, "express": True}
STATUS_OPTS = {"congestion_control": zenoh.CongestionControl.DROP}


def test_the_flat_bus_declares_express_droppable_states_and_newest_first_rings(session):
    """Flat layout: the state publisher on its own key, DROP (a stale state is worth
    less than nothing; BLOCK would stall the control loop), DATA_HIGH, express; the
    status publisher DROP; a ring (RingChannel) for the flat states, the cells' states
    and the obstacles each; the pump task named after the vehicle. On leaving, the pump
    has stopped and the publishers are undeclared."""
    rec = _Recorder(session)

    async def main():
        async with NeighbourBus(rec, "n11", 3, params()) as bus:
            assert rec.pubs == [(state_key("n11", 3), STATE_OPTS),
                                (status_key("n11", 3), STATUS_OPTS)]
            assert [k for k, _ in rec.subs] == [all_states_key("n11"),
                                                all_cell_states_key("n11"),
                                                all_obstacles_key("n11")]
            assert all(len(h) == 1 and isinstance(h[0], zenoh.handlers.RingChannel)
                       for _, h in rec.subs)
            task = bus._task
            assert task.get_name() == "bus-pump-3" and not task.done()
        assert task.done()
        for pub in rec.pub_objs:
            with pytest.raises(zenoh.ZError):
                pub.put(b"x")
        bus.process()                        # a left bus drains nothing and does not fail
    run(main())


def test_the_state_congestion_control_is_the_one_asked(session):
    """``congestion_control`` given to the bus is its state publisher's."""
    rec = _Recorder(session)

    async def main():
        async with NeighbourBus(rec, "n12", 3, params(),
                                congestion_control=zenoh.CongestionControl.BLOCK):
            assert rec.pubs[0] == (state_key("n12", 3), {
                **STATE_OPTS, "congestion_control": zenoh.CongestionControl.BLOCK})
    run(main())


def test_the_spatial_bus_declares_only_its_cells_and_can_be_entered_again(session):
    """Spatial layout: no flat state publisher nor flat rings on entering (only the status
    and the obstacles); the cells' rings come with a position, the state publisher of a
    cell (DROP, DATA_HIGH, express) with the first state in it. Left and entered again,
    it listens to its cells afresh."""
    rec = _Recorder(session)

    async def main():
        bus = NeighbourBus(rec, "n13", 3, params(), cells=GRID)
        async with bus:
            assert rec.pubs == [(status_key("n13", 3), STATUS_OPTS)]
            assert [k for k, _ in rec.subs] == [all_obstacles_key("n13")]
            bus.set_own_position((6.0, 6.0, 6.0))
            assert len(rec.subs) == 1 + 27
            bus.publish_own(0.0, (6.0, 6.0, 6.0), ZERO)
            assert rec.pubs[-1] == (cell_state_key("n13", (0, 0, 0), 3), STATE_OPTS)
        async with bus:
            bus.set_own_position((6.0, 6.0, 6.0))
            assert len(bus.cells) == 27
    run(main())


def test_obstacles_have_one_droppable_publisher_per_id(session):
    """An obstacle's publisher (DROP) is declared at its first state and kept for the
    next ones: one per id."""
    rec = _Recorder(session)
    pub = ObstaclePublisher(rec, "n14")
    for oid in ("rock", "rock", "tree", "rock"):
        pub.publish(oid, 0.0, (5.0, 0.0, 0.0), ZERO, 2.0)
    assert rec.pubs == [(obstacle_key("n14", "rock"), STATUS_OPTS),
                        (obstacle_key("n14", "tree"), STATUS_OPTS)]
    pub.close()


def test_own_state_flags_are_sent_as_given_and_0_by_default(session):
    """publish_own's flags: 0 unless given; a new bus has not lost its session (False)."""
    async def main():
        async with NeighbourBus(session, "n15", 1, params()) as a:
            assert a.publish_own(0.0, ZERO, ZERO).flags == 0
            assert a.publish_own(1.0, ZERO, ZERO, flags=2).flags == 2
            assert a.session_lost is False
    run(main())


# ---------------------------------------------------------------- a shared feed

def test_a_flat_bus_on_a_feed_hears_through_it_and_leaves_it(session):
    """With a feed the bus declares no ring of its own: its table listens on the feed to
    the flat states, the cells' states and the obstacles, hears a neighbour through the
    feed's drain in process(), and is off the feed once it left."""
    rec = _Recorder(session)
    feed = StateFeed(rec)

    async def main():
        clock = ManualClock(0.0)
        a = NeighbourBus(rec, "n16", 1, params(), clock, feed=feed)
        async with a, NeighbourBus(session, "n16", 2, params(), clock) as b:
            keys = {all_states_key("n16"), all_cell_states_key("n16"), all_obstacles_key("n16")}
            assert feed.keys == keys
            assert all(feed._listeners[k] == [a.table] for k in keys)
            assert len(rec.subs) == 3                   # the feed's rings only
            a.set_own_position(ZERO)
            await until(lambda: 2 in a.neighbours(), action=lambda: (
                b.publish_own(clock.advance(0.01), (1.0, 0.0, 0.0), ZERO), a.process()))
        assert feed.keys == frozenset()
    run(main())


def test_a_spatial_bus_on_a_feed_listens_to_its_cells_keys(session):
    """Spatial layout on a feed: each cell listened to is the cell's key on the feed
    (with the bus's table), moving one cell east leaves the 9 of x = -1 for the 9 of
    x = 2, and leaving the bus takes it off every key."""
    feed = StateFeed(session)

    async def main():
        a = NeighbourBus(session, "n17", 1, params(), cells=GRID, feed=feed)
        async with a:
            assert feed.keys == {all_obstacles_key("n17")}
            a.set_own_position((6.0, 6.0, 6.0))
            want = {cell_states_key("n17", c) for c in a.cells}
            assert len(want) == 27 and feed.keys == want | {all_obstacles_key("n17")}
            assert all(feed._listeners[k] == [a.table] for k in want)
            assert set(a._cell_rings.values()) == want
            a.set_own_position((18.0, 6.0, 6.0))
            assert {c[0] for c in a.cells} == {0, 1, 2}
            assert feed.keys == {cell_states_key("n17", c) for c in a.cells} | {
                all_obstacles_key("n17")}
        assert feed.keys == frozenset()
    run(main())


# ---------------------------------------------------------------- rings

class _Ring:
    """A stand-in ring holding ``n`` undecodable samples."""

    def __init__(self, n):
        self.samples = [SimpleNamespace(key_expr="n18/x", payload=SimpleNamespace(
            to_bytes=lambda: b""))] * n
        self.undeclared = False

    def try_recv(self):
        return self.samples.pop() if self.samples else None

    def undeclare(self):
        self.undeclared = True


@pytest.mark.parametrize("n, overflow", [(2, None), (3, None), (4, 1)])
def test_only_a_drain_of_a_whole_ring_counts_an_overflow(session, n, overflow):
    """queue_max 4: a drain of 2 or 3 samples is no overflow, of 4 one."""
    bus = NeighbourBus(session, "n18", 1, params(), queue_max=4)
    bus._drain(_Ring(n))
    assert bus.counters.dropped_by_reason.get("queue_overflow") == overflow


def test_a_cell_left_is_drained_before_its_ring_goes(session):
    """Leaving a cell (no feed): what waits in its ring is taken in first, then the ring
    is undeclared."""
    async def main():
        async with NeighbourBus(session, "n19", 1, params(), cells=GRID) as a:
            a.set_own_position((6.0, 6.0, 6.0))
            old = a._cell_rings[(-1, 0, 0)]
            ring = a._cell_rings[(-1, 0, 0)] = _Ring(2)
            a.set_own_position((18.0, 6.0, 6.0))
            assert ring.samples == [] and ring.undeclared
            assert (-1, 0, 0) not in a.cells
            old.undeclare()
    run(main())


# ---------------------------------------------------------------- a lost session

@pytest.mark.parametrize("where", ["publish", "status", "process", "feed", "move"])
def test_a_lost_session_is_said_once_with_its_error(caplog, where):
    """However the bus first meets its closed session (sending a state or a status,
    draining its rings or its feed, moving its cells), one warning names the vehicle
    and Zenoh's error; meeting it again says nothing more."""
    (s,) = open_mesh(1)

    async def main():
        feed = StateFeed(s) if where == "feed" else None
        cells = GRID if where == "move" else None
        async with NeighbourBus(s, "n20", 1, params(), ManualClock(0.0), cells=cells,
                                feed=feed, tick_s=1e3) as a:
            a.set_own_position((6.0, 6.0, 6.0))
            s.close()
            with caplog.at_level(logging.WARNING, logger="swarmctl.bus.neighbours"):
                {"publish": lambda: a.publish_own(0.0, (6.0, 6.0, 6.0), ZERO),
                 "status": lambda: a.publish_status(VehicleStatus(1, 0.0, "idle")),
                 "process": a.process, "feed": a.process,
                 "move": lambda: a.set_own_position((100.0, 6.0, 6.0))}[where]()
                assert a.session_lost
                a.publish_own(0.0, (6.0, 6.0, 6.0), ZERO)
                a.process()
        (r,) = [r for r in caplog.records if r.name == "swarmctl.bus.neighbours"]
        assert r.levelno == logging.WARNING and r.args[0] == 1
        assert isinstance(r.args[1], zenoh.ZError)
        assert r.getMessage() == (f"vehicle 1: Zenoh session lost ({r.args[1]}): nothing "
                                  "heard or sent any more")
    run(main())


# ---------------------------------------------------------------- waiting, pumping

class _FakeTime:
    """Wall time moved only by the bus's own sleeps (recorded); ``then`` runs after
    each sleep (the world in the meantime)."""

    def __init__(self, t=0.0, then=None):
        self.t, self.delays, self.then = t, [], then

    def monotonic(self):
        return self.t

    async def sleep(self, delay):
        self.delays.append(delay)
        self.t += delay
        if self.then is not None:
            self.then(self)


def _waiting_bus(session, monkeypatch, fake):
    """Bus 1 (not entered: no pump) hearing vehicle 2, whose newest state was sent at
    9.5 s: at frame 10 s, period 0.25 s, lag 1 frame, it is waited for."""
    monkeypatch.setattr(N, "time", fake)
    monkeypatch.setattr(N, "asyncio", fake)
    a = NeighbourBus(session, "n21", 1, params(), ManualClock(10.0))
    a.set_own_position(ZERO)
    a.table.ingest(state_key("n21", 2), codec.encode_vehicle_state(
        VehicleState(2, 0, 9.5, (1.0, 0.0, 0.0), ZERO)))
    a.process()
    assert list(a.heard_ids()) == [2] and a.table.sent_t_s[2] == 9.5
    return a


def test_the_lockstep_wait_polls_every_0_2_ms_until_its_wall_bound(session, monkeypatch):
    """A neighbour that never catches up: checked, then every 0.2 ms of wall time until
    max_wall_s is reached (3 polls of 0.2 ms for a bound of 0.6 ms, inclusive): False."""
    fake = _FakeTime()
    a = _waiting_bus(session, monkeypatch, fake)
    bound = (0.0002 + 0.0002) + 0.0002
    assert run(a.wait_for_frame(10.0, 0.25, bound, lag_frames=1)) is False
    assert fake.delays == [0.0002] * 3


def test_the_lockstep_wait_ends_when_the_neighbour_catches_up(session, monkeypatch):
    """The neighbour's state of 9.75 s arrives during the first poll: True, no more."""
    def arrive(fake):
        a.table.sent_t_s[2] = 9.75
    fake = _FakeTime(then=arrive)
    a = _waiting_bus(session, monkeypatch, fake)
    assert run(a.wait_for_frame(10.0, 0.25, 1.0, lag_frames=1)) is True
    assert fake.delays == [0.0002]


def _pump(session, monkeypatch, t0, last_owner_s=None, last_drain_s=None, ticks=3):
    """Run the pump of a bus with tick 1/64 s on fake wall time from ``t0`` for ``ticks``
    sleeps; ``last_owner_s``: when the owner last drained by itself, ``last_drain_s``:
    the last drain by anyone (None: never)."""
    def stop_after(fake):
        if len(fake.delays) >= ticks:
            bus._closing = True
    fake = _FakeTime(t0, then=stop_after)
    monkeypatch.setattr(N, "time", fake)
    monkeypatch.setattr(N, "asyncio", fake)
    bus = NeighbourBus(session, "n22", 1, params(), ManualClock(0.0), tick_s=1 / 64)
    if last_owner_s is not None:
        bus._last_owner_process_s = last_owner_s
    if last_drain_s is not None:
        bus._last_process_s = last_drain_s
    run(bus._pump())
    return bus, fake.delays


def test_the_pump_drains_every_tick_while_nobody_else_does(session, monkeypatch):
    """Owner never drained: the pump sleeps one tick and drains, each tick (a tick since
    the last drain, exactly, is due)."""
    bus, delays = _pump(session, monkeypatch, 50.0)
    assert delays == [1 / 64] * 3 and bus.pump_drains == 3


def test_the_pump_backs_off_while_the_owner_drains_by_itself(session, monkeypatch):
    """The owner drained at 50 s (now): the pump waits PUMP_BACKOFF_MAX_S (0.1 s) from
    that drain, then drains; an owner whose last drain is exactly OWNER_ACTIVE_S (1 s)
    old (the pump drained since, now) counts as not draining any more: a tick."""
    bus, delays = _pump(session, monkeypatch, 50.0, last_owner_s=50.0, last_drain_s=50.0,
                        ticks=1)
    assert delays == [0.1] and bus.pump_drains == 1
    bus, delays = _pump(session, monkeypatch, 50.0, last_owner_s=49.0, last_drain_s=50.0,
                        ticks=1)
    assert delays == [1 / 64] and bus.pump_drains == 1
