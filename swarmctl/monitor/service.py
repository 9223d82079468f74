"""``swarmctl monitor``: the standalone invariant monitor of any deployment.

One asyncio runtime (a TaskGroup): the loop drains the ``BusObserver`` every
``drain_s``, steps the shared ``MonitorCore`` (health line, edge-triggered alerts,
events, the line on ``swarmctl/<swarm>/health``) every ``1 / rate_hz`` and records
the observed swarm every ``1 / record_hz``; optionally the live page
(``swarmctl.web.monitor_page``, handed in by the caller) serves snapshots of the
same samples. Time is the monitor's
own clock (s since it started): the vehicles' clocks are their autopilots' and
are not shared in a real deployment. On the end (``stop``, ``duration_s``) it
writes ``OUT/summary.json``, ``report.md``, figures (``swarmctl.report``) of what
it observed, beside ``events.jsonl`` and ``health.jsonl`` (one health line per row,
with the vehicle time of each vehicle's state it used).
"""
from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Awaitable, Callable

from ..aio import StopRequest
from .health import limits_from_config
from .mission import MissionTracker
from .observer import BusObserver
from .recorder import ObservedRecorder, config_distances
from .stall import mission_outcomes
from .state import EventLog, MonitorCore

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MonitorOptions:
    connect: tuple = ()                 # Zenoh endpoints to connect to
    listen: tuple = ()                  # Zenoh endpoints to listen on
    out_dir: Path | None = None
    duration_s: float | None = None     # None: until stopped
    rate_hz: float = 2.0                # health lines a second
    record_hz: float = 10.0             # recorded samples a second (report)
    stale_s: float = 3.0                # a vehicle without a state this long is silent
    alert_fraction: float = 0.1
    drain_s: float = 0.1                # wall s between drains of the bus
    http: tuple | None = None           # (host, port) of the live page, None: none
    router: str | None = None
    security: object = None             # security.bus.SecuritySpec: mutual TLS + access control


@dataclass
class MonitorResult:
    lines: int = 0
    events: list = field(default_factory=list)
    written: tuple = ()
    summary: dict | None = None
    end_text: str = ""
    counters: dict = field(default_factory=dict)


