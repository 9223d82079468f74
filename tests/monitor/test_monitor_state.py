"""The shared alert state machine and the per-line step (``swarmctl.monitor.state``).

Numbers are chosen by hand, independently of the code: delta = 5 m and an alert
fraction of 10 % put the pair alert's threshold at 5.5 m ((d - delta) / delta < 0.1);
delta_o = 5 m puts the obstacle's at 5.5 m from the obstacle's surface.
"""
import json

from swarmctl.monitor import (Alert, AlertState, EventLog, Limits, MonitorCore, ObstacleSample,
                              RunMonitor, VehicleSample)

LIM = Limits(delta_m=5.0, comm_radius_m=50.0, delta_o_m=5.0, eps_m=0.1, detection_m=50.0,
             linked=frozenset({(1, 2)}), alert_fraction=0.1)


def _pair(d):
    return [VehicleSample(1, (0.0, 0.0, 10.0), heard=frozenset({2})),
            VehicleSample(2, (d, 0.0, 10.0), heard=frozenset({1}))]


def test_alert_state_is_edge_triggered():
    """Raised on the first line that has it, silent while it persists, cleared once."""
    st = AlertState()
    a, b = Alert("pair", "pair close"), Alert("obstacle", "obstacle close")
    assert st.update((a,)) == (["pair close"], [])
    assert st.update((a,)) == ([], [])                       # persisting: no new event
    assert st.update((a, b)) == (["obstacle close"], [])
    assert st.update((b,)) == ([], ["pair close"])
    assert st.update(()) == ([], ["obstacle close"])
    assert st.update(()) == ([], [])
    assert st.update((a,)) == (["pair close"], [])           # again: a new edge


def test_step_logs_each_crossing_of_the_pair_threshold_once(tmp_path):
    """Pair distances 10, 5.4, 5.3, 5.2, 5.6, 5.45 m against the 5.5 m threshold: raised at
    5.4, nothing at 5.3 / 5.2, cleared at 5.6, raised again at 5.45; in events.jsonl too."""
    core = MonitorCore(LIM, EventLog(tmp_path / "events.jsonl"))
    for t, d in enumerate((10.0, 5.4, 5.3, 5.2, 5.6, 5.45)):
        line = core.step(float(t), _pair(d), [], vehicle_t_s=100.0 + t)
        assert line.min_pair_m == d and line.vehicles_total == 2 and line.lambda2 == 2.0
    core.close()
    got = [(e["t_s"], e["kind"]) for e in core.events]
    assert got == [(1.0, "alert"), (4.0, "alert_cleared"), (5.0, "alert")]
    assert "pair 1-2 at 5.40 m: margin 8%" in core.events[0]["text"]
    rows = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert [(r["t_s"], r["kind"], r["vehicle_t_s"]) for r in rows] == [
        (1.0, "alert", 101.0), (4.0, "alert_cleared", 104.0), (5.0, "alert", 105.0)]


def test_obstacle_and_silent_vehicles():
    """An obstacle of radius 1 m whose centre is 6.3 m from vehicle 2: surface 5.3 m, margin
    6 % -> alert; moved to 7 m (surface 6 m, 20 %) -> cleared. A silent vehicle counts in
    the total, not in ok."""
    core = MonitorCore(LIM)
    near = [ObstacleSample("o", (40.0, 6.3, 10.0), radius_m=1.0)]
    line = core.step(0.0, _pair(40.0), near, absent=1)
    assert abs(line.min_obstacle_m - 5.3) < 1e-9 and line.min_obstacle == (2, "o")
    assert (line.vehicles_total, line.vehicles_ok) == (3, 2)
    assert [e["kind"] for e in core.events] == ["alert"] and "obstacle o" in core.events[0]["text"]
    core.step(1.0, _pair(40.0), [ObstacleSample("o", (40.0, 7.0, 10.0), radius_m=1.0)])
    assert [e["kind"] for e in core.events] == ["alert", "alert_cleared"]
    assert core.active == {}


class _Link:
    flavour = "px4"

    def __init__(self, p):
        self.state = type("S", (), {"p_enu_m": p, "v_enu_mps": (0.0, 0.0, 0.0),
                                    "rel_alt_m": None})()


class _Agent:
    def __init__(self, vid, p, heard):
        self.vehicle_id, self.link = vid, _Link(p)
        self.bus = type("B", (), {"neighbours": lambda s: dict.fromkeys(heard)})()
        self.phase = type("P", (), {"value": "formation"})()
        self.events, self.extra_obstacles = [], None


class _Bridge:
    t_s = 0.0

    def obstacle_states(self, t):
        import numpy as np
        return type("O", (), {"ids": [], "p_enu_m": np.zeros((0, 3)), "v_enu_mps": np.zeros((0, 3)),
                              "radius_m": np.zeros(0)})()


