"""Keeping time (agent/pacing.py): an agent's control rate in vehicle time against the
rate it could step at, and a real-time run's achieved speedup against the one asked.
Both say so once on the edge (lost / back); a control rate below half for a whole
window hands the vehicle to the autopilot's hold."""
import asyncio
import logging
from types import SimpleNamespace as NS

import pytest

from swarmctl.agent import pacing
from swarmctl.agent.hold import flown_by_agent
from swarmctl.agent.lifecycle import Event, Phase, next_phase
from swarmctl.agent.pacing import PacingWatch, RateWatch, pacing_section, pacing_summary


def _run(watch, seconds, stream_hz, step_every, t0=0.0, seq0=0):
    """Samples at ``stream_hz`` of vehicle time, a step on every ``step_every``-th one;
    returns the first low-rate finding (or None) and the end (t, seq)."""
    n = round(seconds * stream_hz)
    found = None
    for k in range(1, n + 1):
        t, seq = t0 + k / stream_hz, seq0 + k
        if k % step_every == 0:
            got = watch.step(t, seq)
            found = found or (got and (t, got))
    return found, (t0 + n / stream_hz, seq0 + n)


def test_a_loop_that_answers_every_sample_is_fine():
    w = RateWatch(50.0)
    assert _run(w, 10.0, 50.0, 1)[0] is None


def test_the_law_faster_than_the_stream_is_judged_on_the_stream():
    """configs/paper.yaml asks 1000 Hz; an agent answers each 50 Hz sample: its rate is
    the stream's, not a starved loop."""
    w = RateWatch(1000.0)
    assert _run(w, 10.0, 50.0, 1)[0] is None


def test_a_starved_loop_answering_one_sample_in_three_is_found_after_a_whole_window():
    w = RateWatch(50.0)
    found, _ = _run(w, 10.0, 50.0, 3)
    t, (got, could) = found
    assert got == pytest.approx(50.0 / 3, abs=0.6) and could == pytest.approx(50.0, abs=0.6)
    assert 2.0 <= t <= 2.1                 # not before one whole window of vehicle time


def test_half_the_rate_exactly_is_not_below_half():
    w = RateWatch(50.0)
    assert _run(w, 10.0, 50.0, 2)[0] is None


def test_samples_a_starved_host_drops_do_not_excuse_its_missing_steps():
    """A healthy window shows a 50 Hz stream; then the host drops 4 samples in 5 and
    steps on the rest (10 Hz): still found against 50 Hz, not excused as 'the stream'."""
    w = RateWatch(50.0)
    _, (t, seq) = _run(w, 3.0, 50.0, 1)
    found, _ = _run(w, 5.0, 10.0, 1, t0=t, seq0=seq)
    assert found is not None and found[1][1] == pytest.approx(50.0, abs=1.0)


def test_reset_starts_a_new_window():
    w = RateWatch(50.0)
    _run(w, 1.5, 50.0, 3)
    w.reset()
    found, _ = _run(w, 1.9, 50.0, 3, t0=100.0, seq0=1000)
    assert found is None                    # 1.9 s into the new phase: not a whole window


def test_a_low_control_rate_hands_a_formation_to_the_autopilots_hold():
    assert next_phase(Phase.FORMATION, Event.CONTROL_RATE_LOW) == Phase.HOLD
    assert not flown_by_agent(Event.CONTROL_RATE_LOW)     # the starved host flies nothing
    for phase in (Phase.HOLD, Phase.LAND, Phase.LANDED, Phase.TAKEOFF):
        assert next_phase(phase, Event.CONTROL_RATE_LOW) == phase


def _pace(watch, wall0, seconds, achieved, vehicle0, hz=10):
    edges = []
    for k in range(1, int(seconds * hz) + 1):
        wall = wall0 + k / hz
        got = watch.sample(wall, vehicle0 + achieved * (wall - wall0))
        if got:
            edges.append((round(wall, 3), got[0], got[1]))
    return edges, wall0 + seconds, vehicle0 + achieved * seconds


