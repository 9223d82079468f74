"""`swarmctl monitor` follows the mission: after an operator's `formation route` it computes
the same r(t) as the agents and the centroid's tracking error of the states it heard.

Real Zenoh sessions in this process (the agents' side, the monitor's, the operator's) and the
real command path: each of the ten vehicles of configs/ring10.yaml has the agent's own
``AgentController`` and command handler (``agent.commands.handle_command``) behind a real
queryable (``bus.commands.serve_commands``), and publishes its states and a status with the
agent's own ``reference_fields`` (the vehicle time of its mission clock's 0 and the route in
force). Vehicle time runs at twice the wall clock, so the monitor cannot lean on its own
clock. Each vehicle flies its slot around the agent's r(t) plus a known, time-varying offset
of the whole ring, so the centroid's error is neither zero nor constant.

Checked against numbers computed here from the published positions: every health line's
tracking error |mean_i p_i - r(t)| (p_i at the vehicle time of the state the line used, r(t)
the first agent's at the mean of those times) and r(t) itself within 2 mm (the line rounds
to 1 mm), route progress as the agent's route has it, and the summary's mission section.
"""
import asyncio
import json
import math
import time

import numpy as np

from swarmctl import config
from swarmctl.agent.commands import handle_command
from swarmctl.agent.controller import AgentController
from swarmctl.agent.lifecycle import Phase
from swarmctl.agent.status import reference_fields
from swarmctl.bus import codec, records
from swarmctl.bus.codec import VehicleState
from swarmctl.bus.records import VehicleStatus
from swarmctl.bus.commands import request_command, serve_commands
from swarmctl.bus.session import (free_tcp_port, local_peer_spec, open_session, state_key,
                                  status_key)
from swarmctl.monitor.service import Monitor, MonitorOptions, mission_summary
from swarmctl.report import summarize

SWARM = "missionmon"
T0_VEHICLE_S = 100.0       # vehicle time at engagement (the mission clock's 0)
RATE = 2.0                 # vehicle seconds per wall second
ROUTE = [[80.0, 0.0, 30.0], [80.0, 60.0, 30.0]]


class _Agent:
    """What the command handler uses of an agent: config, controller, phase, clock, log."""

    def __init__(self, cfg, vid, clock):
        self.cfg, self.vehicle_id, self.clock = cfg, vid, clock
        self.controller = AgentController(cfg, vid)
        self.phase = Phase.FORMATION
        self.events: list = []

    def _vehicle_time(self) -> float:
        return self.clock()

    def _log(self, kind, text):
        self.events.append({"t_s": self.clock(), "kind": kind, "text": text})


def _offset(t_mission_s: float) -> np.ndarray:
    """The ring's known offset from its slots around r(t) (m)."""
    return np.array([1.5 + 0.8 * math.sin(0.7 * t_mission_s), -0.6, 0.25 * math.cos(t_mission_s)])


async def _scenario(tmp_path):
    # the config's route starts late: its reference rests on the start when the command comes
    cfg = config.load("configs/ring10.yaml", overrides=[f"swarm.name={SWARM}", "obstacles=[]",
                                                         "mission.route.start_s=1000"])
    wall0 = None

    def vclock():
        return T0_VEHICLE_S + RATE * (time.monotonic() - wall0) if wall0 else T0_VEHICLE_S
    agents = [_Agent(cfg, vid, vclock) for vid in cfg.vehicle_ids]
    slots = cfg.slot_offsets()
    for a in agents:       # engage: one controller step on vehicle time starts the mission clock
        k = cfg.vehicle_ids.index(a.vehicle_id)
        a.controller.step(cfg.start_positions()[k], np.zeros(3), [], [], 0.02, t_s=T0_VEHICLE_S)
    pa, pb, pc = free_tcp_port(), free_tcp_port(), free_tcp_port()
    sa = open_session(local_peer_spec(pa))
    sm = open_session(local_peer_spec(pb, [pa]))
    so = open_session(local_peer_spec(pc, [pa]))
    published: dict[int, dict[float, np.ndarray]] = {a.vehicle_id: {} for a in agents}
    servers = [serve_commands(sa, SWARM, (lambda req, a=a: handle_command(a, req)),
                              target=a.vehicle_id) for a in agents]
    mon = Monitor(cfg, sm, MonitorOptions(out_dir=tmp_path, rate_hz=10.0, record_hz=10.0))
    stop = asyncio.Event()
    task = asyncio.create_task(mon.run(stop))
    replies = None
    wall0 = time.monotonic()                  # vehicle time T0_VEHICLE_S now
    try:
        seq = 0
        next_status = 0.0
        sent_at = None
        end = time.monotonic() + 15.0       # bound; normally ~1 s to hear + 4 s of route
        while time.monotonic() < end:
            t = vclock()
            for k, a in enumerate(agents):
                ctl = a.controller
                ctl.mission_time_s = t - ctl.mission_origin_s     # what step(t_s=...) does
                r = np.asarray(ctl.reference_state()[0], float)
                p = r + slots[k] + _offset(ctl.mission_time_s)
                t_pub = round(t, 4)
                published[a.vehicle_id][t_pub] = p
                sa.put(state_key(SWARM, a.vehicle_id), codec.encode_vehicle_state(
                    VehicleState(a.vehicle_id, seq, t_pub, tuple(p), (0.0, 0.0, 0.0))))
                if time.monotonic() >= next_status:
                    sa.put(status_key(SWARM, a.vehicle_id), records.encode_status(VehicleStatus(
                        vehicle_id=a.vehicle_id, state="formation", t_s=t_pub,
                        position_enu_m=tuple(p), **reference_fields(ctl))))
            if time.monotonic() >= next_status:
                next_status = time.monotonic() + 0.2
            seq += 1
            # the command once the monitor follows the config's reference (three lines)
            if sent_at is None and len(mon.missions) >= 3:
                sent_at = time.monotonic()
                replies = await request_command(so, SWARM, "*", "formation_route",
                                                {"waypoints_m": ROUTE, "speed_mps": 6.0,
                                                 "delay_s": 0.5}, timeout_s=5.0)
            if sent_at is not None and time.monotonic() - sent_at > 4.0:
                break
            await asyncio.sleep(0.02)
    finally:
        stop.set()
        await task
        # what finish() writes into summary.json, without its figures (seconds of matplotlib)
        mon.health_log.close()
        mon.core.close()
        rec = mon.recorder.recording(time.monotonic() - wall0, mon.core.events,
                                     mon.observer.desired_m(), mon.mission.level)
        res = (mission_summary(mon.missions), summarize(rec))
        for s in servers:
            s.close()
        for s in (so, sm, sa):
            s.close()
    return cfg, agents, published, replies, res


