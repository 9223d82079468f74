"""Operator commands that move the formation (the virtual leader r(t) of
swarmctl/control/reference.py): ``swarmctl formation goto | route | velocity``, and
``formation stop-mission``, which ends the one in force.

Every agent builds the same r(t) from the same request (start time, waypoints, speed);
the CLI adds the centroid of the positions the vehicles report as ``from_m``, which only
a swarm whose config defines no reference uses as the start.

Nothing is sent while a member of the formation cannot fly the new r(t): on hold, landing,
landed or rejoining lost neighbours (``motion_blockers``, from the vehicles' status lines):
the others would fly it without that vehicle, and the centroid would not arrive.
"""
from __future__ import annotations

from . import inputs
from .errors import UsageError
from .inputs import vec3 as _vec3

SPEED = inputs.Number(0.0, inputs.MAX_SPEED_MPS, lo_open=True, unit="m/s")


# the phases in which a vehicle does not fly r(t), and the way back to formation
_WAY_BACK = {
    "hold": "is on hold: `swarmctl resume --vehicle {v}` first",
    "land": "is landing: once landed, `swarmctl takeoff --vehicle {v}` and wait for it to "
            "rejoin the formation first",
    "landed": "is landed: `swarmctl takeoff --vehicle {v}` and wait for it to rejoin the "
              "formation first",
}


def motion_blockers(statuses: dict) -> list[str]:
    """Why the formation cannot fly a new r(t) now, one text per vehicle (vehicle id order;
    empty: it can). ``statuses``: vehicle id -> its ``VehicleStatus``."""
    out = []
    for vid, st in sorted(statuses.items()):
        way = _WAY_BACK.get(st.state)
        if way is not None:
            out.append(f"vehicle {vid} {way.format(v=vid)}")
        elif st.rejoining:
            lost = ", ".join(map(str, sorted(st.rejoining)))
            out.append(f"vehicle {vid} is rejoining (lost vehicle {lost}): wait until it hears "
                       f"them again (`swarmctl status`)")
    return out


# the vehicles' clocks are one time base when their latest states are this close (the SITL
# bridge; autopilots on GPS time): one start vehicle time for all then
SHARED_CLOCK_S = 0.25


async def common_start(conn, targets, payload: dict) -> dict:
    """``payload`` with ``delay_s`` turned into one ``start_s`` (vehicle time) for every
    agent when their clocks are one time base (the latest states of all ``targets`` within
    SHARED_CLOCK_S): the latest vehicle time heard + the delay, so every agent switches
    r(t) at the same vehicle time (after a delay counted from each one's receipt they
    would differ by the spread of the receipts). Otherwise ``payload`` as it is."""
    from ..bus.monitor import vehicle_times
    if payload.get("delay_s") is None:
        return payload
    times = await vehicle_times(conn.session, conn.swarm, targets)
    if not targets or set(targets) - set(times):
        return payload
    if max(times.values()) - min(times.values()) > SHARED_CLOCK_S:
        return payload
    out = {k: v for k, v in payload.items() if k != "delay_s"}
    out["start_s"] = round(max(times.values()) + float(payload["delay_s"]), 3)
    return out


def _send(args, command, payload, precheck=None):
    from .send import send_command
    return send_command(args, command, payload, precheck=precheck, before_send=(
        lambda conn, targets: common_start(conn, targets, payload)))


def height_check(payload: dict, statuses, centroid_m) -> None:
    """Refuse (UsageError) a goto / route whose formation would take a vehicle to or
    below its floor or to or above its ceiling: every vehicle's height changes by the
    route's dz over the formation's centroid ``centroid_m`` (statuses: height above home
    and the floor / ceiling margins each agent reports), that puts the centroid outside
    the altitude band an agent reports, or a vehicle outside the fence it reports (each
    moves with the centroid). The agents check it too."""
    from ..agent.reconfigure import climb_range_m, height_refusal
    from ..control.band import AltitudeBand
    from ..config.models import FenceCfg
    from ..domain.airspace import band_refusal, fence_refusal
    pts = [payload["goal_m"]] if "goal_m" in payload else payload.get("waypoints_m")
    if not pts or centroid_m is None:
        return
    lo, hi = climb_range_m(centroid_m, pts)
    for st in sorted(statuses, key=lambda s: s.vehicle_id):
        h = st.height_above_home_m
        if h is None:
            continue
        floor = h - st.floor_margin_m if st.floor_margin_m is not None else float("-inf")
        top = None if st.ceiling_margin_m is None else h + st.ceiling_margin_m
        why = height_refusal(st.vehicle_id, h, lo, hi, floor, top)
        if why is None and st.altitude_band_m is not None and st.position_enu_m is not None:
            band = AltitudeBand(*(float(x) for x in st.altitude_band_m))
            why = band_refusal(band, st.position_enu_m[2] - h, pts)
        if why is None and st.fence_m is not None:
            cx, cy, radius, gap = st.fence_m
            fence = FenceCfg(centre_enu_m=(cx, cy), radius_m=radius)
            why = fence_refusal(fence, gap, st.vehicle_id, st.position_enu_m, centroid_m, pts)
        if why is not None:
            raise UsageError(f"refused: {why}")


