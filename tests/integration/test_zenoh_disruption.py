"""A real Zenoh disruption under a flying swarm: the hub every agent's session
goes through is lost, then comes back on the same endpoint.

The multi-host layout (docs/bus.md): one router (a Python session in router
mode) and every agent's session a client of it, so agents hear each other only
through the router; or the same with a peer session as the hub (a peer routes
for its clients), which restarts. Losing the hub silences every neighbour at once: each agent
expires them after bus.neighbour_timeout_s and does what
mission.on_all_neighbours_lost says. Zenoh clients keep retrying their hub:
once it is back (10 s of vehicle time later), every agent hears every other
again, with no pair ever closer than delta (min_separation_m) and no invariant
breach.

- ``hold``: after the timeout every vehicle holds where it is (the autopilot's
  position hold); held, it still publishes its state, so all are heard again.
- ``rejoin`` (the default): each flies toward the last heard positions of its
  silent neighbours (swarmctl/control/rejoin.py), meant for an edge stretched
  past Delta. In a total bus outage the neighbours are not far, only silent:
  all three fly at rejoin_speed_mps toward each other's last positions with no
  one heard, so the safety layer (which keeps separation from heard
  neighbours) cannot act, and pairs close below delta within the outage.

And one agent's own session dying under it (the last test): it fails safe
(holds), the others fly on.

Real sessions on loopback, free ports; lockstep bridge, bounded in wall time.
"""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.lifecycle import Phase
from swarmctl.bus.session import SessionSpec, local_endpoint, open_session, run_router
from swarmctl.ports import free_tcp_port

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"
ALL = {1: {2, 3}, 2: {1, 3}, 3: {1, 2}}


OUTAGE_S = 10.0       # vehicle time from the neighbours' expiry to the hub's restart


def _open_hub(kind: str, endpoint: str):
    if kind == "router":
        return run_router([endpoint])
    return open_session(SessionSpec(listen=(endpoint,)))     # a peer


# rejoin: with nobody heard the layer keeps no separation, so the pull must not bring
# vehicles that cannot hear each other together (it stops (Delta + D_s)/2 from where it
# last heard a neighbour; before it did, they closed to 0.88 m in a 10 s outage)
@pytest.mark.parametrize("hub,policy", [("router", "hold"), ("peer", "hold"),
                                        ("router", "rejoin")])
def test_hub_lost_and_back_neighbours_expire_then_are_heard_again(fly_agents, hub, policy):
    cfg = config.load(PAPER, overrides=["obstacles=[]",
                                        f"mission.on_all_neighbours_lost={policy}"])
    endpoint = local_endpoint(free_tcp_port())
    current = {"session": _open_hub(hub, endpoint)}
    seen = {"min_pair_m": np.inf}
    i, j = np.triu_indices(3, 1)

    def heard(agents):
        return {a.vehicle_id: set(a.bus.neighbours()) for a in agents}

    def hook(bridge, agents):
        if "engaged" not in seen and not all(a.engaged for a in agents):
            return
        t = bridge.t_s
        p = bridge.state.p_enu_m
        seen["min_pair_m"] = min(seen["min_pair_m"],
                                 float(np.linalg.norm(p[i] - p[j], axis=1).min()))
        seen.setdefault("engaged", t)
        if "lost" not in seen and t >= seen["engaged"] + 5.0:
            seen["before"] = heard(agents)
            seen["expired0"] = [a.bus.counters.expired for a in agents]
            current["session"].close()                      # the hub is gone
            seen["lost"] = t
        elif "lost" in seen and "silent" not in seen and heard(agents) == {1: set(), 2: set(),
                                                                          3: set()}:
            seen["silent"] = t
            seen["expired1"] = [a.bus.counters.expired for a in agents]
        elif "silent" in seen and "restarted" not in seen and t >= seen["silent"] + OUTAGE_S:
            current["session"] = _open_hub(hub, endpoint)   # back on the same endpoint
            seen["restarted"] = t
        elif "restarted" in seen and "again" not in seen and heard(agents) == ALL:
            seen["again"] = t

    def until(bridge, agents):
        return "again" in seen and bridge.t_s >= seen["again"] + 5.0

    def session_for(_vid):
        return open_session(SessionSpec(mode="client", router=endpoint))

    try:
        bridge, agents = fly_agents(cfg, session_for, until, hook=hook, max_wall_s=60.0)
    finally:
        current["session"].close()
    assert seen["before"] == ALL                            # through the hub only
    assert seen["silent"] - seen["lost"] < 2.0              # expired after the timeout...
    assert all(b > a for a, b in zip(seen["expired0"], seen["expired1"]))   # ...counted
    assert seen["again"] > seen["restarted"]               # the clients reconnected
    assert seen["min_pair_m"] > cfg.geometry.min_separation_m
    for a in agents:
        texts = [e["text"] for e in a.events]
        assert "invariant_breach" not in [e["kind"] for e in a.events]
        if policy == "hold":
            assert a.phase == Phase.HOLD
            assert f"vehicle {a.vehicle_id}: formation -> hold (all_neighbours_lost)" in texts
        else:
            assert a.phase == Phase.FORMATION, texts[-5:]  # the formation resumed
            assert any(x.startswith(f"vehicle {a.vehicle_id}: rejoined") for x in texts)


