"""`swarmctl` command line: one entry, subcommands per job.

Every error a user can cause ends in one line on stderr and a non-zero exit,
never a traceback.
"""
from __future__ import annotations

import argparse
import re
import sys

from .. import __version__
from .configs import load_config
from ..config import SIM_DURATION_MAX_S, ConfigError
from .errors import OneLineParser, UsageError
from .inputs import seconds
from .outdir import claim_out_dir


def _add_scenario_args(p: argparse.ArgumentParser):
    p.add_argument("config", help="scenario YAML (see configs/)")
    p.add_argument("--case", help="a case defined in the config's `cases`")
    p.add_argument("--duration", type=seconds(SIM_DURATION_MAX_S),
                   help=f"simulated seconds, <= {SIM_DURATION_MAX_S:g} (default: the config's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set controller.k_a=0.5 (repeatable)")
    p.add_argument("--out", required=True, help="output directory")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="swarmctl", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    from . import keys; keys.register(sub)  # noqa: E702  (swarmctl keys init/add/revoke/rotate)

    sim = sub.add_parser("sim", help="deterministic in-process simulation of a scenario")
    _add_scenario_args(sim)
    sim.add_argument("--model", choices=["point-mass", "6dof"], help="vehicle model")
    sim.add_argument("--no-progress", action="store_true", help="no progress bar")
    sim.add_argument("--check", action="store_true",
                     help="exit 1 when an objective of Theorem 1 fails or the mission does not "
                          "arrive (report written anyway)")
    sim.set_defaults(func=cmd_sim)

    from . import fleet  # noqa: F401  (registers run/agent/operator commands when present)
    fleet.register(sub, _add_scenario_args)
    from . import replay; replay.register(sub)  # noqa: E702  (swarmctl replay OUT --http)
    from . import monitor; monitor.register(sub)  # noqa: E702  (swarmctl monitor)
    return parser


def cmd_sim(args) -> int:
    from .. import sim
    from ..report import write_all

    cfg = load_config(args)
    claim_out_dir(args.out, "swarmctl sim")      # held until this process ends
    rec = sim.run(cfg, model_name=args.model, duration_s=args.duration,
                  progress=not args.no_progress and sys.stderr.isatty())
    summary = write_all(rec, args.out)
    conn = summary["connectivity"]
    print(f"{summary['case']} / {summary['model']}: {summary['sim_time_s']:.1f} s simulated in "
          f"{summary['wall_time_s']:.1f} s ({summary['real_time_factor'] or 0:.1f}x real time); "
          f"lost edges: {len(conn['lost_edges'])}; connected throughout: "
          f"{conn['connected_throughout']}; report: {args.out}/report.md")
    th = summary["theorem1"]
    if args.check and not th["all_passed"]:
        failed = [k for k in ("1_no_initial_edge_lost", "2_no_pair_within_delta",
                              "3_no_obstacle_within_delta_o", "4_formation_converged", "4_at_rest")
                  if th[k] is False]
        print(f"swarmctl: check failed: Theorem 1 {', '.join(failed)} (see {args.out}/report.md)",
              file=sys.stderr)
        return 1
    mission = summary.get("mission") or {}
    if args.check and mission.get("arrived") is False:
        print(f"swarmctl: check failed: the mission did not arrive: centroid "
              f"{mission['tracking_error_final_m']:.1f} m from the goal at the end, tolerance "
              f"{mission['arrival_tolerance_m']:.1f} m (see {args.out}/report.md)", file=sys.stderr)
        return 1
    return 0


# a point or a list of them that starts with a minus (`formation goto -18,-37,0`, a route
# '-1,2,3;4,5,6'): argparse takes any such word for an option it does not know
_NEGATIVE_POINTS = re.compile(r"^-[0-9.][^,]*,")


def protect_negative_points(argv: list[str]) -> list[str]:
    """Words that are E,N,U points starting with a minus, with a leading space: argparse
    then reads them as values (every point parser strips it), where it would refuse
    them as unknown options (operators had to type `--` first)."""
    return [" " + a if _NEGATIVE_POINTS.match(a) else a for a in argv]


def main(argv=None) -> int:
    parser = build_parser()
    argv = protect_negative_points(sys.argv[1:] if argv is None else list(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:     # --help, --version (0); a refused argument, one line (2)
        return 0 if exc.code is None else int(exc.code)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, UsageError) as exc:
        print(f"swarmctl: error: {exc}", file=sys.stderr)
        return 2
    except FloatingPointError as exc:
        print(f"swarmctl: error: simulation diverged: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("swarmctl: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"swarmctl: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
