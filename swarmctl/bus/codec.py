"""Payload codec of the neighbour bus: pure, no I/O, no clock.

What travels on the bus:

* ``VehicleState`` and ``ObstacleState`` are high-rate (tens of Hz per
  vehicle) and go as compact fixed-layout binary records, struct-packed
  little-endian behind a 4-byte header ``b"SW" | version u8 | kind u8``.
  A vehicle state is what a neighbour j needs to evaluate vehicle i's terms
  of the control law: p_i, v_i (ENU, swarm frame) and the sliding variable
  s_i of (8).
* ``VehicleStatus``, ``SwarmHealth``, ``CommandRequest`` and ``CommandReply``
  are low-rate and human-readable: UTF-8 JSON objects carrying a ``schema``
  name and a ``version``.

Every decoder validates everything and raises ``DecodeError`` whose
``reason`` is a short ``DropReason`` string; callers on the receive path
(``swarmctl.bus.filters.NeighbourTable``) catch it, count the reason and
never use the payload.  ``ReplayGuard`` adds the per-sender checks that need
memory (sequence replay, time going backwards).
"""
from __future__ import annotations

import json
import math
import re
import struct
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

MAGIC = b"SW"
VERSION = 1
KIND_VEHICLE_STATE = 1
KIND_OBSTACLE_STATE = 2

POS_LIMIT_M = 1.0e6          # |each ENU coordinate| beyond this is nonsense
VEL_LIMIT_MPS = 200.0        # multirotors do not fly at 200 m/s
SLIDING_LIMIT_MPS = 1.0e3    # s_i of (8) has velocity units
TIME_LIMIT_S = 1.0e10        # |t_s|: covers swarm time and Unix seconds
RADIUS_LIMIT_M = 1.0e4
OBSTACLE_ID_MAX_LEN = 16
JSON_MAX_BYTES = 64 * 1024

_HEADER = struct.Struct("<2sBB")
# vehicle_id u32, seq u32, t_s f64, p[3] f64, v[3] f64, s[3] f64, flags u32
_VEHICLE = struct.Struct("<2sBBIId3d3d3dI")
# id 16s (ASCII, NUL padded), seq u32, t_s f64, p[3] f64, v[3] f64, radius f64
_OBSTACLE = struct.Struct("<2sBB16sId3d3dd")
VEHICLE_STATE_SIZE = _VEHICLE.size    # 96 bytes
OBSTACLE_STATE_SIZE = _OBSTACLE.size  # 88 bytes

_ID_RE = re.compile(r"^[A-Za-z0-9_-]{1,%d}$" % OBSTACLE_ID_MAX_LEN)
_WORD_RE = re.compile(r"^[A-Za-z0-9_.:-]{0,64}$")


class DropReason:
    """Names of the reasons a received payload is dropped (counter keys)."""

    TRUNCATED = "truncated"            # shorter than its layout
    BAD_LENGTH = "bad_length"          # longer than its layout
    BAD_MAGIC = "bad_magic"
    BAD_VERSION = "bad_version"
    BAD_KIND = "bad_kind"
    NON_FINITE = "non_finite"          # NaN or inf anywhere
    OUT_OF_RANGE = "out_of_range"      # |pos|, |vel|, |s|, |t|, radius limits
    ID_MISMATCH = "id_mismatch"        # payload id != id in the key (spoofed-looking)
    BAD_KEY = "bad_key"                # key not one of ours
    TIME_BACKWARDS = "time_backwards"  # t_s < last accepted t_s of that sender
    SEQ_REPLAY = "seq_replay"          # seq <= last accepted seq of that sender
    BAD_JSON = "bad_json"
    BAD_SCHEMA = "bad_schema"
    BAD_FIELD = "bad_field"


class DecodeError(ValueError):
    """A payload that must not be used; ``reason`` is a ``DropReason`` value."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail


Vec3 = tuple[float, float, float]


def _vec3(x: Any) -> Vec3:
    a, b, c = (float(v) for v in x)
    return (a, b, c)


@dataclass(frozen=True)
class VehicleState:
    """One vehicle's broadcast state in the swarm ENU frame.

    ``sliding_s`` is s_i of (8) (velocity units); ``t_s`` is swarm/vehicle
    time of the measurement; ``seq`` increases by one per publication.
    """

    vehicle_id: int
    seq: int
    t_s: float
    position_enu_m: Vec3
    velocity_enu_mps: Vec3
    sliding_s: Vec3 = (0.0, 0.0, 0.0)
    flags: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_enu_m", _vec3(self.position_enu_m))
        object.__setattr__(self, "velocity_enu_mps", _vec3(self.velocity_enu_mps))
        object.__setattr__(self, "sliding_s", _vec3(self.sliding_s))


# Flag bits of VehicleState.flags (informative; receivers must not depend on them).
FLAG_ARMED = 1 << 0
FLAG_AIRBORNE = 1 << 1
FLAG_SATURATED = 1 << 2
FLAG_LEAVING = 1 << 3   # vehicle is landing / leaving the formation
FLAG_READY = 1 << 4     # at its formation start point (or already in formation)


@dataclass(frozen=True)
class ObstacleState:
    """A (possibly moving) spherical obstacle o_k in the swarm ENU frame."""

    obstacle_id: str
    seq: int
    t_s: float
    position_enu_m: Vec3
    velocity_enu_mps: Vec3
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_enu_m", _vec3(self.position_enu_m))
        object.__setattr__(self, "velocity_enu_mps", _vec3(self.velocity_enu_mps))
        object.__setattr__(self, "radius_m", float(self.radius_m))


def _validated(cls, **fields):
    """An instance of the frozen dataclass ``cls`` from fields a decoder has
    already unpacked as the right types and checked: skips ``__post_init__``'s
    conversions (the receive path runs this for every sample)."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


