"""`swarmctl run --check`'s invariants from a summary: one line per broken invariant
(initial links vs Delta - eps, pairs vs delta, obstacles vs delta_o, the floor, the
ceiling), naming where and when; nothing for a flight that kept them all."""
from __future__ import annotations

import dataclasses

import numpy as np

from swarmctl.report import summarize
from swarmctl.report.checks import broken_invariants


def _with_heights(rec, home_z_m, min_height_m, max_height_m=None):
    return dataclasses.replace(rec, home_z_m=home_z_m, min_height_m=min_height_m,
                               max_height_m=max_height_m)


def test_a_flight_that_kept_every_invariant_has_nothing_to_say(obstacle_pass):
    """The rigid triangle, 10 m up (floor 2 m, ceiling 20 m), obstacle o1 at 7 m: kept.
    (o2 comes within 3 m of vehicle 2: moved out of the way for this one.)"""
    rec = dataclasses.replace(obstacle_pass, obstacle_p_enu_m=obstacle_pass.obstacle_p_enu_m[:, :1],
                              obstacle_ids=["o1"])
    s = summarize(_with_heights(rec, [0.0] * 3, 2.0, 20.0))
    assert broken_invariants(s) == []


def test_separation_and_connectivity_of_the_separating_pairs(separating):
    """||p12|| reaches Delta - eps = 49.5 m at t = 13.17 s; ||p13|| has its minimum 3 m at
    t = 13.33 s (inside delta = 5 m)."""
    lines = broken_invariants(summarize(separating))
    assert [x.split(":")[0] for x in lines] == ["connectivity", "separation"], lines
    assert lines[0].startswith("connectivity: initial edge 1-2 at t 13.") and "49.5 m" in lines[0]
    assert lines[1] == "separation: pair 1-3 at 3.00 m (t 13.30 s) within delta = 5 m"


def test_obstacle_floor_and_ceiling(obstacle_pass):
    """o2 passes vehicle 2 at 3 m (t 10 s); homes 0, 9 and -15 m put the vehicles at 10, 1
    and 25 m above home: vehicle 2 below a 2 m floor, vehicle 3 above a 20 m ceiling."""
    rec = _with_heights(obstacle_pass, [0.0, 9.0, -15.0], 2.0, 20.0)
    lines = broken_invariants(summarize(rec))
    assert [x.split(":")[0] for x in lines] == ["obstacle", "floor", "ceiling"], lines
    assert lines[0] == "obstacle: o2 at 3.00 m of vehicle 2 (t 10.00 s) within delta_o = 5 m"
    assert lines[1] == ("floor: vehicle 2 at 1.00 m above home (t 0.00 s), at or below "
                        "min_height_m = 2 m")
    assert lines[2] == ("ceiling: vehicle 3 at 25.00 m above home (t 0.00 s), at or above "
                        "max_height_m = 20 m")


def test_no_ceiling_configured_is_not_a_breach(obstacle_pass):
    rec = _with_heights(obstacle_pass, [-15.0] * 3, 2.0, None)      # 25 m up, no ceiling
    s = summarize(rec)
    assert s["height"]["ceiling_kept"] is None
    assert [x.split(":")[0] for x in broken_invariants(s)] == ["obstacle"]


def test_many_cases_are_counted_not_listed(separating):
    """More breaches than shown: the line names the worst and counts the rest."""
    rec = separating
    p = rec.p_enu_m.copy()
    for n in range(3):
        p[:, n, 2] = 1.0 + 0.1 * n          # all three at 1.0-1.2 m above a 0 m home
    rec = dataclasses.replace(_with_heights(rec, [0.0] * 3, 2.0), p_enu_m=p)
    (floor,) = [x for x in broken_invariants(summarize(rec), shown=2) if x.startswith("floor")]
    assert floor.startswith("floor: vehicle 1 at 1.00 m above home") and "and 1 more" in floor
    assert np.isfinite(rec.p_enu_m).all()


def test_a_vehicle_landing_on_command_is_not_a_floor_breach(obstacle_pass):
    """Vehicle 2 lands from t = 5 s (its lifecycle event): below its floor after that is the
    landing; vehicle 3 sinking below its floor without one is a breach."""
    rec = obstacle_pass
    p = rec.p_enu_m.copy()
    late = rec.t_s >= 6.0
    p[late, 1, 2] = 0.0
    p[late, 2, 2] = 0.5
    events = [{"t_s": 5.0, "kind": "lifecycle", "text": "vehicle 2: formation -> land (cmd_land)"}]
    rec = dataclasses.replace(_with_heights(rec, [0.0] * 3, 2.0), p_enu_m=p, events=events,
                              obstacle_p_enu_m=rec.obstacle_p_enu_m[:, :1], obstacle_ids=["o1"])
    s = summarize(rec)
    assert s["height"]["judged_until_landing_s"] == {"2": 5.0}
    assert s["height"]["lowest_above_home_m"]["2"]["min_m"] == 10.0
    assert broken_invariants(s) == ["floor: vehicle 3 at 0.50 m above home (t 6.00 s), at or "
                                    "below min_height_m = 2 m"]
