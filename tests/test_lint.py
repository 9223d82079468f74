"""The code has no unused imports or variables and no undefined names (ruff's
pyflakes rules, F): an undefined name is a NameError waiting on a rarely taken
branch, and an unused import is a dependency nobody needs."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_pyflakes_rules_hold_everywhere():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (pip install -e '.[test]' installs it)")
    out = subprocess.run([ruff, "check", "--select", "F", "--no-cache", "--output-format",
                          "concise", "swarmctl", "sitl_bridge", "bench", "tests"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