def test_swarmctl_run_steps_the_same_core():
    """RunMonitor (swarmctl run, in-process samples) logs the same alert edges as the
    standalone core does for the same distances."""
    class Cfg:
        swarm = type("Sw", (), {"name": "t"})()
    run = RunMonitor(Cfg(), limits=LIM, period_s=0.5)
    bridge = _Bridge()
    alone = MonitorCore(LIM)
    for k, d in enumerate((10.0, 5.4, 5.3, 5.6)):
        bridge.t_s = 0.5 * k
        run.hook(0.5 * k, bridge, [_Agent(1, (0.0, 0.0, 10.0), [2]), _Agent(2, (d, 0.0, 10.0), [1])])
        alone.step(0.5 * k, _pair(d), [])
    assert isinstance(run.core, MonitorCore)
    assert run.events == alone.events and [e["kind"] for e in run.events] == ["alert",
                                                                             "alert_cleared"]


def test_floor_is_checked_in_the_same_phases_by_swarmctl_run_and_the_standalone_monitor():
    """The floor (mission.min_height_m above home) binds while a vehicle waits at its start
    point, flies the law or holds; a take-off or a landing passes through it by design. Both
    monitors take a vehicle's height above home in exactly these phases (FLOOR_PHASES): a
    vehicle 1 m above home raises the floor alert on hold, not while it takes off."""
    from swarmctl.monitor.health import FLOOR_PHASES, alerts, health_line
    lim = Limits(5.0, 50.0, 5.0, 0.1, 50.0, frozenset({(1, 2)}), 0.1, min_height_m=2.0)
    assert set(FLOOR_PHASES) == {"ready", "formation", "hold"}

    class Cfg:
        swarm = type("Sw", (), {"name": "t"})()
    for phase, floored in (("takeoff", False), ("land", False), ("ready", True),
                           ("formation", True), ("hold", True)):
        a1, a2 = _Agent(1, (0.0, 0.0, 1.0), [2]), _Agent(2, (20.0, 0.0, 10.0), [1])
        a1.phase.value = phase
        a1.link.state.rel_alt_m = 1.0
        run = RunMonitor(Cfg(), limits=lim, period_s=0.5)
        run.hook(0.0, _Bridge(), [a1, a2])
        assert (run.last.lowest_height_m == 1.0) is floored, (phase, run.last)
        assert any(a.key == "floor" for a in alerts(run.last, lim)) is floored, phase
    # the standalone monitor's samples (observer.vehicle_samples) gate on the same tuple
    from swarmctl.monitor import observer
    assert observer.FLOOR_PHASES is FLOOR_PHASES
    line = health_line(0.0, [VehicleSample(1, (0.0, 0.0, 1.0), height_above_home_m=1.0)], [], lim)
    assert line.lowest_height_m == 1.0


def test_a_pair_is_an_edge_when_either_one_hears_the_other():
    """Heard sets are not symmetric on a lossy bus: an edge of the heard graph (health.py)
    needs one of the two to hear the other, and geometry stands in only where *both* heard
    sets are unknown. Three vehicles, every pair in the band (30, 25, 25 m):

    * 1 hears 2, 3 hears 2, 2 hears no one: edges 1-2, 2-3 (path 1-2-3, lambda2 = 1);
    * 1 and 2 unknown, 3 hears 1: edges 1-2 (geometry), 1-3 (path 2-1-3, lambda2 = 1);
      2-3 is not one (3 does not list 2; 2's set is unknown, 3's is not);
    * 2 hears 1 only: one edge, vehicle 3 cut off (lambda2 = 0, the alert)."""
    p = {1: (0.0, 0.0, 10.0), 2: (30.0, 0.0, 10.0), 3: (15.0, 20.0, 10.0)}
    lim = Limits(delta_m=5.0, comm_radius_m=50.0, delta_o_m=5.0, eps_m=0.1, detection_m=50.0,
                 linked=frozenset({(1, 2), (1, 3), (2, 3)}), alert_fraction=0.1)

    def line(heard):
        return MonitorCore(lim).step(0.0, [VehicleSample(k, p[k], heard=heard[k]) for k in p], [])
    one_way = line({1: frozenset({2}), 2: frozenset(), 3: frozenset({2})})
    assert one_way.heard_edges == 2 and abs(one_way.lambda2 - 1.0) < 1e-9
    mixed = line({1: None, 2: None, 3: frozenset({1})})
    assert mixed.heard_edges == 2 and abs(mixed.lambda2 - 1.0) < 1e-9
    cut = line({1: frozenset(), 2: frozenset({1}), 3: frozenset()})
    assert cut.heard_edges == 1 and cut.lambda2 == 0.0
    from swarmctl.monitor.health import alerts
    assert "lambda2" in {a.key for a in alerts(cut, lim)}
    assert "lambda2" not in {a.key for a in alerts(one_way, lim)}
