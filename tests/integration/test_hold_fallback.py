"""The autopilot's own hold is still what a held vehicle falls back to when its agent
cannot fly it (agent/hold.py), on the built-in bridge in lockstep.

- Ctrl-C / SIGTERM (the agent stops with ``safe_exit``, as `swarmctl agent` and
  `swarmctl fleet` run it) while the agent holds vehicle 1 in its attitude mode:
  the vehicle is left in the autopilot's position hold, PX4 AUTO.LOITER, ArduCopter
  GUIDED with a position target (no more attitude targets followed), armed.
- The agent's loop stalls (its setpoints stop) while it holds a PX4 vehicle: PX4's
  offboard-loss failsafe takes it out of OFFBOARD (COM_OF_LOSS_T, then COM_OBL_RC_ACT
  = 0: POSCTL); the agent sees its autopilot left the attitude mode and leaves the
  vehicle in that failsafe (it does not overrule it with AUTO.LOITER), still on hold.
"""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.lifecycle import Event, Phase
from swarmctl.bus.session import SessionSpec, local_endpoint, open_session
from swarmctl.ports import free_tcp_port

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"
ATTITUDE_MODE = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}
HOLD_MODE = {"px4": "AUTO.LOITER", "ardupilot": "GUIDED"}


def _cfg(flavour):
    return config.load(PAPER, overrides=["obstacles=[]"] + [
        f"vehicles.{k}.flavour={flavour}" for k in range(3)])


def _sessions():
    """``session_for(vehicle_id)``: a peer mesh on loopback (each listens, connects to
    the others), as tests/integration/test_zenoh_disruption.py."""
    eps = {v: local_endpoint(free_tcp_port()) for v in (1, 2, 3)}
    return lambda vid: open_session(SessionSpec(
        listen=(eps[vid],), connect=tuple(ep for k, ep in eps.items() if k != vid)))


def _hold_1_after_engaging(seen):
    """A hook: once every agent is engaged for 2 s, the operator's hold for vehicle 1."""
    def hook(bridge, agents):
        if "engaged" not in seen:
            if all(a.engaged for a in agents):
                seen["engaged"] = bridge.t_s
            return
        a1 = agents[0]
        if "hold" not in seen and bridge.t_s > seen["engaged"] + 2.0:
            seen["hold"] = bridge.t_s
            a1.fire(Event.CMD_HOLD)
        if "hold" in seen and a1.phase == Phase.HOLD:
            seen.setdefault("modes", set()).add(bridge.truth()[1].mode)
    return hook


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_stopping_the_agent_leaves_its_held_vehicle_in_the_autopilot_hold(fly_agents, flavour):
    seen = {}

    def until(bridge, agents):
        a1 = agents[0]
        return "hold" in seen and a1.stats.hold_steps > 100 and bridge.t_s > seen["hold"] + 2.0

    bridge, agents = fly_agents(_cfg(flavour), _sessions(), until,
                                hook=_hold_1_after_engaging(seen), max_wall_s=150.0,
                                safe_exit=True)
    a1 = agents[0]
    assert seen["modes"] == {ATTITUDE_MODE[flavour]}          # the agent held it, streaming
    texts = [e["text"] for e in a1.events]
    assert texts[-1].startswith(f"vehicle 1: airborne: position hold ({HOLD_MODE[flavour]}) at "), \
        texts[-5:]
    tr = bridge.truth()[1]
    assert tr.mode == HOLD_MODE[flavour] and tr.armed and not tr.on_ground
    if flavour == "ardupilot":       # GUIDED flies the position target, not attitude targets
        v1 = next(v for v in bridge.vehicles if v.id == 1)
        assert v1.position_target is not None
        assert v1.position_target.t_rx_s >= v1.target.t_rx_s
    assert np.linalg.norm(tr.v_enu_mps) < 1.0


def test_a_stalled_hold_loop_leaves_the_vehicle_to_the_px4_failsafe(fly_agents):
    seen = {}
    hold = _hold_1_after_engaging(seen)

    def hook(bridge, agents):
        hold(bridge, agents)
        a1 = agents[0]
        if "stall" not in seen and a1.stats.hold_steps > 50:
            seen["stall"] = bridge.t_s
            seen["sent"] = a1.link.counters.setpoints_tx
            a1.link.send_attitude_target = lambda *args, **kw: None    # its setpoints stop

    def until(bridge, agents):
        texts = [e["text"] for e in agents[0].events]
        left = any("the autopilot left OFFBOARD" in x for x in texts)
        seen.setdefault("left", bridge.t_s) if left else None
        return left and bridge.t_s > seen["left"] + 2.0

    bridge, agents = fly_agents(_cfg("px4"), _sessions(), until,
                                hook=hook, max_wall_s=150.0)
    a1 = agents[0]
    texts = [e["text"] for e in a1.events]
    assert "vehicle 1: the autopilot left OFFBOARD (POSCTL): it holds by itself" in texts
    assert 1.0 - 0.1 <= seen["left"] - seen["stall"] < 3.0     # COM_OF_LOSS_T = 1 s
    assert a1.phase == Phase.HOLD and not a1.hold_by_agent
    tr = bridge.truth()[1]
    assert tr.mode == "POSCTL" and tr.armed                   # the failsafe's hold, kept
    assert a1.link.counters.setpoints_tx == seen["sent"]
