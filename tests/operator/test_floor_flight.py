"""The ground is an obstacle too: an operator obstacle dropping onto a vehicle of the formation
at rest, in `swarmctl run` (bridge + agents + Zenoh + MAVLink, the real CLI over Zenoh).

Flown on PX4 SITL before the safety layer existed, such a push re-formed the free 3-D
triangle rotated and drove vehicle 1 below its home altitude while its agent kept streaming.
With the paper's law alone the same drop drives the vehicle into the ground in
`swarmctl sim` (tests/scenarios/test_safety_invariants.py, which also covers the floor and
an obstacle pressing together); here, through the whole stack (each agent's floor from its
autopilot's height above home, 4.5 m under vehicle 1), no vehicle comes below its floor, no
invariant is breached, and status and the summary say how close each came."""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home


def test_watch_piped_prints_a_frame_every_interval(settled_floor_flight):
    """Piped, `watch` is a log: one JSON line per --interval with every vehicle's height above
    home and the health line's lowest one (a live terminal frame would print only once)."""
    f = settled_floor_flight
    r = f.cli("watch", "--duration", "2.2", "--interval", "0.5", "--json")
    assert r.returncode == 0, r.stderr
    frames = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(frames) >= 4
    last = frames[-1]
    heights = [v["height_above_home_m"] for v in last["vehicles"]]
    assert len(heights) == 3 and all(h > 20.0 for h in heights)
    assert last["health"]["lowest_height_m"] == pytest.approx(min(heights), abs=1.0)
    assert last["health"]["min_height_m"] == 20.0
    table = f.cli("watch", "--duration", "1.2", "--interval", "0.5")
    assert table.stdout.count("health:") >= 2


@pytest.mark.ends_flight
def test_obstacle_dropping_at_4_mps_does_not_push_a_vehicle_below_its_floor(settled_floor_flight):
    f = settled_floor_flight
    s = f.last()
    p1 = s.p[1]
    start = p1 + np.array([1.0, 1.0, 25.0])       # above vehicle 1, falling through it
    t0 = s.t_s
    r = f.cli("obstacle", "add", "drop", "--position=" + ",".join(f"{x:.2f}" for x in start),
              "--velocity", "0,0,-4")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    f.wait(lambda s: s.t_s - t0 > 25.0, 150, "the obstacle to pass through the floor")
    during = f.since(t0)
    min_height = f.cfg.mission.min_height_m
    lowest = {i: min(s.p[i][2] for s in during) - GROUND_Z for i in (1, 2, 3)}
    near = min(np.linalg.norm(s.p[1] - s.obstacles["drop"][0]) for s in during if "drop" in s.obstacles)
    assert near < 20.0                           # it came at vehicle 1
    assert all(h > min_height for h in lowest.values()), lowest
    events = [json.loads(x) for x in (f.out / "events.jsonl").read_text().splitlines()]
    assert not any(e["kind"] == "invariant_breach" for e in events), events
    # each agent reports its height above home (the autopilot's) and its floor margin
    rows = {r["vehicle"]: r for r in map(json.loads, f.cli("status", "--json").stdout.splitlines())}
    now = f.last()
    for vid in (1, 2, 3):
        truth = now.p[vid][2] - GROUND_Z
        assert rows[vid]["height_above_home_m"] == pytest.approx(truth, abs=2.0)
        assert rows[vid]["floor_margin_m"] == pytest.approx(truth - min_height, abs=2.0)
    f.finish()
    summary = json.loads((f.out / "summary.json").read_text())
    height = summary["height"]
    assert height["min_height_m"] == min_height and height["floor_kept"] is True
    for vid, h in lowest.items():
        reported = height["lowest_above_home_m"][str(vid)]["min_m"]
        assert reported > min_height and reported <= h + 0.5, (vid, reported, h)
