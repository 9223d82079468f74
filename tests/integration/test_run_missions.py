"""The shipped mission configs still arrive through the whole stack: `swarmctl run CONFIG
--lockstep` (the real CLI as a subprocess: bridge, one agent per vehicle, Zenoh, MAVLink)
of configs/ring10.yaml (10 vehicles) and configs/grid25.yaml (25) on a 60 m leg of their
route (the full routes are `swarmctl sim`'s, tests/scenarios/test_missions_arrive.py),
without ring10's crossing obstacles (they cross the full route's legs). Each summary says
the mission arrived: the centroid within 0.5 m of the goal, every vehicle on its altitude,
Theorem 1's objectives kept. Measured: 62 s and 67 s of wall time on a loaded 2-core
machine; final centroid errors 0.000 and 0.003 m."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.mark.parametrize("name", ["ring10", "grid25"])
def test_the_mission_arrives_through_the_whole_stack(name, tmp_path):
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", "run",
                        str(ROOT / "configs" / f"{name}.yaml"), "--lockstep", "--ports", "auto",
                        "--duration", "45", "--max-wall", "500", "--out", str(tmp_path),
                        "--set", "obstacles=[]",
                        "--set", "mission.route.waypoints_enu_m=[[60,0,30]]",
                        "--set", "mission.route.start_s=10",
                        "--set", f"swarm.name={name}run{os.getpid()}"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    m = s["mission"]
    assert s["theorem1"]["all_passed"] and s["connectivity"]["lost_edges"] == [], s["theorem1"]
    assert m["arrived"] is True and m["route_flown_m"] == pytest.approx(60.0, abs=0.5), m
    assert m["tracking_error_final_m"] < 0.5 and m["altitude_error_max_m"] < 0.5, m
