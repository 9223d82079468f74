"""A lockstep `swarmctl run` answers every frame: each frame the world waits for every
streaming vehicle's setpoint, so a frame no agent answers costs the whole lockstep bound
(1 s; here 60 s, so that no stall of a loaded host can pass for one and every such frame
is counted)."""
import pytest

from swarmctl.run import swarm as run_mod

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"


@pytest.mark.parametrize("rate_hz", [50.0, 25.0])
def test_every_lockstep_frame_is_answered_from_take_off_to_the_end(fly, monkeypatch, rate_hz):
    """No frame waits out the bound, take-off to the run's end:
    - the hand-over to formation answers the sample the READY phase ended on (it went
      unanswered, and most runs waited out one bound there);
    - at the run's end the agents stop and the world no longer waits for them;
    - at 25 Hz of control the world frames every 40 ms, so that every agent answers
      every frame (on 20 ms frames every other frame waited out the bound)."""
    monkeypatch.setattr(run_mod, "LOCKSTEP_GATE_S", 60.0)
    res = fly(PAPER, 5.0, overrides=[f"controller.rate_hz={rate_hz}", "obstacles=[]"],
              max_wall_s=600.0)
    b = res.bridge_stats
    assert abs(b["t_s"] / b["frames"] - 1.0 / rate_hz) < 1e-9
    assert b["lockstep_timeouts"] == 0
    s = res.summary
    assert s["connectivity"]["lost_edges"] == [] and s["height"]["floor_kept"]
    assert all(a.phase.value == "formation" for a in res.agents)


def test_a_swarm_put_on_hold_is_not_waited_for(fly, monkeypatch):
    """Every agent holds at 2 s of formation. The agents fly the hold themselves
    (agent/hold.py) and answer every frame from the formation's last step on: no frame
    waits out the bound. (When the autopilots held, switching to hold stopped a
    client's stream and the world had to step on at once: each vehicle stayed
    'streaming' for 0.5 s of vehicle time and each of those 25 frames had waited the
    whole bound.)"""
    from swarmctl.agent.lifecycle import Event

    monkeypatch.setattr(run_mod, "LOCKSTEP_GATE_S", 60.0)
    held = []

    def hold_all(t, bridge, agents):
        if t >= 2.0 and not held:
            held.append(t)
            for a in agents:
                a.fire(Event.CMD_HOLD)
    res = fly(PAPER, 5.0, overrides=["obstacles=[]"], hooks=hold_all, max_wall_s=150.0)
    assert res.end_reason == "duration", res.end_text
    assert res.bridge_stats["lockstep_timeouts"] == 0
    assert all(a.phase.value == "hold" for a in res.agents)
