"""Range-based dropout through the real bus: an obstacle between two vehicles
pushes them apart (configs/dropout-pair.yaml). With the comparison potential
(38) they cross Delta, stop hearing each other (dropped by range on the bus,
the heard graph loses its edge) and leave the formation; with (37) the
attractive barrier keeps the link."""
import pytest

from swarmctl.agent.lifecycle import Phase

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _watch(seen):
    def hook(t, bridge, agents):
        heard = {a.vehicle_id: set(a.bus.neighbours()) for a in agents}
        seen.setdefault("heard", []).append((t, heard))
    return hook


@pytest.mark.parametrize("case", ["comparison", "connectivity"])
def test_dropout_beyond_delta(fly, case):
    seen = {}
    res = fly("configs/dropout-pair.yaml", 20.0, case=case, hooks=_watch(seen))
    s = res.summary
    by_range = [a.bus.counters.dropped.get("out_of_comm_range", 0) for a in res.agents]
    last_heard = seen["heard"][-1][1]
    if case == "comparison":
        assert [e["pair"] for e in s["connectivity"]["lost_edges"]] == ["1-2"]
        assert s["pairs"]["1-2"]["max_m"] > 50.0
        assert all(n > 0 for n in by_range)            # states from beyond Delta were dropped
        assert last_heard == {1: set(), 2: set()}      # nobody hears anybody
        assert all(a.phase == Phase.HOLD for a in res.agents)   # all neighbours lost -> hold
    else:
        assert s["connectivity"]["lost_edges"] == []
        assert s["pairs"]["1-2"]["max_m"] < 50.0
        assert all(h == {1: {2}, 2: {1}} for _, h in seen["heard"])  # heard throughout
        assert all(a.phase == Phase.FORMATION for a in res.agents)
