"""Operator commands: talk to a flying swarm over Zenoh.

    swarmctl formation set --distance 30 --duration 10
    swarmctl obstacle add box --position 0,-20,2 --velocity 1,0,0 --radius 2
    swarmctl hold --vehicle 2 ; swarmctl resume ; swarmctl stop
    swarmctl status ; swarmctl watch

Finding the swarm: ``--zenoh ENDPOINT`` (else ``--run-dir OUT``'s
``zenoh.json``, else the pointer a running ``swarmctl run`` leaves in
``$TMPDIR/swarmctl-$UID/`` if exactly one run of that swarm is alive); the
swarm name from ``--swarm``, ``--config`` or that file. The CLI listens for the vehicles' status lines
first (who is there), then sends the command to ``*`` (every agent) and
retries, per vehicle, those that did not answer, with the same request id
(an agent that had acted answers again without acting twice). Every reply is printed;
the exit code is 0 only when every addressed vehicle accepted.
"""
from __future__ import annotations

import asyncio
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from .errors import UsageError

LIFECYCLE = ("arm", "takeoff", "hold", "land", "resume")


# ------------------------------------------------------------------ endpoint files
def runtime_dir() -> Path:
    return Path(tempfile.gettempdir()) / f"swarmctl-{os.getuid()}"


def write_endpoint_files(swarm: str, endpoint: str, out_dir: Path | None
                         ) -> tuple[Path | None, Path | None]:
    """A per-run pointer ``$TMPDIR/swarmctl-$UID/<swarm>.<pid>.<port>.json`` and
    ``OUT/zenoh.json``; returns (pointer, out file), None for what could not be written."""
    port = endpoint.rsplit(":", 1)[-1]
    doc = json.dumps({"swarm": swarm, "connect": [endpoint], "pid": os.getpid(),
                      "out_dir": str(out_dir) if out_dir else None}) + "\n"
    written = []
    for p in (runtime_dir() / f"{swarm}.{os.getpid()}.{port}.json",
              Path(out_dir) / "zenoh.json" if out_dir else None):
        try:
            if p is None:
                raise OSError
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_suffix(".tmp")
            tmp.write_text(doc)
            tmp.replace(p)
            written.append(p)
        except OSError:
            written.append(None)
    return written[0], written[1]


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
    swarm = args.swarm
    if swarm is None and args.config:
        from .. import config
        swarm = config.load(args.config).swarm.name
    doc = {}
    if args.run_dir:
        source = Path(args.run_dir) / "zenoh.json"
        doc = _read_json(source)
        if not doc:
            raise UsageError(f"no {source}: not the OUT directory of a `swarmctl run`")
        if swarm is not None and doc.get("swarm") != swarm:
            raise UsageError(f"{source} is swarm {doc.get('swarm')}, not {swarm}")
    elif not args.zenoh:
        runs = [r for r in live_runs() if swarm is None or r["swarm"] == swarm]
        if len(runs) != 1:
            what = f"swarm {swarm}" if swarm else "which swarm?"
            if not runs:
                raise UsageError(f"{what}: no running `swarmctl run` found; give --zenoh ENDPOINT "
                                 f"or --run-dir OUT")
            listed = ", ".join(f"{r['swarm']} (pid {r['pid']}, {r['connect'][0]})" for r in runs)
            raise UsageError(f"{what}: several runs: {listed}; give --run-dir OUT or --zenoh ENDPOINT")
        doc = runs[0]
    swarm = swarm or doc.get("swarm")
    endpoints = list(args.zenoh) or list(doc.get("connect") or [])
    if not swarm:
        raise UsageError("which swarm? give --swarm NAME or --config FILE")
    if not endpoints:
        raise UsageError(f"swarm {swarm}: no Zenoh endpoint (give --zenoh ENDPOINT)")
    from ..bus.keys import _NAME_RE
    if not _NAME_RE.match(swarm):
        raise UsageError(f"swarm name {swarm!r} is not [A-Za-z0-9_-]{{1,64}}")
    for ep in endpoints:
        if "/" not in ep or not ep.split("/", 1)[1]:
            raise UsageError(f"--zenoh {ep!r}: expected e.g. tcp/127.0.0.1:7447")
    return swarm, endpoints


def _read_json(path: Path) -> dict:
    try:
        d = json.loads(Path(path).read_text())
        return d if isinstance(d, dict) else {}
    except (OSError, ValueError):
        return {}


