"""Lifecycle commands through the CLI against a flying swarm, on both flavours.

- `land --vehicle 1` then `takeoff --vehicle 1`: the landed vehicle is
  disarmed in its autopilot's land mode, which refuses arming (PX4: AUTO.LAND
  carries mode_req_prevent_arming); the agent has to leave it, arm, take off
  and rejoin the formation, and the run must go on.
- `hold` in flight: the neighbours keep d_ij to the held vehicle; `resume` of a
  held vehicle that hears no neighbour is refused with the
  reason (the formation would drop back to hold at once); the health line
  counts it as on hold; once it hears its neighbours again, resume is accepted.
- `stop --hold S` lands each vehicle S s of vehicle time after the command.
"""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
DELTA, BIG_DELTA = 5.0, 50.0
D_IJ = 40.0                            # geometry.desired_m of paper-6dof
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof
ATTITUDE_MODE = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}




def _distances(p):
    return [float(np.linalg.norm(p[a] - p[b])) for a, b in ((1, 2), (1, 3), (2, 3))]


def test_takeoff_restarts_a_landed_vehicle_which_rejoins(flavour_flight):
    f = flavour_flight
    f.wait(lambda s: all(ph == "formation" for ph in s.phases.values()), 150, "all in formation")
    r = f.cli("land", "--vehicle", "1")
    assert r.returncode == 0 and "accepted: formation -> land" in r.stdout, r.stdout + r.stderr
    landed = f.wait(lambda s: s.phases[1] == "landed" and s.on_ground[1] and not s.armed[1],
                    150, "vehicle 1 landed and disarmed")
    assert landed.p[1][2] < GROUND_Z + 0.5
    r = f.cli("takeoff", "--vehicle", "1")
    assert r.returncode == 0 and "accepted: landed -> arm" in r.stdout, r.stdout + r.stderr
    back = f.wait(lambda s: s.phases[1] == "formation" and s.armed[1] and not s.on_ground[1],
                  150, "vehicle 1 back in formation")
    assert f.error is None
    # flown by the controller again: 10 s of vehicle time later it is still in formation,
    # at the formation's height, every pair inside (delta, Delta)
    later = f.wait(lambda s: s.t_s > back.t_s + 10.0, 60, "10 s of the rejoined formation")
    assert later.phases[1] == "formation" and later.p[1][2] > GROUND_Z + 20.0
    d = [x for s in f.since(back.t_s) for x in _distances(s.p)]
    assert DELTA < min(d) and max(d) < BIG_DELTA
    row = {r["vehicle"]: r for r in map(json.loads, f.cli("status", "--json").stdout.splitlines())}
    assert row[1]["state"] == "formation" and row[1]["armed"] is True
    assert row[1]["mode"] == ATTITUDE_MODE[f.flavour]
    assert next(a for a in f.agents if a.vehicle_id == 1).engaged


def test_resume_is_refused_while_it_cannot_take_effect(flavour_flight):
    f = flavour_flight
    a2 = next(a for a in f.agents if a.vehicle_id == 2)
    settled = []

    def at_rest(s):        # in formation at d_ij for 2 s (the fixture gives only 1 s of it)
        ok = all(ph == "formation" for ph in s.phases.values()) and \
            max(abs(d - D_IJ) for d in _distances(s.p)) < 0.5
        settled[:] = settled + [s.t_s] if ok else []
        return ok and settled[-1] - settled[0] >= 2.0
    f.wait(at_rest, 150, "the formation at rest at d_ij")
    r = f.cli("hold", "--vehicle", "2")
    assert r.returncode == 0 and "formation -> hold" in r.stdout, r.stdout + r.stderr
    t_hold = f.last().t_s
    a2.bus.neighbours = lambda: {}          # vehicle 2's radio hears nobody any more
    a2.rejoin.last_heard_enu_m.clear()       # and it has nowhere to rejoin them
    try:
        r = f.cli("resume", "--vehicle", "2")
        assert r.returncode == 1, r.stdout + r.stderr
        assert "refused: resume would not take effect: no neighbour heard" in r.stdout
        assert a2.phase.value == "hold"
        t_refused = f.last().t_s
        f.wait(lambda s: s.t_s > t_refused + 1.0, 30, "a new health line")
        h = json.loads(f.cli("watch", "--once", "--json").stdout)["health"]
        assert (h["vehicles_ok"], h["vehicles_total"], h["on_hold"]) == (2, 3, [2])
        assert "vehicles ok 2/3 (on hold: 2)" in f.cli("watch", "--once").stdout
    finally:
        del a2.bus.neighbours               # heard again
    held = [s for s in f.since(t_hold) if s.phases[2] == "hold"]
    r = f.cli("resume", "--vehicle", "2")
    assert r.returncode == 0 and "accepted: hold -> formation" in r.stdout, r.stdout + r.stderr
    back = f.wait(lambda s: s.phases[2] == "formation", 30, "vehicle 2 in formation")
    # while 2 held still in its agent's position hold (it still publishes where it is),
    # 1 and 3 kept d_ij = 40 m to it: the potential's minimum does not care whether a
    # neighbour moves; after resume the formation goes on at d_ij
    after = f.wait(lambda s: s.t_s > back.t_s + 5.0, 60, "5 s of the resumed formation")
    assert held[-1].t_s - held[0].t_s > 1.0
    span = np.linalg.norm(held[-1].p[2] - held[0].p[2])
    to_2 = [float(np.linalg.norm(s.p[k] - s.p[2])) for s in held for k in (1, 3)]
    print(f"held: moved {span:.2f} m, distances to it {min(to_2):.2f}..{max(to_2):.2f} m")
    assert span < 1.0                                        # it did hold
    assert DELTA < min(to_2) and max(abs(d - D_IJ) for d in to_2) < 1.0   # "at d_ij" as elsewhere
    resumed = [x for s in f.since(back.t_s) for x in _distances(s.p)]
    assert max(abs(d - D_IJ) for d in resumed) < 1.0
    assert after.phases == {1: "formation", 2: "formation", 3: "formation"}


@pytest.mark.ends_flight
def test_stop_holds_then_lands_after_hold_s_of_vehicle_time(flavour_flight):
    """`stop --hold 3`: every vehicle holds at once and switches to land when the
    vehicle time the agent named (command time + 3 s) is reached, then lands and
    disarms."""
    f = flavour_flight
    r = f.cli("stop", "--hold", "3")
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    land_at = [float(line.rsplit("land at vehicle time ", 1)[1].split()[0])
               for line in r.stdout.splitlines()]
    assert max(land_at) - min(land_at) < 0.5        # one bridge clock, one request
    f.wait(lambda s: all(ph == "landed" for ph in s.phases.values()) and all(s.on_ground.values()),
           200, "every vehicle landed")
    samples = f.since(min(land_at) - 3.5)
    for vid, t_land in zip((1, 2, 3), land_at):
        held = [s.t_s for s in samples if s.phases[vid] == "hold"]
        landing = [s.t_s for s in samples if s.phases[vid] in ("land", "landed")]
        assert held and max(held) < t_land + 0.1          # on hold until the named time
        assert min(landing) >= t_land - 0.1               # not landing before it
        assert min(landing) < t_land + 0.5                # and landing right after it
    assert not any(f.last().armed.values())
    # no pair closer than delta while they hold and land (each autopilot lands where it is)
    assert min(min(_distances(s.p)) for s in samples) > DELTA