def test_run_pacing_lost_and_back_once_each():
    """4x asked: 4.0x is kept, 3.2x (the host that made 3.2x) is lost once a whole 3 s
    window shows it, and back once a window at 4x does."""
    w = PacingWatch(4.0)
    edges, wall, veh = _pace(w, 0.0, 10.0, 4.0, 0.0)
    assert edges == [] and w.worst == pytest.approx(4.0)
    edges, wall, veh = _pace(w, wall, 10.0, 3.2, veh)
    assert [e[1] for e in edges] == ["lost"] and edges[0][2] < 0.9 * 4.0
    assert w.worst == pytest.approx(3.2)
    edges, wall, veh = _pace(w, wall, 10.0, 4.0, veh)
    assert [e[1] for e in edges] == ["back"]
    assert 9.0 < w.lost_wall_s < 11.0 and w.events == 2      # ~ the 10 s at 3.2x


def test_pacing_is_not_judged_before_a_whole_window():
    w = PacingWatch(1000.0)
    edges, _, _ = _pace(w, 0.0, 2.9, 1.0, 0.0)
    assert edges == [] and w.worst is None


def test_a_run_shorter_than_a_window_is_judged_on_all_it_flew():
    w = PacingWatch(1000.0)
    _pace(w, 0.0, 2.5, 3.6, 0.0)
    assert w.finish(2.5, 9.0) == ("lost", pytest.approx(3.6)) and w.lost
    assert w.worst == pytest.approx(3.6) and w.lost_wall_s == pytest.approx(2.4, abs=0.11)
    kept = PacingWatch(4.0)
    _pace(kept, 0.0, 2.5, 4.0, 0.0)
    assert kept.finish(2.5, 10.0) is None and not kept.lost
    judged = PacingWatch(4.0)                   # windows judged it: the end adds nothing
    _, wall, veh = _pace(judged, 0.0, 5.0, 3.0, 0.0)
    assert judged.lost and judged.finish(wall, veh) is None and judged.events == 1


# ---- exact window edges (times and rates exact in binary, so every bound is hit exactly)

def test_the_first_judgement_comes_one_whole_window_after_the_first_step():
    """8 Hz stream, a step every 4th sample (2 Hz, below half of 8 Hz): at 1.5 s after the
    first step nothing is judged; at exactly 2.0 s (one window) it is, on the 4 steps in
    (0, 2] (the step at exactly t - window is out) against the 8 Hz stream."""
    w = RateWatch(8.0)
    for t in (0.0, 0.5, 1.0, 1.5):
        assert w.step(t, int(8 * t)) is None
    assert w.step(2.0, 16) == (2.0, 8.0)


def test_the_stream_is_measured_from_the_last_sample_at_or_before_the_window_start():
    """Samples 0 at 0 s, 1 at 0.5 s, 17 at 2.5 s: the window (0.5, 2.5] starts at sample 1,
    so the stream is 16 samples in 2 s = 8 Hz (from sample 0: 17 / 2.5 = 6.8 Hz); one step
    in the window: 0.5 Hz."""
    w = RateWatch(100.0)
    assert w.step(0.0, 0) is None and w.step(0.5, 1) is None
    assert w.step(2.5, 17) == (0.5, 8.0)


def test_the_stream_rate_kept_is_the_fastest_of_a_whole_window():
    """A window at 8 Hz then one at 4 Hz: the 8 Hz seen stays what it could step at."""
    w = RateWatch(100.0)
    assert w.step(0.0, 0) is None
    assert w.step(2.0, 16) == (0.5, 8.0)
    assert w.step(4.0, 24) == (0.5, 8.0)
    assert w.stream_hz == 8.0


def test_a_short_window_measures_its_stream_too():
    """window 0.5 s: 8 Hz stream, a step every 4th sample (2 Hz < 4 Hz) is found at 0.5 s."""
    w = RateWatch(8.0, window_s=0.5)
    assert w.step(0.0, 0) is None
    assert w.step(0.5, 4) == (2.0, 8.0)


def test_the_rate_asked_caps_what_it_could_step_at():
    """8 Hz stream, law at 3 Hz: 1 step in a window (0.5 Hz) against 3 Hz, not 8."""
    w = RateWatch(3.0)
    w.step(0.0, 0)
    assert w.step(2.0, 16) == (0.5, 3.0)


