"""Finding a swarm: the endpoint files a `swarmctl run` leaves, and which swarm and
Zenoh endpoints an operator command means (``resolve``)."""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

from . import inputs
from ..bus.run_files import runtime_dir, write_endpoint_files  # noqa: F401  (re-exported)
from .errors import UsageError


# ------------------------------------------------------------------ endpoint files
def live_runs() -> list[dict]:
    """Pointers of running `swarmctl run`s (dead ones removed)."""
    out = []
    for p in sorted(runtime_dir().glob("*.json")) if runtime_dir().is_dir() else []:
        doc = _read_json(p)
        if doc.get("swarm") and _pid_alive(doc.get("pid")):
            out.append({**doc, "file": str(p)})
        elif doc.get("pid") is not None:
            p.unlink(missing_ok=True)
    return out


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
        return True
    except PermissionError:
        return True
    except (OSError, ValueError, TypeError):
        return False


def resolve(args) -> tuple[str, list[str]]:
    """(swarm name, endpoints to connect) from the arguments; UsageError if unknown.

    ``--zenoh`` wins; else ``--run-dir``'s zenoh.json; else the one running
    swarm of that name (two runs of the same name: refused, never a guess).
    """
    for ep in args.zenoh:                    # a bad endpoint is named before anything else
        inputs.zenoh_endpoint(ep)
    swarm = args.swarm
    if swarm is not None:
        _check_swarm_name(swarm, "--swarm")
    if swarm is None and args.config:
        swarm = _config(args).swarm.name
    doc = {}
    if args.run_dir:
        source = Path(args.run_dir) / "zenoh.json"
        doc = _read_json(source)
        if not doc:
            raise UsageError(f"--run-dir {args.run_dir}: no readable {source.name}: not the OUT "
                             f"directory of a running `swarmctl run` (it removes the file "
                             f"when it ends)")
        if swarm is not None and doc.get("swarm") != swarm:
            raise UsageError(f"{source} is swarm {doc.get('swarm')}, not {swarm}")
    elif not args.zenoh:
        runs = [r for r in live_runs() if swarm is None or r["swarm"] == swarm]
        if len(runs) != 1:
            what = f"swarm {swarm}" if swarm else "no --swarm given"
            if not runs:
                raise UsageError(f"{what}: no running `swarmctl run` found on this machine; give "
                                 f"--run-dir OUT, or --zenoh ENDPOINT with --swarm NAME")
            listed = ", ".join(f"{r['swarm']} (pid {r['pid']}, {r['connect'][0]})" for r in runs)
            raise UsageError(f"{what}: several runs: {listed}; give --run-dir OUT or --zenoh ENDPOINT")
        doc = runs[0]
    swarm = swarm or doc.get("swarm")
    endpoints = list(args.zenoh) or list(doc.get("connect") or [])
    if not swarm:
        raise UsageError("which swarm? give --swarm NAME or --config FILE")
    if not endpoints:
        raise UsageError(f"swarm {swarm}: no Zenoh endpoint (give --zenoh ENDPOINT)")
    _check_swarm_name(swarm, "swarm name")
    for ep in endpoints:
        inputs.zenoh_endpoint(ep, "--zenoh" if args.zenoh else "endpoint")
    return swarm, endpoints


def _run_doc(args) -> dict:
    """The run's endpoint file (``--run-dir``, else the one live run of the swarm; none
    with ``--zenoh``)."""
    if args.zenoh:
        return {}
    if args.run_dir:
        return _read_json(Path(args.run_dir) / "zenoh.json")
    runs = [r for r in live_runs() if args.swarm is None or r["swarm"] == args.swarm]
    return runs[0] if len(runs) == 1 else {}


def run_security(args) -> dict | None:
    """What the run's endpoint file says of its CA and roster (a secured run), else None."""
    sec = _run_doc(args).get("security")
    return sec if isinstance(sec, dict) else None


def run_vehicles(args) -> tuple[int, ...]:
    """The vehicle ids the run's endpoint file lists (``--run-dir``, else the one live run
    of the swarm; none with ``--zenoh``, or for a file without them)."""
    doc = _run_doc(args)
    ids = doc.get("vehicles")
    if not isinstance(ids, list):
        return ()
    return tuple(v for v in ids if isinstance(v, int) and not isinstance(v, bool) and v > 0)


def _check_swarm_name(name: str, what: str) -> None:
    """The config's rule (swarm.name), so a name the CLI takes is one a config can have."""
    from ..config import SWARM_NAME_MAX, SWARM_NAME_PATTERN
    if not re.match(SWARM_NAME_PATTERN, str(name)):
        raise UsageError(f"{what} {name!r} is not [A-Za-z0-9_-]{{1,{SWARM_NAME_MAX}}}")


def _config(args):
    """The --config scenario (loaded once per command), or None."""
    if not getattr(args, "config", None):
        return None
    cached = getattr(args, "_cfg", None)
    if cached is None:
        from .. import config
        cached = config.load(args.config)
        args._cfg = cached
    return cached


def _read_json(path: Path) -> dict:
    try:
        d = json.loads(Path(path).read_text())
        return d if isinstance(d, dict) else {}
    except (OSError, ValueError):
        return {}
