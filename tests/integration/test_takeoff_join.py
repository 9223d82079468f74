"""`swarmctl run` from homes in a crossed row (configs/takeoff-join.yaml: homes 8 m
apart on a line, start points the row reversed 12 m north, delta = 5 m), PX4 and
ArduCopter vehicles in one swarm, lockstep.

Facts: with the take-off join every pair stays farther than delta from the
take-off to the engagement (the bridge's truth, sampled by the run's recorder at
25 Hz), each vehicle flies its legs (the climb to its layer, the crossing, the
descent), and the formation engages from the start points; with the join removed
(climb straight up to the start height, then straight to the start point) two
vehicles pass within delta of each other on the same run.
"""
import asyncio

import pytest

from swarmctl import config
from swarmctl.agent import join
from swarmctl.run.swarm import RunOptions, run_swarm
from swarmctl.domain import takeoff

pytestmark = [pytest.mark.integration, pytest.mark.slow]
DELTA_M = 5.0


def fly():
    cfg = config.load("configs/takeoff-join.yaml")
    assert cfg.geometry.min_separation_m == DELTA_M
    return asyncio.run(run_swarm(cfg, RunOptions(duration_s=2.0, max_wall_s=240)))


def test_the_join_keeps_every_pair_beyond_delta():
    res = fly()
    assert res.end_reason == "duration", res.end_text
    d, a, b, _t = res.takeoff_closest
    assert d > DELTA_M, f"pair {a}-{b} at {d:.2f} m during the take-off"
    for agent in res.agents:
        texts = [e["text"] for e in agent.events if e["kind"] == "takeoff"]
        assert any("join: transit" in t for t in texts), texts
        assert any("join: descent" in t for t in texts), texts
    assert {a.vehicle_id: a.link.state.mode for a in res.agents} == {
        1: "OFFBOARD", 2: "GUIDED", 3: "OFFBOARD"}
    # the formation's own minimum after the engagement, for the whole run's
    assert min(p["min_m"] for p in res.summary["pairs"].values()) > DELTA_M


def test_without_the_join_a_pair_passes_within_delta(monkeypatch):
    def straight(agent):
        c = agent.cfg
        return takeoff.direct_plan(c.home_positions(0.0), c.start_positions(),
                                   takeoff.params_from_config(c))[0]
    monkeypatch.setattr(join, "plan_for", straight)
    res = fly()
    d, a, b, _t = res.takeoff_closest
    assert d < DELTA_M, f"closest pair {a}-{b} at {d:.2f} m"
