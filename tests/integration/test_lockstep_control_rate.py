"""A lockstep `swarmctl run` whose control rate is below the bridge's 50 Hz frame: the world
frames at the control period, so no frame waits out the lockstep bound for setpoints that
the agents skip by design."""
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"


def test_a_25_hz_swarm_in_lockstep_answers_every_frame(fly):
    """controller.rate_hz = 25: every agent answers every 40 ms frame, so the lockstep
    gate never runs out (on 20 ms frames every other frame waited its whole bound, and
    the run crawled at a few frames per second), and the formation flies as at 50 Hz."""
    res = fly(PAPER, 8.0, overrides=["controller.rate_hz=25", "obstacles=[]"])
    b = res.bridge_stats
    assert abs(b["t_s"] / b["frames"] - 0.04) < 1e-9
    assert b["lockstep_timeouts"] <= 3, b["lockstep_timeouts"]   # hand-overs at most
    s = res.summary
    assert s["connectivity"]["lost_edges"] == [] and s["height"]["floor_kept"]
    assert all(a.phase.value == "formation" for a in res.agents)
