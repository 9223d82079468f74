"""The autopilot link of one agent lost in flight, through the whole loop.

What each autopilot does on its own when the agent's setpoints stop, and what
the agent does when the link comes back:

- ArduCopter in GUIDED on attitude targets (mode_guided.cpp
  ``angle_control_run``): once no target came for GUID_TIMEOUT (default 3 s)
  it levels roll and pitch, keeps the target's yaw and holds its altitude with
  climb rate 0, still in GUIDED and armed (FS_GCS_ENABLE off by default: no
  mode change). There is no horizontal position hold: only drag slows it.
- PX4 in OFFBOARD: after COM_OF_LOSS_T the offboard-loss failsafe takes the
  action COM_OBL_RC_ACT says; 4 is land (AUTO.LAND): it descends where it is
  (FlightTaskAuto: MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below
  MPC_LAND_ALT2), lands and disarms (COM_DISARM_LAND).
- The link back: the agent sees the HEARTBEATs again (LINK_BACK) and, per its
  fault policy (``on_link_back`` = hold), puts the vehicle in the flavour's
  hold (PX4 AUTO.LOITER); its neighbours hear it again.

The first three run in lockstep, where agents time the link on the
simulator's clock (as `swarmctl run` does); the last one is the wall-clock
path of `swarmctl agent` (an agent with the default clock against a
real-time bridge).
"""
import math

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.lifecycle import Phase
from swarmctl.bus.session import SessionSpec, open_session

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"
CUT_S = 5.0
# the paper's triangle already at d_ij = 40 m, level, 30 m above home: at rest from the start.
# (From the paper's start positions vehicle 1 is still descending at ~1.5 m/s through ~21 m
# five seconds into the formation, so the height it lands from depended on the moment of
# the cut and on the transient, which lockstep does not repeat exactly.)
AT_REST = ("vehicles=[{id: 1, start_enu_m: [-40.0, -30.0, 0.0]}, "
           "{id: 2, start_enu_m: [0.0, -30.0, 0.0]}, {id: 3, start_enu_m: [-20.0, 4.641016, 0.0]}]")


def _tilt_deg(truth) -> float:
    return math.degrees(math.acos(min(1.0, float(truth.r_enu_flu[2, 2]))))


def test_arducopter_levels_and_holds_altitude_in_guided_after_guid_timeout(fly):
    seen = {"samples": []}

    def hook(t, bridge, agents):
        if t >= CUT_S and "cut" not in seen:
            seen["cut"] = t
            seen["guid_timeout_s"] = bridge.vehicle(1).params["GUID_TIMEOUT"]
            bridge.sever_links(1)
        if "cut" in seen:
            tr = bridge.truth()[1]
            seen["samples"].append((t - seen["cut"], tr.mode, tr.armed, _tilt_deg(tr),
                                    float(tr.v_enu_mps[2]), float(tr.p_enu_m[2])))
            seen["phase"] = agents[0].phase

    fly(PAPER, CUT_S + 15.0, overrides=["vehicles.0.flavour=ardupilot", "obstacles=[]"],
        hooks=hook, link_timeout_s=2.0)
    timeout_s = seen["guid_timeout_s"]
    assert timeout_s == 3.0                                # ArduCopter's default
    after = [s for s in seen["samples"] if s[0] > timeout_s + 2.0]
    assert after and all(m == "GUIDED" and armed for _, m, armed, *_ in after)   # no mode change
    assert max(s[3] for s in after) < 1.0                  # levelled (deg)
    assert max(abs(s[4]) for s in after) < 0.05            # climb rate 0
    z = [s[5] for s in after]
    assert max(z) - min(z) < 0.2                           # and it holds that altitude
    assert seen["phase"] == Phase.LINK_LOST                # the agent knows


