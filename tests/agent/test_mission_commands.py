"""The mission commands as each agent answers them (``agent.commands.handle_command`` on
the agent's own ``AgentController``), for every vehicle of configs/ring10.yaml: a looped
route is replaced by a `goto` and ended by `formation stop-mission`, all agents switching
at the same mission time without a step in r or r'; a goto to where r(t) rests, a repeated
`hold`, a preset too wide and a ring preset's reply; `--pair` keeps the d_ij in force.

The agents stand in for ``Agent`` with what the handlers use of it (config, controller,
phase, vehicle time, event log); the flight through the real CLI and bridge is
tests/operator/test_mission_flight.py."""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.commands import handle_command
from swarmctl.agent.controller import AgentController
from swarmctl.agent.lifecycle import Phase, next_phase
from swarmctl.bus.records import CommandRequest
from swarmctl.cli.send import report_replies
from swarmctl.domain.mission import limits_of

LOOP = [[100.0, 0.0, 30.0], [100.0, 100.0, 30.0], [0.0, 100.0, 30.0]]


class _Agent:
    def __init__(self, cfg, vid):
        self.cfg, self.vehicle_id = cfg, vid
        self.controller = AgentController(cfg, vid)
        self.phase = Phase.FORMATION
        self.events, self.tick_hooks = [], []
        self.t_s = 0.0

    def _vehicle_time(self):
        return self.t_s

    def _log(self, kind, text):
        self.events.append({"t_s": self.t_s, "kind": kind, "text": text})

    def fire(self, ev):
        self.phase = next_phase(self.phase, ev)
        return self.phase


def _swarm(overrides=()):
    cfg = config.load("configs/ring10.yaml", overrides=["obstacles=[]", *overrides])
    agents = [_Agent(cfg, vid) for vid in cfg.vehicle_ids]
    for a in agents:       # engaged at vehicle time 0: the mission clock is vehicle time
        a.controller.step(np.zeros(3), np.zeros(3), [], [], 0.02, t_s=0.0)
    return cfg, agents


def _at(agents, t_s):
    for a in agents:
        a.t_s = t_s
        a.controller.mission_time_s = t_s


def _send(agents, command, args, spread_s=0.0):
    """The command as each agent receives it, ``spread_s`` of vehicle time apart (the
    spread of receipt times over a network); replies by vehicle id."""
    t0 = agents[0].t_s
    out = {}
    for k, a in enumerate(agents):
        _at([a], t0 + spread_s * k / max(len(agents) - 1, 1))
        out[a.vehicle_id] = handle_command(a, CommandRequest(command, f"r{command}", args))
    _at(agents, t0)
    return out


def test_a_looped_route_is_replaced_by_a_goto_then_stopped_in_every_agent_alike():
    cfg, agents = _swarm(["mission.route.start_s=100000"])    # the config's route: far later
    _at(agents, 20.0)
    reps = _send(agents, "formation_route", {"waypoints_m": LOOP, "loop": True, "delay_s": 1.0})
    assert all(r.accepted and "loops" in r.reason for r in reps.values())
    _at(agents, 80.0)                        # on its loop, at cruise
    ctl = agents[0].controller
    r_old, v_old, _ = ctl.reference_state(81.0)
    assert np.linalg.norm(v_old) > 3.0
    # the goto reaches the agents over 0.3 s of vehicle time: all start at 80 + 1 s after
    # their own receipt, on the same mission time only with start_s (a shared time base)
    reps = _send(agents, "formation_goto", {"goal_m": [50.0, 50.0, 30.0], "start_s": 81.0},
                 spread_s=0.3)
    assert all(r.accepted for r in reps.values()), [r.reason for r in reps.values()]
    assert "replaces the moving reference there: r(t) brakes from" in reps[1].reason
    ts = np.linspace(79.0, 140.0, 3051)
    for a in agents[1:]:      # one r(t) for all
        for t in ts[::61]:
            assert a.controller.reference_state(t)[0] == pytest.approx(ctl.reference_state(t)[0])
    # the loop flies on until 81 s, then the brake: no step in r nor in r'
    seq = [ctl.reference_state(t) for t in ts]
    steps_r = [np.linalg.norm(b[0] - a[0]) for a, b in zip(seq, seq[1:])]
    steps_v = [np.linalg.norm(b[1] - a[1]) for a, b in zip(seq, seq[1:])]
    dt = ts[1] - ts[0]
    assert max(steps_r) <= 6.0 * dt + 1e-6          # |r'| <= cruise 6 m/s
    assert max(steps_v) <= limits_of(cfg).accel_max_mps2 * dt + 1e-6   # |r''| <= a_max
    assert ctl.reference_state(80.99)[1] == pytest.approx(v_old, abs=0.01)
    assert ctl.reference_state(1000.0)[0] == pytest.approx([50.0, 50.0, 30.0])
    # stop-mission while the goto flies: r(t) brakes to rest where it is then, and stays
    _at(agents, 85.0)
    r_s, v_s, _ = ctl.reference_state(86.0)
    assert np.linalg.norm(v_s) > 1.0
    reps = _send(agents, "formation_stop_mission", {"start_s": 86.0})
    assert all(r.accepted and r.reason.startswith("mission stopped from vehicle time 86.00 s")
               for r in reps.values()), reps[1].reason
    a_max = limits_of(cfg).accel_max_mps2
    stop = np.asarray(r_s) + np.asarray(v_s) * np.linalg.norm(v_s) / (2 * a_max)
    for t in (120.0, 500.0):
        assert ctl.reference_state(t)[0] == pytest.approx(stop, abs=0.01)
        assert ctl.reference_state(t)[1] == pytest.approx([0.0, 0.0, 0.0])
    # a second stop once at rest: nothing to do, said as a repeat (exit 0)
    _at(agents, 130.0)
    again = _send(agents, "formation_stop_mission", {"delay_s": 1.0})
    assert all(r.accepted and r.reason.startswith("already at rest") for r in again.values())
    assert report_replies("formation_stop_mission", sorted(again.items())) == 0