# ----------------------------------------------------------------- binary
def _check_numbers(t_s: float, p: Vec3, v: Vec3, s: Vec3 = (0.0, 0.0, 0.0)) -> None:
    if not all(math.isfinite(x) for x in (t_s, *p, *v, *s)):
        raise DecodeError(DropReason.NON_FINITE)
    if abs(t_s) > TIME_LIMIT_S:
        raise DecodeError(DropReason.OUT_OF_RANGE, "t_s")
    if any(abs(x) > POS_LIMIT_M for x in p):
        raise DecodeError(DropReason.OUT_OF_RANGE, "position")
    if any(abs(x) > VEL_LIMIT_MPS for x in v):
        raise DecodeError(DropReason.OUT_OF_RANGE, "velocity")
    if any(abs(x) > SLIDING_LIMIT_MPS for x in s):
        raise DecodeError(DropReason.OUT_OF_RANGE, "sliding")


def _check_header(data: bytes, kind: int, size: int) -> None:
    if len(data) < _HEADER.size:
        raise DecodeError(DropReason.TRUNCATED, f"{len(data)} bytes")
    magic, version, got_kind = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise DecodeError(DropReason.BAD_MAGIC)
    if version != VERSION:
        raise DecodeError(DropReason.BAD_VERSION, str(version))
    if got_kind != kind:
        raise DecodeError(DropReason.BAD_KIND, str(got_kind))
    if len(data) < size:
        raise DecodeError(DropReason.TRUNCATED, f"{len(data)} < {size}")
    if len(data) > size:
        raise DecodeError(DropReason.BAD_LENGTH, f"{len(data)} > {size}")


def encode_vehicle_state(st: VehicleState) -> bytes:
    """Pack ``st`` (96 bytes). Raises ``ValueError`` on an invalid state:
    a sender must not emit what receivers would drop."""
    if not (0 <= st.vehicle_id < 2**32 and 0 <= st.seq < 2**32 and 0 <= st.flags < 2**32):
        raise ValueError("vehicle_id, seq and flags must fit u32")
    try:
        _check_numbers(st.t_s, st.position_enu_m, st.velocity_enu_mps, st.sliding_s)
    except DecodeError as e:
        raise ValueError(f"invalid VehicleState: {e}") from None
    return _VEHICLE.pack(MAGIC, VERSION, KIND_VEHICLE_STATE, st.vehicle_id, st.seq, st.t_s,
                         *st.position_enu_m, *st.velocity_enu_mps, *st.sliding_s, st.flags)


def decode_vehicle_state(data: bytes, expected_id: int | None = None) -> VehicleState:
    """Unpack and validate; ``expected_id`` is the id the key carried."""
    data = bytes(data)
    _check_header(data, KIND_VEHICLE_STATE, _VEHICLE.size)
    f = _VEHICLE.unpack(data)
    vid, seq, t_s = f[3], f[4], f[5]
    p, v, s, flags = f[6:9], f[9:12], f[12:15], f[15]
    _check_numbers(t_s, p, v, s)
    if expected_id is not None and vid != expected_id:
        raise DecodeError(DropReason.ID_MISMATCH, f"{vid} on key of {expected_id}")
    return _validated(VehicleState, vehicle_id=vid, seq=seq, t_s=t_s, position_enu_m=p,
                      velocity_enu_mps=v, sliding_s=s, flags=flags)


def encode_obstacle_state(ob: ObstacleState) -> bytes:
    """Pack ``ob`` (88 bytes). Raises ``ValueError`` on an invalid obstacle."""
    if not _ID_RE.match(ob.obstacle_id):
        raise ValueError(f"obstacle id must match {_ID_RE.pattern}")
    if not 0 <= ob.seq < 2**32:
        raise ValueError("seq must fit u32")
    try:
        _check_numbers(ob.t_s, ob.position_enu_m, ob.velocity_enu_mps)
        _check_radius(ob.radius_m)
    except DecodeError as e:
        raise ValueError(f"invalid ObstacleState: {e}") from None
    return _OBSTACLE.pack(MAGIC, VERSION, KIND_OBSTACLE_STATE, ob.obstacle_id.encode("ascii"),
                          ob.seq, ob.t_s, *ob.position_enu_m, *ob.velocity_enu_mps, ob.radius_m)


