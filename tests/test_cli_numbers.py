"""Every numeric option of every `swarmctl` command takes the one shared type
(``swarmctl.cli.inputs.Number``): a finite number within its bounds. NaN, +-inf, a
value below its range and 1e12 (a sim of 1e12 s once tried to allocate 3.2 PiB) are
refused by the parser with exit 2 and one line naming the option, never a traceback.
The options are found by walking the real argparse parsers (argparse keeps them in
its ``_actions``), so a numeric option added without the type fails here."""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from swarmctl.cli import inputs
from swarmctl.cli import main as swarmctl_main

REPO = Path(__file__).resolve().parents[1]
BAD = ("nan", "inf", "-inf", "-1", "1e12")
# flags and free text are not numbers; neither are options whose values are lists or
# compound (`--pair I-J=M`, `--position X,Y,Z`: inputs.vec3 / Number.check bound them)
NOT_NUMERIC = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._HelpAction,
               argparse._VersionAction, argparse._SubParsersAction)


def _parsers(parser, path=()):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def _options():
    return [(path, action) for path, p in _parsers(swarmctl_main.build_parser())
            for action in p._actions if not isinstance(action, NOT_NUMERIC)]


NUMERIC = [(path, a.option_strings[0], a.type) for path, a in _options()
           if isinstance(a.type, inputs.Number)]


def _looks_numeric(value) -> bool:
    if isinstance(value, bool) or value is None:
        return False
    try:
        float(value)
        return True
    except (TypeError, ValueError):
        return False


def test_the_walk_finds_the_numeric_options_of_every_kind_of_command():
    found = {(" ".join(p), o) for p, o, _ in NUMERIC}
    for want in [("sim", "--duration"), ("run", "--speedup"), ("run", "--max-wall"),
                 ("agent", "--vehicle"), ("agent", "--baud"), ("fleet", "--link-timeout"),
                 ("formation set", "--distance"), ("formation goto", "--at"),
                 ("obstacle add", "--radius"), ("stop", "--hold"), ("watch", "--interval"),
                 ("monitor", "--record-hz"), ("replay", "--hz"), ("status", "--timeout")]:
        assert want in found, want
    assert len(NUMERIC) >= 50


def test_no_numeric_option_skips_the_shared_type():
    """A bare type=float/int, or an untyped option with a numeric default, would escape
    the bounds (and NaN passes float())."""
    escaped = [(" ".join(p), a.option_strings or a.dest) for p, a in _options()
               if a.type in (float, int)
               or (a.type is None and _looks_numeric(a.default))]
    assert not escaped, escaped


def test_every_bound_is_finite():
    for path, opt, t in NUMERIC:
        assert -1e12 < t.lo <= t.hi < 1e12, (path, opt, t)


@pytest.mark.parametrize("path,opt,kind", NUMERIC, ids=[f"{' '.join(p)} {o}" for p, o, _ in NUMERIC])
def test_bad_numbers_are_one_line_naming_the_option(path, opt, kind, capsys):
    for bad in BAD:
        if kind.lo <= float(bad) <= kind.hi:    # -1 is a fine --heading: it must parse
            assert kind(bad) == float(bad)
            continue
        rc = swarmctl_main.main([*path, f"{opt}={bad}"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2, (path, opt, bad)
        assert len(err) == 1 and err[0].startswith("swarmctl: error: "), err
        assert f"argument {opt}" in err[0] and repr(bad) in err[0], err


def test_values_in_range_parse_at_the_edges():
    """The bounds are inclusive where they say so: hi parses, lo parses unless open."""
    for path, opt, kind in NUMERIC:
        assert kind(repr(kind.hi)) == kind.hi
        if not kind.lo_open:
            assert kind(repr(kind.lo)) == kind.lo
        else:
            with pytest.raises(argparse.ArgumentTypeError, match="out of range"):
                kind(repr(kind.lo))


def test_bounds_shared_with_the_layers_that_enforce_them():
    """The CLI's copies of bounds another layer holds: the bridge's speedup, the agents'
    blend limit, the config's simulation length."""
    from sitl_bridge import cli as bridge_cli
    from swarmctl.bus.commands import MAX_BLEND_S
    from swarmctl.config import SIM_DURATION_MAX_S
    assert inputs.MAX_SPEEDUP == bridge_cli.MAX_SPEEDUP
    assert inputs.MAX_BLEND_S == MAX_BLEND_S
    kinds = {(" ".join(p), o): t for p, o, t in NUMERIC}
    assert kinds["sim", "--duration"].hi == kinds["run", "--duration"].hi == SIM_DURATION_MAX_S


@pytest.mark.parametrize("argv", [["run", "configs/paper-6dof.yaml", "--speedup", "inf"],
                                  ["run", "configs/paper-6dof.yaml", "--speedup", "1e9"],
                                  ["sim", "configs/paper.yaml", "--duration", "inf"],
                                  ["sim", "configs/paper.yaml", "--duration", "1e12"]],
                         ids=lambda a: " ".join(a[::2]))
def test_the_reported_escapes_are_refused_by_the_real_command(argv, tmp_path):
    """As a user typed them (a traceback, an OverflowError, a 3.2 PiB allocation, a
    speedup the bridge cannot fly): exit 2, one line, nothing written."""
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", *argv, "--out", str(out)],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"swarmctl: error: {argv[0]}: argument {argv[2]}: "), lines
    assert not out.exists()


def test_numbers_inside_compound_values_keep_the_same_bounds():
    from swarmctl.cli.errors import UsageError
    with pytest.raises(UsageError, match=r"^--pair 1-2: '1e12' is out of range"):
        inputs.DISTANCE.check("1e12", "--pair 1-2")
    with pytest.raises(UsageError, match="out of range"):
        inputs.vec3("0,0,1e12", "--position")
    with pytest.raises(UsageError, match="not a finite number"):
        inputs.vec3("0,nan,1", "--position")
    with pytest.raises(UsageError, match="out of range"):
        inputs.vehicle_ids(["1,99999999999"])


@pytest.mark.parametrize("argv,dest,want", [
    (["formation", "goto", "-18,-37,0", "--swarm", "s"], "point", [-18.0, -37.0, 0.0]),
    (["formation", "goto", "--speed", "4", "-18.5,37,-2"], "point", [-18.5, 37.0, -2.0]),
    (["formation", "velocity", "-1,0,0", "--duration", "5"], "velocity", [-1.0, 0.0, 0.0]),
])
def test_a_point_that_starts_with_a_minus_is_a_value_not_an_unknown_option(argv, dest, want):
    """argparse takes a word starting with '-' for an option: `formation goto -18,-37,0`
    was refused ("unrecognized arguments") and the guide had to say `--` first. The CLI
    hands such points over as values; the point parsers read them."""
    with pytest.raises(SystemExit):
        swarmctl_main.build_parser().parse_args(argv)      # what argparse alone does
    args = swarmctl_main.build_parser().parse_args(swarmctl_main.protect_negative_points(argv))
    assert inputs.vec3(getattr(args, dest), dest) == want


def test_a_route_that_starts_with_a_minus_and_negative_plain_numbers_parse():
    argv = swarmctl_main.protect_negative_points(["formation", "route", "-1,2,3;-4,5,6",
                                                  "--start-in", "-0"])
    args = swarmctl_main.build_parser().parse_args(argv)
    assert [inputs.vec3(p, "route") for p in args.waypoints.split(";")] == [[-1, 2, 3],
                                                                            [-4, 5, 6]]
    assert argv[-1] == "-0"                 # not a point: left to argparse as it was
