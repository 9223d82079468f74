"""Keeping time (agent/pacing.py): an agent's control rate in vehicle time against the
rate it could step at, and a real-time run's achieved speedup against the one asked.
Both say so once on the edge (lost / back); a control rate below half for a whole
window hands the vehicle to the autopilot's hold."""
import pytest

from swarmctl.agent.hold import flown_by_agent
from swarmctl.agent.lifecycle import Event, Phase, next_phase
from swarmctl.agent.pacing import PacingWatch, RateWatch


def _run(watch, seconds, stream_hz, step_every, t0=0.0, seq0=0):
    """Samples at ``stream_hz`` of vehicle time, a step on every ``step_every``-th one;
    returns the first low-rate finding (or None) and the end (t, seq)."""
    n = int(round(seconds * stream_hz))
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