def reference_send(args, command: str, payload: dict) -> int:
    """Send a virtual-leader command; ``from_m`` is the centroid of the positions the
    vehicles report (used only by a swarm whose config defines no reference). Refused
    before sending when it would take a vehicle out of its floor or ceiling
    (:func:`height_check`)."""
    if getattr(args, "speed", None) is not None:
        payload["speed_mps"] = args.speed
    if args.at is not None:
        payload["start_s"] = args.at
    else:
        payload["delay_s"] = args.start_in

    def precheck(known, board):
        why = motion_blockers({vid: st for vid, (st, _) in board.statuses.items()})
        if why:
            raise UsageError(f"formation {command.removeprefix('formation_')} refused (nothing "
                             f"sent): " + "; ".join(why))
        pts = [st.position_enu_m for st, _ in board.statuses.values()
               if st.position_enu_m is not None]
        if pts:
            payload["from_m"] = [sum(p[c] for p in pts) / len(pts) for c in range(3)]
        height_check(payload, [st for st, _ in board.statuses.values()], payload.get("from_m"))
    return _send(args, command, payload, precheck=precheck)


def cmd_formation_goto(args) -> int:
    return reference_send(args, "formation_goto", {"goal_m": _vec3(args.point, "goto")})


def cmd_formation_route(args) -> int:
    text = args.waypoints
    if args.file:
        try:
            with open(args.file) as fh:
                text = ";".join(line.split("#")[0].strip() for line in fh if line.split("#")[0].strip())
        except OSError as exc:
            raise UsageError(f"--file {args.file}: {exc.strerror or exc}") from None
    if not text:
        raise UsageError("formation route: give 'E,N,U;E,N,U;...' or --file")
    points = [_vec3(p, "route") for p in text.split(";") if p.strip()]
    if not points:
        raise UsageError(f"formation route {text!r}: no point E,N,U")
    return reference_send(args, "formation_route", {"waypoints_m": points, "loop": bool(args.loop)})


def cmd_formation_velocity(args) -> int:
    payload = {"velocity_mps": _vec3(args.velocity, "velocity"),
               "duration_s": args.duration}
    return reference_send(args, "formation_velocity", payload)


def cmd_formation_stop_mission(args) -> int:
    """End the mission in force: every agent brakes r(t) to rest at the same vehicle time
    and holds it there. Never blocked by a vehicle on hold or landed (it moves nothing)."""
    payload: dict = {}
    if args.at is not None:
        payload["start_s"] = args.at
    else:
        payload["delay_s"] = args.start_in
    return _send(args, "formation_stop_mission", payload)


def register(fsub, common) -> None:
    """The goto / route / velocity subcommands of ``swarmctl formation``."""
    def _ref_parser(name, help_text):
        p = fsub.add_parser(name, help=help_text)
        common(p)
        inputs.add_start_options(p)
        return p
    g = _ref_parser("goto", "move the formation's centroid to a point (virtual leader)")
    g.add_argument("point", metavar="E,N,U", help="the centroid's goal, swarm ENU metres")
    g.add_argument("--speed", type=SPEED, help="cruise speed, m/s (default 5, at most the safety "
                                               "limit)")
    g.set_defaults(func=cmd_formation_goto)
    r = _ref_parser("route", "fly the formation's centroid along waypoints")
    r.add_argument("waypoints", nargs="?", metavar="'E,N,U;E,N,U'", help="the waypoints")
    r.add_argument("--file", help="a file with one E,N,U per line instead")
    r.add_argument("--speed", type=SPEED, help="cruise speed, m/s (default 5)")
    r.add_argument("--loop", action="store_true", help="loop the waypoints")
    r.set_defaults(func=cmd_formation_route)
    vel = _ref_parser("velocity", "move the formation at a velocity for a time")
    vel.add_argument("velocity", metavar="VE,VN,VU", help="velocity, m/s")
    vel.add_argument("--duration", type=inputs.seconds(inputs.MAX_OPERATION_S), required=True,
                     help="seconds at that velocity")
    vel.set_defaults(func=cmd_formation_velocity)
    st = _ref_parser("stop-mission", "end the mission in force: the formation's reference "
                                     "brakes to rest and holds there")
    st.set_defaults(func=cmd_formation_stop_mission)
