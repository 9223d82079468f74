"""One flown swarm shared by the operator tests (module scope), driven from the test thread.

``Flight`` runs ``run_swarm`` (bridge + agents + Zenoh, lockstep, 127.0.0.1,
free ports) in a background thread; its supervisor hook records the bridge's
truth about every 0.05 s of vehicle time, so tests can wait for conditions
(every wait bounded in wall time) and check what the CLI printed against it.
"""
from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from swarmctl import config
from swarmctl.run.swarm import RunOptions, StopRequest, run_swarm

# the installed entry point (as an operator types it); `python -m swarmctl.cli.main` would
# load main.py twice (as __main__ and as swarmctl.cli.main) and split its UsageError class
SWARMCTL = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Sample:
    t_s: float             # vehicle time (bridge)
    t_form_s: float        # formation time
    p: dict                # id -> position ENU
    on_ground: dict
    armed: dict
    phases: dict
    obstacles: dict        # operator obstacle id -> (centre, radius)
    yaw: dict | None = None    # id -> heading (rad, ENU, from east counter-clockwise)
    modes: dict | None = None  # id -> autopilot mode


# the lockstep world runs no faster than this x real time: one CLI call (a Python process
# and a Zenoh session, 0.5-3 s of wall time) then costs a bounded stretch of vehicle time
MAX_SPEEDUP = 6.0


