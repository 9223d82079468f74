"""The docs speak to users: every example `swarmctl` / `sitl-bridge` command in a
fenced block of README.md and docs/*.md parses with the real argument parsers, the
configs it names exist in a fresh clone and load with its --case and --set (and an
agent's is one it would fly), and no doc names a path of the machine it was written
on. The cheap ones run as written, as real subprocesses in a scratch directory:
`keys init`, every refusal a doc shows that needs no live swarm (exit 2, exactly the
line the doc prints), and the README's first `sim` with a short --duration. The README's
account of the printed paper example (FAIL on (4b) only, `--check` exits 1) is
checked against a run."""
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_bridge import cli as bridge_cli
from swarmctl.cli import main as swarmctl_main

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
MACHINE_PATHS = re.compile(r"(?<![\w.$])(/work/|/root/|/tmp/|/opt/|/home/|\.\./shared)")
PROGRAMS = {"swarmctl": swarmctl_main.build_parser, "sitl-bridge": bridge_cli.build_parser}


def _fenced_lines(text: str):
    """(line number, line) of the commands inside ``` fences, continuations joined; in a
    block with `$ ` prompts only the prompted lines (the rest is their output)."""
    blocks, block, inside, pending, start = [], [], False, "", 0
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            if inside:
                blocks.append(block)
            inside, pending, block = not inside, "", []
            continue
        if not inside:
            continue
        if not pending:
            start = n
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        block.append((start, (pending + line).strip()))
        pending = ""
    for block in blocks:
        prompted = [(n, x[2:], block[k + 1][1] if k + 1 < len(block) else "")
                    for k, (n, x) in enumerate(block) if x.startswith("$ ")]
        yield from prompted or [(n, x, "") for n, x in block]


def doc_commands():
    """(doc:line, argv, shown) of each example command, ``shown`` the first line of output
    the doc prints for it (a `$ ` block); `a && b` chains split."""
    out = []
    for doc in DOCS:
        for n, line, shown in _fenced_lines(doc.read_text()):
            line = re.sub(r"<[^>]*>", "PLACEHOLDER", line)
            if not any(p in line for p in PROGRAMS):
                continue
            for part in line.split("&&"):
                argv = shlex.split(part, comments=True)
                if argv and argv[0] in PROGRAMS:
                    out.append((f"{doc.relative_to(REPO)}:{n}", argv, shown))
    return out


COMMANDS = doc_commands()


def test_the_docs_have_examples_to_check():
    docs = {where.split(":")[0] for where, _, _ in COMMANDS}
    assert {"README.md", "docs/operator.md", "docs/attach.md"} <= docs
    assert len(COMMANDS) >= 30


@pytest.mark.parametrize("where,argv,shown", COMMANDS, ids=[w for w, _, _ in COMMANDS])
def test_example_command_parses(where, argv, shown, capsys):
    """Every example parses, except one the doc shows refused by the parser: that one must
    be refused with exit 2 and exactly the line the doc prints."""
    parser = PROGRAMS[argv[0]]()
    try:
        args = parser.parse_args(argv[1:])
    except SystemExit as exc:
        err = capsys.readouterr().err.strip()
        if shown.startswith(f"{argv[0]}: error:"):
            assert exc.code == 2 and err.splitlines()[-1] == shown, (where, err)
            return
        pytest.fail(f"{where}: `{' '.join(argv)}` does not parse (exit {exc.code}): {err}")
    for value in vars(args).values():   # configs it names are in the repo
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, str) and v.startswith("configs/"):
                assert (REPO / v).is_file(), f"{where}: {v} is not in the repo"


def test_python_entry_points_and_bench_scripts_exist():
    """`python -m swarmctl...` modules and `python bench/...` scripts the docs name
    (fenced or inline) are in the repo."""
    import importlib.util
    missing = []
    for doc in DOCS:
        text = doc.read_text()
        for mod in re.findall(r"python3? -m ((?:swarmctl|sitl_bridge)[\w.]*)", text):
            if importlib.util.find_spec(mod) is None:
                missing.append(f"{doc.name}: python -m {mod}")
        for script in re.findall(r"python3? (bench/[\w./-]+\.py)", text):
            if not (REPO / script).is_file():
                missing.append(f"{doc.name}: {script}")
    assert not missing, missing


