"""A vehicle on hold keeps avoiding, on both flavours (the agent's hold, agent/hold.py).

- `hold --vehicle 1`, then an operator obstacle flown head-on at the held vehicle
  (`obstacle add --position --velocity` aimed at its hold point): the vehicle keeps
  delta_o from the obstacle's surface, keeps its heading, stays in the attitude mode
  (PX4 OFFBOARD, ArduCopter GUIDED: the agent flies it, not the autopilot's own
  hold) and is back within 1 m of its hold point, horizontally and vertically, once
  the obstacle has passed. Before, the autopilot held (AUTO.LOITER / a GUIDED
  position target) and the obstacle went straight through it.
- a forced breach on vehicle 3 (an operator obstacle added 4.6 m from it, inside
  delta_o = 5 m, sent on the bus: the CLI refuses such a start): the breach line says what and by how much (agent log, the status
  line's events), the vehicle goes formation -> hold (invariant_breach), is pushed
  out of delta_o, flies back to its hold point once the obstacle is gone, and then
  avoids a head-on obstacle the same way.
Each test resumes its vehicle into the formation at the end.
"""
import re

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
DELTA_O = 5.0                      # geometry.obstacle_min_separation_m of paper-6dof
D_IJ = 40.0
ATTITUDE_MODE = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}
SPEED_MPS = 3.0
RADIUS_M = 0.5


def _distances(p):
    return [float(np.linalg.norm(p[a] - p[b])) for a, b in ((1, 2), (1, 3), (2, 3))]


def _at_rest(f):
    settled = []

    def ok(s):
        good = all(ph == "formation" for ph in s.phases.values()) and \
            max(abs(d - D_IJ) for d in _distances(s.p)) < 0.5
        settled[:] = settled + [s.t_s] if good else []
        return good and settled[-1] - settled[0] >= 2.0
    f.wait(ok, 150, "the formation at rest at d_ij")


def _agent(f, vid):
    return next(a for a in f.agents if a.vehicle_id == vid)


def _outward(s, vid):
    """A horizontal unit vector at vehicle ``vid`` away from the formation's centroid."""
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    out = s.p[vid] - c
    out[2] = 0.0
    return out / np.linalg.norm(out)


def _fmt(v):
    return ",".join(f"{x:.2f}" for x in v)


def _head_on(f, vid, p_hold, yaw_hold, oid):
    """Fly obstacle ``oid`` (radius 0.5 m, 3 m/s) from 30 m away straight through the hold
    point of ``vid``, sideways to the formation (the others stay > 30 m off its line);
    check the clearance, the heading and the mode on the way and the return after it.
    Returns (closest surface distance, horizontal and vertical return error)."""
    s0 = f.last()
    along = np.cross(_outward(s0, vid), [0.0, 0.0, 1.0])     # tangential: away from the others
    start = p_hold - 30.0 * along
    for k in (1, 2, 3):
        if k != vid:        # the others are far from its line
            off = s0.p[k] - start
            assert np.linalg.norm(off - (off @ along) * along) > 30.0
    r = f.cli("obstacle", "add", oid, f"--position={_fmt(start)}",
              f"--velocity={_fmt(SPEED_MPS * along)}", f"--radius={RADIUS_M}")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    t0 = f.wait(lambda s: oid in s.obstacles, 30, f"{oid} known").t_s
    t_pass = t0 + 30.0 / SPEED_MPS
    try:
        # past the point by 30 m, and 10 s (5 time constants of the hold) to come back
        end = f.wait(lambda s: s.t_s > t_pass + 10.0 + 10.0, 150, f"{oid} passed, vehicle back")
    finally:
        assert f.cli("obstacle", "remove", oid).returncode == 0
    during = [s for s in f.since(t0) if oid in s.obstacles and s.t_s <= end.t_s]
    assert during and all(s.phases[vid] == "hold" for s in during)
    surf = [float(np.linalg.norm(s.p[vid] - s.obstacles[oid][0])) - RADIUS_M for s in during]
    line = [float(np.linalg.norm(p_hold - s.obstacles[oid][0])) for s in during]
    assert min(line) < 1.0                 # the obstacle really flew through the hold point
    assert min(surf) > DELTA_O             # and the held vehicle kept delta_o from it
    moved = max(float(np.linalg.norm(s.p[vid] - p_hold)) for s in during)
    assert moved > 1.0                     # it had to move for that
    assert {s.modes[vid] for s in during} == {ATTITUDE_MODE[f.flavour]}   # flown by the agent
    yaw_err = max(abs(np.remainder(s.yaw[vid] - yaw_hold + np.pi, 2 * np.pi) - np.pi)
                  for s in during)
    assert yaw_err < np.radians(5.0)       # heading kept
    back = end.p[vid] - p_hold
    horiz, vert = float(np.linalg.norm(back[:2])), abs(float(back[2]))
    assert horiz < 1.0 and vert < 1.0      # back at the hold point
    print(f"{f.flavour} vehicle {vid}: closest surface {min(surf):.2f} m (delta_o {DELTA_O} m), "
          f"moved {moved:.2f} m, return error {horiz:.2f} m horizontal, {vert:.2f} m vertical, "
          f"heading within {np.degrees(yaw_err):.1f} deg")
    return min(surf), horiz, vert