class Flight:
    def __init__(self, cfg, out: Path, max_duration_s: float, max_wall_s: float = 420.0):
        self.cfg, self.out = cfg, out
        self.opts = RunOptions(duration_s=max_duration_s, out_dir=out, max_wall_s=max_wall_s,
                               lockstep_max_speedup=MAX_SPEEDUP)
        self.samples: list[Sample] = []
        self.lock = threading.Lock()
        self.agents = []
        self.result = None
        self.error = None
        self.sent: list[str] = []          # the commands the tests sent (bus names)
        self._loop = self._stop = None
        self._next = 0.0
        self.thread = threading.Thread(target=self._main, daemon=True)

    def _hook(self, t_form, bridge, agents):
        from swarmctl.monitor import operator_obstacle_samples
        t = bridge.t_s
        if t < self._next:
            return
        self._next = t + 0.05
        self.agents = agents
        truth = bridge.truth()
        obs = {o.obstacle_id: (np.array(o.p_enu_m), o.radius_m)
               for o in operator_obstacle_samples(agents, t)}
        s = Sample(t, t_form, {i: tr.p_enu_m.copy() for i, tr in truth.items()},
                   {i: tr.on_ground for i, tr in truth.items()},
                   {i: tr.armed for i, tr in truth.items()},
                   {a.vehicle_id: a.phase.value for a in agents}, obs,
                   {i: float(np.arctan2(tr.r_enu_flu[1, 0], tr.r_enu_flu[0, 0]))
                    for i, tr in truth.items()},
                   {i: tr.mode for i, tr in truth.items()})
        with self.lock:
            self.samples.append(s)

    def _main(self):
        async def run():
            self._loop, self._stop = asyncio.get_running_loop(), StopRequest()
            return await run_swarm(self.cfg, self.opts, hooks=self._hook, stop_request=self._stop)
        try:
            self.result = asyncio.run(run())
        except BaseException as exc:  # reported by the tests
            self.error = exc

    def start(self):
        self.thread.start()
        return self

    def finish(self, timeout_s: float = 120.0):
        """End the run now (report written as at a normal end)."""
        if self._loop is not None and self.thread.is_alive():
            self._loop.call_soon_threadsafe(self._stop.request, "the test")
        self.thread.join(timeout_s)
        assert not self.thread.is_alive(), "run did not end"

    def last(self) -> Sample | None:
        with self.lock:
            return self.samples[-1] if self.samples else None

    def since(self, t_s: float) -> list[Sample]:
        with self.lock:
            return [s for s in self.samples if s.t_s >= t_s]

    def at(self, t_s: float) -> Sample:
        with self.lock:
            return min(self.samples, key=lambda s: abs(s.t_s - t_s))

    def wait(self, pred, wall_timeout_s: float, what: str) -> Sample:
        t_end = time.monotonic() + wall_timeout_s
        while time.monotonic() < t_end:
            if self.error is not None:
                raise AssertionError(f"run failed while waiting for {what}: {self.error!r}")
            s = self.last()
            if s is not None and pred(s):
                return s
            time.sleep(0.05)
        s = self.last()
        raise AssertionError(f"timed out waiting for {what}; last sample t={s and s.t_form_s}")

    def cli_cost_s(self) -> float:
        """Vehicle seconds one CLI round trip (`status`) costs now, at least 1 s: a test
        that must act before a vehicle time scales its margins by it."""
        t0 = self.last().t_s
        assert self.cli("status").returncode == 0
        return max(self.last().t_s - t0, 1.0)

    def endpoint(self) -> str:
        return json.loads((self.out / "zenoh.json").read_text())["connect"][0]

    def resend(self, command: str, args: dict, request_id: str) -> dict:
        """What an operator's resend does: the same request id again (here with other
        args), from a Zenoh session of our own to every agent; vehicle id -> reply."""
        from swarmctl.bus.commands import request_command
        from swarmctl.bus.session import SessionSpec, open_session
        session = open_session(SessionSpec(mode="client", router=self.endpoint()))
        try:
            out = asyncio.run(request_command(session, self.cfg.swarm.name, "*", command, args,
                                              timeout_s=5.0, request_id=request_id))
        finally:
            session.close()
        return {int(r.target): r for r in out.replies}

    def request_ids(self, command: str) -> set[str]:
        """The request ids of ``command`` in the event log ("... from operator [rid] ...")."""
        out = set()
        for line in (self.out / "events.jsonl").read_text().splitlines():
            e = json.loads(line)
            if e["kind"] == "command" and f": {command} " in e["text"] and "[" in e["text"]:
                out.add(e["text"].split("[", 1)[1].split("]", 1)[0])
        return out

    def cli(self, *args, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
        if args[0] in ("formation", "obstacle") and len(args) > 1:
            self.sent.append(f"{args[0]}_{args[1]}")
        elif args[0] not in ("status", "watch", "events"):
            self.sent.append(str(args[0]))
        return swarmctl(*args, "--swarm", self.cfg.swarm.name, "--zenoh", self.endpoint(),
                        timeout_s=timeout_s)


def pytest_configure(config):
    config.addinivalue_line("markers", "ends_flight: the test lands or ends its module's shared "
                            "flight; it runs after the flight's other tests, in any order")


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items):
    """A test marked ``ends_flight`` (it lands or ends the module's shared flight) goes
    after every other test of its module on the same flight (same fixture parameter);
    the others run in whatever order pytest-randomly drew: each one waits for the
    state it needs and none depends on what another did."""
    def group(it):
        cs = getattr(it, "callspec", None)
        return it.nodeid.split("::")[0], tuple(sorted(cs.params.items())) if cs else ()
    for ender in [it for it in items if it.get_closest_marker("ends_flight")]:
        items.remove(ender)
        last = max((k for k, it in enumerate(items) if group(it) == group(ender)), default=None)
        items.insert(len(items) if last is None else last + 1, ender)


@pytest.fixture
def cli():
    return swarmctl


