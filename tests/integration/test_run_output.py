"""What `swarmctl run` shows: on a terminal, a progress line rewritten in place (phases, then
formation time); piped, nothing but its one-line start and end. The end line names the
formation's own real-time factor apart from the whole run's wall time."""
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
RUN = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())",
       "run", "configs/paper-6dof.yaml", "--lockstep", "--duration", "5"]


@pytest.mark.skipif(shutil.which("script") is None, reason="needs script(1) for a pseudo-terminal")
def test_on_a_terminal_the_run_shows_its_progress(tmp_path):
    """The line is rewritten about twice a wall second: the 5 s of formation are flown at
    no more than 2x real time (lockstep runs ~13x free, which can fit them between two
    rewrites), so the formation's line is drawn at least four times."""
    typescript = tmp_path / "tty.txt"
    cmd = " ".join(RUN[:2] + [repr(RUN[2])] + RUN[3:] + ["--max-speedup", "2",
                                                         "--out", str(tmp_path / "out")])
    r = subprocess.run(["script", "-qec", cmd, str(typescript)], capture_output=True,
                       timeout=240, cwd=REPO)
    assert r.returncode == 0, r.stdout.decode(errors="replace")[-2000:]
    screen = [x.strip() for x in re.split(r"[\r\n]+", typescript.read_text(errors="replace"))]
    assert any(x.startswith("take-off, vehicle time") for x in screen)
    assert any(re.match(r"formation \d+\.\d / 5 s: 1=formation, 2=formation, 3=formation", x)
               for x in screen)


def test_piped_the_run_prints_only_its_start_and_end_lines(tmp_path):
    """With --check (how CI checks a flight): the paper-6dof run keeps every invariant, so
    it exits 0 with no check line."""
    r = subprocess.run(RUN + ["--out", str(tmp_path / "out"), "--check"], capture_output=True,
                       text=True, timeout=240, cwd=REPO)
    assert r.returncode == 0, r.stderr
    assert "check failed" not in r.stderr
    assert "take-off, vehicle time" not in r.stdout + r.stderr and "\r" not in r.stdout + r.stderr
    end = r.stdout.strip().splitlines()[-1]
    assert re.search(r"5\.0 s of formation at \d+\.\dx real time \(\d+\.\d s wall for the "
                     r"whole run, take-off included\)", end), end