def test_a_goto_to_where_the_reference_rests_is_already_there_and_a_tiny_one_moves():
    cfg, agents = _swarm()
    _at(agents, 400.0)                          # the config's route ended at 700,300,30
    reps = _send(agents, "formation_goto", {"goal_m": [700.0, 300.0, 30.0]})
    assert all(r.accepted and r.reason.startswith("already at the goal") for r in reps.values())
    assert all("accepted: already at the goal" in a.events[-1]["text"] for a in agents)
    reps = _send(agents, "formation_goto", {"goal_m": [700.7, 300.0, 30.0]})
    assert all(r.accepted and "route of 1 m" in r.reason for r in reps.values()), reps[1].reason
    assert agents[0].controller.reference_state(1000.0)[0] == pytest.approx([700.7, 300, 30])
    bad = _send(agents, "formation_route", {"waypoints_m": [[710, 300, 30], [710, 300, 30]]})
    assert not bad[1].accepted and "waypoints 1 and 2 coincide" in bad[1].reason


def test_a_repeated_hold_is_accepted_as_nothing_to_do_and_logged_so():
    cfg, agents = _swarm()
    a = agents[1]
    assert handle_command(a, CommandRequest("hold", "h1", {})).reason == "formation -> hold"
    rep = handle_command(a, CommandRequest("hold", "h2", {}))
    assert rep.accepted and rep.reason == "already hold"
    assert "[h2] accepted: already hold" in a.events[-1]["text"]
    assert report_replies("hold", [(a.vehicle_id, rep)]) == 0


def test_preset_replies_are_short_and_refusals_quote_the_spacing_asked():
    cfg, agents = _swarm()
    reps = _send(agents, "formation_set", {"preset": {"type": "ring", "spacing_m": 60.0},
                                           "duration_s": 10.0})
    assert not reps[1].accepted
    assert "spacing 60 m puts the linked pair 1-2 60.00 m apart" in reps[1].reason
    assert "smaller --spacing" in reps[1].reason
    reps = _send(agents, "formation_set", {"preset": {"type": "ring", "spacing_m": 24.0},
                                           "duration_s": 10.0})
    text = reps[1].reason
    assert reps[1].accepted and text.startswith("d_ij -> preset ring, spacing 24 m: 24 m (10 pairs)")
    assert len(text) < 160 and "1-2" not in text


def test_pairs_keep_the_distances_in_force_not_the_configs():
    """After --distance 35, then --pair 1-2=33: the other pairs stay at 35 (not the
    config's 40); the same after a shape."""
    cfg = config.load("configs/paper-6dof.yaml", overrides=["obstacles=[]"])
    agents = [_Agent(cfg, vid) for vid in cfg.vehicle_ids]
    assert _send(agents, "formation_set", {"distance_m": 35.0, "duration_s": 5.0})[1].accepted
    _at(agents, 20.0)
    assert all(r.accepted for r in _send(agents, "formation_set",
                                         {"pairs": {"1-2": 33.0}, "duration_s": 5.0}).values())
    to = {a.vehicle_id: a._formation_schedule.to_m for a in agents}
    assert to[1] == {2: 33.0, 3: 35.0} and to[3] == {1: 35.0, 2: 35.0}
    shape = {"1": [0, 0, 0], "2": [30, 0, 0], "3": [15, 20, 0]}
    assert _send(agents, "formation_set", {"shape": shape, "duration_s": 5.0})[1].accepted
    assert _send(agents, "formation_set", {"pairs": {"2-3": 26.0}, "duration_s": 5.0})[1].accepted
    assert agents[0]._formation_schedule.to_m == pytest.approx({2: 30.0, 3: 25.0})
    assert agents[1]._formation_schedule.to_m == pytest.approx({1: 30.0, 3: 26.0})
