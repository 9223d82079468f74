"""Mission and formation commands through the real CLI (subprocesses) against one flown swarm
(paper-6dof, lockstep, the in-process bridge; vehicle 2 an ArduPilot over TCP, 1 and 3 PX4
over UDP): a looped route replaced by a `goto` and ended by `formation stop-mission`, every
agent switching at the same mission time and the formation coming to rest where r(t) braked
to; `--pair` keeping the d_ij in force after `--distance` and after `--shape`; a repeated
`hold` that reads the same in the CLI and in events.jsonl; a `goto` to where r(t) rests and
one 0.7 m from it; a preset too wide refused with the spacing asked. Each test waits for the
state it needs (bounded in wall time) and leaves the swarm in formation."""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
DELTA, BIG_DELTA = 5.0, 50.0


def _pairs(p: dict) -> dict:
    ids = sorted(p)
    return {(a, b): float(np.linalg.norm(p[a] - p[b])) for k, a in enumerate(ids)
            for b in ids[k + 1:]}


def _centroid(s) -> np.ndarray:
    return np.mean([s.p[i] for i in sorted(s.p)], axis=0)


def _fmt(p) -> str:
    return ",".join(f"{x:.2f}" for x in p)


def _goto(f, cli, point, *opts):
    """`formation goto E,N,U` (after `--`: E may be negative, which argparse would take
    for an option)."""
    return cli("formation", "goto", *opts, "--swarm", f.cfg.swarm.name,
                    "--zenoh", f.endpoint(), "--", _fmt(point))


def _ok(r, n=3, word="accepted"):
    assert r.returncode == 0 and r.stdout.count(word) == n, r.stdout + r.stderr
    return r.stdout


def _at_rest(f, what: str):
    """Stop any mission and wait for r(t) at rest (the reference every agent has)."""
    f.cli("formation", "stop-mission", "--start-in", "0.5")
    ctl = f.agents[0].controller
    f.wait(lambda s: np.linalg.norm(ctl.reference_state()[1]) < 1e-9, 90, what)
    return np.asarray(ctl.reference_state()[0], float)


def _held_for(f, pred, hold_s: float, wall_s: float, what: str):
    held = []

    def ok(s):
        good = pred(s)
        held[:] = held + [s.t_s] if good else []
        return good and held[-1] - held[0] >= hold_s
    return f.wait(ok, wall_s, what)


def test_a_looped_route_is_replaced_by_goto_and_ended_by_stop_mission(mission_flight, cli):
    f = mission_flight
    c = _at_rest(f, "r(t) at rest")
    loop = [c + d for d in ([40, -40, 0], [40, 40, 0], [-40, 40, 0], [-40, -40, 0])]
    out = _ok(f.cli("formation", "route", ";".join(_fmt(p) for p in loop), "--loop",
                    "--speed", "4"))
    assert out.count("loops") == 3
    ctls = [a.controller for a in f.agents]
    t_cmd = f.last().t_s
    f.wait(lambda s: s.t_s > t_cmd + 25.0, 120, "25 s on the loop")
    looped = ctls[0].reference
    assert looped.loop and np.linalg.norm(ctls[0].reference_state()[1]) > 3.0
    # refused before: "the formation is still on its route ...: wait for it to end"
    # far enough that stop-mission (a CLI call after 6 s on the way) lands mid-route
    goal = c + np.array([100.0 + 4.0 * 4.0 * f.cli_cost_s(), 0.0, 0.0])
    out = _ok(_goto(f, cli, goal, "--speed", "4"))
    assert out.count("it replaces the moving reference there: r(t) brakes from") == 3
    new = [ctl.references.at(1e9) for ctl in ctls]
    origin = ctls[0].mission_origin_s
    t0 = new[0].t_start_s
    # one switch at one vehicle time (each agent's mission clock counts from its own
    # engagement), and from there the same r(t) in every agent
    switch = {round(r.t_start_s + ctl.mission_origin_s, 6) for r, ctl in zip(new, ctls)}
    assert switch == {round(t0 + origin, 6)}, switch
    for r, ctl in zip(new[1:], ctls[1:]):
        for dt in (0.0, 1.0, 5.0, 30.0, 300.0):
            t_v = t0 + origin + dt
            assert r.state(t_v - ctl.mission_origin_s)[0] == pytest.approx(
                new[0].state(t_v - origin)[0], abs=1e-6)
    r_old, v_old, _ = looped.state(t0)
    r_new, v_new, _ = new[0].state(t0)
    assert r_new == pytest.approx(r_old, abs=1e-9) and v_new == pytest.approx(v_old, abs=1e-9)
    f.wait(lambda s: s.t_s - origin > t0 + new[0].brake_s + 6.0, 120, "the goto under way")
    # stop-mission while the goto moves: r(t) brakes to rest there and holds
    out = _ok(f.cli("formation", "stop-mission"))
    assert out.count("mission stopped from vehicle time") == 3 and "then holds there" in out
    stop = ctls[0].references.at(1e9)
    hold = stop.stop_enu_m
    assert all(ctl.references.at(1e9).stop_enu_m == pytest.approx(hold, abs=1e-6)
               for ctl in ctls)                               # one hold point for all
    assert np.linalg.norm(hold - goal) > 3.0                 # stopped short of the goto's goal
    t_stop = stop.end_s + origin
    _held_for(f, lambda s: s.t_s > t_stop and np.linalg.norm(_centroid(s) - hold) < 3.0
              and all(np.linalg.norm(f.since(s.t_s - 0.5)[0].p[i] - s.p[i]) < 0.25
                      for i in s.p), 5.0, 150, "the formation at rest on the stop point")
    during = f.since(t_cmd)
    assert min(min(_pairs(s.p).values()) for s in during) > DELTA
    assert max(max(_pairs(s.p).values()) for s in during) < BIG_DELTA
    out = f.cli("formation", "stop-mission")
    assert out.returncode == 0 and out.stdout.count("already at rest") == 3, out.stdout
    assert "(nothing to do)" in out.stdout


