"""Keeping time: an agent's control rate and a real-time run's pacing.

The law is a discrete-time one: (12) and the filter (13) are stepped every 1 / rate_hz
of vehicle time, and the barriers' lookahead covers one step and the bus's delay. An
agent that cannot step that often (its host starved of CPU) flies a slower loop than
the one its gains were chosen for; on a loaded host `swarmctl run --speedup 4` made
3.2x, the vehicles oscillated up to 15.6 m/s and lost every link, and nothing said so.

``RateWatch``: the steps an agent made in the last ``window_s`` of vehicle time against
the steps it could make (``controller.rate_hz``, or the autopilot's position stream when
that is slower: a step answers a position sample; the fastest stream seen in a whole
window counts, so that samples a starved host drops do not excuse its missing steps).
Below ``fraction`` of it over a whole window, the agent hands the vehicle to the
autopilot's own hold, which runs on the autopilot's clock, not the starved host's
(docs/operator.md, "Pacing").

``PacingWatch``: a real-time run's vehicle time per wall second against the speedup
asked, over ``window_s`` of wall time; below ``fraction`` of it the run says so
(events, console, report). Both are edge-triggered: one event when lost, one when back.
Both are pure; ``newest_sample`` and ``rate_too_low`` are the agent's uses of them.
"""
from __future__ import annotations

import asyncio
import logging
import math
from collections import deque
from dataclasses import dataclass, field

log = logging.getLogger(__name__)
# how many queued datagrams an agent reads before a step at most (newest_sample)
CATCH_UP_YIELDS = 16
RATE_WINDOW_S = 2.0        # vehicle time a low control rate must last
RATE_FRACTION = 0.5        # of the rate the agent could step at
PACING_WINDOW_S = 3.0      # wall time the pacing is measured over
PACING_FRACTION = 0.9      # of the speedup asked


@dataclass
class RateWatch:
    """Control steps and position samples per second of vehicle time (see module doc)."""

    rate_hz: float
    window_s: float = RATE_WINDOW_S
    fraction: float = RATE_FRACTION
    _steps: deque = field(default_factory=deque)       # vehicle times of the steps
    _samples: deque = field(default_factory=deque)     # (vehicle time, position seq)
    _t0: float | None = None
    stream_hz: float = 0.0        # the fastest position stream of a whole window so far

    def reset(self) -> None:
        """A new phase: measure from its first step (the stream rate seen is kept)."""
        self._steps.clear()
        self._samples.clear()
        self._t0 = None

    def step(self, t_s: float, sample_seq: int) -> tuple[float, float] | None:
        """Record a step answering position sample number ``sample_seq`` at vehicle time
        ``t_s``; returns (measured Hz, Hz it could step at) when the last whole window
        was below ``fraction`` of it, else None."""
        if not math.isfinite(t_s):
            return None
        if self._t0 is None:
            self._t0 = t_s
        self._steps.append(t_s)
        self._samples.append((t_s, sample_seq))
        start = t_s - self.window_s
        while self._steps and self._steps[0] <= start:
            self._steps.popleft()
        while len(self._samples) > 1 and self._samples[1][0] <= start:
            self._samples.popleft()
        if t_s - self._t0 < self.window_s:
            return None
        t_first, seq_first = self._samples[0]
        span = t_s - t_first
        if span > 0:
            self.stream_hz = max(self.stream_hz, (sample_seq - seq_first) / span)
        could_hz = min(self.rate_hz, self.stream_hz)
        got_hz = len(self._steps) / self.window_s
        if got_hz < self.fraction * could_hz:
            return got_hz, could_hz
        return None


