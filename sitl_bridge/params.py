"""Autopilot parameter tables and the MAVLink parameter encodings.

MAVLink parameter protocol (https://mavlink.io/en/services/parameter.html):
PARAM_VALUE carries a float; integer parameters are sent either byte-wise
(the float field holds the int32's bytes: PX4,
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) or cast to float (ArduPilot,
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
INT_TYPES = (1, 2, 3, 4, 5, 6, 7, 8)


@dataclass(frozen=True)
class ParamDef:
    name: str
    default: float
    mav_type: int = MAV_PARAM_TYPE_REAL32
    min_value: float = -math.inf
    max_value: float = math.inf

    @property
    def is_int(self) -> bool:
        return self.mav_type in INT_TYPES


def encode_bytewise(value: float, mav_type: int) -> float:
    """PX4: an integer's int32 bytes reinterpreted as the float field."""
    if mav_type in INT_TYPES:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode_bytewise(raw: float, mav_type: int) -> float:
    if mav_type in INT_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", raw))[0])
    return float(raw)


def encode_c_cast(value: float, mav_type: int) -> float:
    """ArduPilot: the value cast to float."""
    return float(value)


def decode_c_cast(raw: float, mav_type: int) -> float:
    return float(round(raw)) if mav_type in INT_TYPES and math.isfinite(raw) else float(raw)


ENCODINGS = {"bytewise": (encode_bytewise, decode_bytewise),
             "c_cast": (encode_c_cast, decode_c_cast)}


class ParamStore:
    """One vehicle's parameters: ordered, typed, range-checked."""

    def __init__(self, defs: list[ParamDef], encoding: str, overrides=None):
        self._defs = {d.name: d for d in defs}
        self._order = [d.name for d in defs]
        self._values = {d.name: float(d.default) for d in defs}
        self._encode, self._decode = ENCODINGS[encoding]
        for k, v in (overrides or {}).items():
            if k not in self._defs:
                raise KeyError(f"unknown parameter {k!r} for this flavour")
            if not self.set(k, float(v)):
                raise ValueError(f"parameter {k}={v} out of range")

    def __len__(self) -> int:
        return len(self._order)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def names(self) -> list[str]:
        return list(self._order)

    def index_of(self, name: str) -> int:
        return self._order.index(name)

    def definition(self, name: str) -> ParamDef | None:
        return self._defs.get(name)

    def set(self, name: str, value: float) -> bool:
        """Set a decoded value; False (unchanged) if unknown, non-finite or out of range."""
        d = self._defs.get(name)
        if d is None or not math.isfinite(value):
            return False
        if d.is_int:
            value = float(round(value))
        if not d.min_value <= value <= d.max_value:
            return False
        self._values[name] = value
        return True

    def set_from_wire(self, name: str, raw: float, mav_type: int) -> bool:
        d = self._defs.get(name)
        if d is None:
            return False
        # the sender's declared type decides how the float field is read
        return self.set(name, self._decode(raw, mav_type if mav_type in INT_TYPES
                                           or mav_type == MAV_PARAM_TYPE_REAL32 else d.mav_type))

    def wire(self, name: str) -> tuple[str, float, int, int, int]:
        """(param_id, param_value on the wire, type, count, index) for PARAM_VALUE."""
        d = self._defs[name]
        return (name, self._encode(self._values[name], d.mav_type), d.mav_type,
                len(self._order), self._order.index(name))
