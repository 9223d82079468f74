"""The shipped mission configs still arrive: `swarmctl sim CONFIG --check` (the real CLI as
a subprocess) exits 0 for configs/ring10.yaml (10 vehicles, 1 km route with two turns, two
obstacles crossing) and configs/grid25.yaml (25 vehicles, 500 m), Theorem 1's objectives
kept, and the summary says each mission arrived: the centroid within 1 m of the goal at
the end (the check's own tolerance, the monitor's, is 10 % of the route)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["ring10", "grid25"])
def test_the_mission_arrives_and_sim_check_passes(name, tmp_path):
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", "sim",
                        str(ROOT / "configs" / f"{name}.yaml"), "--out", str(tmp_path),
                        "--no-progress", "--check"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    m = s["mission"]
    assert s["theorem1"]["all_passed"] and s["connectivity"]["lost_edges"] == []
    assert m["arrived"] is True and m["route_flown_m"] > 400.0, m
    assert m["tracking_error_final_m"] < 1.0, m
    assert m["altitude_error_max_m"] < 0.5, m           # both fly level


def test_sim_check_fails_in_one_line_when_the_mission_does_not_arrive(monkeypatch, tmp_path, capsys):
    """A unit test of `swarmctl sim --check` (swarmctl/cli/main.py), the simulation replaced
    by its summary: Theorem 1 kept, the centroid 19.2 m from the goal at the end."""
    import swarmctl.report
    import swarmctl.sim
    from swarmctl.cli import main as cli
    summary = {"case": "default", "model": "6dof", "sim_time_s": 1.0, "wall_time_s": 1.0,
               "real_time_factor": 1.0,
               "connectivity": {"lost_edges": [], "connected_throughout": True},
               "theorem1": {"all_passed": True},
               "mission": {"arrived": False, "tracking_error_final_m": 19.2,
                           "arrival_tolerance_m": 4.4}}
    monkeypatch.setattr(swarmctl.sim, "run", lambda *a, **k: None)
    monkeypatch.setattr(swarmctl.report, "write_all", lambda rec, out: summary)
    def argv(out):     # one --out per call: each run holds its own until the process ends
        return ["sim", str(ROOT / "configs" / "paper-6dof.yaml"), "--out", str(tmp_path / out)]
    assert cli.main(argv("a")) == 0                   # without --check: reported, not failed
    capsys.readouterr()
    assert cli.main(argv("b") + ["--check"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["swarmctl: check failed: the mission did not arrive: centroid 19.2 m from "
                   f"the goal at the end, tolerance 4.4 m (see {tmp_path / 'b'}/report.md)"]
    summary["mission"]["arrived"] = None         # a route still moving at the end: not judged
    assert cli.main(argv("c") + ["--check"]) == 0
