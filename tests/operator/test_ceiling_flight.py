"""The ceiling (mission.max_height_m) and the altitude band (formation.altitude_band_m) in
`swarmctl run` (bridge + agents + Zenoh + MAVLink, the real CLI over Zenoh): paper-6dof's
free 3-D triangle flown in a band 25-35 m above home under a ceiling 39 m above home.

An operator obstacle flown at the highest vehicle from outside the formation, 2 m below
its altitude, is escaped upward (the potential of the obstacle pushes up and back): in
`swarmctl sim` the same pass lifts that vehicle to 47 m without the ceiling
(tests/scenarios/test_altitude_band.py). Here no vehicle comes above the ceiling by the
bridge's truth and the band brings the formation back into it within 30 s. Gotos through
the ceiling, out of the band or out of the fence (mission.fence, 60 m around the take-off
centroid) are refused with the reason."""
import json

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home
MAX_HEIGHT_M = 39.0                    # conftest.ceiling_flight
BAND_M = (25.0, 35.0)
IDS = (1, 2, 3)


def _heights(s):
    return {i: float(s.p[i][2] - GROUND_Z) for i in IDS}


def _in_band(s):
    return all(BAND_M[0] <= h <= BAND_M[1] for h in _heights(s).values())


def test_gotos_through_the_ceiling_or_out_of_the_band_or_fence_are_refused(ceiling_flight):
    f = ceiling_flight
    s = f.last()
    c = np.mean([s.p[i] for i in IDS], axis=0)
    up = c + np.array([0.0, 0.0, 15.0])
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in up))  # " -": not an option
    assert r.returncode != 0, r.stdout + r.stderr
    assert "max_height_m" in r.stdout + r.stderr, r.stdout + r.stderr
    # 4 m up keeps every vehicle under the ceiling but puts the centroid (31.7 m above
    # home) above the band's 34.5 m, where the formation can rest
    assert max(_heights(s).values()) + 4.0 < MAX_HEIGHT_M - 1.0
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in c + [0.0, 0.0, 4.0]))
    assert r.returncode != 0 and "altitude_band_m" in r.stdout + r.stderr, r.stdout + r.stderr
    # 45 m east at the same height: the easternmost vehicle (~21 m east of the centroid)
    # would fly ~66 m from the fence's centre, outside its 60 m
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in c + [45.0, 0.0, 0.0]))
    assert r.returncode != 0 and "mission.fence" in r.stdout + r.stderr, r.stdout + r.stderr
    assert not f.request_ids("formation_goto")                   # no agent received any


def test_status_reports_the_ceiling_in_force_its_source_the_band_and_the_fence(ceiling_flight):
    rows = [json.loads(x) for x in ceiling_flight.cli("status", "--json").stdout.splitlines()]
    assert sorted(r["vehicle"] for r in rows) == list(IDS)
    for r in rows:
        assert r["max_height_m"] == MAX_HEIGHT_M and r["ceiling_source"] == "mission.max_height_m"
        assert r["altitude_band_m"] == list(BAND_M)
        assert r["ceiling_margin_m"] == pytest.approx(MAX_HEIGHT_M - r["height_above_home_m"])
        assert r["fence_m"] == [-18.33, -36.67, 60.0, 1.0]
        east, north = r["position_enu_m"][0] + 18.33, r["position_enu_m"][1] + 36.67
        assert r["fence_margin_m"] == pytest.approx(60.0 - np.hypot(east, north))


@pytest.mark.ends_flight
def test_an_obstacle_escaped_upward_stays_under_the_ceiling_and_the_band_is_back_in_30s(
        ceiling_flight):
    f = ceiling_flight
    f.wait(_in_band, 120.0, "the formation at rest inside its altitude band")
    s = f.last()
    before = _heights(s)
    top = max(IDS, key=lambda i: before[i])
    c = np.mean([s.p[i] for i in IDS], axis=0)
    out = s.p[top][:2] - c[:2]
    out /= np.linalg.norm(out)
    # from outside the formation, level, 2 m below the vehicle's altitude, at 12 m/s
    start = s.p[top] + np.array([40.0 * out[0], 40.0 * out[1], -2.0])
    vel = -12.0 * out
    t0 = s.t_s
    r = f.cli("obstacle", "add", "under", "--position=" + ",".join(f"{x:.2f}" for x in start),
              "--velocity=" + ",".join(f"{x:.2f}" for x in (vel[0], vel[1], 0.0)))
    assert r.returncode == 0 and r.stdout.count("accepted") == 3, r.stdout + r.stderr
    # the path starts when the agents receive it, vehicle seconds after t0 (the CLI's start)
    t_seen = f.wait(lambda x: "under" in x.obstacles, 120.0, "the obstacle at the agents").t_s
    f.wait(lambda x: x.t_s - t_seen > 12.0, 300.0, "the obstacle's pass (40 m at 12 m/s)")
    seen = [x for x in f.since(t0) if "under" in x.obstacles]
    gap = [min(np.linalg.norm(x.p[i] - x.obstacles["under"][0]) for i in IDS) for x in seen]
    t_close = seen[int(np.argmin(gap))].t_s
    f.wait(lambda x: x.t_s - t_close > 45.0, 400.0, "45 s after the closest approach")
    during = f.since(t0)
    after = [x for x in during if x.t_s >= t_close]
    highest = {i: max(_heights(x)[i] for x in during) for i in IDS}
    lowest = {i: min(_heights(x)[i] for x in during) for i in IDS}
    out_of_band = [x.t_s for x in after if not _in_band(x)]
    back_s = (out_of_band[-1] - t_close) if out_of_band else 0.0
    print(f"heights before {before}, highest {highest}, lowest {lowest}; closest obstacle "
          f"{min(gap):.2f} m; back in band {back_s:.1f} s after the closest approach")
    # the obstacle came within d_o (its repulsion's range) of the vehicles ...
    assert min(gap) < f.cfg.geometry.obstacle_active_m
    assert min(gap) > f.cfg.geometry.obstacle_min_separation_m
    # ... and was escaped upward: the vehicle climbed toward the ceiling, out of the band
    assert max(highest[i] - before[i] for i in IDS) > 2.0, (before, highest)
    assert max(highest.values()) > BAND_M[1], highest
    # no vehicle above home + max_height_m by the bridge's truth
    assert max(highest.values()) < MAX_HEIGHT_M, highest
    # every vehicle back inside the band within 30 s, and inside it since (15 s at least)
    assert back_s <= 30.0, (back_s, highest, lowest)
    assert after[-1].t_s - t_close - back_s >= 15.0
    events = [json.loads(x) for x in (f.out / "events.jsonl").read_text().splitlines()]
    assert not any(e["kind"] == "invariant_breach" for e in events), \
        [e for e in events if e["kind"] == "invariant_breach"]
    f.finish()