def swarmctl(*args, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run(SWARMCTL + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout_s, cwd=REPO, env=env)


def start_flight(tmp_path_factory, extra_overrides=(), name="optest",
                 max_wall_s: float = 420.0) -> Flight:
    """A paper-6dof swarm flying in formation (at least 1 s of it) in the background."""
    out = tmp_path_factory.mktemp(name)
    # scenario obstacles removed: the operator adds its own; unique swarm name per test process
    cfg = config.load(REPO / "configs/paper-6dof.yaml",
                      overrides=["obstacles=[]", f"swarm.name={name}{os.getpid()}",
                                 *extra_overrides])
    # a bound in vehicle time, not the plan: the tests wait in wall time and the lockstep
    # loop runs up to MAX_SPEEDUP x real time, so each wait spends vehicle seconds; the last
    # test (or teardown) ends the run with finish(); max_wall_s bounds the whole
    f = Flight(cfg, out, max_duration_s=3000.0, max_wall_s=max_wall_s).start()
    f.wait(lambda s: s.t_form_s >= 1.0, 150.0, "formation engaged")
    return f


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    f = start_flight(tmp_path_factory)
    yield f
    if f.thread.is_alive():
        f.finish()


def _one_flavour_flight(flavour, tmp_path_factory, prefix):
    """The swarm with every vehicle of one flavour (PX4 over UDP, ArduPilot over TCP)."""
    f = start_flight(tmp_path_factory, [f"vehicles.{k}.flavour={flavour}" for k in range(3)],
                     name=f"{prefix}{flavour[:3]}")
    f.flavour = flavour
    yield f
    if f.thread.is_alive():
        f.finish()
    assert f.error is None, repr(f.error)


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def flavour_flight(request, tmp_path_factory):
    """The same swarm with every vehicle of one flavour (PX4 over UDP, ArduPilot over TCP)."""
    yield from _one_flavour_flight(request.param, tmp_path_factory, "lc")


def _settled_flight(tmp_path_factory, overrides, name, check_error=True):
    """A paper-6dof swarm with ``overrides``, at rest in formation (60 s of formation)."""
    f = start_flight(tmp_path_factory, overrides, name=name)
    f.wait(lambda s: s.t_form_s >= 60.0, 150.0, "the formation at rest")
    yield f
    if f.thread.is_alive():
        f.finish()
    if check_error:
        assert f.error is None, repr(f.error)


@pytest.fixture(scope="module")
def settled_floor_flight(tmp_path_factory):
    """A paper-6dof swarm at rest in formation with its floor 20 m above home, 4.5 m under
    vehicle 1 (tests/operator/test_floor_flight.py)."""
    yield from _settled_flight(tmp_path_factory, ["mission.min_height_m=20"], "floortest",
                               check_error=False)


@pytest.fixture(scope="module")
def ceiling_flight(tmp_path_factory):
    """A paper-6dof swarm at rest in formation in its altitude band, 25-35 m above home,
    under a ceiling 39 m above home (it starts 30-35 m up), inside a fence of 60 m around
    its take-off centroid (tests/operator/test_ceiling_flight.py)."""
    yield from _settled_flight(tmp_path_factory, [
        "formation.altitude_band_m=[25,35]", "mission.max_height_m=39",
        "mission.fence={centre_enu_m: [-18.33, -36.67], radius_m: 60}"], "ceiltest")


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def hold_flight(request, tmp_path_factory):
    """The swarm of ``flavour_flight`` for tests/operator/test_hold_avoidance.py."""
    yield from _one_flavour_flight(request.param, tmp_path_factory, "ho")


@pytest.fixture(scope="module")
def stall_flight(tmp_path_factory):
    """A paper-6dof swarm formed (30 s of formation) for tests/operator/test_stall_flight.py."""
    f = start_flight(tmp_path_factory, name="stalltest")
    f.wait(lambda s: s.t_form_s >= 30.0, 150.0, "the formation formed")
    yield f
    if f.thread.is_alive():
        f.finish()


@pytest.fixture(scope="module")
def mission_flight(tmp_path_factory):
    """A paper-6dof swarm of both flavours (vehicle 2 ArduPilot over TCP, 1 and 3 PX4 over
    UDP) for tests/operator/test_mission_flight.py."""
    # five tests of minutes of vehicle time each: a loaded host needs more than 420 s wall
    f = start_flight(tmp_path_factory, ["vehicles.1.flavour=ardupilot"], name="mission",
                     max_wall_s=1200.0)
    yield f
    if f.thread.is_alive():
        f.finish()
    assert f.error is None, repr(f.error)
