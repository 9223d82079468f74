"""Attitude tracking controller, eq (30), and its finite-time form (35).

Euler angles are ZYX (roll phi, pitch theta, yaw psi) of R_enu_flu, as in
the matrix printed under (1). eta_dot = Phi(eta) omega with omega the body
rates; Psi = Phi^-1.

Every formula is written once, as a scalar numba kernel (``_phi``, ``_psi``,
``_psi_dot``, ``_wrap``, ``_sig``, ``attitude_torque_one``) that the rigid-
body integrator of ``sitl_bridge.dynamics`` calls per vehicle and per step.
The public functions are thin vectorised wrappers (explicit loops over the
flattened batch) around those kernels. A 3x3 matrix is a row-major 9-tuple.

Caching note: numba's on-disk cache of a kernel in another module (e.g.
``sitl_bridge.dynamics._step_kernel``) is keyed on that module's source file
only; after editing a kernel here, delete ``sitl_bridge/__pycache__/*.nbi``
(or touch ``sitl_bridge/dynamics.py``) so the integrator is recompiled.
"""
from __future__ import annotations

import numba
import numpy as np

_LAWS = {"pd": False, "finite_time": True}


# --- scalar kernels: the one implementation of each formula -----------------------------
@numba.njit(cache=True, inline="always")
def _phi(roll, pitch):
    """Phi(eta) of Section 2.1: eta_dot = Phi omega."""
    sf, cf = np.sin(roll), np.cos(roll)
    tt, ct = np.tan(pitch), np.cos(pitch)
    return (1.0, sf * tt, cf * tt,
            0.0, cf, -sf,
            0.0, sf / ct, cf / ct)


@numba.njit(cache=True, inline="always")
def _psi(roll, pitch):
    """Psi(eta) = Phi(eta)^-1: omega = Psi eta_dot."""
    sf, cf = np.sin(roll), np.cos(roll)
    st, ct = np.sin(pitch), np.cos(pitch)
    return (1.0, 0.0, -st,
            0.0, cf, sf * ct,
            0.0, -sf, cf * ct)


@numba.njit(cache=True, inline="always")
def _psi_dot(roll, pitch, roll_rate, pitch_rate):
    """d/dt Psi(eta) along eta_dot (needed by C of (5))."""
    sf, cf = np.sin(roll), np.cos(roll)
    st, ct = np.sin(pitch), np.cos(pitch)
    fd, td = roll_rate, pitch_rate
    return (0.0, 0.0, -ct * td,
            0.0, -sf * fd, cf * ct * fd - sf * st * td,
            0.0, -cf * fd, -sf * ct * fd - cf * st * td)


@numba.njit(cache=True, inline="always")
def _matvec(m, x0, x1, x2):
    return (m[0] * x0 + m[1] * x1 + m[2] * x2,
            m[3] * x0 + m[4] * x1 + m[5] * x2,
            m[6] * x0 + m[7] * x1 + m[8] * x2)


