"""Autopilot flavours: what differs between PX4 and ArduPilot Copter (pure).

A :class:`Flavour` is picked from HEARTBEAT.autopilot (MAV_AUTOPILOT_PX4 = 12,
MAV_AUTOPILOT_ARDUPILOTMEGA = 3). It knows

- the custom_mode numbers (PX4 ``px4_custom_mode.h``: main mode in byte 2,
  sub mode in byte 3 of custom_mode; ArduCopter ``mode.h`` numbers),
- how to enter the attitude-setpoint mode (PX4 OFFBOARD after a setpoint
  stream > 2 Hz for > 1 s; ArduCopter GUIDED, then arm, then NAV_TAKEOFF),
- the SET_ATTITUDE_TARGET type_mask (7: ignore the three body rates),
- the params that decide what "thrust" means, and how they are checked,
- how PARAM_VALUE encodes integers (PX4 bytewise, ArduPilot C cast),
- the force -> normalized thrust rule with the flavour's corrections.

Sources: /work/shared/protocol-notes.md; ArduPilot issues #10141, #17161,
PR #17185 (GUID_OPTIONS bit 3); AC_AttitudeControl_Multi::get_throttle_boosted
(angle boost = 1/max(cos(lean), 0.1), where the lean angle ``_thrust_angle``
is the vehicle's CURRENT one, AC_AttitudeControl::thrust_vector_rotation_angles); PX4
mavlink_receiver.cpp (thrust is raw), px4_custom_mode.h.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np

from swarmctl.link import packets

G_MPS2 = 9.80665

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12

# MAV_PARAM_TYPE -> struct code of the value inside the 4 bytes of a float.
_BYTEWISE_CODES = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}
_INT_TYPES = frozenset(_BYTEWISE_CODES)


class VehicleConfigError(RuntimeError):
    """The autopilot is configured so that our setpoints would mean something
    else than we intend (or the flavour is unknown). The message names the
    parameter and the fix."""


class UnknownFlavourError(VehicleConfigError):
    """HEARTBEAT.autopilot is neither PX4 nor ArduPilot."""


# --- parameter value encoding ---------------------------------------------

def decode_param_value(wire_value: float, param_type: int, bytewise: bool) -> float | int:
    """PARAM_VALUE.param_value -> the parameter's value.

    ``bytewise`` (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, PX4): the
    float's 4 bytes hold the integer's bytes, e.g. 1.4e-45 is int32 1.
    Otherwise (PARAM_ENCODE_C_CAST, ArduPilot) the float is the value.
    Reals are returned as float, integer types as int.
    """
    if param_type not in _INT_TYPES:
        return float(wire_value)
    if bytewise:
        raw = struct.pack("<f", float(wire_value))
        code = _BYTEWISE_CODES[param_type]
        return int(struct.unpack(code, raw[: struct.calcsize(code)])[0])
    return int(round(float(wire_value)))


def encode_param_value(value: float, param_type: int, bytewise: bool) -> float:
    """Inverse of :func:`decode_param_value`: the float to put in PARAM_SET."""
    if param_type not in _INT_TYPES:
        return float(value)
    iv = int(round(float(value)))
    if bytewise:
        code = _BYTEWISE_CODES[param_type]
        raw = struct.pack(code, iv).ljust(4, b"\x00")
        bits = int.from_bytes(raw, "little")
        if bits & 0x7F800000 == 0x7F800000 and bits & 0x003FFFFF and not bits & 0x00400000:
            # a signalling NaN: converting it to a (double) Python float quiets it, so
            # PARAM_SET would carry another integer than asked for
            raise ValueError(f"integer {iv} packed into PARAM_SET's float is a signalling "
                             f"NaN, which pymavlink's float cannot carry unchanged")
        return struct.unpack("<f", raw)[0]
    return float(iv)


# --- setpoint semantics ----------------------------------------------------

@dataclass(frozen=True)
class SetpointSemantics:
    """What a SET_ATTITUDE_TARGET thrust means on this vehicle, from its params.

    hover_thrust: normalized thrust that balances m g (param value; an
        estimate: refine it in flight). angle_boost: the autopilot multiplies
        the thrust by 1/cos(current tilt), so the link pre-multiplies by
        cos(tilt). setpoint_timeout_s: how long the last setpoint is held.
        to_set: params the check decided to change (allow_set), name -> value.
        attitude_lag_s: the equivalent first-order lag from an attitude setpoint to the
        tilt it gets, from the autopilot's attitude gains (the safety layer's prior
        before it is fitted in flight; docs/paper-mapping.md item 31).
    """
    hover_thrust: float
    angle_boost: bool = False
    setpoint_timeout_s: float | None = None
    to_set: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    attitude_lag_s: float = 0.2
    # the largest tilt the autopilot flies an attitude target at (ArduCopter ANGLE_MAX;
    # None: no limit of its own, PX4 offboard attitude)
    tilt_max_rad: float | None = None
    # the autopilot's own altitude fence, where it is enabled: its height above home (m)
    # and the parameter that set it (FENCE_ALT_MAX, GF_MAX_VER_DIST); None: no fence
    fence_ceiling_m: float | None = None
    fence_param: str | None = None


# PX4 mc_rate_control's closed rate loop adds about this to the attitude loop's 1/P
PX4_RATE_LOOP_S = 0.035
# ArduCopter tracks its shaped attitude target with rate feedforward; the angle P loop
# behind it adds about this to ATC_INPUT_TC
ARDUPILOT_TRACKING_S = 0.05


def px4_attitude_lag_s(params: dict) -> float:
    """mc_att_control: rate setpoint = MC_ROLL_P / MC_PITCH_P * attitude error, so the
    tilt closes with time constant 1/P (default 6.5: 0.15 s), behind the rate loop."""
    gains = [params.get(n) for n in ("MC_ROLL_P", "MC_PITCH_P")]
    gains = [float(g) for g in gains if g is not None and g > 0.0]
    return 1.0 / min(gains or [6.5]) + PX4_RATE_LOOP_S


def ardupilot_tilt_max_rad(params: dict) -> float | None:
    """ANGLE_MAX (centidegrees): AC_AttitudeControl limits GUIDED attitude targets to it."""
    cdeg = params.get("ANGLE_MAX")
    return None if cdeg is None or not 0.0 < cdeg <= 9000.0 else math.radians(cdeg / 100.0)


def ardupilot_attitude_lag_s(params: dict) -> float:
    """AC_AttitudeControl shapes the target with time constant ATC_INPUT_TC (default
    0.15 s) and follows it with feedforward and the angle P loop."""
    tc = params.get("ATC_INPUT_TC")
    tc = 0.15 if tc is None or not 0.0 <= tc <= 1.0 else float(tc)
    return tc + ARDUPILOT_TRACKING_S


def ardupilot_fence_ceiling_m(params: dict) -> float | None:
    """FENCE_ALT_MAX (m above home) when the altitude fence will be on in flight: AC_Fence
    enables the configured FENCE_TYPE bits with FENCE_ENABLE = 1, or from take-off / arming
    on with FENCE_AUTOENABLE 1-3; bit 0 (value 1) of FENCE_TYPE is the max-altitude fence."""
    kind, top = params.get("FENCE_TYPE"), params.get("FENCE_ALT_MAX")
    on = any(params.get(n) not in (None, 0) for n in ("FENCE_ENABLE", "FENCE_AUTOENABLE"))
    if not on or kind is None or not int(kind) & 1 or top is None:
        return None
    return float(top) if math.isfinite(top) and top > 0.0 else None


def px4_fence_ceiling_m(params: dict) -> float | None:
    """GF_MAX_VER_DIST (m from home; 0 disables it) when GF_ACTION is not 0 (none)."""
    act, top = params.get("GF_ACTION"), params.get("GF_MAX_VER_DIST")
    if act is None or int(act) == 0 or top is None:
        return None
    return float(top) if math.isfinite(top) and top > 0.0 else None


def thrust_norm_from_force(f_enu_n: np.ndarray, body_z_enu: np.ndarray, mass_kg: float,
                           sem: SetpointSemantics, g_mps2: float = G_MPS2,
                           hover_thrust: float | None = None) -> float:
    """Force (swarm ENU, newtons) -> normalized thrust for SET_ATTITUDE_TARGET.

    thrust = hover_thrust * (F . body_z) / (m g), with body_z the thrust axis
    (body +z of FLU, in ENU): the vehicle's current one from
    ATTITUDE_QUATERNION (or the commanded one before telemetry arrives). If
    the autopilot applies angle boost (ArduCopter ATC_ANGLE_BOOST=1: throttle
    times 1/max(cos(lean), 0.1), lean = the current angle of the thrust axis
    from vertical) the result is multiplied by that cosine so the boost
    yields the force we want. Clipped to [0, 1]. ``hover_thrust``: an estimate
    to use instead of the parameter's (swarmctl.agent.hover).
    """
    fx, fy, fz = (float(c) for c in f_enu_n)
    bx, by, bz = (float(c) for c in body_z_enu)
    nb = math.sqrt(bx * bx + by * by + bz * bz)
    hover = sem.hover_thrust if hover_thrust is None else hover_thrust
    t = hover * (fx * bx + fy * by + fz * bz) / nb / (mass_kg * g_mps2)
    if sem.angle_boost:
        t *= min(max(bz / nb, 0.1), 1.0)
    return min(max(t, 0.0), 1.0)


# --- flavours --------------------------------------------------------------

@dataclass(frozen=True)
class Flavour:
    """One autopilot family. Mode names are the autopilot's own spelling."""
    name: str
    autopilot_id: int
    modes: dict[str, tuple[int, int]]       # name -> (DO_SET_MODE param2, param3)
    attitude_mode: str                      # the mode SET_ATTITUDE_TARGET needs
    attitude_modes: frozenset[str]          # modes in which it is accepted
    takeoff_mode: str | None                # mode to be in before NAV_TAKEOFF
    hold_mode: str
    land_mode: str
    prestream_s: float                      # setpoint stream before attitude_mode
    param_bytewise: bool
    hover_param: str
    params: tuple[str, ...]                 # read by check_setpoint_semantics
    type_mask: int = packets.TYPEMASK_IGNORE_BODY_RATES
    # hold = hold_mode plus a position target at the current position (ArduCopter
    # GUIDED); False: hold_mode alone holds (PX4 AUTO.LOITER)
    hold_by_position_target: bool = False
    # modes in which the autopilot flies the vehicle home and lands it by itself (a return
    # the operator or a failsafe chose): an agent that finds its vehicle so leaves it be
    return_modes: frozenset[str] = frozenset()

    # modes
    def encode_mode(self, name: str) -> tuple[int, float, float]:
        """Mode name -> (HEARTBEAT custom_mode, DO_SET_MODE param2, param3)."""
        try:
            p2, p3 = self.modes[name.upper()]
        except KeyError:
            raise ValueError(f"{self.name}: unknown mode {name!r}; known: "
                             f"{', '.join(sorted(self.modes))}") from None
        return self._custom_mode(p2, p3), float(p2), float(p3)

    def _custom_mode(self, p2: int, p3: int) -> int:
        return p2

    def decode_mode(self, custom_mode: int) -> str:
        """HEARTBEAT.custom_mode -> mode name (``UNKNOWN(<n>)`` if not listed)."""
        for name, (p2, p3) in self.modes.items():
            if self._custom_mode(p2, p3) == custom_mode:
                return name
        return f"UNKNOWN({custom_mode})"

    # params
    def decode_param(self, wire_value: float, param_type: int,
                     bytewise: bool | None = None) -> float | int:
        return decode_param_value(wire_value, param_type,
                                  self.param_bytewise if bytewise is None else bytewise)

    def encode_param(self, value: float, param_type: int, bytewise: bool | None = None) -> float:
        return encode_param_value(value, param_type,
                                  self.param_bytewise if bytewise is None else bytewise)

    def takeoff_param7(self, alt_rel_m: float, home_amsl_m: float | None) -> float:
        """NAV_TAKEOFF param7 for a climb to ``alt_rel_m`` above home."""
        return float(alt_rel_m)

    def check_semantics(self, params: dict[str, float], allow_set: bool) -> SetpointSemantics:
        raise NotImplementedError


