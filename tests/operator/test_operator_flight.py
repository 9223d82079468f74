"""The operator CLI against one flying swarm (paper-6dof, lockstep, in-process bridge).

The tests share one flight and run in file order: status and watch are
checked against the bridge's truth, a refused formation changes nothing, a
formation change 40 -> 30 m, an obstacle on the swarm's path, a fast obstacle
that raises an alert, then `stop` lands everyone and the event log and report
are read. Each waits for its condition with a wall-time bound.
"""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
DELTA, BIG_DELTA, DELTA_O = 5.0, 50.0, 5.0
LINKED = {(1, 2), (1, 3), (2, 3)}


def pair_distances(p: dict) -> dict:
    ids = sorted(p)
    return {(a, b): float(np.linalg.norm(p[a] - p[b])) for k, a in enumerate(ids) for b in ids[k + 1:]}


def _json_lines(text):
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_status_matches_the_bridge_truth(flight):
    flight.wait(lambda s: s.t_form_s >= 3.0, 60, "3 s of formation")
    r = flight.cli("status", "--json")
    assert r.returncode == 0, r.stderr
    rows = {row["vehicle"]: row for row in _json_lines(r.stdout)}
    assert sorted(rows) == [1, 2, 3]
    for vid, row in rows.items():
        assert row["state"] == "formation" and row["armed"] is True
        assert row["flavour"] == "px4" and row["mode"] == "OFFBOARD"
        assert row["neighbours_heard"] == 2 and sorted(row["link_ages_s"]) == sorted(
            str(k) for k in (1, 2, 3) if k != vid)
        assert all(0 <= age < 0.5 for age in row["link_ages_s"].values())
        assert row["last_setpoint_age_s"] is not None and row["last_setpoint_age_s"] < 1.0
        truth = flight.at(row["t_s"])
        assert abs(truth.t_s - row["t_s"]) < 0.1
        err = np.linalg.norm(np.array(row["position_enu_m"]) - truth.p[vid])
        assert err < 0.3, (vid, row["position_enu_m"], truth.p[vid])
    table = flight.cli("status")            # the rich table has the same numbers
    assert table.returncode == 0 and "formation" in table.stdout and "OFFBOARD" in table.stdout


def test_refused_formation_changes_nothing_and_says_why(flight):
    before = [(dict(a.controller.desired_override_m), list(a.tick_hooks)) for a in flight.agents]
    r = flight.cli("formation", "set", "--distance", "50", "--duration", "5")
    assert r.returncode == 1
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 3 and all("refused" in line for line in lines)
    assert "must be < 49.6 m = Delta - eps - safety.margin_m" in lines[0]
    after = [(dict(a.controller.desired_override_m), list(a.tick_hooks)) for a in flight.agents]
    assert after == before
    assert all(getattr(a, "_formation_schedule", None) is None for a in flight.agents)
    # not realisable: a triangle with 10 + 12 < 30
    r = flight.cli("formation", "set", "--pair", "1-2=10", "--pair", "1-3=12", "--pair", "2-3=30")
    assert r.returncode == 1 and "triangle inequality" in r.stdout


def test_watch_shows_the_truth(flight):
    r = flight.cli("watch", "--once", "--json")
    assert r.returncode == 0, r.stderr
    frame = json.loads(r.stdout)
    h = frame["health"]
    assert h is not None and h["vehicles_total"] == 3 and h["connected"]
    truth = min(flight.since(0.0), key=lambda s: abs(s.t_form_s - h["t_s"]))
    d = pair_distances(truth.p)
    assert abs(h["min_pair_m"] - min(d.values())) < 0.3
    assert abs(h["max_link_m"] - max(d[k] for k in LINKED)) < 0.3
    assert h["lambda2"] == pytest.approx(3.0, abs=1e-6)     # complete graph of 3: lambda2 = 3
    assert h["delta_m"] == DELTA and h["comm_radius_m"] == BIG_DELTA
    text = flight.cli("watch", "--once", "--alert-fraction", "0.9")
    assert text.returncode == 0 and "lambda2 3.000" in text.stdout
    # links at ~40 m of Delta = 50: a margin of ~20 % < 90 % -> an alert in the view
    assert "ALERT: linked pair" in text.stdout


