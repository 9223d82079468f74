"""The ceiling (mission.max_height_m) in `swarmctl run` (bridge + agents + Zenoh + MAVLink,
the real CLI over Zenoh): an operator obstacle flown head-on at the highest vehicle of
the formation at rest, dead ahead at its height. Without a ceiling the safety layer's
escape from a dead-ahead obstacle is upward (and on ArduCopter SITL the formation rose
~20 m and stayed); with the ceiling a few metres above the formation the escape is
sideways: no vehicle comes above home + max_height_m by the bridge's truth, delta_o holds,
no invariant is breached, and status reports each vehicle's ceiling margin."""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home
MAX_HEIGHT_M = 40.0                    # conftest.ceiling_flight: 30-35 m above home at start


def test_a_head_on_obstacle_is_escaped_below_the_ceiling(ceiling_flight):
    f = ceiling_flight
    s = f.last()
    top = max((1, 2, 3), key=lambda i: s.p[i][2])
    p = s.p[top]
    assert p[2] - GROUND_Z < MAX_HEIGHT_M - 1.0          # the formation is under the ceiling
    start = p + np.array([-40.0, 0.0, 0.0])               # dead ahead, level, at 8 m/s
    t0 = s.t_s
    r = f.cli("obstacle", "add", "ceil", "--position=" + ",".join(f"{x:.2f}" for x in start),
              "--velocity", "8,0,0")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    f.wait(lambda s: s.t_s - t0 > 15.0, 150, "the obstacle to pass the formation")
    during = f.since(t0)
    highest = {i: max(s.p[i][2] for s in during) - GROUND_Z for i in (1, 2, 3)}
    clear = min(np.linalg.norm(s.p[i] - s.obstacles["ceil"][0]) - s.obstacles["ceil"][1]
                for s in during if "ceil" in s.obstacles for i in (1, 2, 3))
    near = min(np.linalg.norm(s.p[top] - s.obstacles["ceil"][0])
               for s in during if "ceil" in s.obstacles)
    print(f"highest above home {highest}, min obstacle clearance {clear:.2f} m, "
          f"vehicle {top} from {p[2] - GROUND_Z:.2f} m")
    assert near < 15.0                                    # it came at the vehicle
    assert all(h < MAX_HEIGHT_M for h in highest.values()), highest
    assert clear > f.cfg.geometry.obstacle_min_separation_m, clear
    events = [json.loads(x) for x in (f.out / "events.jsonl").read_text().splitlines()]
    assert not any(e["kind"] == "invariant_breach" for e in events), \
        [e for e in events if e["kind"] == "invariant_breach"]
    # each agent reports what it has left below its ceiling, as its height above home says
    f.wait(lambda s: s.t_s - t0 > 40.0, 150, "the formation back at rest")
    rows = {r["vehicle"]: r for r in map(json.loads, f.cli("status", "--json").stdout.splitlines())}
    for vid in (1, 2, 3):
        assert rows[vid]["ceiling_margin_m"] == pytest.approx(
            MAX_HEIGHT_M - rows[vid]["height_above_home_m"], abs=1e-6)
        assert 0.0 < rows[vid]["ceiling_margin_m"] < MAX_HEIGHT_M


@pytest.mark.ends_flight
def test_a_goto_above_the_ceiling_is_refused_with_the_reason(ceiling_flight):
    f = ceiling_flight
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    goal = c + np.array([0.0, 0.0, 15.0])
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in goal))  # " -": not an option
    assert r.returncode != 0, r.stdout + r.stderr
    assert "max_height_m" in r.stdout + r.stderr, r.stdout + r.stderr
    f.finish()