# ------------------------------------------------------------------ Zenoh edge
class Connection:
    """Session + status board of one operator command (``async with``)."""

    def __init__(self, swarm: str, endpoints: list[str], timeout_s: float):
        self.swarm, self.endpoints, self.timeout_s = swarm, endpoints, timeout_s
        self.session = None
        self.board = None

    async def __aenter__(self) -> "Connection":
        from ..bus.monitor import StatusBoard
        from ..bus.session import SessionSpec, open_session
        try:
            self.session = await asyncio.to_thread(open_session, SessionSpec(connect=tuple(self.endpoints)))
        except Exception as exc:
            raise UsageError(f"cannot open a Zenoh session to {', '.join(self.endpoints)}: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
        self.board = StatusBoard(self.session, self.swarm)
        await self.board.__aenter__()
        return self

    async def __aexit__(self, *exc) -> None:
        if self.board is not None:
            await self.board.__aexit__(*exc)
        if self.session is not None:
            await asyncio.to_thread(self.session.close)

    async def discover(self, settle_s: float = 0.8) -> list[int]:
        """Vehicle ids heard; waits for the first status, then until no new one for settle_s."""
        t_end = time.monotonic() + self.timeout_s
        last_n, last_change = 0, time.monotonic()
        while time.monotonic() < t_end:
            n = len(self.board.statuses)
            if n != last_n:
                last_n, last_change = n, time.monotonic()
            if n and time.monotonic() - last_change >= settle_s:
                break
            await asyncio.sleep(0.05)
        if not self.board.statuses:
            raise UsageError(f"swarm {self.swarm} not reachable at {', '.join(self.endpoints)}: "
                             f"no vehicle status heard in {self.timeout_s:g} s")
        return sorted(self.board.statuses)

    async def command(self, command: str, args: dict, vehicles: list[int] | None) -> list:
        """Send to ``*`` (or each listed vehicle); retry silent ones; replies by vehicle id."""
        from ..bus.commands import new_request_id, request_command
        known = await self.discover()
        targets = known if not vehicles else vehicles
        for v in targets:
            if v not in known:
                raise UsageError(f"unknown vehicle {v}: swarm {self.swarm} has "
                                 f"{', '.join(map(str, known))}")
        replies = {}
        first = "*" if not vehicles else None
        rid = new_request_id()   # one id for the command and its resends: agents act once
        for attempt in range(3):
            missing = [v for v in targets if v not in replies]
            if not missing:
                break
            sends = [first] if (attempt == 0 and first) else missing
            outs = await asyncio.gather(*(request_command(self.session, self.swarm, t, command,
                                                          args, timeout_s=2.0, request_id=rid)
                                          for t in sends))
            for out in outs:
                for r in out.replies:
                    vid = int(r.target) if str(r.target).isdigit() else r.target
                    if vid in targets:
                        replies.setdefault(vid, r)
            if len(replies) < len(targets):
                await asyncio.sleep(0.3)
        return [(v, replies.get(v)) for v in targets]


def _run(coro):
    try:
        return asyncio.run(coro)
    except UsageError:
        raise
    except Exception as e:   # one line, never a traceback
        text = str(e).splitlines()[0] if str(e) else ""
        raise UsageError(f"{type(e).__name__}: {text}") from None


def _report(command: str, results: list) -> int:
    bad = 0
    for vid, rep in results:
        if rep is None:
            print(f"vehicle {vid}: {command}: no answer")
            bad += 1
        elif rep.accepted:
            print(f"vehicle {vid}: {command}: accepted{': ' + rep.reason if rep.reason else ''}")
        else:
            print(f"vehicle {vid}: {command}: refused: {rep.reason}")
            bad += 1
    return 0 if bad == 0 else 1


def _send(args, command: str, payload: dict, vehicles=None) -> int:
    swarm, eps = resolve(args)

    async def go():
        async with Connection(swarm, eps, args.timeout) as c:
            return await c.command(command, payload, vehicles)
    return _report(command, _run(go()))


# ------------------------------------------------------------------ parsing helpers
def _float(text: str, what: str) -> float:
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"{what}: {text!r} is not a number") from None
    if x != x or x in (float("inf"), float("-inf")):
        raise UsageError(f"{what}: {text!r} is not a finite number")
    return x


def _vec3(text: str, what: str) -> list[float]:
    parts = str(text).replace(" ", "").split(",")
    if len(parts) != 3:
        raise UsageError(f"{what}: expected x,y,z, got {text!r}")
    return [_float(p, what) for p in parts]