@numba.njit(cache=True, inline="always")
def _wrap(a):
    """Wrap to (-pi, pi]: a yaw error of 350 deg is -10 deg."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


@numba.njit(cache=True, inline="always")
def _sig(x, power):
    """sig^zeta(x) of Remark 5: sign(x) |x|^zeta."""
    return np.sign(x) * np.abs(x) ** power


@numba.njit(cache=True, inline="always")
def _attitude_error(e0, e1, e2, d0, d1, d2):
    """eta_tilde of (28), yaw wrapped."""
    return e0 - d0, e1 - d1, _wrap(e2 - d2)


@numba.njit(cache=True)
def attitude_torque_one(e0, e1, e2, w0, w1, w2, d0, d1, d2, j0, j1, j2, kp, kd,
                        finite_time, zeta1, rd0, rd1, rd2, ad0, ad1, ad2):
    """Torque of (30)/(35) for one vehicle; see :func:`attitude_torque`."""
    ed0, ed1, ed2 = _matvec(_phi(e0, e1), w0, w1, w2)        # eta_dot = Phi omega
    x0, x1, x2 = _attitude_error(e0, e1, e2, d0, d1, d2)
    y0, y1, y2 = ed0 - rd0, ed1 - rd1, ed2 - rd2
    if finite_time:
        zeta2 = 2 * zeta1 / (1 + zeta1)
        v0 = -kp * _sig(x0, zeta1) - kd * _sig(y0, zeta2) + ad0
        v1 = -kp * _sig(x1, zeta1) - kd * _sig(y1, zeta2) + ad1
        v2 = -kp * _sig(x2, zeta1) - kd * _sig(y2, zeta2) + ad2
    else:
        v0 = -kp * x0 - kd * y0 + ad0
        v1 = -kp * x1 - kd * y1 + ad1
        v2 = -kp * x2 - kd * y2 + ad2
    a0, a1, a2 = _matvec(_psi(e0, e1), v0, v1, v2)
    b0, b1, b2 = _matvec(_psi_dot(e0, e1, ed0, ed1), ed0, ed1, ed2)
    o0, o1, o2 = a0 + b0, a1 + b1, a2 + b2                  # omega_dot desired
    h0, h1, h2 = j0 * w0, j1 * w1, j2 * w2                  # J omega
    return (j0 * o0 + (w1 * h2 - w2 * h1),
            j1 * o1 + (w2 * h0 - w0 * h2),
            j2 * o2 + (w0 * h1 - w1 * h0))


# --- batch kernels behind the public functions (float64 C-contiguous, flattened) ---------
@numba.njit(cache=True)
def _matrix_batch(which, e, ed, out):
    for k in range(e.shape[0]):
        if which == 0:
            m = _phi(e[k, 0], e[k, 1])
        elif which == 1:
            m = _psi(e[k, 0], e[k, 1])
        else:
            m = _psi_dot(e[k, 0], e[k, 1], ed[k, 0], ed[k, 1])
        for r in range(3):
            for c in range(3):
                out[k, r, c] = m[3 * r + c]


@numba.njit(cache=True)
def _elementwise_batch(which, x, power, out):
    for k in range(x.shape[0]):
        out[k] = _wrap(x[k]) if which == 0 else _sig(x[k], power)


@numba.njit(cache=True)
def _attitude_error_batch(e, d, out):
    for k in range(e.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = _attitude_error(e[k, 0], e[k, 1], e[k, 2],
                                                          d[k, 0], d[k, 1], d[k, 2])


@numba.njit(cache=True)
def _attitude_torque_batch(e, w, d, j, kp, kd, finite_time, zeta1, rd, ad, out):
    for k in range(e.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = attitude_torque_one(
            e[k, 0], e[k, 1], e[k, 2], w[k, 0], w[k, 1], w[k, 2], d[k, 0], d[k, 1], d[k, 2],
            j[k, 0], j[k, 1], j[k, 2], kp[k], kd[k], finite_time, zeta1,
            rd[k, 0], rd[k, 1], rd[k, 2], ad[k, 0], ad[k, 1], ad[k, 2])


def as_kernel_array(a, shape) -> np.ndarray:
    """``a`` broadcast to ``shape`` as a writeable float64 C-contiguous array.

    Always the same numba type (a read-only view, e.g. from np.broadcast_to,
    would be a distinct type and compile a second signature); copies only
    when ``a`` is not already such an array.
    """
    if (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape
            and a.flags.c_contiguous and a.flags.writeable):
        return a
    return np.array(np.broadcast_to(np.asarray(a, dtype=np.float64), shape), order="C")


def _vec_batch(shape, *arrays):
    """Broadcast (..., 3) arrays to ``shape`` + (3,) and flatten to C-contiguous (M, 3)."""
    m = int(np.prod(shape, dtype=np.int64))
    return [as_kernel_array(np.broadcast_to(np.asarray(a, dtype=np.float64), shape + (3,))
                            .reshape(m, 3), (m, 3)) for a in arrays]


def _matrix(which, euler_rad, euler_rate_rps=None):
    e = np.asarray(euler_rad, dtype=np.float64)
    ed = e if euler_rate_rps is None else np.asarray(euler_rate_rps, dtype=np.float64)
    shape = np.broadcast_shapes(e.shape[:-1], ed.shape[:-1])
    ef, edf = _vec_batch(shape, e, ed)
    out = np.empty((ef.shape[0], 3, 3))
    _matrix_batch(which, ef, edf, out)
    return out.reshape(shape + (3, 3))


def euler_rate_matrix(euler_rad):
    """Phi(eta) of Section 2.1: eta_dot = Phi omega."""
    return _matrix(0, euler_rad)


def euler_rate_matrix_inv(euler_rad):
    """Psi(eta) = Phi(eta)^-1: omega = Psi eta_dot."""
    return _matrix(1, euler_rad)


def euler_rate_matrix_inv_dot(euler_rad, euler_rate_rps):
    """d/dt Psi(eta) along eta_dot (needed by C of (5))."""
    return _matrix(2, euler_rad, euler_rate_rps)


def _elementwise(which, x, power=1.0):
    a = np.asarray(x, dtype=np.float64)
    flat = as_kernel_array(a.reshape(-1), (a.size,))
    out = np.empty_like(flat)
    _elementwise_batch(which, flat, float(power), out)
    return out.reshape(a.shape) if a.ndim else out[0]


def wrap_angle(a):
    """Wrap to (-pi, pi]: a yaw error of 350 deg is -10 deg."""
    return _elementwise(0, a)


def sig(x, power):
    """sig^zeta(x) of Remark 5: sign(x) |x|^zeta componentwise."""
    return _elementwise(1, x, power)


def attitude_error(euler_rad, euler_des_rad):
    """eta_tilde of (28), yaw wrapped."""
    e = np.asarray(euler_rad, dtype=np.float64)
    d = np.asarray(euler_des_rad, dtype=np.float64)
    shape = np.broadcast_shapes(e.shape[:-1], d.shape[:-1])
    ef, df = _vec_batch(shape, e, d)
    out = np.empty_like(ef)
    _attitude_error_batch(ef, df, out)
    return out.reshape(shape + (3,))


def attitude_torque(euler_rad, omega_rps, euler_des_rad, inertia_kgm2, kp, kd,
                    law="pd", zeta1=0.8, euler_rate_des_rps=None, euler_acc_des_rps2=None):
    """Body torque of (30) (law="pd") or (35) (law="finite_time").

    tau = J Psi [-a5 e - a6 e_dot + eta_dd_des] + Phi^T C eta_dot, and with
    C from (5) (rigid body: J omega_dot + omega x J omega = tau) the last term
    is J Psi_dot eta_dot + omega x J omega, which is what is computed.
    ``inertia_kgm2`` is the diagonal of J, shape (..., 3).
    (35) prints "+ eta_dot_des" inside the bracket; the acceleration
    eta_dd_des is meant (docs/paper-mapping.md). The desired rates and
    accelerations default to zero: an autopilot receives only the attitude.
    """
    vecs = [euler_rad, omega_rps, euler_des_rad, inertia_kgm2,
            0.0 if euler_rate_des_rps is None else euler_rate_des_rps,
            0.0 if euler_acc_des_rps2 is None else euler_acc_des_rps2]
    vecs = [np.asarray(a, dtype=np.float64) for a in vecs]
    kp = np.asarray(kp, dtype=np.float64)
    kd = np.asarray(kd, dtype=np.float64)
    shape = np.broadcast_shapes(kp.shape, kd.shape, *(a.shape[:-1] for a in vecs if a.ndim))
    e, w, d, j, rd, ad = _vec_batch(shape, *vecs)
    m = e.shape[0]
    kpf, kdf = (as_kernel_array(np.broadcast_to(g, shape).reshape(m), (m,)) for g in (kp, kd))
    out = np.empty_like(e)
    _attitude_torque_batch(e, w, d, j, kpf, kdf, _LAWS.get(law, False), float(zeta1), rd, ad, out)
    return out.reshape(shape + (3,))