def test_px4_offboard_loss_with_the_land_action_lands_and_disarms(fly):
    seen = {}

    def hook(t, bridge, agents):
        v = bridge.vehicle(1)
        if "set" not in seen:          # the operator configured "land" on this autopilot
            seen["set"] = True
            assert v.params.set("COM_OBL_RC_ACT", 4)
        tr = bridge.truth()[1]
        if t >= CUT_S and "cut" not in seen:
            seen["cut"] = (t, tr.p_enu_m.copy())
            bridge.sever_links(1)
        if "cut" in seen:
            seen.setdefault("modes", []).append(tr.mode)
            if tr.mode == "AUTO.LAND" and not tr.on_ground:
                h = float(tr.p_enu_m[2] - v.home_enu_m[2])
                seen.setdefault("descent", []).append((h, float(tr.v_enu_mps[2])))
            seen["last"] = (tr, agents[0].phase)

    fly(PAPER, CUT_S + 52.0, overrides=["obstacles=[]", AT_REST], hooks=hook, link_timeout_s=2.0)
    tr, phase = seen["last"]
    modes = list(dict.fromkeys(seen["modes"]))
    assert modes[:2] == ["OFFBOARD", "AUTO.LAND"]          # COM_OF_LOSS_T, then the land action
    h, vz = np.array(seen["descent"]).T
    assert h.max() > 29.0                                  # from where it was, at rest, 30 m up
    # FlightTaskAuto: MPC_Z_V_AUTO_DN above MPC_LAND_ALT1 (10 m), MPC_LAND_SPEED below ALT2 (5 m)
    assert np.median(vz[(h > 12.0) & (h < h.max() - 3.0)]) == pytest.approx(-1.5, abs=0.05)
    assert np.median(vz[(h > 1.0) & (h < 4.0)]) == pytest.approx(-0.7, abs=0.05)
    assert tr.on_ground and not tr.armed                   # landed and disarmed (COM_DISARM_LAND)
    assert np.linalg.norm(tr.p_enu_m[:2] - seen["cut"][1][:2]) < 3.0   # where it was
    assert phase == Phase.LINK_LOST


def test_link_back_the_agent_holds_and_its_neighbours_hear_it_again(fly):
    seen = {}

    def hook(t, bridge, agents):
        if t >= CUT_S and "cut" not in seen:
            seen["cut"] = t
            bridge.sever_links(1)
        if "cut" in seen and "back" not in seen and agents[0].phase == Phase.LINK_LOST:
            seen["lost"] = ({a.vehicle_id: set(a.bus.neighbours()) for a in agents[1:]},
                            bridge.truth()[1].mode)
            if t >= seen["cut"] + 6.0:
                seen["back"] = t
                bridge.sever_links(1, False)
        if "back" in seen and t >= seen["back"] + 5.0 and "after" not in seen:
            seen["after"] = (agents[0].phase, bridge.truth()[1],
                             {a.vehicle_id: set(a.bus.neighbours()) for a in agents[1:]},
                             [e["text"] for e in agents[0].events])

    fly(PAPER, CUT_S + 17.0, overrides=["obstacles=[]"], hooks=hook, link_timeout_s=2.0)
    heard_lost, mode_lost = seen["lost"]
    assert heard_lost == {2: {3}, 3: {2}} and mode_lost == "POSCTL"   # cut: PX4's own failsafe
    phase, tr, heard, texts = seen["after"]
    assert "vehicle 1: link_lost -> hold (link_back)" in texts
    assert phase == Phase.HOLD
    assert tr.mode == "AUTO.LOITER" and tr.armed           # the agent's hold, not the failsafe's
    assert np.linalg.norm(tr.v_enu_mps) < 0.5
    assert heard == {2: {1, 3}, 3: {1, 2}}                 # vehicle 1 publishes again


def test_wall_clock_agent_detects_the_lost_link_and_holds_when_it_returns(fly_agents):
    """`swarmctl agent`'s clock is the wall clock: the autopilot's own time stops
    with its telemetry, so only a clock of our own can time a silent link. One
    PX4 vehicle on a real-time bridge, cut while it climbs (AUTO.TAKEOFF goes on
    by itself): while the link is cut the vehicle time the agent knows stands
    still, yet the agent calls the link lost, and after the link returns it
    holds (AUTO.LOITER)."""
    cfg = config.load(PAPER, overrides=["obstacles=[]",     # one vehicle, a 10 m climb
                                        "vehicles=[{id: 1, start_enu_m: [-40.0, -30.0, -20.0]}]"])
    seen = {}

    def hook(bridge, agents):
        a = agents[0]
        if "cut" not in seen and a.phase == Phase.TAKEOFF and bridge.truth()[1].armed:
            seen["cut"] = bridge.t_s
            bridge.sever_links(1)
        if "cut" in seen and "lost" not in seen and a.phase == Phase.LINK_LOST:
            seen["lost"] = (a.link.vehicle_time_s(), bridge.t_s)
            bridge.sever_links(1, False)

    def until(bridge, agents):
        return "lost" in seen and agents[0].phase == Phase.HOLD \
            and bridge.truth()[1].mode == "AUTO.LOITER"

    bridge, agents = fly_agents(cfg, lambda _vid: open_session(SessionSpec()), until, hook=hook,
                                lockstep=False, max_wall_s=60.0, link_timeout_s=1.0)
    t_agent_s, t_bridge_s = seen["lost"]
    assert t_agent_s <= seen["cut"] + 0.1 < t_bridge_s     # its vehicle clock stopped at the cut
    texts = [e["text"] for e in agents[0].events]
    assert "vehicle 1: takeoff -> link_lost (link_lost)" in texts
    assert "vehicle 1: link_lost -> hold (link_back)" in texts