def _vehicle_ids(items) -> list[int] | None:
    if not items:
        return None
    out = []
    for t in items:
        for part in str(t).split(","):
            if not part.strip().isdigit():
                raise UsageError(f"--vehicle {part!r}: expected a vehicle id (integer)")
            out.append(int(part))
    return out


# ------------------------------------------------------------------ commands
def cmd_formation_set(args) -> int:
    given = [x for x in (args.distance, args.pair, args.shape) if x]
    if len(given) != 1:
        raise UsageError("formation set: give exactly one of --distance, --pair, --shape")
    payload: dict = {"duration_s": _float(args.duration, "--duration")}
    if args.at is not None:
        payload["start_s"] = _float(args.at, "--at")
    else:
        payload["delay_s"] = _float(args.start_in, "--start-in")
    if args.distance:
        payload["distance_m"] = _float(args.distance, "--distance")
    elif args.pair:
        pairs = {}
        for item in args.pair:
            if "=" not in item:
                raise UsageError(f"--pair {item!r}: expected I-J=METRES, e.g. 1-2=30")
            k, v = item.split("=", 1)
            pairs[k.strip()] = _float(v, f"--pair {k}")
        payload["pairs"] = pairs
    else:
        shape = {}
        for item in args.shape:
            if "=" not in item or not item.split("=", 1)[0].strip().isdigit():
                raise UsageError(f"--shape {item!r}: expected ID=X,Y,Z, e.g. 1=0,0,0")
            k, v = item.split("=", 1)
            shape[k.strip()] = _vec3(v, f"--shape {k}")
        payload["shape"] = shape
    return _send(args, "formation_set", payload)


def _obstacle_payload(args, need_path: bool) -> dict:
    payload: dict = {"id": args.id}
    if args.radius is not None:
        payload["radius_m"] = _float(args.radius, "--radius")
    if args.position is not None:
        payload["position_m"] = _vec3(args.position, "--position")
    if args.velocity is not None:
        payload["velocity_mps"] = _vec3(args.velocity, "--velocity")
    if args.waypoints is not None:
        payload["waypoints_m"] = [_vec3(p, "--waypoints") for p in args.waypoints.split(";") if p]
        payload["speed_mps"] = _float(args.speed if args.speed is not None else "1", "--speed")
        payload["loop"] = bool(args.loop)
    if need_path and "position_m" not in payload and "waypoints_m" not in payload:
        raise UsageError("obstacle add: give --position X,Y,Z or --waypoints 'X,Y,Z;X,Y,Z'")
    return payload


def cmd_obstacle(args) -> int:
    if args.action == "remove":
        return _send(args, "obstacle_remove", {"id": args.id})
    return _send(args, f"obstacle_{args.action}", _obstacle_payload(args, args.action == "add"))


def cmd_lifecycle(args) -> int:
    return _send(args, args.command, {}, _vehicle_ids(args.vehicle))


def cmd_stop(args) -> int:
    return _send(args, "stop", {"hold_s": _float(args.hold, "--hold")})


def cmd_status(args) -> int:
    from . import operator_view as view
    swarm, eps = resolve(args)

    async def go():
        async with Connection(swarm, eps, args.timeout) as c:
            await c.discover()
            return dict(c.board.statuses)
    statuses = _run(go())
    if args.json:
        for vid, (st, _) in sorted(statuses.items()):
            print(json.dumps(view.status_dict(st), separators=(",", ":")))
    else:
        view.print_status(swarm, statuses)
    return 0


def cmd_watch(args) -> int:
    from . import operator_view as view
    swarm, eps = resolve(args)
    fraction = _float(args.alert_fraction, "--alert-fraction")
    if not 0.0 <= fraction <= 10.0:
        raise UsageError("--alert-fraction must be in [0, 10]")
    duration = None if args.duration is None else _float(args.duration, "--duration")
    interval = _float(args.interval, "--interval")
    if not interval > 0:
        raise UsageError("--interval must be > 0")

    async def go():
        async with Connection(swarm, eps, args.timeout) as c:
            await c.discover()
            if args.once:
                t_end = time.monotonic() + min(args.timeout, 2.0)   # a health line, if one comes
                while c.board.health is None and time.monotonic() < t_end:
                    await asyncio.sleep(0.05)
                view.print_watch(swarm, c.board, fraction, as_json=args.json)
                return
            await view.live_watch(swarm, c.board, fraction, interval, duration)
    _run(go())
    return 0


