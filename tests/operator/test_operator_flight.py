"""The operator CLI against one flying swarm (paper-6dof, lockstep, in-process bridge).

The tests share one flight, in any order (pytest-randomly), each waiting for
the state it needs: status and watch are checked against the bridge's truth,
a refused formation changes nothing, a formation change 40 -> 30 m, an
obstacle on the swarm's path, a fast obstacle that raises an alert, the event
log lists commands as the agents received them; last (``ends_flight``) `stop`
lands everyone and the report lists what the tests sent. Each waits for its
condition with a wall-time bound.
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
    # (a blend another test started may still move desired_override_m: compare what a
    # command would replace, the schedule and the tick hooks)
    before = [(list(a.tick_hooks), id(getattr(a, "_formation_schedule", None)))
              for a in flight.agents]
    r = flight.cli("formation", "set", "--distance", "50", "--duration", "5")
    assert r.returncode == 1
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 3 and all("refused" in line for line in lines), r.stdout + r.stderr
    assert "must be < 49.6 m = Delta - eps - safety.margin_m" in lines[0]
    after = [(list(a.tick_hooks), id(getattr(a, "_formation_schedule", None)))
             for a in flight.agents]
    assert after == before            # no new schedule, no hook added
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
    before = flight.request_ids("formation_set")
    r = flight.cli("formation", "set", "--distance", "30", "--duration", "15", "--start-in", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("accepted") == 3
    schedules = {a.vehicle_id: a._formation_schedule for a in flight.agents}
    starts = {vid: sch.start_s for vid, sch in schedules.items()}
    assert max(starts.values()) - min(starts.values()) < 0.5   # one schedule for everyone
    # the CLI's resend of this command (same request id; here asking 20 m) reaches every
    # agent, which answers as the first time and does not act again
    (rid,) = flight.request_ids("formation_set") - before
    again = flight.resend("formation_set", {"distance_m": 20.0, "duration_s": 1.0}, rid)
    assert sorted(again) == [1, 2, 3] and all(rep.accepted for rep in again.values())
    assert {a.vehicle_id: a._formation_schedule for a in flight.agents} == schedules
    assert all(a._formation_schedule is schedules[a.vehicle_id] for a in flight.agents)
    n_logged = sum(rid in e["text"] for e in _json_lines((flight.out / "events.jsonl").read_text()))
    assert n_logged == 3, n_logged                          # acted on once per agent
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
    # it followed the blend, not a step: each agent's d_ij(t) (smoothstep from the d_ij in
    # force, over 15 s) comes within 1 m of 30 at t_ref, and pairs tracking a shrinking
    # d_ij(t) lag behind it, so none is inside 30 +/- 1 m before (0.5 s: sampling)
    grid = np.linspace(0.0, 15.0, 1501)
    t_ref = max(sch.start_s + next(x for x in grid if all(
        abs(d - 30.0) <= 1.0 for d in sch.desired_at(sch.start_s + x).values()))
        for sch in schedules.values())
    assert t_ref - min(starts.values()) > 5.0             # a blend, not a step
    assert steady[0] >= t_ref - 0.5, (steady[0], t_ref)
    print(f"30 +/- 1 m held 3 s at {reached.t_s - t0:.1f} s after the command; min pair {dmin:.2f} m")


def test_formation_set_at_with_a_shape_replaces_a_running_blend(flight):
    """`formation set --shape ... --at T` while another blend runs: every agent's new
    schedule starts at exactly vehicle time T (the bridge is one time base), from the
    d_ij in force when it replaced the old blend (midway: neither the old start nor its
    target; held until T), to the distances of the shape's offsets (32 m, an equilateral
    triangle). The shape is sent a fifth into the first blend; T is taken from the swarm's
    own clock: a few times what one CLI round trip just cost in vehicle time ahead (the
    lockstep loop runs at whatever speed the machine gives it, up to its cap), later if the
    agents still found it in the past (refused: nothing changes)."""
    cli_s = flight.cli_cost_s()                      # one CLI round trip, in vehicle time
    now = list(pair_distances(flight.last().p).values())
    # the first blend goes one way, the shape lies the other way: the pairs cannot pass
    # the shape's distance before the shape's blend starts
    target, side = (44, min(now) - 4.0) if max(now) < 40 else (26, max(now) + 4.0)
    blend_s = max(60.0, 12.0 * cli_s)
    r = flight.cli("formation", "set", "--distance", target, "--duration", f"{blend_s:.1f}",
                   "--start-in", "0.5")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    old = {a.vehicle_id: a._formation_schedule for a in flight.agents}
    start = max(s.start_s for s in old.values())
    shape = ["--shape", "1=0,0,0", "--shape", f"2={side:.4f},0,0",
             "--shape", f"3={side / 2:.4f},{side / 2 * 3 ** 0.5:.4f},0", "--duration", "5"]
    # the shape is received a fifth into the first blend (its d_ij then midway), T later
    flight.wait(lambda x: x.t_s > start + 0.2 * blend_s, 120, "the first blend under way")
    for ahead in (2.0, 4.0, 6.0):                    # T inside the first blend (12 round trips)
        t_at = round(max(start, flight.last().t_s) + ahead * cli_s, 2)
        r = flight.cli("formation", "set", *shape, "--at", t_at)
        if "is in the past" not in r.stdout:
            break
        assert r.stdout.count("refused") == 3, r.stdout + r.stderr      # all or none
        assert all(a._formation_schedule is old[a.vehicle_id] for a in flight.agents)
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    assert t_at < start + blend_s
    for a in flight.agents:
        new = a._formation_schedule
        assert new is not old[a.vehicle_id] and new.start_s == pytest.approx(t_at, abs=1e-9)
        o = old[a.vehicle_id]
        for k, d in new.from_m.items():                         # midway along the old blend
            lo, hi = sorted((o.from_m[k], o.to_m[k]))
            assert lo + 0.1 < d < hi - 0.1, (k, d, o.from_m[k], o.to_m[k])
        assert new.to_m == pytest.approx({k: side for k in new.to_m}, abs=1e-3)
    held = []

    def at_side(s):
        ok = all(abs(d - side) <= 1.0 for d in pair_distances(s.p).values())
        held[:] = held + [s.t_s] if ok else []
        return ok and held[-1] - held[0] >= 3.0
    flight.wait(at_side, 150, f"pair distances {side:.1f} +/- 1 m")
    assert held[0] > t_at                                      # not before the shape's start


def test_obstacle_move_and_a_looping_path(flight):
    """Far above the swarm (out of every detection range; the flight is not disturbed):
    `obstacle move --velocity` re-anchors the path where the obstacle is at that moment;
    `--waypoints A;B --speed S --loop` goes A -> B -> A ... at S. The agents' own view
    of them (what they avoid) is checked."""
    s0 = flight.last()
    up = s0.p[1] + np.array([0.0, 0.0, 400.0])
    fmt = lambda p: ",".join(f"{x:.2f}" for x in p)            # noqa: E731
    assert flight.cli("obstacle", "add", "mv", f"--position={fmt(up)}",
                      "--velocity", "2,0,0").returncode == 0
    t1 = flight.wait(lambda s: "mv" in s.obstacles, 30, "mv known").t_s
    flight.wait(lambda s: s.t_s > t1 + 3.0, 30, "mv moving")
    assert flight.cli("obstacle", "move", "mv", "--velocity", "0,-3,0").returncode == 0
    t_move = flight.last().t_s
    flight.wait(lambda s: s.t_s > t_move + 4.0, 30, "mv moved")
    track = [(s.t_s, s.obstacles["mv"][0]) for s in flight.since(t1) if "mv" in s.obstacles]
    steps = [np.linalg.norm(b - a) / (tb - ta) for (ta, a), (tb, b) in zip(track, track[1:])
             if tb > ta]
    assert max(steps) < 3.5                 # continuous at the move: no jump back to its start
    late = [(t, p) for t, p in track if t > t_move + 1.5]
    v = (late[-1][1] - late[0][1]) / (late[-1][0] - late[0][0])
    assert v == pytest.approx([0.0, -3.0, 0.0], abs=0.05)
    a, b = up + np.array([0.0, 20.0, 0.0]), up + np.array([20.0, 20.0, 0.0])
    assert flight.cli("obstacle", "add", "lp", f"--waypoints={fmt(a)};{fmt(b)}",
                      "--speed", "10", "--loop").returncode == 0
    t2 = flight.wait(lambda s: "lp" in s.obstacles, 30, "lp known").t_s
    flight.wait(lambda s: s.t_s > t2 + 9.0, 30, "two laps of lp")
    lp = [(s.t_s, s.obstacles["lp"][0]) for s in flight.since(t2) if "lp" in s.obstacles]
    near_a = [t for t, p in lp if np.linalg.norm(p - a) < 1.0]
    near_b = [t for t, p in lp if np.linalg.norm(p - b) < 1.0]
    # a 4 s lap (20 m there, 20 m back at 10 m/s): back at A after B, and at B again
    assert near_b and any(t > near_b[0] + 1.0 for t in near_a)
    assert any(t > near_b[0] + 3.0 for t in near_b)
    for name in ("mv", "lp"):
        assert flight.cli("obstacle", "remove", name).returncode == 0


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
    # operator obstacles are not published on the obstacles key, which every agent's bus
    # subscribes to (they would count twice): no agent's bus has heard of it, while each
    # agent has it as an operator obstacle
    assert all(a.bus.obstacles() == {} for a in flight.agents)
    assert all("rock" in s.obstacles for s in flight.since(flight.last().t_s - 1.0))
    surf = [min(np.linalg.norm(s.p[i] - s.obstacles["rock"][0]) - 1.0 for i in (1, 2, 3))
            for s in during]
    links = [max(pair_distances(s.p)[k] for k in LINKED) for s in during]
    pairs = [min(pair_distances(s.p).values()) for s in during]
    assert min(surf) < 15.0            # it came inside d_o: it really was on the path
    assert min(surf) > DELTA_O         # and was avoided
    assert max(links) < BIG_DELTA and min(pairs) > DELTA
    assert all(a.phase.value == "formation" for a in flight.agents)
    print(f"obstacle: min surface distance {min(surf):.2f} m, max linked pair {max(links):.2f} m")
    r = flight.cli("obstacle", "remove", "rock")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3


def test_fast_obstacle_raises_a_closing_speed_alert(flight):
    # faster than the monitor's envelope (published with the health line): passing 20 m
    # north of the northernmost vehicle, whatever the formation's size (outside its d_o =
    # 15 m), it enters the 50 m detection range 45.8 m west of it, closing at 45.8/50 of its
    # speed = 1.47 envelopes, above the envelope for the 30 m until x/sqrt(x^2 + 20^2) < 1/1.6
    # (~4.7 s: several health lines)
    env = json.loads(flight.cli("watch", "--once", "--json").stdout)["health"]["envelope_mps"]
    speed = 1.6 * env
    s = flight.last()
    north = max((1, 2, 3), key=lambda i: s.p[i][1])
    start = s.p[north] + np.array([-48.0, 20.0, 0.0])
    t0 = s.t_s
    r = flight.cli("obstacle", "add", "fast", "--position=" + ",".join(f"{x:.2f}" for x in start),
                   "--velocity", f"{speed:.1f},0,0")
    assert r.returncode == 0, r.stdout + r.stderr
    flight.wait(lambda s: s.t_s - t0 > 96.0 / speed + 3.0, 60, "the fast obstacle to pass")
    def fast_alerts():
        return [e for e in _json_lines((flight.out / "events.jsonl").read_text())
                if e["kind"].startswith("alert") and "obstacle fast closes on" in e["text"]]
    assert any(e["kind"] == "alert" for e in fast_alerts())
    # and cleared once it is past (edge-triggered: one line when it stops holding, at the
    # next health line without it)
    flight.wait(lambda s: any(e["kind"] == "alert_cleared" for e in fast_alerts()), 60,
                "the closing-speed alert cleared")
    assert flight.cli("obstacle", "remove", "fast").returncode == 0


def test_unknown_vehicle_is_a_one_line_error(flight):
    r = flight.cli("hold", "--vehicle", "7")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert "unknown vehicle 7" in r.stderr and r.stdout == ""


def test_event_log_lists_the_commands_as_each_agent_received_them(flight):
    """events.jsonl (written as the run goes) has one `command` event per agent for
    each command, refusals included, with the verdict."""
    t0 = flight.last().t_s
    assert flight.cli("formation", "set", "--distance", "50").returncode == 1      # refused
    far = ",".join(f"{x:.1f}" for x in flight.last().p[1] + np.array([0.0, 0.0, 400.0]))
    assert flight.cli("obstacle", "add", "far", f"--position={far}").returncode == 0
    assert flight.cli("obstacle", "remove", "far").returncode == 0
    flight.wait(lambda s: s.t_s > t0 + 1.0, 30, "a second of vehicle time")
    cmds = [e for e in _json_lines((flight.out / "events.jsonl").read_text())
            if e["kind"] == "command" and e["vehicle_t_s"] >= t0 - 0.5]
    for name in ("formation_set", "obstacle_add", "obstacle_remove"):
        assert sum(name in e["text"] for e in cmds) == 3, (name, cmds)   # one per agent
    assert sum("formation_set" in e["text"] and "refused" in e["text"] for e in cmds) == 3


@pytest.mark.ends_flight
def test_stop_lands_every_vehicle_and_the_report_lists_the_commands(flight):
    t_stop = flight.last().t_s
    r = flight.cli("stop", "--hold", "2")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    # resent (same request id, a 60 s hold asked): the first answer again, no second stop
    (rid,) = flight.request_ids("stop")
    again = flight.resend("stop", {"hold_s": 60.0}, rid)
    assert sorted(again) == [1, 2, 3]
    first = {int(line.split(":")[0].split()[-1]): line for line in r.stdout.splitlines()}
    for vid, rep in again.items():
        assert rep.accepted and rep.reason in first[vid], (rep.reason, first[vid])
    flight.wait(lambda s: all(ph == "landed" for ph in s.phases.values())
                and all(s.on_ground.values()), 200, "every vehicle landed")
    assert not any(flight.last().armed.values())
    seen = {ph for s in flight.since(0.0) for ph in s.phases.values()}
    assert {"hold", "land", "landed"} <= seen
    # separation kept through the hold and the autopilots' landings (each lands where it is)
    assert min(min(pair_distances(s.p).values()) for s in flight.since(t_stop)) > DELTA
    flight.finish()
    assert flight.error is None, repr(flight.error)
    events = _json_lines((flight.out / "events.jsonl").read_text())
    report = (flight.out / "report.md").read_text()
    for name in set(flight.sent) - {"hold"}:   # hold --vehicle 7: refused by the CLI itself
        assert sum(name in e["text"] for e in events if e["kind"] == "command") >= 3, name
        assert name in report, name
    if any(e["kind"] == "alert" for e in events):
        assert "alert" in report