class Monitor:
    """The observer + core + recorder of one monitor run (``run(stop)``)."""

    def __init__(self, cfg, session, opts: MonitorOptions,
                 clock: Callable[[], float] = time.monotonic,
                 page: Callable[["Monitor"], Awaitable[None]] | None = None):
        """``page``: serves the live page of this monitor on ``opts.http`` (given by the
        caller, e.g. ``swarmctl.web.monitor_page.serve_monitor_page``: the monitor does
        not know the web layer)."""
        from ..bus.monitor import HealthPublisher
        self.cfg, self.session, self.opts, self.page = cfg, session, opts, page
        self._clock0 = clock()
        self.clock = lambda: clock() - self._clock0
        self.limits = limits_from_config(cfg, opts.alert_fraction)
        out = Path(opts.out_dir) if opts.out_dir else None
        self.out = out
        self.core = MonitorCore(self.limits, EventLog(out / "events.jsonl" if out else None),
                                HealthPublisher(session, cfg.swarm.name))
        self.health_log = open(out / "health.jsonl", "a", encoding="utf-8") if out else None
        self.observer = BusObserver(session, cfg.swarm.name, tuple(cfg.vehicle_ids),
                                    opts.stale_s, self.clock)
        self.recorder = ObservedRecorder(cfg, 1.0 / opts.record_hz)
        self.lines = 0
        self.config_desired_m = config_distances(cfg)   # d_ij of the config (the page)
        self.mission = MissionTracker(cfg)      # r(t) as the agents fly it (monitor.mission)
        self.missions: list[dict] = []          # every line's mission sample (the summary)

    async def run(self, stop: asyncio.Event) -> None:
        async with self.observer:
            self.core.event(0.0, "monitor", f"monitor of swarm {self.cfg.swarm.name} started "
                            f"({self.opts.rate_hz:g} health lines/s)")
            async with asyncio.TaskGroup() as tg:
                tasks = []
                if self.opts.http is not None and self.page is not None:
                    tasks.append(tg.create_task(self.page(self)))
                try:
                    await self._loop(stop)
                finally:
                    for t in tasks:
                        t.cancel()

    async def _loop(self, stop: asyncio.Event) -> None:
        period = 1.0 / self.opts.rate_hz
        wait_s = min(self.opts.drain_s, period, 1.0 / self.opts.record_hz)
        next_line = 0.0
        end = self.opts.duration_s
        while not stop.is_set():
            t = self.clock()
            if end is not None and t >= end:
                return
            self.drain(t)
            if self.out is not None and self.recorder.due(t):    # for the report only
                vs, _ = self.observer.vehicle_samples(t)
                ms = self.mission_sample(t, vs)
                self.recorder.sample(t, vs, self.observer.obstacle_samples(t),
                                     None if ms is None else ms.reference_enu_m)
            if t >= next_line:
                next_line += period            # on the period's grid; after a stall, from now
                if next_line <= t:
                    next_line = t + period
                self.line(t)
            try:
                await asyncio.wait_for(stop.wait(), wait_s)
            except TimeoutError:
                pass

    def drain(self, t: float) -> None:
        for e in self.observer.drain() + self.observer.check_silence():
            self.core.event(t, e.pop("kind"), e.pop("text"), e.pop("vehicle_t_s", None), **e)

    def mission_sample(self, t: float, vs):
        """The mission at the vehicle time of the states in ``vs`` (monitor.mission)."""
        self.mission.take(self.observer.fresh_statuses(t))
        return self.mission.sample(vs, self.observer.state_times())

    def line(self, t: float):
        vs, absent = self.observer.vehicle_samples(t)
        ms = self.mission_sample(t, vs)
        line = self.core.step(t, vs, self.observer.obstacle_samples(t), absent=len(absent),
                              mission=ms)
        if line.mission is not None:
            self.missions.append({"t_s": round(t, 3), **line.mission})
        self.lines += 1
        if self.health_log is not None:
            row = {k: v for k, v in dataclasses.asdict(line).items()}
            row["alerts"] = [a.key for a in self.core.last_alerts]
            row["silent"] = absent
            times = self.observer.state_times()
            row["state_t_s"] = {str(s.vehicle_id): times[s.vehicle_id] for s in vs}
            self.health_log.write(json.dumps(row, separators=(",", ":"), default=list) + "\n")
            self.health_log.flush()
        return line

    # ----------------------------------------------------------------- end
    def finish(self, wall_s: float, end_text: str) -> MonitorResult:
        t = self.clock()
        self.drain(t)
        self.core.event(t, "monitor", f"monitor ended: {end_text}")
        res = MonitorResult(self.lines, list(self.core.events), end_text=end_text,
                            counters={"received": dict(self.observer.received),
                                      "dropped": dict(self.observer.dropped)})
        self.core.close()
        if self.health_log is not None:
            self.health_log.close()
        rec = self.recorder.recording(wall_s, self.core.events, self.observer.desired_m(),
                                      self.mission.level)
        if self.out is None or rec is None:
            if rec is None:
                res.end_text += "; fewer than 2 samples observed: no report"
            return res
        from ..report import write_all
        try:
            res.summary = write_all(rec, self.out, [("What the monitor observed",
                                                     self._section(res))],
                                    title="swarmctl monitor report")
            path = self.out / "summary.json"
            doc = json.loads(path.read_text())
            doc["monitor"] = {"health_lines": self.lines, "counters": res.counters,
                              "alerts": [e["text"] for e in self.core.events
                                         if e["kind"] == "alert"],
                              "source": "bus (vehicles' own states and statuses)",
                              "mission": mission_summary(self.missions)}
            path.write_text(json.dumps(doc, indent=2) + "\n")
        except Exception as exc:   # noqa: BLE001 (the end line says what could not be written)
            log.exception("report not written")
            res.end_text += f"; report not written: {type(exc).__name__}: {exc}"
        res.written = tuple(sorted(p.name for p in self.out.iterdir()))
        return res

    def _section(self, res: MonitorResult) -> str:
        raised = [e for e in self.core.events if e["kind"] == "alert"]
        ms = mission_summary(self.missions)
        mission = [] if ms is None else [
            "", f"Mission followed (r(t) computed from the route the agents report, "
            f"{ms['source']}): route flown {ms['progress_m']:.1f} of {ms['length_m']:.1f} m; "
            f"centroid tracking error {_g(ms['tracking_error_max_m'])} m at most from mission "
            f"time {ms['settle_s']:g} s, {_g(ms['tracking_error_final_m'])} m at the last line"
            + ("" if ms["altitude_error_max_m"] is None else
               f"; altitude error |z_i - r_z| {_g(ms['altitude_error_max_m'])} m at most from "
               f"mission time {ms['altitude_settle_s']:g} s") + "." + _arrival_text(ms)]
        rows = [f"Observed over the bus (the vehicles' own states and statuses): "
                f"{self.lines} health lines, {self.recorder.samples} recorded samples at "
                f"{self.opts.record_hz:g} Hz; received {res.counters['received']}, dropped "
                f"{res.counters['dropped'] or 'none'}. Attitude, thrust and control columns are "
                "not observed (empty figures). The report's lambda2 is that of the proximity "
                "graph (6) of the observed positions; the health line's (health.jsonl) that of "
                "the heard graph.", *mission, "", f"Alerts raised: {len(raised)}", ""]
        rows += [f"- t = {e['t_s']:.1f} s: {e['text']}" for e in raised[:50]]
        return "\n".join(rows)