def _need(params: dict[str, float], name: str, flavour: str) -> float:
    if name not in params or params[name] is None:
        raise VehicleConfigError(
            f"{flavour}: parameter {name} could not be read; without it the meaning of "
            f"SET_ATTITUDE_TARGET thrust is unknown. Check the link/firmware and retry.")
    return params[name]


@dataclass(frozen=True)
class ArduPilotFlavour(Flavour):
    def check_semantics(self, params: dict[str, float], allow_set: bool) -> SetpointSemantics:
        """GUID_OPTIONS bit 3 (8) must be set: without it ArduCopter reads
        thrust as a climb-rate demand (0.5 = hold altitude). ATC_ANGLE_BOOST=1
        multiplies thrust by 1/cos(tilt): set it to 0 when allowed, else the
        thrust is pre-compensated. MOT_THST_HOVER is the hover thrust."""
        to_set: dict[str, float] = {}
        notes: list[str] = []
        opts = int(_need(params, "GUID_OPTIONS", self.name))
        if not opts & 8:
            if not allow_set:
                raise VehicleConfigError(
                    f"ardupilot: GUID_OPTIONS={opts} has bit 3 (value 8) clear, so ArduCopter "
                    f"treats SET_ATTITUDE_TARGET thrust as a climb-rate demand, not thrust. "
                    f"Fix: set GUID_OPTIONS={opts | 8} (param set GUID_OPTIONS {opts | 8}) or "
                    f"allow the link to set it (allow_set=True).")
            to_set["GUID_OPTIONS"] = float(opts | 8)
            notes.append(f"GUID_OPTIONS {opts} -> {opts | 8} (thrust is thrust)")
        readable = params.get("ATC_ANGLE_BOOST") is not None
        boost = int(params["ATC_ANGLE_BOOST"]) != 0 if readable else True
        if not readable:
            notes.append("ATC_ANGLE_BOOST unreadable: assuming 1 (boost pre-compensated)")
        if boost and allow_set and readable:
            to_set["ATC_ANGLE_BOOST"] = 0.0
            notes.append("ATC_ANGLE_BOOST 1 -> 0")
            boost = False
        elif boost:
            notes.append("ATC_ANGLE_BOOST=1: thrust pre-multiplied by cos(current tilt)")
        hover = float(_need(params, self.hover_param, self.name))
        if not 0.05 < hover < 0.95:
            raise VehicleConfigError(f"ardupilot: MOT_THST_HOVER={hover} is implausible "
                                     f"(expected 0.05..0.95); calibrate or set it.")
        timeout = params.get("GUID_TIMEOUT")
        if timeout is None:
            notes.append("GUID_TIMEOUT unreadable (default 3 s)")
        fence = ardupilot_fence_ceiling_m(params)
        return SetpointSemantics(hover, boost, None if timeout is None else float(timeout),
                                 to_set, tuple(notes), ardupilot_attitude_lag_s(params),
                                 ardupilot_tilt_max_rad(params), fence,
                                 None if fence is None else "FENCE_ALT_MAX")