def test_exactly_the_fraction_is_not_low_and_just_below_is():
    """8 Hz could, fraction 0.5: 8 steps in 2 s (4 Hz) is not below; 7 (3.5 Hz) is."""
    w = RateWatch(8.0)
    for k in range(8):
        w.step(0.25 * k, 2 * k)
    assert w.step(2.0, 16) is None                          # (0, 2]: 8 steps, 4.0 Hz
    w = RateWatch(8.0)
    for k in (0, 1, 2, 3, 4, 5, 6):
        w.step(0.25 * k, 2 * k)
    assert w.step(2.0, 16) == (3.5, 8.0)                    # 0.25 .. 1.5 and 2.0: 7


def test_a_step_at_a_non_finite_time_is_not_counted():
    """A NaN vehicle time neither starts the window nor counts as a step."""
    w = RateWatch(8.0)
    assert w.step(float("nan"), 0) is None
    assert w.step(0.0, 0) is None
    assert w.step(1.5, 12) is None                         # 1.5 s into the window: not judged
    assert w.step(2.0, 16) == (1.0, 8.0)                   # 1.5 and 2.0 in (0, 2]


def test_a_vehicle_time_stepping_back_to_the_windows_first_sample_is_judged_without_it():
    """Steps at 0, 3, 6 s (8 Hz stream), then one at 3 s again (the vehicle's clock stepped
    back): its window starts at the sample of 3 s, no time since it, so the stream rate
    is not re-measured (8 Hz kept) and the step is judged: 2 steps in 2 s (6 and 3)."""
    w = RateWatch(100.0)
    w.step(0.0, 0)
    assert w.step(3.0, 24) == (0.5, 8.0)
    assert w.step(6.0, 48) == (0.5, 8.0)
    assert w.step(3.0, 49) == (1.0, 8.0)
    assert w.stream_hz == 8.0


def test_reset_forgets_the_steps_but_keeps_the_stream_seen():
    """After reset the window starts again at the next step (judged 2 s later, on its
    steps only), while the 8 Hz stream seen before still counts as what it could do."""
    w = RateWatch(100.0)
    w.step(0.0, 0)
    w.step(2.0, 16)
    w.reset()
    assert w.stream_hz == 8.0 and w._t0 is None and not w._steps and not w._samples
    assert w.step(10.0, 100) is None and w.step(11.5, 101) is None
    assert w.step(12.0, 102) == (1.0, 8.0)                 # 11.5, 12: 2 steps; stream 1 Hz


def test_pacing_window_start_is_the_last_reading_at_or_before_wall_minus_window():
    """window 2 s; readings (wall, vehicle) (0, 0), (1, 1), (3, 9): at 3 s the window
    starts at the reading of 1 s: (9 - 1) / 2 = 4x (from 0 s it would be 3x)."""
    w = PacingWatch(4.0, window_s=2.0)
    assert w.sample(0.0, 0.0) is None and w.sample(1.0, 1.0) is None
    assert w.sample(3.0, 9.0) is None and w.worst == 4.0


def test_pacing_is_judged_from_0999_of_a_window_on():
    """A span of exactly 0.999 window is judged; 0.998 is not."""
    w = PacingWatch(4.0, window_s=2.0)
    w.sample(0.0, 0.0)
    assert w.sample(2.0 * 0.998, 8.0) is None and w.worst is None
    assert w.sample(2.0 * 0.999, 2.0) == ("lost", 2.0 / (2.0 * 0.999))
    assert w.worst == 2.0 / (2.0 * 0.999)


def test_pacing_at_exactly_the_fraction_is_kept():
    """4x asked, fraction 0.5: 2.0x achieved is kept; 1.5x is lost, 4x back."""
    w = PacingWatch(4.0, window_s=2.0, fraction=0.5)
    w.sample(0.0, 0.0)
    assert w.sample(2.0, 4.0) is None and not w.lost
    assert w.sample(4.0, 7.0) == ("lost", 1.5) and w.lost and w.events == 1
    assert w.sample(6.0, 15.0) == ("back", 4.0) and not w.lost and w.events == 2
    assert w.worst == 1.5


