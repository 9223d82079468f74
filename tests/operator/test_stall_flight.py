"""A mission that cannot arrive says so, in `swarmctl run` (bridge + agents + Zenoh + MAVLink,
the real CLI over Zenoh).

A `formation goto` to a goal 10 m under the ground is accepted (the route is flyable as a
path) but the safety layer's floor (mission.min_height_m above each home) stops the
formation above it: once the route's expected end plus the settle time have passed, the
monitor raises `mission_stalled` naming the vehicle at its floor (seen on ArduCopter SITL: a
goto came to rest 19 m short with no alert). Then, with vehicle 1 on hold, a goto is refused
by the CLI with the way out, and nothing is sent."""
import json
import re

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home


def _alerts(f, needle):
    rows = [json.loads(x) for x in (f.out / "events.jsonl").read_text().splitlines()]
    return [e for e in rows if e["kind"] == "alert" and needle in e["text"]]


def test_goto_below_the_floor_raises_mission_stalled_naming_the_floor(stall_flight):
    f = stall_flight
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    goal = (c[0], c[1], GROUND_Z - 10.0)
    t_cmd = s.t_s
    # a leading space: argparse would take "-18.2,..." for an option
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in goal), "--speed", "5")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    # the agents' reply: "route of L m at V m/s from vehicle time T s, ends D s later"
    m = re.search(r"from vehicle time ([0-9.]+) s, ends ([0-9.]+) s later", r.stdout)
    t_end = float(m.group(1)) + float(m.group(2))
    assert t_end > t_cmd
    f.wait(lambda s: bool(_alerts(f, "mission stalled")) or s.t_s > t_end + 40.0, 240.0,
           "mission_stalled")
    stalled = _alerts(f, "mission stalled")
    assert stalled, "no mission_stalled alert within 40 s of the route's end"
    first = stalled[0]
    assert first["vehicle_t_s"] <= t_end + 30.0, (first, t_end)
    assert first["vehicle_t_s"] >= t_end + 15.0 - 1.0, (first, t_end)    # not before end+settle
    assert re.search(r"held by vehicle \d at its floor \(", first["text"]), first["text"]
    floor = f.cfg.mission.min_height_m
    low = min(f.last().p[i][2] - GROUND_Z for i in (1, 2, 3))
    # the floor barrier stops it 1 m above min_height_m (domain.model.FLOOR_MARGIN_MIN_M)
    assert low == pytest.approx(floor + 1.0, abs=0.5), (low, first["text"])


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
    summary = json.loads((f.out / "summary.json").read_text())
    if summary.get("mission") is not None:
        assert summary["mission"]["arrived"] is False, summary["mission"]