def test_the_extractor_catches_a_broken_example(tmp_path, capsys):
    """Negative control: a misspelled option in a fenced block fails to parse."""
    bad = "```\n$ swarmctl formation set --distanse 30 \\\n    --run-dir out/x\n```\n"
    (line,) = list(_fenced_lines(bad))
    argv = shlex.split(line[1])
    assert argv[:4] == ["swarmctl", "formation", "set", "--distanse"] and "--run-dir" in argv
    with pytest.raises(SystemExit):
        PROGRAMS["swarmctl"]().parse_args(argv[1:])


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_no_doc_names_a_machine_path(doc):
    hits = [f"{doc.name}:{n}: {line.strip()}" for n, line in
            enumerate(doc.read_text().splitlines(), 1) if MACHINE_PATHS.search(line)]
    assert not hits, "\n".join(hits)


def test_machine_path_pattern():
    for bad in ("see /work/shared/protocol-notes.md", "--out /tmp/x", "(`../shared/paper.md`)",
                "/root/.cargo/x.rs", "/opt/px4"):
        assert MACHINE_PATHS.search(bad), bad
    for fine in ("`$TMPDIR/swarmctl-$UID/`", "/dev/ttyUSB0", "`/tmp`-free", "out/run/report.md"):
        assert not MACHINE_PATHS.search(fine), fine


def test_readme_paper_example_fails_4b_only_and_check_exits_1(tmp_path, capsys):
    """The README: the printed law of configs/paper.yaml chatters at the kink of (37),
    so (4b) 'at rest' fails (max final speed as the README states) while (1)-(4a)
    hold; with the C1 shape it comes to rest; --check turns a failure into exit 1."""
    out = tmp_path / "paper"
    assert swarmctl_main.main(["sim", "configs/paper.yaml", "--out", str(out), "--check",
                               "--no-progress"]) == 1
    assert "check failed: Theorem 1 4_at_rest" in capsys.readouterr().err
    th = json.loads((out / "summary.json").read_text())["theorem1"]
    assert th["4_at_rest"] is False
    assert all(th[k] for k in ("1_no_initial_edge_lost", "2_no_pair_within_delta",
                               "3_no_obstacle_within_delta_o", "4_formation_converged"))
    stated = re.search(r"final speeds up to\s+([0-9.]+) m/s", (REPO / "README.md").read_text())
    assert stated and float(stated.group(1)) == round(th["final_speed_max_mps"], 2)
    c1 = tmp_path / "c1"
    assert swarmctl_main.main(["sim", "configs/paper.yaml", "--out", str(c1), "--check",
                               "--no-progress", "--set", "controller.potential_shape=c1"]) == 0
    assert json.loads((c1 / "summary.json").read_text())["theorem1"]["all_passed"]