def test_pacing_counts_the_wall_time_after_each_lost_reading():
    """Lost at 2 s; readings at 2.5 s and 4 s while lost add 0.5 s and 1.5 s; the
    reading that finds it back (4 s) still adds the time since the last lost reading;
    kept readings add nothing."""
    w = PacingWatch(4.0, window_s=2.0, fraction=0.5)
    w.sample(0.0, 0.0)
    w.sample(1.0, 4.0)
    assert w.lost_wall_s == 0.0
    assert w.sample(2.0, 3.0) == ("lost", 1.5)
    assert w.lost_wall_s == 0.0
    assert w.sample(2.5, 4.5) is None and w.lost
    assert w.lost_wall_s == 0.5
    assert w.sample(4.0, 14.0) == ("back", 5.5)            # (14 - 3) / (4 - 2)
    assert w.lost_wall_s == 2.0
    w.sample(5.0, 18.0)
    assert w.lost_wall_s == 2.0


def test_the_judged_wall_time_is_a_window_or_all_the_run_so_far():
    """No reading: 0; since the first reading less than a window: that time; else the
    window."""
    w = PacingWatch(4.0, window_s=2.0)
    assert w.judged_wall_s(5.0) == 0.0                      # nothing read yet
    w.sample(1.0, 0.0)
    assert w.judged_wall_s(2.5) == 1.5
    w.sample(4.0, 12.0)
    assert w.judged_wall_s(4.0) == 2.0


def test_finish_judges_a_short_run_exactly_and_skips_an_empty_or_instant_one():
    """A run of 2 s wall (window 3 s) at 1.5x of 4x asked: lost, the 2 s counted as lost;
    at exactly half (2x) it is kept; no reading or no wall time since the first: nothing."""
    assert PacingWatch(4.0).finish(1.0, 1.0) is None
    w = PacingWatch(4.0, fraction=0.5)
    w.sample(1.0, 0.0)
    assert w.finish(1.0, 5.0) is None and w.worst is None and w.events == 0
    assert w.finish(3.0, 3.0) == ("lost", 1.5)
    assert (w.lost, w.events, w.lost_wall_s, w.worst) == (True, 1, 2.0, 1.5)
    k = PacingWatch(4.0, fraction=0.5)
    k.sample(1.0, 0.0)
    assert k.finish(3.0, 4.0) is None
    assert (k.lost, k.events, k.lost_wall_s, k.worst) == (False, 0, 0.0, 2.0)


# ---- what the run's summary and report say

def _agents(*holds):
    return [NS(vehicle_id=v, stats=NS(rate_holds=h)) for v, h in holds]


def test_pacing_summary_of_a_lockstep_run_names_no_speedup_and_the_holds():
    """Lockstep: no speedup asked, no pacing fields; only agents with holds are named."""
    got = pacing_summary(True, 4.0, None, _agents((1, 0), (2, 3)))
    assert got == {"lockstep": True, "speedup_asked": None, "control_rate_holds": {"2": 3}}


def test_pacing_summary_of_a_real_time_run():
    """Real time: the speedup asked, the watch's window, fraction, worst, lost wall time
    (to the ms) and kept = no edge ever."""
    w = PacingWatch(4.0, window_s=2.0, fraction=0.5)
    w.worst, w.lost_wall_s, w.events = 1.5, 1.23456, 2
    got = pacing_summary(False, 4.0, w, _agents((1, 0)))
    assert got == {"lockstep": False, "speedup_asked": 4.0, "control_rate_holds": {},
                   "window_s": 2.0, "fraction": 0.5, "worst_speedup": 1.5,
                   "lost_wall_s": 1.235, "kept": False}
    w.events = 0
    assert pacing_summary(False, 4.0, w, [])["kept"] is True


def test_pacing_section_words():
    """The report's sentences: lost with its wall time, kept, n/a without a window
    judged, the vehicles handed to the hold, lockstep."""
    lost = {"lockstep": False, "speedup_asked": 4.0, "window_s": 3.0, "fraction": 0.9,
            "worst_speedup": 3.21, "lost_wall_s": 10.04, "kept": False,
            "control_rate_holds": {}}
    assert pacing_section(lost) == (
        "Real time x 4 asked; the slowest 3 s of wall time made 3.2x. **Pacing lost**: "
        "below 90% of the speedup asked for 10.0 s of wall time.")
    kept = {**lost, "kept": True, "worst_speedup": None, "control_rate_holds": {"2": 1, "5": 2}}
    assert pacing_section(kept) == (
        "Real time x 4 asked; the slowest 3 s of wall time made n/a. Pacing kept: never "
        "below 90% of the speedup asked.\n\n**Control rate too low**: vehicle 2, vehicle 5 "
        "handed to the autopilot's hold (docs/operator.md, \"Pacing\").")
    assert pacing_section({"lockstep": True, "control_rate_holds": {}}) == (
        "Lockstep: the world waited for every agent's setpoint.")