# ------------------------------------------------------------------ argparse
def _one_line_errors(parser) -> None:
    """argparse prints usage + error; an operator gets one line (exit 2)."""
    def error(message):
        if message.endswith("expected one argument"):
            message += " (a value starting with '-' needs '=': --position=-35,0,2)"
        print(f"swarmctl: error: {parser.prog.split(' ', 1)[-1]}: {message}", file=sys.stderr)
        sys.exit(2)
    parser.error = error
    parse_known = parser.parse_known_args

    def parse_known_args(args=None, namespace=None):   # extras would reach the top parser
        ns, extras = parse_known(args, namespace)
        if extras:
            error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras
    parser.parse_known_args = parse_known_args


def _common(p) -> None:
    _one_line_errors(p)
    p.add_argument("--swarm", help="swarm name (default: from --config or the run's zenoh.json)")
    p.add_argument("--config", help="scenario YAML (for the swarm name)")
    p.add_argument("--zenoh", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to (default: what `swarmctl run` wrote)")
    p.add_argument("--run-dir", help="the OUT directory of `swarmctl run` (reads OUT/zenoh.json)")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to find the swarm")


def register(sub) -> None:
    form = sub.add_parser("formation", help="change the formation of a flying swarm")
    _one_line_errors(form)
    fsub = form.add_subparsers(dest="action", required=True)
    fs = fsub.add_parser("set", help="new desired distances d_ij, blended over --duration")
    _common(fs)
    fs.add_argument("--distance", help="one d_ij for every pair, metres")
    fs.add_argument("--pair", action="append", metavar="I-J=M", help="d_ij of one pair (repeatable)")
    fs.add_argument("--shape", action="append", metavar="ID=X,Y,Z",
                    help="offset of each vehicle; d_ij are their distances (repeat for every vehicle)")
    fs.add_argument("--duration", default="10", help="blend time, s of vehicle time (default 10)")
    fs.add_argument("--start-in", default="1", help="start this long after receipt (default 1 s)")
    fs.add_argument("--at", help="start at this absolute vehicle time (shared time base only)")
    fs.set_defaults(func=cmd_formation_set)

    obs = sub.add_parser("obstacle", help="operator obstacles the agents avoid")
    _one_line_errors(obs)
    osub = obs.add_subparsers(dest="action", required=True)
    for action in ("add", "move", "remove"):
        p = osub.add_parser(action, help=f"{action} an operator obstacle")
        _common(p)
        p.add_argument("id", help="obstacle id [A-Za-z0-9_-]{1,16}")
        if action != "remove":
            p.add_argument("--position", metavar="X,Y,Z", help="centre now, swarm ENU metres")
            p.add_argument("--velocity", metavar="VX,VY,VZ", help="constant velocity, m/s")
            p.add_argument("--waypoints", metavar="'X,Y,Z;X,Y,Z'", help="path through points")
            p.add_argument("--speed", help="speed along --waypoints, m/s (default 1)")
            p.add_argument("--loop", action="store_true", help="loop the waypoints")
            p.add_argument("--radius", help="radius, m (default 0: a point)")
        p.set_defaults(func=cmd_obstacle)

    for name in LIFECYCLE:
        p = sub.add_parser(name, help=f"{name} the given vehicles (default: all)")
        _common(p)
        p.add_argument("--vehicle", action="append", metavar="ID", help="vehicle id (repeatable)")
        p.set_defaults(func=cmd_lifecycle)

    stop = sub.add_parser("stop", help="every vehicle holds, then lands")
    _common(stop)
    stop.add_argument("--hold", default="2", help="seconds of hold before landing (default 2)")
    stop.set_defaults(func=cmd_stop)

    status = sub.add_parser("status", help="one table of the vehicles' status lines")
    _common(status)
    status.add_argument("--json", action="store_true", help="one JSON object per vehicle")
    status.set_defaults(func=cmd_status)

    watch = sub.add_parser("watch", help="live view: status table + health line + alerts")
    _common(watch)
    watch.add_argument("--once", action="store_true", help="print one frame and exit")
    watch.add_argument("--duration", help="stop after this many seconds")
    watch.add_argument("--interval", default="0.5", help="refresh period, s")
    watch.add_argument("--alert-fraction", default="0.1",
                       help="alert when a margin is below this fraction of its bound (default 0.1)")
    watch.add_argument("--json", action="store_true", help="with --once: the frame as JSON")
    watch.set_defaults(func=cmd_watch)
