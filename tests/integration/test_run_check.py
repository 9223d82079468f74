"""`swarmctl run` with a law that cannot fly a vehicle (configs/paper.yaml: the paper's
law alone, point-mass gains) as the real CLI: it warns why and what to fly instead,
the agents still keep its floor, and `--check` turns the broken invariants (the links
it loses) into exit 1 with one line each. `swarmctl agent` and `fleet` refuse that law
(real autopilots) in one line, before anything opens."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
SWARMCTL = [sys.executable, "-m", "swarmctl.cli.main"]
# the formation engages 30 and 35 m above home; the printed law's first swing took vehicle 3
# down to 23.5 m within 4 s (and, left alone, every vehicle to the ground in 150 s): a floor
# 27 m above home is met at once
FLOOR_M = 27.0


def test_printed_law_keeps_its_floor_and_check_fails_on_the_links_it_loses(tmp_path):
    out = tmp_path / "paper"
    r = subprocess.run(SWARMCTL + ["run", "configs/paper.yaml", "--lockstep", "--duration", "20",
                                   "--check", "--set", f"mission.min_height_m={FLOOR_M:g}",
                                   "--out", str(out)],
                       capture_output=True, text=True, timeout=400, cwd=REPO)
    err = r.stderr.splitlines()
    warnings = [x for x in err if x.startswith("swarmctl run: warning: configs/paper.yaml")]
    assert any("controller.safety.mode is paper" in x for x in warnings), r.stderr
    assert any("att_kp = 2, att_kd = 3.5" in x for x in warnings), r.stderr
    assert any("configs/paper-6dof.yaml" in x for x in warnings), r.stderr
    s = json.loads((out / "summary.json").read_text())
    lowest = {v: h["min_m"] for v, h in s["height"]["lowest_above_home_m"].items()}
    assert s["height"]["floor_kept"] and min(lowest.values()) > FLOOR_M, lowest
    failed = [x for x in err if x.startswith("swarmctl run: check failed: ")]
    assert s["connectivity"]["lost_edges"], "the printed law kept its links: nothing checked"
    assert r.returncode == 1, r.stderr
    assert [x.split(": ")[2] for x in failed] == ["connectivity"], failed
    assert "Delta - eps = 49.9 m" in failed[0]
    assert "Traceback" not in r.stderr
    kinds = [json.loads(x)["kind"] for x in (out / "events.jsonl").read_text().splitlines()]
    assert kinds.count("warning") == len(warnings)          # the report's events say so too


@pytest.mark.parametrize("command", [["agent", "--vehicle", "1", "--mavlink",
                                      "udpin:127.0.0.1:14999"],
                                     ["fleet", "--vehicles", "1-3"]])
def test_agents_refuse_a_law_that_cannot_fly_a_vehicle(command, tmp_path):
    r = subprocess.run(SWARMCTL + [command[0], "--config", "configs/paper.yaml", *command[1:]],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"swarmctl: error: {command[0]}: configs/paper.yaml: refused")
    assert "controller.safety.mode is paper" in lines[0] and "configs/paper-6dof.yaml" in lines[0]
    assert "att_kp" not in lines[0]        # a real autopilot flies its own attitude loop
