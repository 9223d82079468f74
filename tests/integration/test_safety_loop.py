"""The safety layer and the rejoin law through the whole stack (bridge + agents + Zenoh +
MAVLink, lockstep): what `swarmctl sim` shows for the layer holds over the real links."""
import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"


@pytest.mark.parametrize("desired", [49.5])
def test_wide_admissible_formation_keeps_every_edge_over_mavlink(fly, desired):
    """d_ij = 49.5 m, the widest admission accepts (< Delta - eps - margin = 49.6 m): the
    saturated paper law loses edges from 48 m on (tests/scenarios/test_safety_invariants.py,
    which flies 44-49.5 m in process); with the layer every agent keeps them from what it
    hears over Zenoh, and the formation comes to rest on d_ij with the paper scenario's
    obstacles passing by."""
    res = fly(PAPER, 150.0, overrides=[f"formation.desired_m={desired}"])
    s = res.summary
    assert s["connectivity"]["lost_edges"] == [] and s["connectivity"]["connected_throughout"]
    for key, p in s["pairs"].items():
        assert p["min_m"] > 5.0 and p["max_m"] < 50.0 - 0.1, key
        assert abs(p["final_m"] - desired) <= 0.1, (key, s["pairs"], s["final_speed_mps"])
    assert s["height"]["floor_kept"]


def _gust(vehicle_id, speed_mps, at_s, for_s, seen):
    """Carry one vehicle away from the group at ``speed_mps`` for ``for_s`` seconds (a wind
    no airframe here can fight: the bridge's truth is overwritten every frame)."""
    def hook(t, bridge, agents):
        k = [a.vehicle_id for a in agents].index(vehicle_id)
        p = bridge.state.p_enu_m
        if at_s <= t < at_s + for_s:
            if "away" not in seen:
                away = p[k] - p.mean(axis=0)
                away[2] = 0.0
                seen["away"] = away / np.linalg.norm(away)
            bridge.state.v_enu_mps[k] = speed_mps * seen["away"]
        if t >= at_s:
            far = max(np.linalg.norm(p[a] - p[b]) for a, b in ((0, 1), (0, 2), (1, 2)))
            seen["max_pair_m"] = max(seen.get("max_pair_m", 0.0), far)
    return hook


def test_a_vehicle_thrown_out_of_range_rejoins(fly):
    """Vehicle 3 loses every neighbour; it keeps flying (no hold), toward where it last heard
    them, and the formation is whole again at the end."""
    # formed (every pair within 0.5 m of d_ij) by ~12 s; thrown at 20 s, whole again by ~73 s
    seen = {}
    res = fly(PAPER, 95.0, overrides=["obstacles=[]"], hooks=_gust(3, 20.0, 20.0, 4.0, seen))
    s = res.summary
    assert seen["max_pair_m"] > 70.0                       # the links really were lost
    assert s["connectivity"]["lost_edges"]
    texts = [e["text"] for e in s["events"] if e["kind"] in ("rejoin", "lifecycle")]
    assert "vehicle 3: flying toward the last heard positions of [1, 2]" in texts
    assert any(t.startswith("vehicle 3: rejoined") for t in texts), texts
    assert not any("-> hold" in t for t in texts)
    for key, p in s["pairs"].items():                     # back in formation at the end
        assert abs(p["final_m"] - 40.0) < 0.5, (key, p["final_m"])
        assert p["min_m"] > 5.0, key
    assert s["connectivity"]["lambda2_final"] > 0
    assert all(a.phase.value == "formation" for a in res.agents)


def test_without_rejoin_the_thrown_vehicle_holds_where_it_was_thrown(fly):
    """The same gust with mission.on_all_neighbours_lost = hold: vehicle 3 leaves the
    formation and holds (what the rejoin law replaces)."""
    seen = {}
    res = fly(PAPER, 40.0, overrides=["obstacles=[]", "mission.on_all_neighbours_lost=hold"],
              hooks=_gust(3, 20.0, 20.0, 4.0, seen))
    texts = [e["text"] for e in res.summary["events"] if e["kind"] == "lifecycle"]
    assert "vehicle 3: formation -> hold (all_neighbours_lost)" in texts
    assert res.agents[2].phase.value == "hold"
