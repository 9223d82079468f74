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
import math
import time

from . import inputs
from .discovery import _config, live_runs, resolve, runtime_dir, write_endpoint_files  # noqa: F401
from .errors import UsageError
from .send import Connection, run_one_line, security_of, send_command
from .inputs import vec3 as _vec3, vehicle_ids as _vehicle_ids

LIFECYCLE = ("arm", "takeoff", "hold", "land", "resume")


# ------------------------------------------------------------------ commands
def cmd_formation_set(args) -> int:
    given = [x for x in (args.distance, args.pair, args.shape, args.preset) if x]
    if len(given) != 1:
        raise UsageError("formation set: give exactly one of --distance, --pair, --shape, --preset")
    if (args.spacing is not None or args.heading is not None) and not args.preset:
        raise UsageError("formation set: --spacing and --heading go with --preset")
    payload: dict = {"duration_s": args.duration}     # > 0: 0 would be a step in d_ij
    if args.at is not None:
        payload["start_s"] = args.at
    else:
        payload["delay_s"] = args.start_in
    ids: set[int] = set()
    if args.preset:
        if args.spacing is None:
            raise UsageError("formation set --preset: give --spacing METRES")
        payload["preset"] = {"type": args.preset, "spacing_m": args.spacing,
                             "heading_deg": args.heading if args.heading is not None else 0.0}
    elif args.distance:
        payload["distance_m"] = args.distance
    elif args.pair:
        payload["pairs"] = _pairs(args.pair, ids)
    else:
        payload["shape"] = _shape(args.shape, ids)
    cfg = _config(args)
    if cfg is not None:
        _known_ids(ids, cfg.vehicle_ids, f"{args.config}")
    shape_ids = set(ids) if args.shape else None

    def precheck(known, board):
        _known_ids(ids, known, f"swarm {board.swarm}")
        if shape_ids is not None and set(known) - shape_ids:
            raise UsageError(f"--shape: no offset for vehicles "
                             f"{', '.join(map(str, sorted(set(known) - shape_ids)))} "
                             f"(every vehicle needs one)")
    return send_command(args, "formation_set", payload, precheck=precheck)


def _pairs(items, ids: set) -> dict:
    from ..bus.commands import CommandArgsError, pair_ids
    pairs = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq:
            raise UsageError(f"--pair {item!r}: expected I-J=METRES, e.g. 1-2=30")
        try:
            i, j = pair_ids(name)
        except CommandArgsError as exc:
            raise UsageError(f"--pair {item!r}: {exc}") from None
        key = f"{min(i, j)}-{max(i, j)}"
        if key in pairs:
            raise UsageError(f"--pair {item!r}: pair {key} given twice")
        pairs[key] = inputs.DISTANCE.check(value, f"--pair {name.strip()}")
        ids.update((i, j))
    return pairs


def _shape(items, ids: set) -> dict:
    shape = {}
    for item in items:
        k, eq, v = item.partition("=")
        if not eq or not k.strip().isdigit():
            raise UsageError(f"--shape {item!r}: expected ID=X,Y,Z, e.g. 1=0,0,0")
        if k.strip() in shape:
            raise UsageError(f"--shape {item!r}: vehicle {k.strip()} given twice")
        shape[k.strip()] = _vec3(v, f"--shape {k.strip()}")
        ids.add(int(k))
    return shape


def _known_ids(ids, known, where: str) -> None:
    unknown = sorted(set(ids) - set(known))
    if unknown:
        raise UsageError(f"vehicle {', '.join(map(str, unknown))} is not in {where} "
                         f"(vehicles {', '.join(map(str, sorted(known)))})")


def _obstacle_payload(args, action: str) -> dict:
    payload: dict = {"id": args.id}
    if args.position is not None and args.waypoints is not None:
        raise UsageError(f"obstacle {action}: give --position or --waypoints, not both")
    if args.waypoints is not None and args.velocity is not None:
        raise UsageError(f"obstacle {action}: --velocity goes with --position "
                         f"(--waypoints move at --speed)")
    if args.waypoints is None and (args.speed is not None or args.loop):
        raise UsageError(f"obstacle {action}: --speed and --loop go with --waypoints")
    if args.radius is not None:
        payload["radius_m"] = args.radius
    if args.position is not None:
        payload["position_m"] = _vec3(args.position, "--position")
    if args.velocity is not None:
        payload["velocity_mps"] = _vec3(args.velocity, "--velocity")
    if args.waypoints is not None:
        points = [_vec3(p, "--waypoints") for p in args.waypoints.split(";") if p.strip()]
        if len(points) < 2:
            raise UsageError(f"--waypoints {args.waypoints!r}: give at least 2 points "
                             f"'X,Y,Z;X,Y,Z' (one point is a --position)")
        payload["waypoints_m"] = points
        payload["speed_mps"] = args.speed if args.speed is not None else 1.0
        payload["loop"] = bool(args.loop)
    if action == "add" and "position_m" not in payload and "waypoints_m" not in payload:
        raise UsageError("obstacle add: give --position X,Y,Z or --waypoints 'X,Y,Z;X,Y,Z'")
    if action == "move" and len(payload) == 1:
        raise UsageError(f"obstacle move {args.id}: give --position, --velocity, --waypoints "
                         f"or --radius (nothing to change)")
    return payload


