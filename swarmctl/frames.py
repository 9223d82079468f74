"""Every frame conversion of the project, in one place.

Frames
------
- Swarm frame ``_enu``: East-North-Up metres around the swarm origin of the
  config. The paper's inertial frame F_I has e3 pointing up, so the control law
  works in ENU unchanged.
- Body frame ``_flu``: Forward-Left-Up. The paper's body z axis is the thrust
  axis pointing up (T R e3 in (1)), so the paper's R_i is ``R_enu_flu``.
- MAVLink frames ``_ned`` / ``_frd``: North-East-Down and Forward-Right-Down.
  A MAVLink attitude quaternion (w, x, y, z) is the attitude of BODY_FRD in
  LOCAL_NED: its rotation matrix maps FRD vectors to NED vectors.
- Geodetic: WGS-84 latitude/longitude in degrees, altitude in metres (AMSL).

All functions are pure. The batch functions are vectorised over leading
axes; the scalar kernels at the end (numba, plain floats, one vehicle) are
what per-vehicle loops and per-message paths use.
"""
from __future__ import annotations

import functools
import math

import numba
import numpy as np

# Vector permutation ENU <-> NED (its own inverse).
_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# Body FLU <-> FRD (its own inverse).
_FLU_FRD = np.diag([1.0, -1.0, -1.0])

_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3


