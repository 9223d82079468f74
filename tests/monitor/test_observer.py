"""The bus observer of `swarmctl monitor` over real Zenoh sessions (two peers in this
process): what vehicles publish becomes health-line samples; bad payloads are dropped
and counted; the agents' events are logged once; silence is noticed.

The observer's clock is a hand-moved one, so ages and silence are exact."""
import asyncio
import time

from swarmctl.bus import codec, records
from swarmctl.bus.codec import ObstacleState, VehicleState
from swarmctl.bus.records import VehicleStatus
from swarmctl.bus.session import (cell_state_key, free_tcp_port, local_peer_spec, obstacle_key,
                                  open_session, state_key, status_key)
from swarmctl.monitor.observer import BusObserver

SWARM = "obs"


class Clock:
    t = 100.0

    def __call__(self):
        return self.t


def _status(vid, n_events=0, **kw):
    ev = [{"n": n, "t_s": float(n), "kind": "command", "text": f"vehicle {vid}: cmd {n}"}
          for n in range(n_events)][-8:]
    return VehicleStatus(vehicle_id=vid, state=kw.pop("state", "formation"), t_s=1.0,
                         recent_events=ev, **kw)


async def _scenario():
    pa, pb = free_tcp_port(), free_tcp_port()
    pub = open_session(local_peer_spec(pa))
    sub = open_session(local_peer_spec(pb, [pa]))
    clock = Clock()
    try:
        async with BusObserver(sub, SWARM, known=(1, 2, 3), stale_s=3.0, clock=clock) as obs:
            await asyncio.sleep(0.5)                 # subscriptions propagate
            put = pub.put
            for seq in range(3):     # only the newest per sender is used, whichever its key:
                key = state_key(SWARM, 1) if seq < 2 else cell_state_key(SWARM, (0, 0, 0), 1)
                put(key, codec.encode_vehicle_state(        # (the last from a cell of bus.spatial)
                    VehicleState(1, seq, 10.0 + seq, (seq, 0.0, 20.0), (1.0, 0.0, 0.0))))
            put(cell_state_key(SWARM, (0, 1, 0), 2), codec.encode_vehicle_state(
                VehicleState(2, 0, 12.0, (30.0, 40.0, 20.0), (0.0, 0.0, 0.0))))
            put(state_key(SWARM, 3), codec.encode_vehicle_state(      # spoofed: 2 on 3's key
                VehicleState(2, 0, 12.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))))
            put(state_key(SWARM, 2).replace("state", "status"), b"not json")
            put(status_key(SWARM, 1), records.encode_status(_status(
                1, 2, link_ages_s={"2": 0.1}, height_above_home_m=20.0, hover_estimate=0.51,
                operator_obstacles=[{"id": "box", "p_enu_m": [0.0, -10.0, 20.0],
                                     "v_enu_mps": [0.0, 2.0, 0.0], "radius_m": 1.0}],
                desired_m={"2": 30.0}, max_height_m=32.0, ceiling_source="FENCE_ALT_MAX")))
            put(obstacle_key(SWARM, "o1"), codec.encode_obstacle_state(
                ObstacleState("o1", 0, 1.0, (100.0, 0.0, 0.0), (0.0, 0.0, 0.0), 2.0)))
            events = []
            t_end = time.monotonic() + 10
            while sum(obs.received.values()) < 8 and time.monotonic() < t_end:
                await asyncio.sleep(0.05)
                events += obs.drain()
            first = (list(events), dict(obs.received), dict(obs.dropped))
            vs, absent = obs.vehicle_samples()
            clock.t += 0.5                           # half a second later: box moved 1 m
            obstacles = {o.obstacle_id: o for o in obs.obstacle_samples()}
            details, desired = obs.details(), obs.desired_m()
            # vehicle 1's next status: events 0-1 again (seen), 2-3 new
            put(status_key(SWARM, 1), records.encode_status(_status(1, 4, link_ages_s={"2": 0.1})))
            # 12 events later: 3 of them fell out of the last 8 the status carries
            put(status_key(SWARM, 2), records.encode_status(_status(2, 1)))
            again = []
            t_end = time.monotonic() + 10
            while len(again) < 3 and time.monotonic() < t_end:
                await asyncio.sleep(0.05)
                again += obs.drain()
            put(status_key(SWARM, 2), records.encode_status(_status(2, 12)))
            gap = []
            t_end = time.monotonic() + 10
            while len(gap) < 9 and time.monotonic() < t_end:
                await asyncio.sleep(0.05)
                gap += obs.drain()
            clock.t += 3.0                           # nothing for 3.5 s: silent
            silent = obs.check_silence()
            vs_late, absent_late = obs.vehicle_samples()
    finally:
        sub.close()
        pub.close()
    return (first, vs, absent, obstacles, details, desired, again, gap, silent, vs_late,
            absent_late)


def test_observer_turns_the_bus_into_samples_and_events():
    (first, vs, absent, obstacles, details, desired, again, gap, silent, vs_late,
     absent_late) = asyncio.run(asyncio.wait_for(_scenario(), 40))
    events, received, dropped = first
    assert received["state"] == 5 and received["status"] == 2 and received["obstacle"] == 1
    assert dropped == {"id_mismatch": 1, "bad_json": 1}
    by = {s.vehicle_id: s for s in vs}
    assert sorted(by) == [1, 2] and absent == [3]            # 3 never published a valid state
    assert by[1].p_enu_m == (2.0, 0.0, 20.0)                 # the newest of its three states
    assert by[2].p_enu_m == (30.0, 40.0, 20.0)               # heard from its cell
    assert by[1].heard == frozenset({2}) and by[1].ok and by[1].height_above_home_m == 20.0
    assert by[2].heard is None                                # no status: heard set unknown
    # the ceiling its agent flies under (an autopilot fence below the config's), not Limits'
    assert (by[1].max_height_m, by[1].ceiling_source) == (32.0, "FENCE_ALT_MAX")
    assert (by[2].max_height_m, by[2].ceiling_source) == (None, None)
    kinds = [(e["kind"], e["text"]) for e in events]
    assert ("vehicle", "vehicle 1: first heard") in kinds
    assert [t for k, t in kinds if k == "command"] == ["vehicle 1: cmd 0", "vehicle 1: cmd 1"]
    assert obstacles["o1"].radius_m == 2.0
    assert obstacles["box"].p_enu_m == (0.0, -9.0, 20.0)     # 0.5 s at 2 m/s since the status
    assert details[1]["hover_estimate"] == 0.51 and desired == {(1, 2): 30.0}
    assert [e["text"] for e in again if e["kind"] == "command"] == ["vehicle 1: cmd 2",
                                                                    "vehicle 1: cmd 3",
                                                                    "vehicle 2: cmd 0"]
    assert gap[0]["text"] == "vehicle 2: 3 events not seen (its status carries its latest only)"
    assert [e["text"] for e in gap[1:]] == [f"vehicle 2: cmd {n}" for n in range(4, 12)]
    assert {e["text"] for e in silent} == {"vehicle 1: silent (no state for 3 s)",
                                           "vehicle 2: silent (no state for 3 s)"}
    assert vs_late == [] and absent_late == [1, 2, 3]