def test_formation_change_40_to_30_without_separation_violation(flight):
    t0 = flight.last().t_s
    r = flight.cli("formation", "set", "--distance", "30", "--duration", "15", "--start-in", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("accepted") == 3
    starts = {a.vehicle_id: a._formation_schedule.start_s for a in flight.agents}
    assert max(starts.values()) - min(starts.values()) < 0.5   # one schedule for everyone
    steady = []

    def at_30(s):
        ok = all(abs(d - 30.0) <= 1.0 for d in pair_distances(s.p).values())
        steady[:] = steady + [s.t_s] if ok else []
        return ok and steady[-1] - steady[0] >= 3.0         # held for 3 s of vehicle time
    reached = flight.wait(at_30, 150, "pair distances 30 +/- 1 m")
    during = flight.since(t0)
    dmin = min(min(pair_distances(s.p).values()) for s in during)
    dmax = max(max(pair_distances(s.p)[k] for k in LINKED) for s in during)
    assert dmin > DELTA and dmax < BIG_DELTA
    flight.reached_30 = (reached.t_s - t0, dmin)
    print(f"30 +/- 1 m held 3 s at {reached.t_s - t0:.1f} s after the command; min pair {dmin:.2f} m")


def test_obstacle_on_the_path_is_avoided_and_links_kept(flight):
    s = flight.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    start = c + np.array([-35.0, 0.0, 0.0])
    t0 = s.t_s
    r = flight.cli("obstacle", "add", "rock", "--position=" + ",".join(f"{x:.2f}" for x in start),
                   "--velocity", "2,0,0", "--radius", "1")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    flight.wait(lambda s: s.t_s - t0 > 40.0, 150, "the obstacle to pass")
    during = [s for s in flight.since(t0) if "rock" in s.obstacles]
    assert during
    surf = [min(np.linalg.norm(s.p[i] - s.obstacles["rock"][0]) - 1.0 for i in (1, 2, 3))
            for s in during]
    links = [max(pair_distances(s.p)[k] for k in LINKED) for s in during]
    pairs = [min(pair_distances(s.p).values()) for s in during]
    assert min(surf) < 15.0            # it came inside d_o: it really was on the path
    assert min(surf) > DELTA_O         # and was avoided
    assert max(links) < BIG_DELTA and min(pairs) > DELTA
    assert all(a.phase.value == "formation" for a in flight.agents)
    flight.obstacle_min = (min(surf), max(links))
    print(f"obstacle: min surface distance {min(surf):.2f} m, max linked pair {max(links):.2f} m")
    r = flight.cli("obstacle", "remove", "rock")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3


def test_fast_obstacle_raises_a_closing_speed_alert(flight):
    # faster than the monitor's envelope (published with the health line): passing ~30 m
    # north of the group inside the 50 m detection range, its closing speed on the nearest
    # vehicle peaks at ~0.77 of its speed (x/dist with x ~ 38 m, dist 50 m)
    env = json.loads(flight.cli("watch", "--once", "--json").stdout)["health"]["envelope_mps"]
    speed = 1.6 * env
    s = flight.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    start = c + np.array([-48.0, 32.0, 0.0])
    t0 = s.t_s
    r = flight.cli("obstacle", "add", "fast", "--position=" + ",".join(f"{x:.2f}" for x in start),
                   "--velocity", f"{speed:.1f},0,0")
    assert r.returncode == 0, r.stdout + r.stderr
    flight.wait(lambda s: s.t_s - t0 > 96.0 / speed + 3.0, 60, "the fast obstacle to pass")
    events = _json_lines((flight.out / "events.jsonl").read_text())
    assert any(e["kind"] == "alert" and "closes on" in e["text"] for e in events)
    assert flight.cli("obstacle", "remove", "fast").returncode == 0


def test_unknown_vehicle_is_a_one_line_error(flight):
    r = flight.cli("hold", "--vehicle", "7")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert "unknown vehicle 7" in r.stderr and r.stdout == ""


def test_stop_lands_every_vehicle(flight):
    r = flight.cli("stop", "--hold", "2")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    flight.wait(lambda s: all(ph == "landed" for ph in s.phases.values())
                and all(s.on_ground.values()), 200, "every vehicle landed")
    assert not any(flight.last().armed.values())
    seen = {ph for s in flight.since(0.0) for ph in s.phases.values()}
    assert {"hold", "land", "landed"} <= seen


def test_event_log_and_report_list_the_commands(flight):
    flight.finish()
    assert flight.error is None, repr(flight.error)
    events = _json_lines((flight.out / "events.jsonl").read_text())
    cmds = [e for e in events if e["kind"] == "command"]
    for name in ("formation_set", "obstacle_add", "obstacle_remove", "stop"):
        assert sum(name in e["text"] for e in cmds) >= 3, name   # one per agent as received
    assert any("refused" in e["text"] for e in cmds)
    report = (flight.out / "report.md").read_text()
    assert "formation_set" in report and "alert" in report