def obstacle_clearance(payload: dict, positions: dict, delta_o_m: float) -> tuple | None:
    """(vehicle, surface distance) of the first vehicle a new obstacle path would start
    within delta_o of, else None. ``positions``: vehicle id -> ENU position (or None)."""
    start = payload.get("position_m") or (payload.get("waypoints_m") or [None])[0]
    if start is None:
        return None
    r = float(payload.get("radius_m", 0.0))
    for vid, p in sorted(positions.items()):
        if p is None:
            continue
        gap = math.dist(start, p) - r
        if gap <= delta_o_m:
            return vid, max(gap, 0.0)
    return None


def _delta_o(args, board) -> float | None:
    cfg = _config(args)
    if cfg is not None:
        return cfg.geometry.obstacle_min_separation_m
    if board.health is not None:
        from ..monitor import health_extra
        return health_extra(board.health[0]).get("delta_o_m")
    return None


def cmd_obstacle(args) -> int:
    if args.action == "remove":
        return send_command(args, "obstacle_remove", {"id": args.id})
    payload = _obstacle_payload(args, args.action)

    def precheck(known, board):
        delta_o = _delta_o(args, board)
        if delta_o is None:
            return      # neither --config nor a health line: the agents' own checks only
        hit = obstacle_clearance(payload, {v: st.position_enu_m
                                           for v, (st, _) in board.statuses.items()}, delta_o)
        if hit is not None:
            raise UsageError(f"obstacle {args.id}: starts {hit[1]:.2f} m from vehicle {hit[0]}, "
                             f"inside delta_o = {delta_o:g} m: place it farther away")
    return send_command(args, f"obstacle_{args.action}", payload, precheck=precheck)


def cmd_lifecycle(args) -> int:
    vehicles = _vehicle_ids(args.vehicle)
    cfg = _config(args)
    if cfg is not None and vehicles:
        _known_ids(vehicles, cfg.vehicle_ids, args.config)
    return send_command(args, args.command, {}, vehicles)


def stop_level_z(positions: list, delta_m: float | None, force: bool = False) -> float | None:
    """The altitude a formation levels at before it lands (the mean reported), when landing
    straight down could bring two vehicles within delta: some pair closer than 2 delta
    horizontally (stacked), or ``force``; else None (land where they are)."""
    pts = [p for p in positions if p is not None]
    if not pts:
        return None
    z = sum(p[2] for p in pts) / len(pts)
    if force:
        return z
    if delta_m is None:
        return None
    for a in range(len(pts)):
        for b in range(a + 1, len(pts)):
            if math.hypot(pts[a][0] - pts[b][0], pts[a][1] - pts[b][1]) <= 2.0 * delta_m:
                return z
    return None


def cmd_stop(args) -> int:
    payload = {"hold_s": args.hold}

    def precheck(known, board):
        cfg = _config(args)
        delta = cfg.geometry.min_separation_m if cfg is not None else None
        if delta is None and board.health is not None:
            from ..monitor import health_extra
            delta = health_extra(board.health[0]).get("delta_m")
        z = stop_level_z([st.position_enu_m for st, _ in board.statuses.values()], delta,
                         force=args.level)
        if z is not None:
            payload["level_z_m"] = z
    return send_command(args, "stop", payload, precheck=precheck)


def cmd_status(args) -> int:
    from . import operator_view as view
    swarm, eps = resolve(args)

    async def go():
        async with Connection(swarm, eps, args.timeout, security_of(args, swarm, READERS)) as c:
            await c.discover()
            return dict(c.board.statuses)
    statuses = run_one_line(go())
    if args.json:
        for vid, (st, _) in sorted(statuses.items()):
            print(json.dumps(view.status_dict(st), separators=(",", ":")))
    else:
        view.print_status(swarm, statuses)
    return 0


def cmd_watch(args) -> int:
    from . import operator_view as view
    swarm, eps = resolve(args)
    fraction, duration, interval = args.alert_fraction, args.duration, args.interval

    async def go():
        async with Connection(swarm, eps, args.timeout, security_of(args, swarm, READERS)) as c:
            await c.discover()
            if args.once:
                t_end = time.monotonic() + min(args.timeout, 2.0)   # a health line, if one comes
                while c.board.health is None and time.monotonic() < t_end:
                    await asyncio.sleep(0.05)
                view.print_watch(swarm, c.board, fraction, as_json=args.json)
                return
            await view.live_watch(swarm, c.board, fraction, interval, duration, as_json=args.json)
    run_one_line(go())
    return 0


# ------------------------------------------------------------------ argparse
READERS = ("operator", "observer")   # status and watch only read