def _hold_point(f, vid, t_after):
    a = _agent(f, vid)
    f.wait(lambda s: s.t_s > t_after + 0.5 and a.hold_point_enu_m is not None
           and a.stats.hold_steps > 10, 30, f"vehicle {vid} held by its agent")
    return np.array(a.hold_point_enu_m), f.at(t_after + 0.5).yaw[vid]


def _resume(f, vid):
    r = f.cli("resume", "--vehicle", str(vid))
    assert r.returncode == 0 and "accepted: hold -> formation" in r.stdout, r.stdout + r.stderr
    f.wait(lambda s: s.phases[vid] == "formation", 30, f"vehicle {vid} in formation")


def test_operator_hold_avoids_a_head_on_obstacle_and_returns(hold_flight):
    f = hold_flight
    _at_rest(f)
    r = f.cli("hold", "--vehicle", "1")
    assert r.returncode == 0 and "formation -> hold" in r.stdout, r.stdout + r.stderr
    t_hold = f.last().t_s
    p_hold, yaw_hold = _hold_point(f, 1, t_hold)
    assert np.linalg.norm(f.at(t_hold).p[1] - p_hold) < 0.5     # where the hold began
    _head_on(f, 1, p_hold, yaw_hold, "hoa")
    texts = [e["text"] for e in _agent(f, 1).events]
    assert any("vehicle 1: the agent holds at" in x for x in texts)
    _resume(f, 1)


def test_a_forced_breach_is_logged_by_how_much_and_the_hold_avoids(hold_flight):
    f = hold_flight
    _at_rest(f)
    s = f.last()
    near = s.p[3] + 4.6 * _outward(s, 3)            # 4.6 m outside vehicle 3: inside delta_o
    # straight onto the bus: the CLI refuses an obstacle that starts inside delta_o
    replies = f.resend("obstacle_add", {"id": "brk", "position_m": [float(x) for x in near]},
                       "forced-breach")
    assert sorted(replies) == [1, 2, 3] and all(r.accepted for r in replies.values()), replies
    a3 = _agent(f, 3)
    f.wait(lambda s: s.phases[3] == "hold", 30, "vehicle 3 on hold after the breach")
    t_breach = f.last().t_s
    try:
        texts = [e["text"] for e in a3.events]
        line = next(x for x in texts if "obstacle brk at" in x)
        m = re.fullmatch(r"vehicle 3: obstacle brk at (\d+\.\d\d) m <= delta_o 5\.00 m "
                         r"\(by (\d+\.\d\d) m\)", line)
        assert m, line
        d, by = float(m[1]), float(m[2])
        assert abs(d - 4.6) < 0.2 and by == pytest.approx(5.0 - d, abs=0.011)
        assert texts[texts.index(line) + 1] == "vehicle 3: formation -> hold (invariant_breach)"
        # the same line in its status line's events (what a monitor relays)
        seen = [e for e in a3.status().recent_events if e["kind"] == "invariant_breach"]
        assert seen and seen[0]["text"] == line, a3.status().recent_events
        p_hold, yaw_hold = _hold_point(f, 3, t_breach)
        # pushed out of delta_o while the obstacle stays
        pushed = f.wait(lambda s: s.t_s > t_breach + 10.0, 60, "10 s next to the obstacle")
        assert np.linalg.norm(pushed.p[3] - near) > DELTA_O
    finally:
        assert f.cli("obstacle", "remove", "brk").returncode == 0
    t_gone = f.last().t_s
    back = f.wait(lambda s: s.t_s > t_gone + 10.0, 60, "10 s after the obstacle left")
    assert np.linalg.norm(back.p[3] - p_hold) < 1.0
    _head_on(f, 3, p_hold, yaw_hold, "hob")
    _resume(f, 3)
