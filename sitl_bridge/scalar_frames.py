"""Scalar numba forms of the ``swarmctl.frames`` conversions the bridge's kernels need.

One vehicle at a time, plain floats in and out, so the per-frame kernels
(``telemetry._snapshot_kernel``, ``autopilot_control._commands_kernel``) run
without per-call numpy overhead. Each function is the scalar transcription
of the named ``swarmctl.frames`` function (same operations in the same
order, so the results agree to float rounding; checked against frames in
tests/sitl_bridge/test_kernels.py). A 3x3 matrix is a row-major 9-tuple.

Caching note: numba's on-disk cache of a kernel that inlines these helpers is
keyed on the kernel's own source file; after editing a helper here, delete
``sitl_bridge/__pycache__/*.nbi`` / ``*.nbc`` so the kernels are recompiled.
"""
from __future__ import annotations

import numba
import numpy as np

_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3


@numba.njit(cache=True, inline="always")
def quat_to_rot_one(qw, qx, qy, qz):
    """``frames.quat_to_rot``: (w, x, y, z), normalised first -> R (body -> world)."""
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / n, qx / n, qy / n, qz / n
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


@numba.njit(cache=True, inline="always")
def rot_swap_enu_flu_ned_frd(r):
    """``frames.rot_enu_flu_to_ned_frd`` (and its inverse, the same map):
    ``P R F`` with P the ENU <-> NED permutation and F = diag(1, -1, -1)."""
    return (r[3], -r[4], -r[5],
            r[0], -r[1], -r[2],
            -r[6], r[7], r[8])


@numba.njit(cache=True, inline="always")
def rot_to_euler_one(r):
    """``frames.rot_to_euler_zyx``: (roll, pitch, yaw), pitch in [-pi/2, pi/2]."""
    return (np.arctan2(r[7], r[8]), -np.arcsin(min(max(r[6], -1.0), 1.0)),
            np.arctan2(r[3], r[0]))


@numba.njit(cache=True, inline="always")
def rot_to_quat_one(r):
    """``frames.rot_to_quat`` (batch form): Shepperd's method, w >= 0, unit norm."""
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
def _lla_to_ecef_one(lat_deg, lon_deg, alt_m):
    """``frames._lla_to_ecef``: WGS-84 geodetic -> ECEF metres."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = _WGS84_A_M / np.sqrt(1.0 - _WGS84_E2 * np.sin(lat) ** 2)
    return ((n + alt_m) * np.cos(lat) * np.cos(lon), (n + alt_m) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - _WGS84_E2) + alt_m) * np.sin(lat))


@numba.njit(cache=True, inline="always")
def geodetic_origin(lat0_deg, lon0_deg, alt0_m):
    """ECEF of the origin and ``frames._ecef_to_enu_matrix`` (row-major) of it."""
    lat, lon = np.radians(lat0_deg), np.radians(lon0_deg)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    m = (-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl)
    return _lla_to_ecef_one(lat0_deg, lon0_deg, alt0_m), m


@numba.njit(cache=True, inline="always")
def enu_to_lla_one(e, n, u, ecef0, m):
    """``frames.enu_to_lla`` of one point, origin given by :func:`geodetic_origin`.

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


@numba.njit(cache=True)
def _quat_to_rot_kernel(q, out):
    for k in range(q.shape[0]):
        r = quat_to_rot_one(q[k, 0], q[k, 1], q[k, 2], q[k, 3])
        for j in range(9):
            out[k, j // 3, j % 3] = r[j]


def quat_to_rot(q_wxyz) -> np.ndarray:
    """``frames.quat_to_rot`` of an (N,4) batch as one kernel call: (N,3,3)."""
    q = np.ascontiguousarray(q_wxyz, dtype=np.float64).reshape(-1, 4)
    out = np.empty((q.shape[0], 3, 3))
    _quat_to_rot_kernel(q, out)
    return out