def test_pair_keeps_the_distances_in_force_after_distance_and_after_shape(mission_flight):
    f = mission_flight
    _ok(f.cli("formation", "set", "--distance", "35", "--duration", "5"))
    _held_for(f, lambda s: all(abs(d - 35.0) < 1.0 for d in _pairs(s.p).values()), 3.0, 150,
              "every pair at 35 m")
    _ok(f.cli("formation", "set", "--pair", "1-2=33", "--duration", "5"))
    assert {a.vehicle_id: a._formation_schedule.to_m for a in f.agents}[3] == {1: 35.0, 2: 35.0}
    _held_for(f, lambda s: abs(_pairs(s.p)[(1, 2)] - 33.0) < 1.0 and all(
        abs(_pairs(s.p)[k] - 35.0) < 1.0 for k in ((1, 3), (2, 3))), 3.0, 150,
        "1-2 at 33 m, the others kept at 35 m")
    side = 32.0
    _ok(f.cli("formation", "set", "--shape", "1=0,0,0", "--shape", f"2={side},0,0", "--shape",
              f"3={side / 2},{side / 2 * 3 ** 0.5:.4f},0", "--duration", "5"))
    _ok(f.cli("formation", "set", "--pair", "1-2=30", "--duration", "5"))
    _held_for(f, lambda s: abs(_pairs(s.p)[(1, 2)] - 30.0) < 1.0 and all(
        abs(_pairs(s.p)[k] - side) < 1.0 for k in ((1, 3), (2, 3))), 3.0, 150,
        "1-2 at 30 m, the shape's others kept at 32 m")
    _ok(f.cli("formation", "set", "--distance", "40", "--duration", "5"))


def test_a_repeated_hold_reads_the_same_in_the_cli_and_the_event_log(mission_flight):
    f = mission_flight
    f.wait(lambda s: s.phases[2] == "formation", 60, "vehicle 2 in formation")
    assert f.cli("hold", "--vehicle", "2").stdout.strip() == "vehicle 2: hold: accepted: formation -> hold"
    again = f.cli("hold", "--vehicle", "2")
    assert again.returncode == 0
    assert again.stdout.strip() == "vehicle 2: hold: already hold (nothing to do)"
    (rid,) = [e["text"] for e in map(json.loads, (f.out / "events.jsonl").read_text().splitlines())
              if e["kind"] == "command" and e["text"].startswith("vehicle 2: hold")][-1:]
    assert rid.endswith("accepted: already hold"), rid
    assert f.cli("resume", "--vehicle", "2").returncode == 0
    f.wait(lambda s: s.phases[2] == "formation", 60, "vehicle 2 back in formation")


def test_a_goto_to_where_the_reference_rests_and_one_0_7_m_from_it(mission_flight, cli):
    f = mission_flight
    p = _at_rest(f, "r(t) at rest")
    r = _goto(f, cli, p)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("already at the goal: the reference rests at") == 3, r.stdout
    near = p + np.array([0.7, 0.0, 0.0])
    out = _ok(_goto(f, cli, near))
    assert out.count("route of 1 m") == 3
    ctl = f.agents[0].controller
    assert ctl.references.at(1e9).state(1e9)[0] == pytest.approx(np.round(near, 2), abs=1e-6)


def test_a_preset_too_wide_is_refused_with_the_spacing_asked(mission_flight):
    r = mission_flight.cli("formation", "set", "--preset", "ring", "--spacing", "60")
    assert r.returncode == 1
    assert r.stdout.count("preset ring with spacing 60 m puts the linked pair 1-2 60.00 m "
                          "apart: it must be < 49.6 m") == 3, r.stdout