def test_an_agents_own_session_dies_in_flight_it_holds_and_the_others_fly_on(fly_agents):
    """An agent's own Zenoh session dies under it mid-formation (closed: what a
    crashed runtime or a restart leaves behind; a closed session cannot reopen).
    Its bus must not raise into the control loop (before, the ring's ZError ended
    the agent and with it `swarmctl run`): it hears and sends nothing any more,
    so its neighbours expire after bus.neighbour_timeout_s and its fault policy
    (mission.on_all_neighbours_lost = hold) puts the vehicle in the autopilot's
    position hold (PX4 AUTO.LOITER), where it stays. The other two stop hearing it
    and go on with their formation; no pair comes closer than delta.
    Peer mesh on loopback (every session listens and connects to the others)."""
    cfg = config.load(PAPER, overrides=["obstacles=[]", "mission.on_all_neighbours_lost=hold"])
    eps = {v: local_endpoint(free_tcp_port()) for v in (1, 2, 3)}
    sessions = {}
    seen = {"min_pair_m": np.inf, "v1_after": []}
    i, j = np.triu_indices(3, 1)
    timeout_s = cfg.bus.neighbour_timeout_s

    def session_for(vid):
        sessions[vid] = open_session(SessionSpec(
            listen=(eps[vid],), connect=tuple(ep for k, ep in eps.items() if k != vid)))
        return sessions[vid]

    def hook(bridge, agents):
        if "engaged" not in seen and not all(a.engaged for a in agents):
            return
        t = bridge.t_s
        p = bridge.state.p_enu_m
        seen["min_pair_m"] = min(seen["min_pair_m"],
                                 float(np.linalg.norm(p[i] - p[j], axis=1).min()))
        seen.setdefault("engaged", t)
        if "closed" not in seen and t >= seen["engaged"] + 5.0:
            seen["before"] = {a.vehicle_id: set(a.bus.neighbours()) for a in agents}
            sessions[1].close()
            seen["closed"] = t
        if "closed" in seen and t >= seen["closed"] + timeout_s + 3.0:
            tr = bridge.truth()[1]
            seen["v1_after"].append((tr.mode, float(np.linalg.norm(tr.v_enu_mps))))

    def until(bridge, agents):
        return "closed" in seen and bridge.t_s >= seen["closed"] + timeout_s + 12.0

    try:
        bridge, agents = fly_agents(cfg, session_for, until, hook=hook, max_wall_s=60.0)
    finally:
        for s in sessions.values():
            s.close()
    a1, a2, a3 = agents
    assert seen["before"] == ALL
    assert a1.bus.session_lost and a1.bus.unsent > 0
    assert a1.phase == Phase.HOLD
    assert "vehicle 1: formation -> hold (all_neighbours_lost)" in [e["text"] for e in a1.events]
    assert {m for m, _ in seen["v1_after"]} == {"AUTO.LOITER"}      # the autopilot's hold
    assert max(v for _, v in seen["v1_after"][-50:]) < 0.5           # and it holds still
    assert (a2.phase, a3.phase) == (Phase.FORMATION, Phase.FORMATION)
    assert {2: set(a2.bus.neighbours()), 3: set(a3.bus.neighbours())} == {2: {3}, 3: {2}}
    assert seen["min_pair_m"] > cfg.geometry.min_separation_m
