"""Fault tests of the full loop (bridge + agents + Zenoh + MAVLink), lockstep.

- the autopilot link of one agent is cut: the agent marks it lost, the PX4
  vehicle's own offboard-loss failsafe takes over (COM_OF_LOSS_T, then hold);
- one neighbour's states stop: the others expire it after the timeout;
- 30 % Zenoh loss and 100 ms latency: no separation violation, no lost edge,
  and every state is heard 100 ms (of vehicle time) after it was sent.
"""
import numpy as np
import pytest

from swarmctl.agent.lifecycle import Phase

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"


def test_autopilot_link_cut_fails_safe_on_both_sides(fly):
    seen = {}

    def hook(t, bridge, agents):
        if t >= 10.0 and "cut" not in seen:
            seen["cut"] = t
            bridge.sever_links(1)
        if t >= 30.0 and "after" not in seen:
            truth = bridge.truth()[1]
            seen["after"] = (agents[0].phase, truth.mode, float(np.linalg.norm(truth.v_enu_mps)),
                             truth.armed, {a.vehicle_id: set(a.bus.neighbours()) for a in agents})

    fly(PAPER, 31.0, hooks=hook, link_timeout_s=6.0)
    phase, mode, speed, armed, heard = seen["after"]
    assert phase == Phase.LINK_LOST                      # the agent knows it lost the autopilot
    assert mode != "OFFBOARD" and armed                  # PX4 left OFFBOARD after COM_OF_LOSS_T
    assert mode == "POSCTL"                              # COM_OBL_RC_ACT = 0: position hold
    assert speed < 1.0                                   # and it holds
    assert 1 not in heard[2] and 1 not in heard[3]       # the others no longer hear vehicle 1


def test_silent_neighbour_expires(fly):
    seen = {}

    def hook(t, bridge, agents):
        a3 = agents[2]
        if t >= 10.0 and "mute" not in seen:
            seen["mute"] = t
            a3.bus.publish_own = lambda *args, **kw: None   # vehicle 3's radio goes silent
            seen["expired0"] = {a.vehicle_id: a.bus.counters.expired for a in agents[:2]}
        if t >= 9.0 and "before" not in seen:
            seen["before"] = {a.vehicle_id: set(a.bus.neighbours()) for a in agents[:2]}
        if t >= 12.0 and "after" not in seen:
            seen["after"] = {a.vehicle_id: set(a.bus.neighbours()) for a in agents[:2]}
            seen["expired1"] = {a.vehicle_id: a.bus.counters.expired for a in agents[:2]}

    fly(PAPER, 13.0, hooks=hook)
    assert seen["before"] == {1: {2, 3}, 2: {1, 3}}
    assert seen["after"] == {1: {2}, 2: {1}}             # expired after neighbour_timeout_s
    assert all(seen["expired1"][v] > seen["expired0"][v] for v in (1, 2))


def test_lossy_slow_bus_keeps_every_invariant(fly):
    """Loss and latency are drawn in each receiver's filter (bus.loss_prob,
    bus.latency_s). A state carries its sender's vehicle time t_s and is
    delivered once the receiver's vehicle clock reaches its arrival + 100 ms:
    every heard state's lag (heard_at - t_s; the bridge's vehicles share one
    clock) is at least the latency less one telemetry period (the receiver's
    clock is its latest GLOBAL_POSITION_INT, 50 Hz). Beyond the latency a state
    waits for the receiver's next control step (it releases due states before
    each, 20 ms apart) and, in lockstep, for Zenoh's own transit while vehicle
    time runs on (a few frames now and then, no bound of ours): the median lag
    is within two control periods of the latency."""
    lags = {}

    def hook(t, bridge, agents):
        for a in agents:
            for vid, h in a.bus.neighbours().items():
                lags[(a.vehicle_id, vid, h.state.seq)] = h.heard_at_s - h.state.t_s

    res = fly(PAPER, 60.0, overrides=["bus.loss_prob=0.3", "bus.latency_s=0.1"], hooks=hook)
    s = res.summary
    assert s["violations"]["separation"] == [] and s["violations"]["obstacle"] == []
    assert s["connectivity"]["lost_edges"] == []
    dropped = sum(a.bus.counters.dropped.get("simulated_loss", 0) for a in res.agents)
    delivered = sum(a.bus.counters.delivered for a in res.agents)
    assert 0.2 < dropped / (dropped + delivered) < 0.4    # the loss really happened
    lag = np.array(list(lags.values()))
    assert len(lag) > 1000
    period_s = 0.02                                       # 50 Hz telemetry and control
    assert lag.min() >= 0.1 - period_s - 1e-6             # the latency really happened
    assert np.median(lag) <= 0.1 + 2 * period_s + 1e-6    # and not more of it