@dataclass(frozen=True)
class PX4Flavour(Flavour):
    def _custom_mode(self, p2: int, p3: int) -> int:
        # union px4_custom_mode { uint16 reserved; uint8 main_mode; uint8 sub_mode; }
        return ((p2 & 0xFF) << 16) | ((p3 & 0xFF) << 24)

    def decode_mode(self, custom_mode: int) -> str:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        for name, (p2, p3) in self.modes.items():
            if p2 == main and (p3 == sub or (main != 4 and p3 == 0)):
                return name
        return f"UNKNOWN({custom_mode})"

    def takeoff_param7(self, alt_rel_m: float, home_amsl_m: float | None) -> float:
        """PX4 reads NAV_TAKEOFF param7 as AMSL; NaN = MIS_TAKEOFF_ALT."""
        if home_amsl_m is None:
            return float("nan")
        return float(home_amsl_m) + float(alt_rel_m)

    def check_semantics(self, params: dict[str, float], allow_set: bool) -> SetpointSemantics:
        """PX4 uses attitude-setpoint thrust raw: MPC_THR_HOVER is the hover
        thrust. COM_OF_LOSS_T / COM_OBL_RC_ACT say what a setpoint gap does."""
        hover = float(_need(params, self.hover_param, self.name))
        if not 0.05 < hover < 0.95:
            raise VehicleConfigError(f"px4: MPC_THR_HOVER={hover} is implausible "
                                     f"(expected 0.05..0.95).")
        notes = []
        loss = params.get("COM_OF_LOSS_T")
        if loss is None:
            notes.append("COM_OF_LOSS_T unreadable (default 1.0 s)")
        act = params.get("COM_OBL_RC_ACT")
        if act is not None:
            notes.append(f"offboard loss action COM_OBL_RC_ACT={int(act)}")
        fence = px4_fence_ceiling_m(params)
        return SetpointSemantics(hover, False, None if loss is None else float(loss), {},
                                 tuple(notes), px4_attitude_lag_s(params), None, fence,
                                 None if fence is None else "GF_MAX_VER_DIST")