def test_monitor_tracking_error_matches_the_vehicles_positions_after_a_route_command(tmp_path):
    cfg, agents, published, replies, res = asyncio.run(_scenario(tmp_path))
    assert replies is not None and len(replies.replies) == 10 and replies.accepted, replies
    route = agents[0].controller.reference
    assert route is not None and route.waypoints_enu_m == tuple(tuple(w) for w in ROUTE)
    assert all(a.controller.reference == route for a in agents)   # the same r(t) everywhere
    lines = [json.loads(x) for x in (tmp_path / "health.jsonl").read_text().splitlines()]
    # before the command: the config's route (at rest on its start)
    before = [ln for ln in lines if ln["mission"] and ln["mission"]["source"] == "config"]
    after = [ln for ln in lines if ln["mission"] and ln["mission"]["source"] == "route"]
    assert len(before) >= 3 and len(after) >= 10, (len(before), len(after))
    ctl = agents[0].controller
    moving = 0
    for ln in after:
        times = ln["state_t_s"]
        assert len(times) == 10, ln
        ps = np.array([published[int(v)][t] for v, t in times.items()])
        c = ps.mean(axis=0)
        t_m = float(np.mean(list(times.values()))) - ctl.mission_origin_s
        r = np.asarray(route.state(t_m)[0])
        m = ln["mission"]
        assert np.allclose(m["reference_enu_m"], r, atol=2e-3), (m, r)
        assert abs(m["tracking_error_m"] - np.linalg.norm(c - r)) < 2e-3, (m, c, r)
        assert abs(m["progress_m"] - route.progress_m(t_m)) < 0.02, m
        assert abs(m["length_m"] - route.length_m) < 0.01
        # level flight: the largest |z_i - r_z| (the ring's vertical offset)
        assert abs(m["altitude_error_max_m"] - np.abs(ps[:, 2] - r[2]).max()) < 2e-3, m
        moving += m["progress_m"] > 1.0
    assert moving >= 5, "r(t) never moved along the route"
    errs = [ln["mission"]["tracking_error_m"] for ln in after]
    assert max(errs) - min(errs) > 0.1, errs        # the varying offset is seen, not a constant
    # the summary: the monitor's mission section and the report's tracking of the recording
    ms, summary = res
    assert ms["source"] == "route" and ms["lines"] == len(before) + len(after), ms
    assert ms["tracking_error_final_m"] == after[-1]["mission"]["tracking_error_m"]
    flown = summary["mission"]["route_flown_m"]
    assert abs(flown - after[-1]["mission"]["progress_m"]) < 2.0, (flown, ms)


def test_the_published_health_line_carries_the_mission_to_swarmctl_watch():
    """The health line on the bus carries the mission sample; `swarmctl watch` prints the
    route flown of its length and the centroid's distance to r(t) (3-4-0 m off r(t): 5 m)."""
    from swarmctl.bus.records import decode_health, encode_health
    from swarmctl.cli.operator_view import health_text, health_view
    from swarmctl.control.reference import Route
    from swarmctl.monitor import Limits, MonitorCore, VehicleSample, to_swarm_health
    from swarmctl.monitor.mission import mission_view
    lim = Limits(5.0, 50.0, 5.0, 0.1, 50.0, frozenset({(1, 2)}))
    route = Route((0.0, 0.0, 30.0), ((100.0, 0.0, 30.0),), 5.0, 0.0, False, 1.6)
    r = route.state(12.0)[0]
    vs = [VehicleSample(1, tuple(r + (-7.0, 4.0, 0.0)), heard=frozenset({2})),
          VehicleSample(2, tuple(r + (13.0, 4.0, 0.0)), heard=frozenset({1}))]
    line = MonitorCore(lim).step(1.0, vs, [], mission=mission_view(route, 12.0, vs, True))
    h = decode_health(encode_health(to_swarm_health(line, lim, ())))
    text = health_text(health_view((h, 0.0), 0.1))
    flown = route.progress_m(12.0)
    assert f"route {flown:.0f}/100 m, centroid to r(t) 5.00 m, |z - r_z| <= 0.00 m" in text, text