# ---- the agent's uses

class _Link:
    """A link with ``backlog`` datagrams queued, each bringing the position seq it names
    (None: a datagram with no position) when the loop runs (the patched asyncio.sleep)."""

    def __init__(self, seq, backlog, p=(1.0, 2.0, 3.0)):
        self.position_seq, self.backlog = seq, list(backlog)
        self.state = NS(p_enu_m=p)
        self.yields = 0

    def input_pending(self):
        return bool(self.backlog)

    def read_one(self):
        self.yields += 1
        new = self.backlog.pop(0)
        if new is not None:
            self.position_seq = new


def _newest(monkeypatch, link, got, delays=None):
    async def sleep(delay):
        if delays is not None:
            delays.append(delay)
        link.read_one()
    monkeypatch.setattr(pacing.asyncio, "sleep", sleep)
    return asyncio.run(pacing.newest_sample(NS(link=link), got))


def test_newest_sample_without_a_backlog_takes_no_loop_iteration(monkeypatch):
    """Nothing queued: the sample given, or the link's newer one, without a yield."""
    link = _Link(5, [])
    assert _newest(monkeypatch, link, ("s", 5)) == ("s", 5) and link.yields == 0
    link = _Link(6, [])
    assert _newest(monkeypatch, link, ("s", 5)) == (link.state, 6) and link.yields == 0
    assert _newest(monkeypatch, link, None) is None


def test_newest_sample_reads_a_backlog_up_to_its_newest(monkeypatch):
    """3 queued positions: read them all, answer the last; each read is one loop
    iteration (asyncio.sleep(0)), never a wait."""
    link, delays = _Link(5, [6, 7, 8]), []
    assert _newest(monkeypatch, link, ("s", 5), delays) == (link.state, 8) and link.yields == 3
    assert delays == [0, 0, 0]


def test_newest_sample_reads_at_most_16_datagrams(monkeypatch):
    """30 queued: 16 read (CATCH_UP_YIELDS), the newest of those answered."""
    link = _Link(0, list(range(1, 31)))
    assert pacing.CATCH_UP_YIELDS == 16
    assert _newest(monkeypatch, link, ("s", 0)) == (link.state, 16) and link.yields == 16


def test_newest_sample_stops_at_a_datagram_without_a_position(monkeypatch):
    """An iteration that brings no newer sample ends the catch-up."""
    link = _Link(5, [6, None, 7])
    assert _newest(monkeypatch, link, ("s", 5)) == (link.state, 6) and link.yields == 2


def test_newest_sample_keeps_the_given_one_while_the_link_has_no_position(monkeypatch):
    """A newer seq but no position in the link's state: the sample given is kept."""
    link = _Link(6, [], p=None)
    assert _newest(monkeypatch, link, ("s", 5)) == ("s", 5)


def test_rate_too_low_logs_once_per_finding_and_counts_a_hold(caplog):
    """The finding is said as a pacing event and a warning, with the rates found, and
    counted in the agent's rate_holds; a step that finds nothing says nothing."""
    logged = []
    a = NS(rate_watch=RateWatch(8.0), vehicle_id=4, stats=NS(rate_holds=0),
           _log=lambda kind, text: logged.append((kind, text)))
    a.stats.rate_holds = 2
    assert pacing.rate_too_low(a, 0.0, 0, "hold") is False
    with caplog.at_level(logging.WARNING, logger="swarmctl.agent.pacing"):
        assert pacing.rate_too_low(a, 2.0, 16, "hold") is True
    text = ("control rate 0.5 Hz over the last 2 s of vehicle time in hold, below 50% of "
            "the 8 Hz it steps at (the host cannot keep up): the autopilot holds")
    assert logged == [("pacing", text)] and a.stats.rate_holds == 3
    assert [r.getMessage() for r in caplog.records] == [f"vehicle 4: {text}"]
    assert caplog.records[0].levelno == logging.WARNING
