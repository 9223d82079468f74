"""The checks of a reference flight, the same for every autopilot. Each states the
guarantee it checks and reads only what the autopilots reported."""
from __future__ import annotations

import pytest

from flight import D_IJ_M, DELTA_O_M


def _step(rec, name, value):
    if value is None:
        pytest.fail(f"step {name} was not flown: {rec.errors or 'an earlier step failed'}")
    return value


def formation_within_1m(rec):
    """Take-off and formation: every pair within 1 m of d_ij = 40 m at rest."""
    pairs = _step(rec, "formation", rec.formation_pairs_m)
    assert all(abs(d - D_IJ_M) <= 1.0 for d in pairs.values()), pairs


def guarantees_20mps(rec):
    """Each agent, from the lag, thrust and drag it identified, guarantees delta_o
    against head-on obstacles of at least 20 m/s (the speed flown next)."""
    g = _step(rec, "formation", rec.guaranteed_mps)
    assert len(g) == 3 and all(x is not None and x >= 20.0 for x in g.values()), g


def obstacle_keeps_delta_o(rec):
    """A head-on operator point obstacle at 20 m/s stays farther than delta_o = 5 m from
    every vehicle (the autopilots' positions against the path the agents evaluated)."""
    closest = _step(rec, "obstacle", rec.obstacle)
    assert min(closest.values()) > DELTA_O_M, closest


def breach_hold_keeps_avoiding(rec):
    """After a breach the vehicle holds under the agent's control with the safety layer
    on: a second head-on obstacle at 16 m/s, 20 s into the hold, stays beyond delta_o."""
    bh = _step(rec, "breach_hold", rec.breach_hold)
    closest = _step(rec, "breach_hold", rec.hold_obstacle_m)
    assert closest > DELTA_O_M, (closest, bh.get("breach_line"))


def breach_logged_with_margin(rec):
    """A breach says what was breached and by how much."""
    bh = _step(rec, "breach_hold", rec.breach_hold)
    text = "\n".join(bh["breach_line"])
    assert "obstacle breach" in text and "by " in text, text


def hold_stays_put(rec):
    """The operator's hold keeps every vehicle within 1 m horizontally and 0.75 m
    vertically of where it was 1 s into the hold, over 20 s (the agent's hold law;
    PX4 SIH measured 0.34 m / 0.44 m, ArduCopter 0.02 m / 0.05 m)."""
    drift = _step(rec, "hold", rec.hold_drift)
    assert all(h <= 1.0 and z <= 0.75 for h, z, _ in drift.values()), drift


def goto_arrives(rec):
    """`formation goto` 22 m away at 4 m/s: the centroid within 3 m of the goal 20 s after
    the route's end, and the pairs back within 1.5 m of d_ij at most 30 s after that."""
    g = _step(rec, "goto", rec.goto)
    assert g["error_m"] <= 3.0, g
    assert g["pairs_m"] is not None, g
    assert all(abs(d - D_IJ_M) <= 1.5 for d in g["pairs_m"].values()), g


def restarted_agent_adopts_its_flying_vehicle(rec):
    """Ctrl-C of an agent leaves its vehicle in the autopilot's own hold; a new agent
    process for it adopts it airborne into its hold (status hold, armed), never landed or
    a take-off, and the vehicle keeps its height within 3 m throughout (the stop step
    then lands it with the others)."""
    a = _step(rec, "adopt", rec.adopt)
    assert "airborne: position hold" in a["exit_line"], a["exit_line"]
    assert "holding with the safety layer on" in a["adopted"], a["adopted"]
    assert a["status"]["state"] == "hold" and a["status"]["armed"] is True, a["status"]
    assert "-> landed" not in a["phase_log"] and "-> arm" not in a["phase_log"], a["phase_log"]
    assert a["height_change_m"] < 3.0, a


def stop_lands_everyone_apart(rec):
    """`swarmctl stop`: every vehicle lands and disarms (its height above home < 1 m:
    the barometer of a landed PX4 SIH drifts by half a metre), no pair closer than
    delta = 5 m on the way down."""
    st = _step(rec, "stop", rec.stop)
    assert st["closest_pair_m"] > 5.0, st
    assert all(abs(h) < 1.0 for h in st["rel_alt_m"].values()), st


ALL = [formation_within_1m, guarantees_20mps, obstacle_keeps_delta_o, breach_hold_keeps_avoiding,
       breach_logged_with_margin, hold_stays_put, goto_arrives,
       restarted_agent_adopts_its_flying_vehicle, stop_lands_everyone_apart]
