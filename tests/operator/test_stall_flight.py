"""A mission that cannot arrive says so, in `swarmctl run` (bridge + agents + Zenoh + MAVLink,
the real CLI over Zenoh), on one swarm flying under a ceiling 40 m above home.

A `formation goto` to a goal 10 m under the ground is refused at admission, naming the floor
(mission.min_height_m above each home); one that would lift the formation through the
ceiling is refused naming the ceiling (mission.max_height_m). Then, with vehicle 1 on hold,
a goto is refused by the CLI with the way out, and nothing is sent. (The escape of a
dead-ahead obstacle under the ceiling is pinned by the kernel's tests,
tests/control/test_ceiling.py.)"""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home
MAX_HEIGHT_M = 40.0                    # conftest.stall_flight: 30-35 m above home at start


def _alerts(f, needle):
    rows = [json.loads(x) for x in (f.out / "events.jsonl").read_text().splitlines()]
    return [e for e in rows if e["kind"] == "alert" and needle in e["text"]]


def test_goto_below_the_floor_is_refused_at_admission_naming_the_floor(stall_flight):
    """A goal under the ground: every vehicle would fly below home + min_height_m, so the
    command is refused before it is sent, naming the floor (the stall rule that reports a
    mission held by a floor it could not see coming is unit-tested in
    tests/monitor/test_mission_stall.py)."""
    f = stall_flight
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    before = len(f.request_ids("formation_goto"))
    # a leading space: argparse would take "-18.2,..." for an option
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in (c[0], c[1], GROUND_Z - 10.0)),
              "--speed", "5")
    assert r.returncode == 2 and "min_height_m" in r.stderr, r.stdout + r.stderr
    assert len(f.request_ids("formation_goto")) == before       # no agent received it


def test_a_goto_above_the_ceiling_is_refused_with_the_reason(stall_flight):
    """15 m up from 30-35 m takes every vehicle above the ceiling 40 m above home: refused
    before it is sent, naming the ceiling."""
    f = stall_flight
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    assert all(s.p[i][2] - GROUND_Z + 15.0 > MAX_HEIGHT_M for i in (1, 2, 3))
    before = len(f.request_ids("formation_goto"))
    goal = c + np.array([0.0, 0.0, 15.0])
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in goal))  # " -": not an option
    assert r.returncode == 2, r.stdout + r.stderr
    assert "max_height_m" in r.stderr, r.stdout + r.stderr
    assert len(f.request_ids("formation_goto")) == before       # no agent received it


@pytest.mark.ends_flight
def test_goto_with_a_vehicle_on_hold_is_refused_and_nothing_is_sent(stall_flight):
    f = stall_flight
    r = f.cli("hold", "--vehicle", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    f.wait(lambda s: s.phases.get(1) == "hold", 60.0, "vehicle 1 on hold")
    before = len(f.request_ids("formation_goto"))
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    r = f.cli("formation", "goto", f" {c[0] + 30.0:.2f},{c[1]:.2f},{c[2] + 20.0:.2f}")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "vehicle 1 is on hold: `swarmctl resume --vehicle 1` first" in r.stderr
    assert len(f.request_ids("formation_goto")) == before       # no agent received it
    f.finish()
