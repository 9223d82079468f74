"""Telemetry: per-link stream schedules and the per-frame snapshot.

- ``StreamTable``: message id -> interval, as set by SET_MESSAGE_INTERVAL
  (MAV_CMD 511; interval -1 disables, 0 restores the default) or by
  REQUEST_DATA_STREAM (ArduPilot stream groups, used by MAVProxy).
- ``snapshot``: all vehicles' telemetry numbers, in one numba kernel, from
  the true rigid-body state (the emulated EKF is perfect). LOCAL_POSITION_NED is
  relative to each vehicle's own home (its EKF origin) in the home's own
  tangent plane. Swarm ENU -> home ENU is an exact affine map (both are
  affine images of ECEF); :func:`home_frame_affine` fits it once through
  ``frames`` (swarm ENU -> lat/lon/alt -> home ENU) and the snapshot applies
  it to positions and velocities.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from swarmctl import frames
from sitl_bridge.flavours import (ATTITUDE, EXTENDED_SYS_STATE, GLOBAL_POSITION_INT,
                                  GPS_GLOBAL_ORIGIN, HEARTBEAT, HOME_POSITION, LOCAL_POSITION_NED,
                                  SYS_STATUS, VFR_HUD, ATTITUDE_QUATERNION, ATTITUDE_TARGET)
from sitl_bridge.packets import N_FLOAT_COLS, N_INT_COLS, TelemetrySnapshot
from swarmctl.control.attitude import as_kernel_array as _f64

STREAMABLE = (HEARTBEAT, SYS_STATUS, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
              GLOBAL_POSITION_INT, GPS_GLOBAL_ORIGIN, HOME_POSITION, EXTENDED_SYS_STATE,
              ATTITUDE_TARGET, VFR_HUD)
# ArduPilot's MAV_DATA_STREAM groups (GCS_Common.cpp) restricted to what we stream
DATA_STREAM_GROUPS = {
    2: (SYS_STATUS, EXTENDED_SYS_STATE),          # EXTENDED_STATUS
    6: (GLOBAL_POSITION_INT, LOCAL_POSITION_NED),  # POSITION
    10: (ATTITUDE,),                               # EXTRA1
    11: (VFR_HUD,),                                # EXTRA2
}
DATA_STREAM_GROUPS[0] = tuple(m for g in DATA_STREAM_GROUPS.values() for m in g)  # ALL
MAX_STREAM_HZ = 1000.0


class StreamTable:
    """Interval and next due time of each streamed message on one link."""

    def __init__(self, default_hz: dict[int, float], now_s: float):
        self._default_hz = dict(default_hz)
        self.interval_s: dict[int, float] = {m: 1.0 / hz for m, hz in default_hz.items() if hz > 0}
        self._next_s: dict[int, float] = {m: now_s for m in self.interval_s}
        self.interval_s.setdefault(HEARTBEAT, 1.0)
        self._next_s.setdefault(HEARTBEAT, now_s)

    def set_interval(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """False (DENIED) for messages we cannot stream; HEARTBEAT stays at 1 Hz."""
        if msg_id not in STREAMABLE or msg_id == HEARTBEAT or not math.isfinite(interval_us):
            return False
        if interval_us == 0:
            hz = self._default_hz.get(msg_id, 0.0)
            if hz <= 0:
                self.interval_s.pop(msg_id, None)
                return True
            interval_s = 1.0 / hz
        elif interval_us < 0:
            self.interval_s.pop(msg_id, None)
            return True
        else:
            interval_s = max(interval_us * 1e-6, 1.0 / MAX_STREAM_HZ)
        self.interval_s[msg_id] = interval_s
        self._next_s[msg_id] = now_s
        return True

    def set_group(self, stream_id: int, rate_hz: float, start: bool, now_s: float) -> bool:
        group = DATA_STREAM_GROUPS.get(stream_id)
        if group is None or not math.isfinite(rate_hz):
            return False
        for m in group:
            if start and rate_hz > 0:
                self.set_interval(m, 1e6 / min(rate_hz, MAX_STREAM_HZ), now_s)
            else:
                self.interval_s.pop(m, None)
        return True

    def due(self, now_s: float) -> list[int]:
        out = []
        nxt = self._next_s
        for m, dt in self.interval_s.items():
            t = nxt.get(m, now_s)
            if t <= now_s + 1e-9:
                out.append(m)
                t += dt
                nxt[m] = t if t > now_s else now_s + dt
        return out


def home_frame_affine(home_lla, origin_lla, span_m: float = 1000.0):
    """(A (N,3,3), b (N,3)) with p_home_enu = A p_swarm_enu + b, per vehicle."""
    pts = np.array([[0, 0, 0], [span_m, 0, 0], [0, span_m, 0], [0, 0, span_m]], float)
    lla = frames.enu_to_lla(pts, origin_lla)
    a, b = [], []
    for h in np.asarray(home_lla, float).reshape(-1, 3):
        img = frames.lla_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], tuple(h))
        b.append(img[0])
        a.append(((img[1:] - img[0]) / span_m).T)
    return np.array(a).reshape(-1, 3, 3), np.array(b).reshape(-1, 3)


@numba.njit(cache=True, inline="always")
def _rint(x):
    """``np.round(x).astype(np.int64)`` of one float (half to even)."""
    return np.int64(np.rint(x))


@numba.njit(cache=True, inline="always")
def _affine(a, b, k, x, y, z):
    """Row k of ``einsum("nij,nj->ni", a, p) + b`` for p = (x, y, z)."""
    return ((a[k, 0, 0] * x + a[k, 0, 1] * y + a[k, 0, 2] * z) + b[0],
            (a[k, 1, 0] * x + a[k, 1, 1] * y + a[k, 1, 2] * z) + b[1],
            (a[k, 2, 0] * x + a[k, 2, 1] * y + a[k, 2, 2] * z) + b[2])


@numba.njit(cache=True)
def _snapshot_kernel(p, v, q, w, throttle, home_lla, a, b, lat0, lon0, alt0, out_f, out_i):
    """Every vehicle's telemetry numbers (see :func:`snapshot`) into ``out_f`` / ``out_i``.

    p, v, w: (N,3) swarm ENU / body FLU; q: (N,4) wxyz FLU -> ENU; throttle:
    (N,); home_lla (N,3); a, b: (N,3,3), (N,3) swarm ENU -> home ENU (affine).
    Columns: the ``F_*`` / ``I_*`` layout of ``packets.TelemetrySnapshot``.
    """
    ecef0, m = frames.geodetic_origin(lat0, lon0, alt0)
    zero = (0.0, 0.0, 0.0)
    for k in range(p.shape[0]):
        lat, lon, alt = frames.enu_to_lla_one(p[k, 0], p[k, 1], p[k, 2], ecef0, m)
        pe, pn, pu = _affine(a, (b[k, 0], b[k, 1], b[k, 2]), k, p[k, 0], p[k, 1], p[k, 2])
        ve, vn, vu = _affine(a, zero, k, v[k, 0], v[k, 1], v[k, 2])   # home ENU
        r = frames.rot_swap_enu_flu_ned_frd(frames.quat_to_rot_one(q[k, 0], q[k, 1], q[k, 2], q[k, 3]))
        roll, pitch, yaw = frames.rot_to_euler_one(r)
        qw, qx, qy, qz = frames.rot_to_quat_one(r)
        f = out_f[k]
        f[0], f[1], f[2] = pn, pe, -pu                      # F_P_NED (ENU -> NED)
        f[3], f[4], f[5] = vn, ve, -vu                      # F_V_NED
        f[6], f[7], f[8] = roll, pitch, yaw                 # F_EULER
        f[9], f[10], f[11] = w[k, 0], -w[k, 1], -w[k, 2]   # F_OMEGA (FLU -> FRD)
        f[12], f[13], f[14], f[15] = qw, qx, qy, qz         # F_Q
        f[16] = np.sqrt(v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1])  # F_GROUNDSPEED
        f[17] = v[k, 2]                                     # F_CLIMB
        f[18] = alt                                         # F_ALT_AMSL
        o = out_i[k]
        o[0], o[1] = _rint(lat * 1e7), _rint(lon * 1e7)    # I_LAT, I_LON
        o[2], o[3] = _rint(alt * 1000), _rint((alt - home_lla[k, 2]) * 1000)  # I_ALT, I_REL_ALT
        for j in range(3):                                  # I_V_NED
            o[4 + j] = _rint(min(max(f[3 + j] * 100, -32767.0), 32767.0))
        o[7] = _rint(min(max(np.mod(np.degrees(yaw), 360.0) * 100, 0.0), 35999.0))  # I_HDG
        o[8] = _rint(min(max(throttle[k] * 100, 0.0), 100.0))  # I_THROTTLE


def snapshot(t_s: float, p_enu_m, v_enu_mps, q_enu_flu, omega_flu_rps, throttle,
             home_lla, home_affine, origin_lla) -> TelemetrySnapshot:
    """Telemetry rows of all N vehicles at vehicle time ``t_s`` (one kernel call).

    From the true state (p, v swarm ENU; q, omega body FLU -> ENU): lat/lon
    (1e7 deg) and AMSL / home-relative altitude (mm) of ``frames.enu_to_lla``;
    LOCAL_POSITION_NED position and velocity in each home's tangent plane
    (``home_affine``), NED velocity in cm/s (clipped to int16); the NED/FRD
    attitude as ZYX Euler angles and quaternion (w >= 0), FRD body rates;
    heading (cdeg, 0..35999), ground speed, climb rate, throttle percent.
    Integers are rounded half to even (as ``np.round``).
    """
    n = p_enu_m.shape[0]
    out_f, out_i = np.empty((n, N_FLOAT_COLS)), np.empty((n, N_INT_COLS), np.int64)
    a, b = home_affine
    _snapshot_kernel(_f64(p_enu_m, (n, 3)), _f64(v_enu_mps, (n, 3)), _f64(q_enu_flu, (n, 4)),
                     _f64(omega_flu_rps, (n, 3)), _f64(throttle, (n,)), _f64(home_lla, (n, 3)),
                     _f64(a, (n, 3, 3)), _f64(b, (n, 3)), float(origin_lla[0]),
                     float(origin_lla[1]), float(origin_lla[2]), out_f, out_i)
    return TelemetrySnapshot(int(t_s * 1000.0), int(t_s * 1e6), out_f.tolist(), out_i.tolist())
