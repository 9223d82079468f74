"""What the docs claim of a run, checked against a run: the README's comparison case (the
potential (38) of the paper) loses the number of links it says, counted by a real
`swarmctl sim` through the CLI; the operator guide's capture run lasts the 240 s its
commands are typed in (lockstep, the default, flew those 240 s of formation in 18-35 s
of wall time: real time is `--speedup 1`)."""
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "import sys; from swarmctl.cli.main import main; sys.exit(main())"]
WORDS = {"a": 1, "one": 1, "two": 2, "three": 3}


def test_the_readme_says_how_many_links_the_comparison_case_loses(tmp_path):
    line = next(x for x in (REPO / "README.md").read_text().splitlines()
                if "--case comparison" in x and x.startswith("swarmctl sim"))
    said = re.search(r"loses (\w+) links?", line)
    assert said, line
    claimed = WORDS.get(said.group(1), None) or int(said.group(1))
    argv = shlex.split(line.split("#")[0])[1:]
    argv[argv.index("--out") + 1] = str(tmp_path / "cmp")
    r = subprocess.run(CLI + argv, capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode == 0, r.stderr
    lost = json.loads((tmp_path / "cmp" / "summary.json").read_text())["connectivity"]["lost_edges"]
    assert len(lost) == claimed, (line, lost)


def test_the_operator_guides_capture_run_lasts_its_duration_in_real_time():
    text = (REPO / "docs" / "operator.md").read_text()
    head = " ".join(text.split("## ")[0].split())          # the guide's opening paragraph
    cmd = re.search(r"captured against `([^`]+)`", head)
    assert cmd, head
    argv = shlex.split(cmd.group(1))
    assert argv[:2] == ["swarmctl", "run"] and "--duration" in argv
    # the commands below are typed while it flies: it must run at real time, not lockstep
    assert "--speedup" in argv and float(argv[argv.index("--speedup") + 1]) == 1.0, argv
    finding = text.split("## Finding the swarm", 1)[1]
    assert f"$ {cmd.group(1)}" in finding          # the same run as its captured start line