def enu_to_ned(v_enu: np.ndarray) -> np.ndarray:
    """[east, north, up] -> [north, east, down]."""
    v = np.asarray(v_enu, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v_ned: np.ndarray) -> np.ndarray:
    """[north, east, down] -> [east, north, up]."""
    v = np.asarray(v_ned, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def rot_enu_flu_to_ned_frd(r_enu_flu: np.ndarray) -> np.ndarray:
    """Attitude matrix FLU->ENU to the same attitude as FRD->NED."""
    return _ENU_NED @ np.asarray(r_enu_flu, dtype=float) @ _FLU_FRD


def rot_ned_frd_to_enu_flu(r_ned_frd: np.ndarray) -> np.ndarray:
    """Attitude matrix FRD->NED to the same attitude as FLU->ENU."""
    return _ENU_NED @ np.asarray(r_ned_frd, dtype=float) @ _FLU_FRD


def euler_zyx_to_rot(euler_rad: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): the matrix printed under (1).

    ``euler_rad[..., :] = (roll phi, pitch theta, yaw psi)``. Used for both the
    ENU/FLU attitude of the paper and the NED/FRD attitude of MAVLink (the
    angles differ between the two, the formula does not).
    """
    e = np.asarray(euler_rad, dtype=float)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, st = np.cos(e[..., 1]), np.sin(e[..., 1])
    cp, sp = np.cos(e[..., 2]), np.sin(e[..., 2])
    r = np.empty(e.shape[:-1] + (3, 3))
    r[..., 0, 0] = ct * cp
    r[..., 0, 1] = sf * st * cp - cf * sp
    r[..., 0, 2] = cf * st * cp + sf * sp
    r[..., 1, 0] = ct * sp
    r[..., 1, 1] = sf * st * sp + cf * cp
    r[..., 1, 2] = cf * st * sp - sf * cp
    r[..., 2, 0] = -st
    r[..., 2, 1] = sf * ct
    r[..., 2, 2] = cf * ct
    return r


def rot_to_euler_zyx(r: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_zyx_to_rot` (pitch in [-pi/2, pi/2])."""
    r = np.asarray(r, dtype=float)
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    pitch = -np.arcsin(np.clip(r[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def heading_enu_rad(r_enu_flu: np.ndarray | None, default: float | None = 0.0) -> float | None:
    """Yaw of the body x axis, from east counter-clockwise (ZYX yaw of ``r_enu_flu``);
    ``default`` when the attitude is not known yet (None)."""
    if r_enu_flu is None:
        return default
    return float(np.arctan2(r_enu_flu[1, 0], r_enu_flu[0, 0]))


def quat_to_rot(q_wxyz: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) -> rotation matrix (body -> world), over
    leading axes, through the scalar kernel :func:`quat_to_rot_one`.

    The quaternion is normalised first; callers that must refuse non-unit
    quaternions (ArduPilot does) check the norm before calling.
    """
    q = np.asarray(q_wxyz, dtype=np.float64)
    flat = np.ascontiguousarray(q.reshape(-1, 4))
    out = np.empty((flat.shape[0], 3, 3))
    _quat_to_rot_kernel(flat, out)
    return out.reshape(q.shape[:-1] + (3, 3))


def rot_to_quat(r: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z) with w >= 0.

    Shepperd's method, branch-free over a batch: pick the largest of
    (w, x, y, z)^2 to divide by.
    """
    r = np.asarray(r, dtype=float)
    if r.shape == (3, 3):
        return _rot_to_quat_one(r)
    batch = r.shape[:-2]
    m = r.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cand = np.stack(
        [tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=-1
    )  # proportional to 4w^2-1 ... choose largest diagonal term
    k = np.argmax(cand, axis=-1)
    q = np.empty((m.shape[0], 4))
    for idx in range(4):
        sel = k == idx
        if not np.any(sel):
            continue
        a = m[sel]
        if idx == 0:
            s = np.sqrt(1.0 + a[:, 0, 0] + a[:, 1, 1] + a[:, 2, 2]) * 2
            q[sel] = np.stack([0.25 * s, (a[:, 2, 1] - a[:, 1, 2]) / s,
                               (a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 1, 0] - a[:, 0, 1]) / s], -1)
        elif idx == 1:
            s = np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, 0.25 * s,
                               (a[:, 0, 1] + a[:, 1, 0]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s], -1)
        elif idx == 2:
            s = np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 0, 1] + a[:, 1, 0]) / s,
                               0.25 * s, (a[:, 1, 2] + a[:, 2, 1]) / s], -1)
        else:
            s = np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1]) * 2
            q[sel] = np.stack([(a[:, 1, 0] - a[:, 0, 1]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s,
                               (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s], -1)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q.reshape(batch + (4,))


def _rot_to_quat_one(r: np.ndarray) -> np.ndarray:
    """One matrix through the scalar kernel :func:`rot_to_quat_one` (the per-setpoint path)."""
    return np.array(rot_to_quat_one(tuple(float(c) for c in np.ravel(r))))


def quat_ned_frd_from_rot_enu_flu(r_enu_flu: np.ndarray) -> np.ndarray:
    """The MAVLink quaternion (LOCAL_NED -> BODY_FRD) of an ENU/FLU attitude."""
    return rot_to_quat(rot_enu_flu_to_ned_frd(r_enu_flu))


def quat_ned_frd_from_euler_enu_flu(roll_rad: float, pitch_rad: float,
                                    yaw_rad: float) -> np.ndarray:
    """The MAVLink quaternion (w >= 0) of ZYX Euler angles of the ENU/FLU attitude,
    in plain floats (the per-setpoint path): the same attitude in NED/FRD has
    roll phi, pitch -theta and yaw pi/2 - psi, and q = qz(yaw) qy(pitch) qx(roll)."""
    hr, hp, hy = 0.5 * roll_rad, -0.5 * pitch_rad, 0.5 * (0.5 * math.pi - yaw_rad)
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    sign = -1.0 if w < 0 else 1.0
    return np.array([sign * w, sign * x, sign * y, sign * z])


def rot_enu_flu_from_quat_ned_frd(q_wxyz: np.ndarray) -> np.ndarray:
    """ENU/FLU attitude matrix of a MAVLink quaternion."""
    return rot_ned_frd_to_enu_flu(quat_to_rot(q_wxyz))


# --- geodetic ---------------------------------------------------------------

def _lla_to_ecef(lat_deg, lon_deg, alt_m):
    lat = np.radians(lat_deg)
    lon = np.radians(lon_deg)
    n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * np.sin(lat) ** 2)
    x = (n + alt_m) * np.cos(lat) * np.cos(lon)
    y = (n + alt_m) * np.cos(lat) * np.sin(lon)
    z = (n * (1.0 - _WGS84_E2) + alt_m) * np.sin(lat)
    return np.stack([x, y, z], axis=-1)


def _ecef_to_enu_matrix(lat0_deg, lon0_deg):
    lat, lon = np.radians(lat0_deg), np.radians(lon0_deg)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def lla_to_enu(lat_deg, lon_deg, alt_m, origin_lla) -> np.ndarray:
    """Geodetic point(s) -> ENU metres around ``origin_lla = (lat, lon, alt)``."""
    lat0, lon0, alt0 = origin_lla
    d = _lla_to_ecef(np.asarray(lat_deg, float), np.asarray(lon_deg, float),
                     np.asarray(alt_m, float)) - _lla_to_ecef(lat0, lon0, alt0)
    return d @ _ecef_to_enu_matrix(lat0, lon0).T


def enu_to_lla(p_enu: np.ndarray, origin_lla) -> np.ndarray:
    """ENU metres around ``origin_lla`` -> (lat_deg, lon_deg, alt_m), over leading
    axes, through the scalar kernel :func:`enu_to_lla_one` (Bowring's iteration on
    ECEF; converges to < 1 mm within 3 iterations for the ranges a swarm flies)."""
    p = np.asarray(p_enu, dtype=np.float64)
    flat = np.ascontiguousarray(p.reshape(-1, 3))
    out = np.empty_like(flat)
    ecef0, m = _origin_tables(*(float(c) for c in origin_lla))
    _enu_to_lla_kernel(flat, ecef0, m, out)
    return out.reshape(p.shape)


# --- scalar kernels ----------------------------------------------------------
# One vehicle at a time, plain floats in and out (a 3x3 matrix is a row-major
# 9-tuple), compiled with numba: the per-vehicle loops of the bridge's kernels
# inline them, and Python callers (an agent, per message) call them directly.
# Each is the scalar form of the batch function it names, same operations in
# the same order; tests/test_frames.py checks every pair against each other.
# numba caches a kernel that inlines these by the kernel's own file: after an
# edit here, delete the stale caches (``find . -name '*.nb[ic]' -delete``).

@numba.njit(cache=True, inline="always")
def quat_to_rot_one(qw, qx, qy, qz):
    """scalar :func:`quat_to_rot`: (w, x, y, z), normalised first -> R (body -> world)."""
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / n, qx / n, qy / n, qz / n
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


@numba.njit(cache=True, inline="always")
def rot_swap_enu_flu_ned_frd(r):
    """:func:`rot_enu_flu_to_ned_frd` (and its inverse, the same map):
    ``P R F`` with P the ENU <-> NED permutation and F = diag(1, -1, -1)."""
    return (r[3], -r[4], -r[5],
            r[0], -r[1], -r[2],
            -r[6], r[7], r[8])


@numba.njit(cache=True, inline="always")
def rot_to_euler_one(r):
    """:func:`rot_to_euler_zyx`: (roll, pitch, yaw), pitch in [-pi/2, pi/2]."""
    return (np.arctan2(r[7], r[8]), -np.arcsin(min(max(r[6], -1.0), 1.0)),
            np.arctan2(r[3], r[0]))


@numba.njit(cache=True, inline="always")
def rot_to_quat_one(r):
    """:func:`rot_to_quat`: Shepperd's method, w >= 0, unit norm."""
    a, b, c, d, e, f, g, h, i = r
    tr = a + e + i
    if tr >= a and tr >= e and tr >= i:        # argmax picks the first maximum
        s = np.sqrt(1.0 + a + e + i) * 2
        qw, qx, qy, qz = 0.25 * s, (h - f) / s, (c - g) / s, (d - b) / s
    elif a >= e and a >= i:
        s = np.sqrt(1.0 + a - e - i) * 2
        qw, qx, qy, qz = (h - f) / s, 0.25 * s, (b + d) / s, (c + g) / s
    elif e >= i:
        s = np.sqrt(1.0 + e - a - i) * 2
        qw, qx, qy, qz = (c - g) / s, (b + d) / s, 0.25 * s, (f + h) / s
    else:
        s = np.sqrt(1.0 + i - a - e) * 2
        qw, qx, qy, qz = (d - b) / s, (c + g) / s, (f + h) / s, 0.25 * s
    if qw < 0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return qw / n, qx / n, qy / n, qz / n


@numba.njit(cache=True, inline="always")
def lla_to_ecef_one(lat_deg, lon_deg, alt_m):
    """:func:`_lla_to_ecef`: WGS-84 geodetic -> ECEF metres."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * np.sin(lat) ** 2)
    return ((n + alt_m) * np.cos(lat) * np.cos(lon), (n + alt_m) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - _WGS84_E2) + alt_m) * np.sin(lat))


@numba.njit(cache=True, inline="always")
def geodetic_origin(lat0_deg, lon0_deg, alt0_m):
    """ECEF of the origin and :func:`_ecef_to_enu_matrix` (row-major) of it."""
    lat, lon = np.radians(lat0_deg), np.radians(lon0_deg)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    m = (-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl)
    return lla_to_ecef_one(lat0_deg, lon0_deg, alt0_m), m


@numba.njit(cache=True, inline="always")
def enu_to_lla_one(e, n, u, ecef0, m):
    """:func:`enu_to_lla` of one point, origin given by :func:`geodetic_origin`.

    ECEF = ECEF0 + M^T p, then Bowring's iteration (5 rounds): (lat_deg, lon_deg, alt_m).
    """
    x = ecef0[0] + (e * m[0] + n * m[3] + u * m[6])
    y = ecef0[1] + (e * m[1] + n * m[4] + u * m[7])
    z = ecef0[2] + (e * m[2] + n * m[5] + u * m[8])
    lon = np.arctan2(y, x)
    rho = np.hypot(x, y)
    lat = np.arctan2(z, rho * (1.0 - _WGS84_E2))
    for _ in range(5):
        nn = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * np.sin(lat) ** 2)
        alt = rho / np.cos(lat) - nn
        lat = np.arctan2(z, rho * (1.0 - _WGS84_E2 * nn / (nn + alt)))
    nn = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * np.sin(lat) ** 2)
    alt = rho / np.cos(lat) - nn
    return np.degrees(lat), np.degrees(lon), alt


@numba.njit(cache=True, inline="always")
def lla_to_enu_one_k(lat_deg, lon_deg, alt_m, ecef0, m):
    """:func:`lla_to_enu` of one point, origin given by :func:`geodetic_origin`."""
    x, y, z = lla_to_ecef_one(lat_deg, lon_deg, alt_m)
    dx, dy, dz = x - ecef0[0], y - ecef0[1], z - ecef0[2]
    return (m[0] * dx + m[1] * dy + m[2] * dz, m[3] * dx + m[4] * dy + m[5] * dz,
            m[6] * dx + m[7] * dy + m[8] * dz)


@numba.njit(cache=True)
def _rot_enu_flu_from_quat_ned_frd_kernel(w, x, y, z):
    return rot_swap_enu_flu_ned_frd(quat_to_rot_one(w, x, y, z))


@numba.njit(cache=True)
def _enu_to_lla_kernel(p, ecef0, m, out):
    for k in range(p.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = enu_to_lla_one(p[k, 0], p[k, 1], p[k, 2], ecef0, m)


@numba.njit(cache=True)
def _quat_to_rot_kernel(q, out):
    for k in range(q.shape[0]):
        r = quat_to_rot_one(q[k, 0], q[k, 1], q[k, 2], q[k, 3])
        for j in range(9):
            out[k, j // 3, j % 3] = r[j]


@functools.lru_cache(maxsize=64)
def _origin_tables(lat0_deg: float, lon0_deg: float, alt0_m: float):
    return geodetic_origin(lat0_deg, lon0_deg, alt0_m)


def lla_to_enu_one(lat_deg: float, lon_deg: float, alt_m: float, origin_lla) -> np.ndarray:
    """:func:`lla_to_enu` of one point (the per-message path of an agent): (3,)."""
    ecef0, m = _origin_tables(*(float(c) for c in origin_lla))
    return np.array(lla_to_enu_one_k(float(lat_deg), float(lon_deg), float(alt_m), ecef0, m))


def rot_enu_flu_from_quat_ned_frd_one(w: float, x: float, y: float, z: float) -> np.ndarray:
    """:func:`rot_enu_flu_from_quat_ned_frd` of one MAVLink quaternion: (3,3)."""
    return np.array(_rot_enu_flu_from_quat_ned_frd_kernel(float(w), float(x), float(y),
                                                  float(z))).reshape(3, 3)
