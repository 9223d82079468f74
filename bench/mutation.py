"""Mutation testing of the modules whose unit tests should pin them down (mutmut 3).

    python bench/mutation.py                       # every module below, one after the other
    python bench/mutation.py lifecycle codec -j 2  # some of them, 2 workers
    python bench/mutation.py --list                # the modules and the tests each runs
    python bench/mutation.py codec --survivors-of mutation-results.json   # after new tests

Each module is mutated on its own in a scratch copy of the tree (the files git
tracks, as they are in the working tree): mutmut 3 writes its ``mutants/`` and
state next to the config it reads, so the checkout is left alone. Per module the
copy's ``[tool.mutmut]`` (pyproject.toml) is the project's plus ``only_mutate``
= that module and ``pytest_add_cli_args_test_selection`` = that module's unit
tests, so a mutant is judged only by the tests that are meant to catch it.

Prints one line per module (killed / total, the score, survivors by name) and
writes ``mutation-results.json`` (``--out``). A survivor is either equivalent
(no behaviour changes) or a missing test; docs/testing.md lists which is which.
Not run in CI: a few minutes per module on one core.

numba kernels: mutmut leaves decorated functions alone, so in the scratch copy
the module's ``@numba.njit(...)`` lines are removed and the tests run with
``NUMBA_DISABLE_JIT=1``: each kernel is mutated and judged as the Python it is
written in (numba compiles the same semantics; what it cannot express it
refuses to compile, so no mutant is lost that way on the real path).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# the config's unit tests (tests/test_config*.py), the specification of swarmctl/config/
CONFIG_TESTS = ("tests/test_config.py", "tests/test_config_properties.py",
                "tests/test_config_homes.py", "tests/test_config_mixed_fleet.py",
                "tests/test_config_airspace.py", "tests/test_config_airframe_presets.py",
                "tests/test_config_disturbance.py", "tests/test_config_comm.py",
                "tests/test_config_airframe.py", "tests/test_config_loading.py",
                "tests/test_config_models.py")

# module key -> (source file, the unit tests that are its specification)
MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "lifecycle": ("swarmctl/agent/lifecycle.py", ("tests/agent/test_lifecycle.py",)),
    "link_flavours": ("swarmctl/link/flavours.py", ("tests/link/test_flavours.py",
                                                   "tests/link/test_flavour_semantics.py",
                                                   "tests/link/test_packets_properties.py")),
    "codec": ("swarmctl/bus/codec.py", ("tests/bus/test_codec.py",
                                       "tests/bus/test_codec_fields.py",
                                       "tests/bus/test_codec_properties.py")),
    "records": ("swarmctl/bus/records.py", ("tests/bus/test_codec.py",
                                           "tests/bus/test_codec_fields.py",
                                           "tests/bus/test_codec_properties.py",
                                           "tests/bus/test_codec_plain.py")),
    "cli_inputs": ("swarmctl/cli/inputs.py", ("tests/operator/test_pure.py",
                                             "tests/operator/test_inputs_properties.py")),
    "bridge_flavours": ("sitl_bridge/flavours.py", ("tests/sitl_bridge/test_px4_flavour.py",
                                                   "tests/sitl_bridge/test_ardupilot_flavour.py",
                                                   "tests/sitl_bridge/test_ardupilot_modes.py",
                                                   "tests/sitl_bridge/test_ground_station.py",
                                                   "tests/sitl_bridge/test_telemetry_and_runtime.py",
                                                   "tests/sitl_bridge/test_robustness.py",
                                                   "tests/sitl_bridge/test_bridge_packets.py",
                                                   "tests/sitl_bridge/test_flavour_rules.py",
                                                   "tests/sitl_bridge/test_flavour_programs.py")),
    "band": ("swarmctl/control/band.py", ("tests/control/test_band.py",)),
    "adopt": ("swarmctl/agent/adopt.py", ("tests/agent/test_adopt.py",)),
    "handover": ("swarmctl/agent/handover.py", ("tests/agent/test_handover.py",)),
    "agent_airspace": ("swarmctl/agent/airspace.py", ("tests/agent/test_airspace.py",)),
    "domain_airspace": ("swarmctl/domain/airspace.py", ("tests/test_config_airspace.py",
                                                       "tests/agent/test_airspace.py",
                                                       "tests/domain/test_airspace.py")),
    "health": ("swarmctl/monitor/health.py", ("tests/operator/test_pure.py",
                                             "tests/monitor/test_monitor_state.py",
                                             "tests/monitor/test_monitor_mixed_comm.py",
                                             "tests/monitor/test_health.py")),
    "summary": ("swarmctl/report/summary.py", ("tests/report/test_summary.py",
                                              "tests/report/test_checks.py",
                                              "tests/report/test_summary_verdicts.py")),
    "snapshot": ("swarmctl/web/snapshot.py", ("tests/web/test_snapshot.py",
                                             "tests/web/test_snapshot_fields.py")),
    # the neighbour bus's receive side and the security layer
    "filters": ("swarmctl/bus/filters.py", ("tests/bus/test_filters.py",
                                           "tests/security/test_plausibility.py")),
    "plausibility": ("swarmctl/bus/plausibility.py", ("tests/bus/test_plausibility_limits.py",
                                                     "tests/security/test_plausibility.py")),
    "cells": ("swarmctl/bus/cells.py", ("tests/bus/test_cells.py",
                                       "tests/bus/test_spatial_cells.py")),
    "signing": ("swarmctl/security/signing.py", ("tests/security/test_signing.py",)),
    "admission": ("swarmctl/security/admission.py", ("tests/security/test_admission.py",)),
    "keys": ("swarmctl/security/keys.py", ("tests/security/test_keys.py",
                                          "tests/security/test_signing.py",
                                          "tests/security/test_bus.py")),
    "security_bus": ("swarmctl/security/bus.py", ("tests/security/test_bus.py",)),
    "security_setup": ("swarmctl/security/setup.py", ("tests/security/test_setup.py",)),
    "neighbours": ("swarmctl/bus/neighbours.py", ("tests/bus/test_neighbours.py",)),
    # the controller's safety layer and graph/potential laws (numba kernels)
    "safety": ("swarmctl/control/safety.py", ("tests/control/test_safety.py",
                                             "tests/control/test_safety_rows.py",
                                             "tests/control/test_ceiling.py",
                                             "tests/control/test_fence.py",
                                             "tests/control/test_comm_per_pair.py")),
    "safety_obstacle": ("swarmctl/control/safety_obstacle.py", ("tests/control/test_safety_obstacle.py",
                                                               "tests/control/test_safety.py",
                                                               "tests/control/test_safety_rows.py",
                                                               "tests/control/test_ceiling.py",
                                                               "tests/control/test_fence.py",
                                                               "tests/control/test_comm_per_pair.py")),
    "potentials": ("swarmctl/control/potentials.py", ("tests/control/test_potentials.py",
                                                     "tests/control/test_position.py",
                                                     "tests/control/test_comm_per_pair.py")),
    "graph": ("swarmctl/control/graph.py", ("tests/control/test_graph.py",
                                           "tests/control/test_position.py")),
    "rejoin": ("swarmctl/control/rejoin.py", ("tests/control/test_rejoin.py",)),
    # the domain layer and the config; "domain_airspace" above is of this group
    "domain_model": ("swarmctl/domain/model.py", ("tests/domain/test_model.py",
                                                 "tests/test_config_mixed_fleet.py")),
    "domain_takeoff": ("swarmctl/domain/takeoff.py", ("tests/control/test_takeoff_plan.py",
                                                     "tests/domain/test_takeoff.py",
                                                     "tests/agent/test_join.py")),
    "domain_mission": ("swarmctl/domain/mission.py", ("tests/domain/test_mission.py",
                                                     "tests/test_config_airspace.py",
                                                     "tests/agent/test_mission_commands.py")),
    "domain_obstacles": ("swarmctl/domain/obstacles.py", ("tests/domain/test_obstacles.py",)),
    "domain_wind": ("swarmctl/domain/wind.py", ("tests/control/test_wind_disturbance.py",
                                               "tests/domain/test_wind.py")),
    "domain_actuation": ("swarmctl/domain/actuation.py", ("tests/domain/test_actuation.py",
                                                         "tests/test_config_airframe_presets.py")),
    "domain_airframe": ("swarmctl/domain/airframe.py", ("tests/domain/test_airframe.py",
                                                       "tests/control/test_wind_disturbance.py")),
    "domain_flight_law": ("swarmctl/domain/flight_law.py", ("tests/domain/test_flight_law.py",)),
    "config_models": ("swarmctl/config/models.py", CONFIG_TESTS),
    "config_loading": ("swarmctl/config/loading.py", CONFIG_TESTS),
    "config_airframe": ("swarmctl/config/airframe.py", CONFIG_TESTS),
    "config_comm": ("swarmctl/config/comm.py", CONFIG_TESTS),
    "config_disturbance": ("swarmctl/config/disturbance.py", CONFIG_TESTS),
    # control: the position law (8)-(13), (27) thrust + attitude, routes, hold, lag, shapes,
    # the autopilots' inner-loop gains, disturbances
    "position": ("swarmctl/control/position.py", ("tests/control/test_position.py",
                                                 "tests/control/test_position_law.py",
                                                 "tests/control/test_comm_per_pair.py",
                                                 "tests/control/test_reference.py")),
    "thrust": ("swarmctl/control/thrust.py", ("tests/control/test_thrust.py",)),
    "attitude": ("swarmctl/control/attitude.py", ("tests/control/test_attitude.py",)),
    "reference": ("swarmctl/control/reference.py", ("tests/control/test_reference.py",
                                                   "tests/control/test_reference_units.py",
                                                   "tests/control/test_band.py")),
    "path": ("swarmctl/control/path.py", ("tests/control/test_path.py",
                                         "tests/control/test_reference.py")),
    "hold": ("swarmctl/control/hold.py", ("tests/control/test_hold_yield.py",
                                         "tests/control/test_hold.py")),
    "lag": ("swarmctl/control/lag.py", ("tests/control/test_lag_units.py",
                                       "tests/control/test_lag.py")),
    "shapes": ("swarmctl/control/shapes.py", ("tests/control/test_shapes.py",
                                             "tests/control/test_shape_layouts.py")),
    "inner_loop": ("swarmctl/control/inner_loop.py", ("tests/control/test_inner_loop.py",)),
    "disturbance": ("swarmctl/control/disturbance.py", ("tests/control/test_wind_disturbance.py",
                                                       "tests/control/test_disturbance.py")),
    # the monitor (health math, alert state, mission, stall), the live page, the summary
    "monitor_state": ("swarmctl/monitor/state.py", ("tests/monitor/test_monitor_state.py",
                                                   "tests/monitor/test_alert_state.py")),
    "monitor_mission": ("swarmctl/monitor/mission.py", ("tests/monitor/test_mission_stall.py",
                                                       "tests/monitor/test_mission.py")),
    "monitor_stall": ("swarmctl/monitor/stall.py", ("tests/monitor/test_mission_stall.py",
                                                   "tests/monitor/test_stall.py")),
    # the MAVLink link (swarmctl/link) and the bridge's dynamics, commands and controllers
    "link_wire": ("swarmctl/link/wire.py", ("tests/link/test_wire.py",
                                           "tests/link/test_fast_frames.py",
                                           "tests/link/test_channel_bind.py")),
    "link_fastwire": ("swarmctl/link/fastwire.py", ("tests/link/test_fast_frames.py",)),
    "link_actions": ("swarmctl/link/actions.py", ("tests/link/test_actions.py",)),
    "link_vehicle": ("swarmctl/link/vehicle.py", ("tests/link/test_vehicle_unit.py",)),
    "link_channel": ("swarmctl/link/channel.py", ("tests/link/test_channel.py",
                                                 "tests/link/test_channel_bind.py",
                                                 "tests/link/test_fast_frames.py")),
    "bridge_dynamics": ("sitl_bridge/dynamics.py", ("tests/sitl_bridge/test_dynamics.py",
                                                   "tests/sitl_bridge/test_inner_loops.py")),
    "bridge_commands": ("sitl_bridge/commands.py", ("tests/sitl_bridge/test_bridge_commands.py",
                                                   "tests/sitl_bridge/test_px4_flavour.py",
                                                   "tests/sitl_bridge/test_ardupilot_flavour.py")),
    "bridge_autopilot_control": ("sitl_bridge/autopilot_control.py",
                                 ("tests/sitl_bridge/test_autopilot_control.py",
                                  "tests/sitl_bridge/test_bridge_kernels.py",
                                  "tests/sitl_bridge/test_flavour_rules.py",
                                  "tests/sitl_bridge/test_flavour_programs.py")),
    # the agent's pure modules, judged by their unit tests (no flights)
    "agent_reconfigure": ("swarmctl/agent/reconfigure.py", ("tests/agent/test_reconfigure.py",
                                                           "tests/operator/test_pure.py")),
    "agent_commands": ("swarmctl/agent/commands.py", ("tests/agent/test_agent_commands.py",
                                                     "tests/operator/test_pure.py")),
    "agent_ground": ("swarmctl/agent/ground.py", ("tests/agent/test_ground.py",)),
    "agent_join": ("swarmctl/agent/join.py", ("tests/agent/test_join.py",)),
    "agent_hover": ("swarmctl/agent/hover.py", ("tests/agent/test_hover.py",)),
    "agent_missions": ("swarmctl/agent/missions.py", ("tests/agent/test_agent_missions.py",)),
    "agent_status": ("swarmctl/agent/status.py", ("tests/agent/test_status.py",)),
    "agent_pacing": ("swarmctl/agent/pacing.py", ("tests/agent/test_pacing.py",)),
    "agent_hold_law": ("swarmctl/agent/hold_law.py", ("tests/agent/test_warmup.py",
                                                     "tests/control/test_hold.py")),
    "bridge_inner_loops": ("sitl_bridge/inner_loops.py", ("tests/sitl_bridge/test_inner_loops.py",
                                                         "tests/sitl_bridge/test_dynamics.py")),
    "agent_operator_obstacles": ("swarmctl/agent/operator_obstacles.py",
                                 ("tests/agent/test_operator_obstacles.py",
                                  "tests/operator/test_pure.py")),
}

# tests left out of a module's mutation run: each costs far more per mutant than the
# rest of the module's tests together; what it pins is pinned again by faster tests
DESELECT: dict[str, tuple[str, ...]] = {
    # N = 1000 random swarm, 26 s a mutant; the same agreement is checked at N = 80
    "summary": ("tests/report/test_summary.py::test_n1000_initial_edge_scope_agrees_with_all_pairs",),
}

# modules whose tests open Zenoh sessions: a session does not survive mutmut's fork of the
# process that ran the tests once (a session opened in the child hangs on close), so each
# mutant would time out whatever it changed; a fork server starts the workers clean
ISOLATION: dict[str, str] = {"neighbours": "forkserver"}


def _toml_list(xs) -> str:
    return "[" + ", ".join(json.dumps(str(x)) for x in xs) + "]"


def scratch_copy(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.splitlines()
    for rel in files:
        src = REPO / rel
        if not src.is_file() or rel.startswith(("mutants/", ".venv/")):
            continue
        out = dst / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, out)


def configure(copy: Path, source: str, tests: tuple[str, ...],
              deselect: tuple[str, ...] = (), isolation: str | None = None) -> None:
    """The copy's [tool.mutmut]: the project's keys, this module, these tests (less
    ``deselect``)."""
    py = copy / "pyproject.toml"
    text = py.read_text()
    base = tomllib.loads(text).get("tool", {}).get("mutmut", {})
    text = re.sub(r"(?ms)^\[tool\.mutmut\]\n.*?(?=^\[|\Z)", "", text)
    keys = {**base, "only_mutate": [source],
            "pytest_add_cli_args_test_selection": [t for t in tests if (copy / t).exists()]}
    if isolation:
        keys["process_isolation"] = isolation
    if deselect:
        keys["pytest_add_cli_args"] = [*base.get("pytest_add_cli_args", []),
                                       *(a for t in deselect for a in ("--deselect", t))]
    lines = ["[tool.mutmut]"]
    for k, v in keys.items():
        if isinstance(v, list):
            lines.append(f"{k} = {_toml_list(v)}")
        elif isinstance(v, bool):
            lines.append(f"{k} = {'true' if v else 'false'}")
        elif isinstance(v, (int, float)):
            lines.append(f"{k} = {v}")
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    py.write_text(text.rstrip() + "\n\n" + "\n".join(lines) + "\n")


NJIT_LINE = re.compile(r"(?m)^[ \t]*@numba\.njit(\(.*\))?[ \t]*\n")


def strip_kernels(copy: Path, source: str) -> bool:
    """Remove the ``@numba.njit`` decorators of ``source`` in the copy (so mutmut mutates
    the kernels); True when there were any (the tests then run with the JIT off)."""
    path = copy / source
    text = path.read_text()
    stripped, n = NJIT_LINE.subn("", text)
    if n:
        path.write_text(stripped)
    return n > 0


def parse_results(text: str) -> dict[str, str]:
    """``mutmut results --all true`` lines ``    name: status`` -> {name: status}."""
    out = {}
    for line in text.splitlines():
        m = re.match(r"\s*(\S+__mutmut_\d+): (.+)$", line)
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


def run_module(key: str, workers: int, keep: bool, show: bool = True,
               previous: dict | None = None) -> dict:
    """Mutate ``key``'s module and judge each mutant by its tests. ``previous`` (this
    module's entry of an earlier results file, same source): run only its survivors
    again (after new tests); the killed ones stay killed (tests were only added)."""
    source, tests = MODULES[key]
    tmp = Path(tempfile.mkdtemp(prefix=f"mutmut-{key}-"))
    try:
        scratch_copy(tmp)
        configure(tmp, source, tests, DESELECT.get(key, ()), ISOLATION.get(key))
        kernels = strip_kernels(tmp, source)
        # the copy, not the editable install of the checkout, must be what the tests import
        (tmp / "mutants").mkdir()      # on sys.path from the start (a missing dir is cached as such)
        env = {**os.environ, "PYTHONPATH": str(tmp / "mutants"), "NUMBA_CACHE_DIR": str(tmp / ".nb")}
        if kernels:
            env["NUMBA_DISABLE_JIT"] = "1"
        t0 = time.monotonic()
        names = sorted(previous["not_killed"]) if previous else []
        run = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(workers),
                              *names], cwd=tmp, env=env, capture_output=True, text=True)
        wall = time.monotonic() - t0
        res = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"],
                             cwd=tmp, env=env, capture_output=True, text=True)
        status = parse_results(res.stdout)
        if previous:
            if len(status) != previous["total"]:
                raise RuntimeError(f"{source} changed since the previous run: run it in full")
            status = {n: ("killed" if n not in previous["not_killed"] else st)
                      for n, st in status.items()}
        if not status or all(s == "not checked" for s in status.values()):
            raise RuntimeError(f"mutmut produced no results for {key}:\n{run.stdout[-3000:]}\n"
                               f"{run.stderr[-3000:]}")
        killed = [n for n, s in status.items() if s == "killed"]
        survived = sorted(n for n, s in status.items() if s != "killed")
        diffs = {}
        for name in (survived if show else ()):
            d = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=tmp, env=env,
                               capture_output=True, text=True).stdout
            diffs[name] = d
        return {"module": source, "tests": list(tests), "total": len(status),
                "killed": len(killed), "score": len(killed) / len(status),
                "not_killed": {n: status[n] for n in survived}, "diffs": diffs,
                "wall_s": round(wall, 1)}
    finally:
        if keep:
            print(f"  scratch copy kept: {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", choices=[[], *MODULES], default=[],
                    help="module keys (default: all)")
    ap.add_argument("-j", "--workers", type=int, default=1, help="mutmut --max-children (1)")
    ap.add_argument("--out", type=Path, default=Path("mutation-results.json"))
    ap.add_argument("--keep", action="store_true", help="keep the scratch copies")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--no-diffs", action="store_true", help="skip `mutmut show` of each survivor")
    ap.add_argument("--survivors-of", type=Path, metavar="RESULTS_JSON",
                    help="run only the mutants that survived in this earlier results file")
    a = ap.parse_args(argv)
    if a.list:
        for k, (src, tests) in MODULES.items():
            print(f"{k:16s} {src:32s} {' '.join(tests)}")
        return 0
    results = json.loads(a.out.read_text()) if a.out.exists() else {}
    earlier = json.loads(a.survivors_of.read_text()) if a.survivors_of else {}
    for key in a.modules or list(MODULES):
        r = run_module(key, a.workers, a.keep, not a.no_diffs, earlier.get(key))
        results[key] = r
        a.out.write_text(json.dumps(results, indent=1))
        print(f"{r['module']:32s} {r['killed']:4d}/{r['total']:<4d} killed  "
              f"{100 * r['score']:5.1f} %  ({r['wall_s']:.0f} s)  not killed: "
              f"{', '.join(n.split('__mutmut_')[0].rsplit('.', 1)[-1] + '_' + n.rsplit('_', 1)[1] for n in r['not_killed']) or '-'}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