@dataclass
class PacingWatch:
    """A real-time run's pacing (see module doc); ``worst`` is the lowest achieved speedup
    of a whole window, ``lost_wall_s`` the wall time spent below the fraction."""

    speedup: float
    window_s: float = PACING_WINDOW_S
    fraction: float = PACING_FRACTION
    lost: bool = False
    worst: float | None = None
    lost_wall_s: float = 0.0
    events: int = 0
    _hist: deque = field(default_factory=deque)         # (wall, vehicle time)
    _last_wall: float | None = None

    def sample(self, wall_s: float, vehicle_s: float) -> tuple[str, float] | None:
        """One (wall, vehicle time) reading; returns ("lost", x) or ("back", x) with the
        achieved speedup x on an edge, else None."""
        if self._last_wall is not None and self.lost:
            self.lost_wall_s += wall_s - self._last_wall
        self._last_wall = wall_s
        h = self._hist
        h.append((wall_s, vehicle_s))
        while len(h) > 1 and h[1][0] <= wall_s - self.window_s:
            h.popleft()
        span = wall_s - h[0][0]
        if span < self.window_s * 0.999:
            return None
        achieved = (vehicle_s - h[0][1]) / span
        self.worst = achieved if self.worst is None else min(self.worst, achieved)
        low = achieved < self.fraction * self.speedup
        if low != self.lost:
            self.lost = low
            self.events += 1
            return ("lost" if low else "back"), achieved
        return None


    def judged_wall_s(self, wall_s: float) -> float:
        """The wall time the last judgement covered (a window, or a shorter whole run)."""
        return min(self.window_s, wall_s - self._hist[0][0]) if self._hist else 0.0

    def finish(self, wall_s: float, vehicle_s: float) -> tuple[str, float] | None:
        """The run's end: a run shorter than one window is judged on all it flew (as an
        edge, like :meth:`sample`); a longer one is left as its windows judged it."""
        if self.worst is not None or not self._hist or wall_s <= self._hist[0][0]:
            return None
        achieved = (vehicle_s - self._hist[0][1]) / (wall_s - self._hist[0][0])
        self.worst = achieved
        if achieved < self.fraction * self.speedup:
            self.lost = True
            self.events += 1
            self.lost_wall_s += wall_s - self._hist[0][0]
            return "lost", achieved
        return None


def pacing_summary(lockstep: bool, speedup: float, pacing: PacingWatch | None,
                   agents) -> dict:
    """summary.json's ``pacing``: how the run kept time, and which agents handed their
    vehicle to the autopilot's hold for a control rate too low (agent/pacing.py)."""
    holds = {str(a.vehicle_id): a.stats.rate_holds for a in agents if a.stats.rate_holds}
    out = {"lockstep": lockstep, "speedup_asked": None if lockstep else speedup,
           "control_rate_holds": holds}
    if pacing is not None:
        out.update(window_s=pacing.window_s, fraction=pacing.fraction,
                   worst_speedup=pacing.worst, lost_wall_s=round(pacing.lost_wall_s, 3),
                   kept=pacing.events == 0)
    return out


def pacing_section(p: dict) -> str:
    """The report's words on the run's pacing."""
    lines = []
    if not p["lockstep"]:
        worst = "n/a" if p.get("worst_speedup") is None else f"{p['worst_speedup']:.1f}x"
        lines.append(f"Real time x {p['speedup_asked']:g} asked; the slowest {p['window_s']:g} s "
                     f"of wall time made {worst}. "
                     + (f"**Pacing lost**: below {p['fraction']:.0%} of the speedup asked for "
                        f"{p['lost_wall_s']:.1f} s of wall time." if not p["kept"] else
                        f"Pacing kept: never below {p['fraction']:.0%} of the speedup asked."))
    else:
        lines.append("Lockstep: the world waited for every agent's setpoint.")
    if p["control_rate_holds"]:
        who = ", ".join(f"vehicle {v}" for v in p["control_rate_holds"])
        lines.append(f"**Control rate too low**: {who} handed to the autopilot's hold "
                     f"(docs/operator.md, \"Pacing\").")
    return "\n\n".join(lines)


async def newest_sample(agent, got):
    """The newest position sample from ``got`` on: datagrams that queued while the agent
    did not run (a starved host) are read one per loop iteration, so yield while some
    wait unread and an iteration brings a newer sample (at most CATCH_UP_YIELDS); with
    none waiting (a host that keeps up) the step goes on without a loop iteration. A starved agent then
    answers the vehicle's present, skipping its backlog, and the skipped samples show
    in its control rate (agent/pacing.py); a lockstep world brings none (it waits)."""
    if got is None:
        return None
    link = agent.link
    for _ in range(CATCH_UP_YIELDS):
        if not link.input_pending():
            break
        seq = link.position_seq
        await asyncio.sleep(0)
        if link.position_seq == seq:
            break
    if link.position_seq != got[1] and link.state.p_enu_m is not None:
        return link.state, link.position_seq
    return got


def rate_too_low(agent, t_s: float, seq: int, what: str) -> bool:
    """Count a step of ``what`` (formation, hold) on sample ``seq``; True (said once, as
    a warning) when the last window's control rate fell below its threshold."""
    low = agent.rate_watch.step(t_s, seq)
    if low is None:
        return False
    w = agent.rate_watch
    text = (f"control rate {low[0]:.1f} Hz over the last {w.window_s:g} s of vehicle time "
            f"in {what}, below {w.fraction:.0%} of the {low[1]:.0f} Hz it steps at (the host "
            f"cannot keep up): the autopilot holds")
    agent._log("pacing", text)
    log.warning("vehicle %d: %s", agent.vehicle_id, text)
    agent.stats.rate_holds += 1
    return True
