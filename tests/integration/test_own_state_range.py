"""An agent never dies of its own state: a sliding variable beyond the bus codec's range
(what agents of a 100-vehicle fleet fallen behind real time computed, and died of with
``ValueError: invalid VehicleState: out_of_range: sliding``) is dropped from the state it
sends (FLAG_NO_SLIDING), counted in the agent's status, and the agent flies on: its
setpoints keep going to the autopilot, its neighbours keep hearing it and, using their
own estimate of its s_j, keep the formation. On the built-in bridge in lockstep, real
Zenoh sessions and MAVLink links."""
import dataclasses
import math

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.lifecycle import Phase
from swarmctl.bus import codec, records
from swarmctl.bus.session import SessionSpec, local_endpoint, open_session
from swarmctl.ports import free_tcp_port

pytestmark = [pytest.mark.integration, pytest.mark.slow]
STEPS_AFTER = 150          # control steps of vehicle 1 after its sliding variable ran away
S_RUNAWAY = (2.5 * codec.SLIDING_LIMIT_MPS, -4.0 * codec.SLIDING_LIMIT_MPS, math.nan)


def _sessions():
    eps = {v: local_endpoint(free_tcp_port()) for v in (1, 2, 3)}
    return lambda vid: open_session(SessionSpec(
        listen=(eps[vid],), connect=tuple(ep for k, ep in eps.items() if k != vid)))


def test_a_sliding_variable_beyond_the_codec_range_is_clamped_counted_and_flown_on(fly_agents):
    cfg = config.load("configs/paper-6dof.yaml", overrides=["obstacles=[]"])
    seen = {}

    def hook(bridge, agents):
        a1 = agents[0]
        if "from" not in seen and all(a.engaged for a in agents):
            step = a1.controller.step

            def runaway(*args, **kw):     # the law's s_i of (8), as a fleet behind time had it
                return dataclasses.replace(step(*args, **kw), s_mps=np.array(S_RUNAWAY))
            a1.controller.step = runaway
            seen["from"] = (a1.stats.control_steps, a1.link.counters.setpoints_tx)
        if "from" in seen:
            heard = agents[1].bus.neighbours().get(1)
            if heard is not None and heard.state.flags & codec.FLAG_NO_SLIDING:
                seen["heard"] = heard.state
            seen.setdefault("phases", set()).update(a.phase for a in agents)

    def said(agent):
        return [e["text"] for e in agent.events if "beyond the bus codec's range" in e["text"]]

    def until(bridge, agents):      # (the events are written at the status rate, in wall time)
        return ("from" in seen and "heard" in seen and bool(said(agents[0]))
                and agents[0].stats.control_steps > seen["from"][0] + STEPS_AFTER)

    bridge, agents = fly_agents(cfg, _sessions(), until, hook=hook, max_wall_s=150.0)
    a1 = agents[0]
    steps0, sent0 = seen["from"]
    assert a1.phase == Phase.FORMATION, a1.events[-3:]       # it did not die: still flying
    assert a1.link.counters.setpoints_tx - sent0 >= STEPS_AFTER
    n = a1.bus.own_out_of_range["sliding"]
    assert n >= STEPS_AFTER and set(a1.bus.own_out_of_range) == {"sliding"}
    # vehicle 2 heard vehicle 1's states without s_1 (its own estimate in its place), and
    # no vehicle left the formation over it
    assert seen["heard"].sliding_s == (0.0, 0.0, 0.0)
    assert all(math.isnan(x) for x in codec.heard_sliding(seen["heard"]))
    assert seen["phases"] == {Phase.FORMATION}, [a.events[-3:] for a in agents]
    # the status JSON counts it, and the events say so once
    st = records.decode_status(records.encode_status(a1.status()), expected_id=1)
    assert st.own_state_out_of_range["sliding"] >= STEPS_AFTER
    assert len(said(a1)) == 1 and said(a1)[0].startswith("vehicle 1: own sliding beyond"), \
        said(a1)
    assert bridge.truth()[1].armed and not bridge.truth()[1].on_ground
