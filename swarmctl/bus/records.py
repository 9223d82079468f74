"""JSON records of the bus: pure, no I/O, no clock.

``VehicleStatus``, ``SwarmHealth``, ``CommandRequest`` and ``CommandReply`` are
low-rate and human-readable: UTF-8 JSON objects carrying a ``schema`` name and a
``version`` (the high-rate binary states are ``swarmctl.bus.codec``). Every decoder
validates everything and raises ``codec.DecodeError`` with a ``DropReason``.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from .codec import (JSON_MAX_BYTES, RADIUS_LIMIT_M, DecodeError, DropReason, Vec3, _ID_RE,
                    _WORD_RE, _vec3)


SCHEMA_STATUS = "swarmctl.status"
SCHEMA_HEALTH = "swarmctl.health"
SCHEMA_CMD_REQUEST = "swarmctl.cmd.request"
SCHEMA_CMD_REPLY = "swarmctl.cmd.reply"
JSON_VERSION = 1


def _plain(x: Any) -> Any:
    """``dataclasses.asdict`` for JSON: the same tree, without deep-copying every leaf
    (json.dumps copies nothing; asdict's deepcopy of each float and string was most of
    the cost of an agent's status line)."""
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    if isinstance(x, dict):
        return {_plain(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if is_dataclass(x) and not isinstance(x, type):
        return {f.name: _plain(getattr(x, f.name)) for f in fields(x)}
    return x


def _json_encode(schema: str, obj: Any) -> bytes:
    d = {"schema": schema, "version": JSON_VERSION, **_plain(obj)}
    return json.dumps(d, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _json_decode(data: bytes, schema: str) -> dict[str, Any]:
    data = bytes(data)
    if len(data) > JSON_MAX_BYTES:
        raise DecodeError(DropReason.BAD_LENGTH, f"{len(data)} bytes")

    def no_const(name: str) -> None:
        raise ValueError(name)

    try:
        d = json.loads(data.decode("utf-8"), parse_constant=no_const)
    except (UnicodeDecodeError, ValueError) as e:
        raise DecodeError(DropReason.BAD_JSON, str(e)[:80]) from None
    if not isinstance(d, dict):
        raise DecodeError(DropReason.BAD_JSON, "not an object")
    if d.pop("schema", None) != schema:
        raise DecodeError(DropReason.BAD_SCHEMA, f"expected {schema}")
    if d.pop("version", None) != JSON_VERSION:
        raise DecodeError(DropReason.BAD_VERSION)
    return d


def _build(cls: type, d: dict[str, Any], checks: dict[str, Any]) -> Any:
    """Build ``cls`` from ``d`` with per-field type checks: ``checks`` maps a
    field to a predicate; unknown fields are ignored (forward compatible)."""
    kw = {}
    for name, ok in checks.items():
        if name not in d:
            continue  # dataclass default applies, or TypeError below
        val = d[name]
        if not ok(val):
            raise DecodeError(DropReason.BAD_FIELD, name)
        kw[name] = val
    try:
        return cls(**kw)
    except (TypeError, ValueError) as e:
        raise DecodeError(DropReason.BAD_FIELD, str(e)[:80]) from None


def _is_num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _is_opt_num(x: Any) -> bool:
    return x is None or _is_num(x)


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


def _is_word(x: Any) -> bool:
    return isinstance(x, str) and bool(_WORD_RE.fullmatch(x))


def _is_text(x: Any) -> bool:
    return isinstance(x, str) and len(x) <= 1024


def _is_dict(x: Any) -> bool:
    return isinstance(x, dict)


def _is_target(x: Any) -> bool:
    return _is_int(x) or _is_word(x)


# what can set a vehicle's ceiling: the config, or its autopilot's altitude fence
CEILING_SOURCES = ("mission.max_height_m", "FENCE_ALT_MAX", "GF_MAX_VER_DIST")


@dataclass(frozen=True)
class VehicleStatus:
    """Low-rate (~1-2 Hz) status line of one vehicle's agent."""

    vehicle_id: int
    state: str                 # agent lifecycle state, e.g. "idle", "flying"
    t_s: float
    flavour: str = ""          # "px4" | "ardupilot" | "sim" ...
    mode: str = ""             # autopilot mode name
    armed: bool = False
    neighbours_heard: int = 0
    last_setpoint_age_s: float | None = None
    saturation_fraction: float = 0.0   # share of recent steps with u_i saturated
    text: str = ""
    # version-1 additions (optional; older senders omit them, older receivers ignore them)
    position_enu_m: Vec3 | None = None       # swarm ENU frame, from the autopilot's telemetry
    speed_mps: float | None = None
    link_ages_s: dict[str, float] = field(default_factory=dict, hash=False)  # heard id -> age
    obstacles_heard: int = 0
    height_above_home_m: float | None = None   # the autopilot's relative altitude
    floor_margin_m: float | None = None        # above home + mission.min_height_m (safety layer)
    ceiling_margin_m: float | None = None      # below home + max_height_m (None: no ceiling)
    # the ceiling in force above home and what set it: "mission.max_height_m" or the
    # autopilot's fence, "FENCE_ALT_MAX" / "GF_MAX_VER_DIST" (the lower wins; None: none)
    max_height_m: float | None = None
    ceiling_source: str | None = None
    altitude_band_m: list | None = None        # formation.altitude_band_m [lo, hi] above home
    # mission.fence: [E, N, radius, barrier margin] (m; None: none), and the horizontal
    # distance left to its radius
    fence_m: list | None = None
    fence_margin_m: float | None = None
    safety_active_fraction: float = 0.0        # share of steps the safety layer changed u
    # version-1 additions for observers (`swarmctl monitor`): what an agent alone knows
    hover_estimate: float | None = None        # in-flight hover throttle, 0..1
    yaw_enu_rad: float | None = None           # heading, from east counter-clockwise
    # id -> d_ij in force now where it differs from the config's (a `formation set`)
    desired_m: dict[str, float] = field(default_factory=dict, hash=False)
    # operator obstacles as this agent has them at t_s: [{"id", "p_enu_m", "v_enu_mps",
    # "radius_m"}] (centre, velocity, radius; swarm ENU)
    operator_obstacles: list = field(default_factory=list, hash=False)
    # the agent's latest events, oldest first: [{"n", "t_s", "kind", "text"}], n counting
    # from 0 per agent run (a gap in n: events an observer missed); None: not reported
    recent_events: list | None = field(default=None, hash=False)
    # what was refused so far, by reason: the autopilot link (other senders, signing) and
    # the neighbour bus (decode, replay, plausibility, range...)
    link_rejected: dict[str, int] = field(default_factory=dict, hash=False)
    bus_dropped: dict[str, int] = field(default_factory=dict, hash=False)
    # the virtual leader r(t) as this agent flies it (docs/paper-mapping.md item 24), for an
    # observer to compute the same r(t): the vehicle time at which its mission clock read 0
    # (None: not engaged yet) and the operator route in force on that clock (``Route.spec()``:
    # start, waypoints, speed, start time, loop, acceleration, the start velocity it brakes
    # from; None: the config's reference)
    mission_origin_s: float | None = None
    route: dict | None = field(default=None, hash=False)
    # the actuation the agent identified (docs/paper-mapping.md item 31): its barriers'
    # lookahead (setpoint-to-tilt lag + latency, s) and the head-on obstacle speed it
    # guarantees delta_o against (m/s); None: not flying its own setpoints yet
    lookahead_s: float | None = None
    guaranteed_obstacle_mps: float | None = None
    # the initial neighbours this vehicle has lost and is flying back to (agent/rejoin.py);
    # empty: none (or not reported)
    rejoining: list = field(default_factory=list, hash=False)
    # own states beyond the bus codec's range so far, by field: velocity / sliding clamped
    # to it and sent, t_s / position not sent (the agent flies on)
    own_state_out_of_range: dict[str, int] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        if self.position_enu_m is not None:
            object.__setattr__(self, "position_enu_m", _vec3(self.position_enu_m))


def _is_opt_vec3(x: Any) -> bool:
    return x is None or (isinstance(x, (list, tuple)) and len(x) == 3 and all(_is_num(v) for v in x))


def _is_counts(x: Any) -> bool:
    return (isinstance(x, dict) and len(x) <= 64
            and all(_is_word(k) and _is_int(v) for k, v in x.items()))


def _is_ages(x: Any) -> bool:
    return (isinstance(x, dict) and len(x) <= 1024
            and all(isinstance(k, str) and k.isdigit() and len(k) <= 10 and _is_num(v) and v >= 0
                    for k, v in x.items()))


def _is_distances(x: Any) -> bool:
    return (isinstance(x, dict) and len(x) <= 1024
            and all(isinstance(k, str) and k.isdigit() and len(k) <= 10 and _is_num(v) and v > 0
                    for k, v in x.items()))


def _is_operator_obstacles(x: Any) -> bool:
    return isinstance(x, list) and len(x) <= 64 and all(
        isinstance(o, dict) and isinstance(o.get("id"), str) and bool(_ID_RE.fullmatch(o["id"]))
        and _is_opt_vec3(o.get("p_enu_m")) and o.get("p_enu_m") is not None
        and _is_opt_vec3(o.get("v_enu_mps")) and _is_num(o.get("radius_m"))
        and 0.0 <= o["radius_m"] <= RADIUS_LIMIT_M for o in x)


def _is_route(x: Any) -> bool:
    """A ``Route.spec()`` (shape and finiteness; whether it is flyable is the reader's)."""
    return x is None or (
        isinstance(x, dict) and _is_opt_vec3(x.get("start_enu_m")) and x.get("start_enu_m")
        is not None and isinstance(x.get("waypoints_enu_m"), list)
        and len(x["waypoints_enu_m"]) <= 64
        and all(_is_opt_vec3(w) and w is not None for w in x["waypoints_enu_m"])
        and _is_opt_vec3(x.get("start_velocity_enu_mps"))
        and all(_is_num(x.get(k)) for k in ("speed_mps", "t_start_s", "accel_max_mps2"))
        and isinstance(x.get("loop"), bool))


def _is_events(x: Any) -> bool:
    return x is None or (isinstance(x, list) and len(x) <= 16 and all(
        isinstance(e, dict) and _is_int(e.get("n")) and _is_num(e.get("t_s"))
        and _is_word(e.get("kind")) and _is_text(e.get("text")) for e in x))


def encode_status(st: VehicleStatus) -> bytes:
    return _json_encode(SCHEMA_STATUS, st)


def decode_status(data: bytes, expected_id: int | None = None) -> VehicleStatus:
    d = _json_decode(data, SCHEMA_STATUS)
    st = _build(VehicleStatus, d, {
        "vehicle_id": _is_int, "state": _is_word, "t_s": _is_num, "flavour": _is_word,
        "mode": _is_word, "armed": lambda x: isinstance(x, bool),
        "neighbours_heard": _is_int, "last_setpoint_age_s": _is_opt_num,
        "saturation_fraction": lambda x: _is_num(x) and 0.0 <= x <= 1.0, "text": _is_text,
        "position_enu_m": _is_opt_vec3, "speed_mps": lambda x: x is None or (_is_num(x) and x >= 0),
        "link_ages_s": _is_ages, "obstacles_heard": _is_int,
        "height_above_home_m": _is_opt_num, "floor_margin_m": _is_opt_num,
        "ceiling_margin_m": _is_opt_num, "max_height_m": _is_opt_num,
        "ceiling_source": lambda x: x is None or x in CEILING_SOURCES,
        "altitude_band_m": lambda x: x is None or (isinstance(x, list) and len(x) == 2
                                                   and all(_is_num(v) for v in x)),
        "fence_m": lambda x: x is None or (isinstance(x, list) and len(x) == 4
                                           and all(_is_num(v) for v in x) and x[2] > 0),
        "fence_margin_m": _is_opt_num,
        "safety_active_fraction": lambda x: _is_num(x) and 0.0 <= x <= 1.0,
        "hover_estimate": lambda x: x is None or (_is_num(x) and 0.0 <= x <= 1.0),
        "yaw_enu_rad": _is_opt_num, "desired_m": _is_distances,
        "operator_obstacles": _is_operator_obstacles, "recent_events": _is_events,
        "link_rejected": _is_counts, "bus_dropped": _is_counts,
        "mission_origin_s": _is_opt_num, "route": _is_route,
        "lookahead_s": lambda x: x is None or (_is_num(x) and 0.0 <= x <= 10.0),
        "guaranteed_obstacle_mps": lambda x: x is None or (_is_num(x) and x >= 0.0),
        "rejoining": lambda x: isinstance(x, list) and len(x) <= 256 and all(map(_is_int, x)),
        "own_state_out_of_range": _is_counts})
    if expected_id is not None and st.vehicle_id != expected_id:
        raise DecodeError(DropReason.ID_MISMATCH, f"{st.vehicle_id} on key of {expected_id}")
    return st


@dataclass(frozen=True)
class SwarmHealth:
    """Swarm-level monitor line (published by whoever watches the swarm)."""

    t_s: float
    vehicles_total: int
    vehicles_ok: int
    lambda2: float | None = None             # algebraic connectivity of the graph (6)
    min_separation_m: float | None = None
    min_obstacle_separation_m: float | None = None
    connected: bool = True
    text: str = ""


def encode_health(h: SwarmHealth) -> bytes:
    return _json_encode(SCHEMA_HEALTH, h)


def decode_health(data: bytes) -> SwarmHealth:
    d = _json_decode(data, SCHEMA_HEALTH)
    return _build(SwarmHealth, d, {
        "t_s": _is_num, "vehicles_total": _is_int, "vehicles_ok": _is_int,
        "lambda2": _is_opt_num, "min_separation_m": _is_opt_num,
        "min_obstacle_separation_m": _is_opt_num,
        "connected": lambda x: isinstance(x, bool), "text": _is_text})


@dataclass(frozen=True)
class CommandRequest:
    """An operator command, sent as the payload of a Zenoh query."""

    command: str                     # e.g. "takeoff", "land", "start", "stop"
    request_id: str = ""
    args: dict[str, Any] = field(default_factory=dict, hash=False)
    sender: str = "operator"


def encode_command(req: CommandRequest) -> bytes:
    return _json_encode(SCHEMA_CMD_REQUEST, req)


def decode_command(data: bytes) -> CommandRequest:
    d = _json_decode(data, SCHEMA_CMD_REQUEST)
    return _build(CommandRequest, d, {
        "command": lambda x: _is_word(x) and len(x) > 0, "request_id": _is_word,
        "args": _is_dict, "sender": _is_word})


@dataclass(frozen=True)
class CommandReply:
    """An agent's answer to a ``CommandRequest``: accepted, or refused with a reason."""

    accepted: bool
    reason: str = ""
    command: str = ""
    request_id: str = ""
    target: int | str = ""           # replying vehicle id (or service name)
    data: dict[str, Any] = field(default_factory=dict, hash=False)


def encode_reply(rep: CommandReply) -> bytes:
    return _json_encode(SCHEMA_CMD_REPLY, rep)


def decode_reply(data: bytes) -> CommandReply:
    d = _json_decode(data, SCHEMA_CMD_REPLY)
    return _build(CommandReply, d, {
        "accepted": lambda x: isinstance(x, bool), "reason": _is_text, "command": _is_word,
        "request_id": _is_word, "target": _is_target, "data": _is_dict})