MISSION_SETTLE_S = 20.0     # as the report: tracking judged once the formation formed
ALTITUDE_SETTLE_S = 10.0


def mission_summary(rows: list[dict]) -> dict | None:
    """The mission over the health lines: the largest tracking error after
    ``MISSION_SETTLE_S`` of mission time, the largest level-flight altitude error after
    ``ALTITUDE_SETTLE_S``, the last line's progress and error, and per mission (route) whether
    it arrived (``monitor.stall.mission_outcomes``; ``arrived``: the last one's) (None: no
    mission followed)."""
    if not rows:
        return None
    last = rows[-1]
    late = [r["tracking_error_m"] for r in rows if r["tracking_error_m"] is not None
            and r["t_mission_s"] >= MISSION_SETTLE_S]
    alt = [r["altitude_error_max_m"] for r in rows if r["altitude_error_max_m"] is not None
           and r["t_mission_s"] >= ALTITUDE_SETTLE_S]
    missions = mission_outcomes(rows)
    return {"arrived": missions[-1]["arrived"], "missions": missions,
            "source": last["source"], "progress_m": last["progress_m"],
            "length_m": last["length_m"], "loop": last["loop"],
            "reference_enu_m": last["reference_enu_m"], "settle_s": MISSION_SETTLE_S,
            "tracking_error_max_m": max(late) if late else None,
            "tracking_error_final_m": last["tracking_error_m"],
            "altitude_settle_s": ALTITUDE_SETTLE_S,
            "altitude_error_max_m": max(alt) if alt else None, "lines": len(rows)}


def _arrival_text(ms: dict) -> str:
    judged = [m for m in ms["missions"] if m["arrived"] is not None]
    if not judged:
        return ""
    parts = [f"{'arrived' if m['arrived'] else 'did NOT arrive'} ({_g(m['tracking_error_final_m'])}"
             f" m from the goal, tolerance {m['tolerance_m']:g} m"
             f"{', stalled' if m['stalled'] else ''})" for m in judged[-5:]]
    return " Routes with an end: " + "; ".join(parts) + "."


def _g(x) -> str:
    return "-" if x is None else f"{x:.2f}"


async def run_monitor(cfg, opts: MonitorOptions, stop: StopRequest | None = None,
                      ready: Callable[[Monitor], None] | None = None,
                      page: Callable[[Monitor], Awaitable[None]] | None = None) -> MonitorResult:
    """Open the session, monitor until ``stop`` or ``duration_s``, write, close;
    ``page`` serves the live page (``Monitor``)."""
    from ..bus.session import SessionSpec, open_session
    stop = stop or StopRequest()
    spec = SessionSpec(listen=tuple(opts.listen), connect=tuple(opts.connect), router=opts.router,
                       security=opts.security)
    session = await asyncio.to_thread(open_session, spec)
    wall0 = time.perf_counter()
    try:
        mon = Monitor(cfg, session, opts, page=page)
        if ready is not None:
            ready(mon)
        end_text = "failed"
        try:
            await mon.run(stop.event)
            end_text = (f"stopped by {stop.reason or 'request'}" if stop.event.is_set()
                        else f"{opts.duration_s:g} s monitored")
        finally:
            res = mon.finish(time.perf_counter() - wall0, end_text)
    finally:
        await asyncio.to_thread(session.close)
    return res


__all__ = ["Monitor", "MonitorOptions", "MonitorResult", "run_monitor"]