def _common(p) -> None:
    p.add_argument("--swarm", help="swarm name (default: from --config or the run's zenoh.json)")
    p.add_argument("--config", help="scenario YAML (for the swarm name)")
    p.add_argument("--zenoh", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to (default: what `swarmctl run` wrote)")
    p.add_argument("--run-dir", help="the OUT directory of `swarmctl run` (reads OUT/zenoh.json)")
    p.add_argument("--keys", metavar="DIR", help="key directory of a secured swarm (ca.pem, swarm.json, "
                   "your operator-NAME.pem/.key; default: the --config's bus.security)")
    p.add_argument("--identity", metavar="NAME", help="which identity of --keys, e.g. operator-alice "
                   "(default: the only operator key there)")
    p.add_argument("--timeout", type=inputs.seconds_arg, default=5.0,
                   help="seconds to find the swarm (default 5)")


def register(sub) -> None:
    form = sub.add_parser("formation", help="change the formation of a flying swarm")
    fsub = form.add_subparsers(dest="action", required=True)
    fs = fsub.add_parser("set", help="new desired distances d_ij, blended over --duration")
    _common(fs)
    fs.add_argument("--distance", type=inputs.DISTANCE, help="one d_ij for every pair, metres")
    fs.add_argument("--pair", action="append", metavar="I-J=M", help="d_ij of one pair (repeatable)")
    fs.add_argument("--shape", action="append", metavar="ID=X,Y,Z",
                    help="offset of each vehicle; d_ij are their distances (repeat for every vehicle)")
    fs.add_argument("--preset", choices=("line", "ring", "grid", "wedge"),
                    help="a shape for every vehicle (with --spacing, optional --heading)")
    fs.add_argument("--spacing", type=inputs.DISTANCE, help="--preset: slot spacing, metres")
    fs.add_argument("--heading", type=inputs.Number(-360.0, 360.0),
                    help="--preset: turn of the shape, deg counter-clockwise from east")
    fs.add_argument("--duration", type=inputs.seconds(inputs.MAX_BLEND_S), default="10",
                    help=f"blend time, s of vehicle time, <= {inputs.MAX_BLEND_S:g} (default 10)")
    inputs.add_start_options(fs)
    fs.set_defaults(func=cmd_formation_set)

    from . import formation_motion
    formation_motion.register(fsub, _common)

    obs = sub.add_parser("obstacle", help="operator obstacles the agents avoid")
    osub = obs.add_subparsers(dest="action", required=True)
    for action in ("add", "move", "remove"):
        p = osub.add_parser(action, help=f"{action} an operator obstacle")
        _common(p)
        p.add_argument("id", help="obstacle id [A-Za-z0-9_-]{1,16}")
        if action != "remove":
            p.add_argument("--position", metavar="X,Y,Z", help="centre now, swarm ENU metres")
            p.add_argument("--velocity", metavar="VX,VY,VZ", help="constant velocity, m/s")
            p.add_argument("--waypoints", metavar="'X,Y,Z;X,Y,Z'", help="path through points")
            p.add_argument("--speed", type=inputs.Number(0.0, inputs.MAX_OBSTACLE_SPEED_MPS,
                                                         lo_open=True),
                           help="speed along --waypoints, m/s (default 1)")
            p.add_argument("--loop", action="store_true", help="loop the waypoints")
            p.add_argument("--radius", type=inputs.Number(0.0, inputs.MAX_DISTANCE_M),
                           help="radius, m (default 0: a point)")
        p.set_defaults(func=cmd_obstacle)

    for name in LIFECYCLE:
        p = sub.add_parser(name, help=f"{name} the given vehicles (default: all)")
        _common(p)
        p.add_argument("--vehicle", action="append", metavar="ID", help="vehicle id (repeatable)")
        p.set_defaults(func=cmd_lifecycle)

    stop = sub.add_parser("stop", help="every vehicle holds (a 3-D formation levels first), then lands")
    _common(stop)
    stop.add_argument("--hold", type=inputs.seconds(inputs.MAX_WAIT_S, zero=True), default="2",
                      help="seconds of hold before landing (default 2)")
    stop.add_argument("--level", action="store_true",
                      help="level the formation first even if no two vehicles are stacked")
    stop.set_defaults(func=cmd_stop)

    status = sub.add_parser("status", help="one table of the vehicles' status lines")
    _common(status)
    status.add_argument("--json", action="store_true", help="one JSON object per vehicle")
    status.set_defaults(func=cmd_status)

    watch = sub.add_parser("watch", help="live view: status table + health line + alerts")
    _common(watch)
    watch.add_argument("--once", action="store_true", help="print one frame and exit")
    watch.add_argument("--duration", type=inputs.seconds(inputs.MAX_OPERATION_S),
                       help="stop after this many seconds")
    watch.add_argument("--interval", type=inputs.seconds(inputs.MAX_WAIT_S), default="0.5",
                       help="refresh period, s")
    watch.add_argument("--alert-fraction", type=inputs.ALERT_FRACTION, default="0.1",
                       help="alert when a margin is below this fraction of its bound (default 0.1)")
    watch.add_argument("--json", action="store_true", help="with --once: the frame as JSON")
    watch.set_defaults(func=cmd_watch)
