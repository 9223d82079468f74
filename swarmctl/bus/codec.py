"""Payload codec of the neighbour bus: pure, no I/O, no clock.

What travels on the bus:

* ``VehicleState`` and ``ObstacleState`` are high-rate (tens of Hz per
  vehicle) and go as compact fixed-layout binary records, struct-packed
  little-endian behind a 4-byte header ``b"SW" | version u8 | kind u8``.
  A vehicle state is what a neighbour j needs to evaluate vehicle i's terms
  of the control law: p_i, v_i (ENU, swarm frame) and the sliding variable
  s_i of (8).
* ``VehicleStatus``, ``SwarmHealth``, ``CommandRequest`` and ``CommandReply``
  are low-rate and human-readable: UTF-8 JSON objects (``swarmctl.bus.records``).

Every decoder validates everything and raises ``DecodeError`` whose
``reason`` is a short ``DropReason`` string; callers on the receive path
(``swarmctl.bus.filters.NeighbourTable``) catch it, count the reason and
never use the payload.  ``ReplayGuard`` adds the per-sender checks that need
memory (sequence replay, time going backwards).
"""
from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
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


# Flag bits of VehicleState.flags (informative: receivers must not depend on them;
# FLAG_NO_SLIDING is the exception).
FLAG_ARMED = 1 << 0
FLAG_AIRBORNE = 1 << 1
FLAG_SATURATED = 1 << 2
FLAG_LEAVING = 1 << 3   # vehicle is landing / leaving the formation
FLAG_READY = 1 << 4     # at its formation start point (or already in formation)
# s_i was beyond the codec's range and is not sent (zeros in its place): a receiver takes
# the sliding variable it computes itself (``heard_sliding``); one that ignores the flag
# reads s_i = 0, which pushes nobody
FLAG_NO_SLIDING = 1 << 5
_NO_SLIDING = (math.nan, math.nan, math.nan)


def heard_sliding(st: "VehicleState") -> Vec3:
    """The s_j of (8) a receiver uses: as sent, or NaN (its own estimate of s_j) where
    the sender could not send it (FLAG_NO_SLIDING)."""
    return _NO_SLIDING if st.flags & FLAG_NO_SLIDING else st.sliding_s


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
    px, py, pz = p
    vx, vy, vz = v
    sx, sy, sz = s
    # every sample passes here: one test for the usual case (a finite sum means no NaN or
    # inf in it), the reason of a refusal from the checks below
    if (math.isfinite(t_s + px + py + pz + vx + vy + vz + sx + sy + sz)
            and abs(t_s) <= TIME_LIMIT_S
            and max(abs(px), abs(py), abs(pz)) <= POS_LIMIT_M
            and max(abs(vx), abs(vy), abs(vz)) <= VEL_LIMIT_MPS
            and max(abs(sx), abs(sy), abs(sz)) <= SLIDING_LIMIT_MPS):
        return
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


def _clamped(x: Vec3, limit: float) -> Vec3:
    """Each component within +-limit; a NaN (no value) as 0."""
    a, b, c = (0.0 if math.isnan(v) else min(max(v, -limit), limit) for v in x)
    return (a, b, c)


def sendable_vehicle_state(st: VehicleState) -> tuple[VehicleState | None, tuple[str, ...]]:
    """``st`` as a receiver accepts it, and the fields that were out of range. A
    velocity beyond VEL_LIMIT_MPS (a measurement) is clamped to it per component (a NaN
    component sent as 0). A sliding variable beyond SLIDING_LIMIT_MPS (or not finite) is
    no value of (8) a neighbour should fly on, clamped or not: it is dropped
    (FLAG_NO_SLIDING, zeros) and each receiver uses its own estimate of it. The
    position still tells the neighbours where the vehicle is. A time or position out
    of range (or not finite) cannot be mended: ``None`` (nothing to send). The sender
    counts what it mended; this never raises."""
    try:
        _check_numbers(st.t_s, st.position_enu_m, st.velocity_enu_mps, st.sliding_s)
        return st, ()
    except DecodeError:
        pass
    if not math.isfinite(st.t_s) or abs(st.t_s) > TIME_LIMIT_S:
        return None, ("t_s",)
    if not all(math.isfinite(x) and abs(x) <= POS_LIMIT_M for x in st.position_enu_m):
        return None, ("position",)
    fixed = []
    v, s, flags = st.velocity_enu_mps, st.sliding_s, st.flags
    if not all(abs(x) <= VEL_LIMIT_MPS for x in v):      # (False for NaN too)
        v = _clamped(v, VEL_LIMIT_MPS)
        fixed.append("velocity")
    if not all(abs(x) <= SLIDING_LIMIT_MPS for x in s):
        s, flags = (0.0, 0.0, 0.0), flags | FLAG_NO_SLIDING
        fixed.append("sliding")
    return VehicleState(st.vehicle_id, st.seq, st.t_s, st.position_enu_m, v, s, flags), \
        tuple(fixed)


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
    if not _ID_RE.fullmatch(ob.obstacle_id):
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
    if not _ID_RE.fullmatch(oid):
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