@pytest.mark.parametrize("program", sorted(PROGRAMS))
def test_version_prints_the_installed_version(program, capsys):
    from importlib.metadata import version
    with pytest.raises(SystemExit) as exc:
        PROGRAMS[program]().parse_args(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"{program} {version('swarmctl')}"


SCRIPT = {"swarmctl": "swarmctl.cli.main", "sitl-bridge": "sitl_bridge.cli"}


def _run_doc_command(argv, cwd, timeout_s=120):
    """The example as a user runs it from a fresh clone (configs/ relative to cwd: the
    repo's configs are linked into the scratch directory)."""
    (cwd / "configs").exists() or (cwd / "configs").symlink_to(REPO / "configs")
    r = subprocess.run([sys.executable, "-m", SCRIPT[argv[0]], *argv[1:]], capture_output=True,
                       text=True, timeout=timeout_s, cwd=cwd)
    assert "Traceback" not in r.stderr, r.stderr
    return r


def _config_of(args):
    path = getattr(args, "config", None)
    return path if isinstance(path, str) and path.startswith("configs/") else None


@pytest.mark.parametrize("where,argv,shown", COMMANDS, ids=[w for w, _, _ in COMMANDS])
def test_example_configs_load_with_their_case_and_overrides(where, argv, shown):
    """A --set key the config does not have, or a case it does not define, fails only
    when the command runs: load them as it would; an agent or a fleet must be one the
    command flies (the refusal a doc shows aside)."""
    try:
        args = PROGRAMS[argv[0]]().parse_args(argv[1:])
    except SystemExit:
        return                                   # refused by the parser, as the doc shows
    path = _config_of(args)
    if path is None:
        return
    from swarmctl import config
    cfg = config.load(REPO / path, case=getattr(args, "case", None),
                      overrides=getattr(args, "set", None) or [])
    if argv[0] == "swarmctl" and argv[1] in ("agent", "fleet") and \
            not shown.startswith("swarmctl: error:"):
        from swarmctl.domain.flight_law import flight_law_problems
        assert flight_law_problems(cfg, simulated=False) == [], where


REFUSALS = [(w, a, s) for w, a, s in COMMANDS if s.startswith(f"{a[0]}: error:")]
# what a refusal that needs a live swarm says without one (the doc shows it with one)
NEEDS_A_SWARM = ("no readable zenoh.json", "no running `swarmctl run` found", "cannot connect to")


@pytest.mark.parametrize("where,argv,shown", REFUSALS, ids=[w for w, _, _ in REFUSALS])
def test_refusals_the_docs_show_are_the_real_commands_line(where, argv, shown, tmp_path):
    r = _run_doc_command(argv, tmp_path, timeout_s=60)
    lines = r.stderr.strip().splitlines()
    if r.returncode == 2 and lines and any(n in lines[-1] for n in NEEDS_A_SWARM):
        pytest.skip("needs a live swarm: covered by the operator tests")
    assert r.returncode == 2 and lines and lines[-1] == shown, (where, r.returncode, r.stderr)


KEYS_INIT = [(w, a, s) for w, a, s in COMMANDS if a[:3] == ["swarmctl", "keys", "init"]]


@pytest.mark.parametrize("where,argv,shown", KEYS_INIT, ids=[w for w, _, _ in KEYS_INIT])
def test_keys_init_examples_run_as_written(where, argv, shown, tmp_path):
    r = _run_doc_command(argv, tmp_path, timeout_s=60)
    assert r.returncode == 0, (where, r.stderr)
    d = tmp_path / argv[3]
    roster = json.loads((d / "swarm.json").read_text())
    assert roster["swarm"] == argv[argv.index("--swarm") + 1]
    assert (d / "ca.pem").is_file() and (d / "operator-alice.key").is_file()


def test_keys_examples_name_the_swarm_of_the_config_they_fly_with():
    """docs/security.md: the keys init before `run --keys` is of that config's swarm (the
    run refuses keys of another swarm)."""
    from swarmctl import config
    for doc in DOCS:
        block = [(n, a) for w, a, _ in COMMANDS if w.startswith(str(doc.relative_to(REPO)))
                 for n in [int(w.rsplit(":", 1)[1])]]
        for k, (n, a) in enumerate(block):
            if a[:2] == ["swarmctl", "run"] and "--keys" in a:
                init = [b for m, b in block[:k] if b[:3] == ["swarmctl", "keys", "init"]
                        and b[3] == a[a.index("--keys") + 1]]
                assert init, (doc.name, n)
                swarm = init[-1][init[-1].index("--swarm") + 1]
                assert swarm == config.load(REPO / a[2]).swarm.name, (doc.name, n, swarm)


# the README's first command (each sim example's config, case and --set load above)
# the README's first sim example (the paper, point-mass, in-process): the one a new user runs
SIMS = [(w, a, s) for w, a, s in COMMANDS
        if a[:2] == ["swarmctl", "sim"] and w.startswith("README.md:")][:1]


@pytest.mark.parametrize("where,argv,shown", SIMS, ids=[w for w, _, _ in SIMS])
def test_sim_examples_run_with_a_short_duration(where, argv, shown, tmp_path):
    """As written, 2 s of simulated time (the full runs are the scenario tests): exit 0
    and the outputs the docs describe, where they say."""
    r = _run_doc_command([*argv, "--duration", "2"], tmp_path, timeout_s=180)
    assert r.returncode == 0, (where, r.stderr)
    out = tmp_path / argv[argv.index("--out") + 1]
    for name in ("report.md", "summary.json", "timeseries.npz"):
        assert (out / name).is_file(), name
    assert f"report: {argv[argv.index('--out') + 1]}/report.md" in r.stdout


def test_the_short_runs_are_of_examples_the_docs_have():
    assert len(SIMS) == 1 and len(KEYS_INIT) >= 2
