"""The alert state machine, the events log and ``MonitorCore``'s step (``monitor.state``).

delta = 5 m with a 10 % alert fraction: a pair closer than 5.5 m raises the ``pair`` alert.
"""
import json
from pathlib import Path

from swarmctl.bus.records import SwarmHealth
from swarmctl.monitor.health import Alert, Limits, VehicleSample
from swarmctl.monitor.state import AlertState, EventLog, MonitorCore

LIM = Limits(delta_m=5.0, comm_radius_m=50.0, delta_o_m=5.0, eps_m=0.1, detection_m=50.0,
             linked=frozenset({(1, 2)}))


def _pair(d):
    return [VehicleSample(1, (0.0, 0.0, 10.0)), VehicleSample(2, (d, 0.0, 10.0))]


def test_a_persisting_alert_keeps_its_key_and_is_cleared_with_its_latest_text():
    """The text of a persisting alert follows the line (its numbers change) without a new
    event; the clearing names the text of the last line that had it. Two alerts of one key
    in a line: the first one counts."""
    st = AlertState()
    assert st.update((Alert("pair", "at 5.4"), Alert("pair", "dup"))) == (["at 5.4"], [])
    assert st.active == {"pair": "at 5.4"}
    assert st.update((Alert("pair", "at 5.2"),)) == ([], [])
    assert st.active == {"pair": "at 5.2"}
    assert st.update(()) == ([], ["at 5.2"])
    assert st.active == {}


def test_raised_and_cleared_come_in_the_lines_order():
    st = AlertState()
    st.update((Alert("a", "A"), Alert("b", "B")))
    assert st.update((Alert("d", "D"), Alert("c", "C"))) == (["D", "C"], ["A", "B"])


def test_the_events_log_is_json_lines_flushed_per_write_and_appended(tmp_path):
    """Each event one compact JSON line, readable before the log is closed; what JSON has no
    type for goes as text; a second log on the same file appends; closing twice is fine."""
    path = tmp_path / "events.jsonl"
    log = EventLog(path)
    assert log.path == path
    log.write({"t_s": 1.0, "kind": "alert", "where": Path("/x")})
    assert path.read_text() == '{"t_s":1.0,"kind":"alert","where":"/x"}\n'
    log.close()
    log.close()
    log.write({"lost": True})                 # after close: dropped, no error
    again = EventLog(str(path))
    again.write({"t_s": 2.0})
    again.close()
    assert [json.loads(x) for x in path.read_text().splitlines()] == [
        {"t_s": 1.0, "kind": "alert", "where": "/x"}, {"t_s": 2.0}]
    off = EventLog(None)
    assert off.path is None
    off.write({"t_s": 0.0})
    off.close()


class _Pub:
    def __init__(self, fail=False):
        self.sent, self.fail, self.closed = [], fail, False

    def publish(self, h):
        if self.fail:
            raise RuntimeError("session closed")
        self.sent.append(h)

    def close(self):
        self.closed = True


def test_step_publishes_the_line_and_a_closing_session_is_not_an_error():
    """Each step publishes its line (lambda2 of one edge: 2; the pair at 5.2 m: its
    alert in the text); a publisher that raises does not stop the step; close() closes it."""
    pub = _Pub()
    core = MonitorCore(LIM, publisher=pub)
    line = core.step(1.0, _pair(5.2), [])
    assert core.last is line and [a.key for a in core.last_alerts] == ["pair"]
    assert len(pub.sent) == 1 and isinstance(pub.sent[0], SwarmHealth)
    assert pub.sent[0].lambda2 == 2.0 and pub.sent[0].min_separation_m == 5.2
    assert json.loads(pub.sent[0].text)["alerts"] == [core.active["pair"]]
    core.close()
    assert pub.closed and core.publisher is None
    core.close()                                     # twice: nothing left to close
    bad = MonitorCore(LIM, publisher=_Pub(fail=True))
    assert bad.step(2.0, _pair(20.0), []).min_pair_m == 20.0
    assert bad.last.t_s == 2.0


def test_events_round_times_and_carry_extras_only_in_the_log(tmp_path):
    """t_s and the vehicles' time are rounded to 1 ms; extra fields go to the log's row,
    the in-memory events keep t_s, kind and text; no vehicle time, no such field."""
    core = MonitorCore(LIM, EventLog(tmp_path / "e.jsonl"))
    core.event(1.23456, "command", "formation goto", 7.40049, who="op")
    core.event(2.0, "note", "plain")
    core.close()
    assert core.events == [{"t_s": 1.235, "kind": "command", "text": "formation goto"},
                           {"t_s": 2.0, "kind": "note", "text": "plain"}]
    rows = [json.loads(x) for x in (tmp_path / "e.jsonl").read_text().splitlines()]
    assert rows == [{"t_s": 1.235, "kind": "command", "text": "formation goto", "who": "op",
                     "vehicle_t_s": 7.4},
                    {"t_s": 2.0, "kind": "note", "text": "plain"}]


def test_step_events_are_raised_then_cleared_in_one_line():
    """One line clears the pair alert while it raises three (1-2 at 50 m: the link's margin,
    the lost initial link, and no edge so lambda2 = 0): the raised ones are logged first,
    all at the line's time."""
    core = MonitorCore(LIM)
    core.step(0.0, _pair(5.2), [])
    core.step(1.0, _pair(50.0), [])
    assert [(e["t_s"], e["kind"]) for e in core.events] == [
        (0.0, "alert"), (1.0, "alert"), (1.0, "alert"), (1.0, "alert"), (1.0, "alert_cleared")]
    assert core.events[-1]["text"].startswith("pair 1-2 at 5.20 m")
    assert set(core.active) == {"link", "lost:1-2", "lambda2"}


class _Mission:
    """A mission sample 30 s after a route's end, its centroid 19 m from the goal."""

    def as_dict(self):
        return {"t_mission_s": 40.0, "end_s": 10.0, "length_m": 44.0, "tracking_error_m": 19.0,
                "reference_enu_m": [44.0, 0.0, 30.0], "centroid_enu_m": [25.0, 0.0, 30.0],
                "source": "route"}


def test_step_carries_the_mission_and_its_stall():
    """With a mission sample the line carries its dict, and a stalled one raises
    mission_stalled after the line's own alerts (the pair at 5.2 m: its alert first); the
    stall names what the samples show (an obstacle 2 m from vehicle 1, within d_o = 15 m);
    without a mission, no stall."""
    from swarmctl.monitor.health import ObstacleSample
    lim = Limits(delta_m=5.0, comm_radius_m=50.0, delta_o_m=1.0, eps_m=0.1, detection_m=50.0,
                 linked=frozenset({(1, 2)}), obstacle_active_m=15.0)
    core = MonitorCore(lim)
    rock = ObstacleSample("rock", (-2.0, 0.0, 10.0))
    line = core.step(5.0, _pair(5.2), [rock], mission=_Mission())
    assert line.mission == _Mission().as_dict()
    assert [a.key for a in core.last_alerts] == ["pair", "mission_stalled"]
    stall = core.active["mission_stalled"]
    assert stall.startswith("mission stalled: centroid 19.0 m from the goal")
    assert "obstacle rock 2.0 m from vehicle 1" in stall
    plain = MonitorCore(LIM)
    assert plain.step(5.0, _pair(20.0), []).mission is None and plain.last_alerts == ()
    assert plain.events == []