_COPTER_MODES = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
    "RTL": 6, "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14,
    "AUTOTUNE": 15, "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "GUIDED_NOGPS": 20,
    "SMART_RTL": 21,
}

ARDUPILOT = ArduPilotFlavour(
    name="ardupilot", autopilot_id=MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={k: (v, 0) for k, v in _COPTER_MODES.items()},
    attitude_mode="GUIDED", attitude_modes=frozenset({"GUIDED", "GUIDED_NOGPS"}),
    # hold: GUIDED + position target, not LOITER (climb rate from the RC throttle
    # stick: with no pilot it descends, lands and disarms); see FlightActions.hold
    takeoff_mode="GUIDED", hold_mode="GUIDED", hold_by_position_target=True,
    land_mode="LAND", prestream_s=0.0, return_modes=frozenset({"RTL", "SMART_RTL"}),
    param_bytewise=False, hover_param="MOT_THST_HOVER",
    params=("GUID_OPTIONS", "ATC_ANGLE_BOOST", "MOT_THST_HOVER", "GUID_TIMEOUT", "ATC_INPUT_TC",
            "ANGLE_MAX", "FENCE_ENABLE", "FENCE_AUTOENABLE", "FENCE_TYPE", "FENCE_ALT_MAX"),
)

PX4 = PX4Flavour(
    name="px4", autopilot_id=MAV_AUTOPILOT_PX4,
    modes={"MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0),
           "AUTO.READY": (4, 1), "AUTO.TAKEOFF": (4, 2), "AUTO.LOITER": (4, 3),
           "AUTO.MISSION": (4, 4), "AUTO.RTL": (4, 5), "AUTO.LAND": (4, 6),
           "ACRO": (5, 0), "OFFBOARD": (6, 0), "STABILIZED": (7, 0)},
    attitude_mode="OFFBOARD", attitude_modes=frozenset({"OFFBOARD"}),
    takeoff_mode=None, hold_mode="AUTO.LOITER", land_mode="AUTO.LAND", prestream_s=1.5,
    return_modes=frozenset({"AUTO.RTL"}),
    param_bytewise=True, hover_param="MPC_THR_HOVER",
    params=("MPC_THR_HOVER", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MC_ROLL_P", "MC_PITCH_P",
            "GF_ACTION", "GF_MAX_VER_DIST"),
)

FLAVOURS: dict[str, Flavour] = {"px4": PX4, "ardupilot": ARDUPILOT}
_BY_AUTOPILOT = {f.autopilot_id: f for f in FLAVOURS.values()}


def flavour_for_autopilot(autopilot_id: int) -> Flavour:
    """HEARTBEAT.autopilot -> Flavour, or :class:`UnknownFlavourError`."""
    try:
        return _BY_AUTOPILOT[int(autopilot_id)]
    except KeyError:
        raise UnknownFlavourError(
            f"HEARTBEAT.autopilot={autopilot_id} is not supported (PX4=12, "
            f"ARDUPILOTMEGA=3)") from None


def get_flavour(name: str) -> Flavour:
    try:
        return FLAVOURS[name.lower()]
    except KeyError:
        raise UnknownFlavourError(f"unknown flavour {name!r}; known: {sorted(FLAVOURS)}") from None


def tilt_rad(body_z_enu: np.ndarray) -> float:
    """Angle between a thrust axis (ENU) and the vertical."""
    bz = np.asarray(body_z_enu, dtype=float)
    return math.acos(max(-1.0, min(1.0, float(bz[2] / np.linalg.norm(bz)))))
