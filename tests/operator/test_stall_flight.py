"""A mission that cannot arrive says so, in `swarmctl run` (bridge + agents + Zenoh + MAVLink,
the real CLI over Zenoh).

A `formation goto` to a goal 10 m under the ground is refused at admission, naming the floor
(mission.min_height_m above each home). A goto accepted before vehicle 1 is put on hold
cannot arrive (the held vehicle keeps its place, its links keep the others): the monitor
raises `mission_stalled` naming the hold within 30 s of the route's end, and clears it once
the vehicle resumes and the formation arrives. With vehicle 1 on hold, a goto is refused by
the CLI with the way out, and nothing is sent."""
import json
import re

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home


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


def test_a_goto_held_back_by_a_vehicle_on_hold_raises_mission_stalled_naming_it(stall_flight):
    """The route starts at least 20 s (and 6 CLI round trips of vehicle time) after the
    goto is received, so the hold (another CLI call) lands before it runs."""
    f = stall_flight
    start_in = max(20.0, 6.0 * f.cli_cost_s())
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    goal = c + np.array([30.0, 0.0, 0.0])
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in goal), "--speed", "5",
              "--start-in", f"{start_in:.1f}")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    m = re.search(r"from vehicle time ([0-9.]+) s, ends ([0-9.]+) s later", r.stdout)
    t_start = float(m.group(1))
    t_end = t_start + float(m.group(2))
    try:
        r = f.cli("hold", "--vehicle", "1")
        assert r.returncode == 0, r.stdout + r.stderr
        f.wait(lambda x: x.phases.get(1) == "hold", 60.0, "vehicle 1 on hold")
        held_at = [e["vehicle_t_s"] for e in _events(f) if e["kind"] == "lifecycle"
                   and "vehicle 1: formation -> hold" in e["text"]][-1]
        assert held_at < t_start, (held_at, t_start)          # on hold before the route runs
        f.wait(lambda x: x.t_s > t_end + 30.0, 200.0, "30 s past the route's end")
        held = [e for e in _alerts(f, "mission stalled") if e["vehicle_t_s"] >= t_end]
        assert held, _alerts(f, "")
        assert held[0]["vehicle_t_s"] - t_end <= 30.0, held[0]
        assert "vehicle 1 on hold" in held[0]["text"], held[0]
    finally:        # the other tests of this flight want vehicle 1 in formation
        r = f.cli("resume", "--vehicle", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    # resumed, the formation flies on to the goal and the alert clears (its last event)
    f.wait(lambda x: np.linalg.norm(np.mean([x.p[i] for i in (1, 2, 3)], axis=0) - goal) < 3.0,
           200.0, "the formation on the goal")

    def cleared(_):
        rows = [e for e in _events(f) if "mission stalled" in e["text"]]
        return rows[-1]["kind"] == "alert_cleared"       # none active now it arrived
    f.wait(cleared, 60.0, "the alert cleared on arrival")


def _events(f):
    return [json.loads(x) for x in (f.out / "events.jsonl").read_text().splitlines()]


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