def _check_radius(r: float) -> None:
    if not math.isfinite(r):
        raise DecodeError(DropReason.NON_FINITE, "radius")
    if not 0.0 <= r <= RADIUS_LIMIT_M:  # 0: a point obstacle, as in the paper
        raise DecodeError(DropReason.OUT_OF_RANGE, "radius")


def decode_obstacle_state(data: bytes, expected_id: str | None = None) -> ObstacleState:
    """Unpack and validate; ``expected_id`` is the id the key carried."""
    data = bytes(data)
    _check_header(data, KIND_OBSTACLE_STATE, _OBSTACLE.size)
    f = _OBSTACLE.unpack(data)
    raw_id = f[3].rstrip(b"\0")
    try:
        oid = raw_id.decode("ascii")
    except UnicodeDecodeError:
        raise DecodeError(DropReason.BAD_FIELD, "obstacle id") from None
    if not _ID_RE.match(oid):
        raise DecodeError(DropReason.BAD_FIELD, "obstacle id")
    seq, t_s, p, v, r = f[4], f[5], f[6:9], f[9:12], f[12]
    _check_numbers(t_s, p, v)
    _check_radius(r)
    if expected_id is not None and oid != expected_id:
        raise DecodeError(DropReason.ID_MISMATCH, f"{oid} on key of {expected_id}")
    return _validated(ObstacleState, obstacle_id=oid, seq=seq, t_s=t_s, position_enu_m=p,
                      velocity_enu_mps=v, radius_m=r)


# ------------------------------------------------------------ replay guard
class ReplayGuard:
    """Per-sender memory of the last accepted (seq, t_s).

    ``check(sender, seq, t_s, now_s)`` raises ``DecodeError`` with
    ``SEQ_REPLAY`` when seq <= last seq (replays and stale reordered
    packets) or ``TIME_BACKWARDS`` when t_s < last t_s, else records it.
    A sender silent for ``forget_after_s`` (receiver clock) is forgotten, so
    a restarted sender whose seq starts again at 0 is heard again.
    """

    def __init__(self, forget_after_s: float = 5.0) -> None:
        self.forget_after_s = float(forget_after_s)
        self._last: dict[Any, tuple[int, float, float]] = {}

    def check(self, sender: Any, seq: int, t_s: float, now_s: float,
              record: bool = True) -> None:
        """``record=False``: check only; :meth:`record` it once later stages accept it
        (a sample dropped as implausible must not move the sender's seq forward)."""
        last = self._last.get(sender)
        if last is not None and now_s - last[2] <= self.forget_after_s:
            if seq <= last[0]:
                raise DecodeError(DropReason.SEQ_REPLAY, f"{seq} <= {last[0]}")
            if t_s < last[1]:
                raise DecodeError(DropReason.TIME_BACKWARDS, f"{t_s} < {last[1]}")
        if record:
            self._last[sender] = (seq, t_s, now_s)

    def record(self, sender: Any, seq: int, t_s: float, now_s: float) -> None:
        self._last[sender] = (seq, t_s, now_s)

    def forget(self, sender: Any) -> None:
        self._last.pop(sender, None)


# -------------------------------------------------------------------- JSON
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
    return isinstance(x, str) and bool(_WORD_RE.match(x))


def _is_text(x: Any) -> bool:
    return isinstance(x, str) and len(x) <= 1024


def _is_dict(x: Any) -> bool:
    return isinstance(x, dict)


def _is_target(x: Any) -> bool:
    return _is_int(x) or _is_word(x)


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
    # start, waypoints, speed, start time, loop, acceleration; None: the config's reference)
    mission_origin_s: float | None = None
    route: dict | None = field(default=None, hash=False)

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
        isinstance(o, dict) and isinstance(o.get("id"), str) and bool(_ID_RE.match(o["id"]))
        and _is_opt_vec3(o.get("p_enu_m")) and o.get("p_enu_m") is not None
        and _is_opt_vec3(o.get("v_enu_mps")) and _is_num(o.get("radius_m"))
        and 0.0 <= o["radius_m"] <= RADIUS_LIMIT_M for o in x)


def _is_route(x: Any) -> bool:
    """A ``Route.spec()`` (shape and finiteness; whether it is flyable is the reader's)."""
    return x is None or (
        isinstance(x, dict) and _is_opt_vec3(x.get("start_enu_m")) and x.get("start_enu_m")
        is not None and isinstance(x.get("waypoints_enu_m"), list)
        and 1 <= len(x["waypoints_enu_m"]) <= 64
        and all(_is_opt_vec3(w) and w is not None for w in x["waypoints_enu_m"])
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
        "safety_active_fraction": lambda x: _is_num(x) and 0.0 <= x <= 1.0,
        "hover_estimate": lambda x: x is None or (_is_num(x) and 0.0 <= x <= 1.0),
        "yaw_enu_rad": _is_opt_num, "desired_m": _is_distances,
        "operator_obstacles": _is_operator_obstacles, "recent_events": _is_events,
        "link_rejected": _is_counts, "bus_dropped": _is_counts,
        "mission_origin_s": _is_opt_num, "route": _is_route})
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
