"""Attitude tracking controller, eq (30), and its finite-time form (35).

Euler angles are ZYX (roll phi, pitch theta, yaw psi) of R_enu_flu, as in
the matrix printed under (1). eta_dot = Phi(eta) omega with omega the body
rates; Psi = Phi^-1.
"""
from __future__ import annotations

import numpy as np


def euler_rate_matrix(euler_rad):
    """Phi(eta) of Section 2.1: eta_dot = Phi omega."""
    e = np.asarray(euler_rad, dtype=float)
    sf, cf = np.sin(e[..., 0]), np.cos(e[..., 0])
    tt, ct = np.tan(e[..., 1]), np.cos(e[..., 1])
    out = np.zeros(e.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 1] = sf * tt
    out[..., 0, 2] = cf * tt
    out[..., 1, 1] = cf
    out[..., 1, 2] = -sf
    out[..., 2, 1] = sf / ct
    out[..., 2, 2] = cf / ct
    return out


def euler_rate_matrix_inv(euler_rad):
    """Psi(eta) = Phi(eta)^-1: omega = Psi eta_dot."""
    e = np.asarray(euler_rad, dtype=float)
    sf, cf = np.sin(e[..., 0]), np.cos(e[..., 0])
    st, ct = np.sin(e[..., 1]), np.cos(e[..., 1])
    out = np.zeros(e.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 2] = -st
    out[..., 1, 1] = cf
    out[..., 1, 2] = sf * ct
    out[..., 2, 1] = -sf
    out[..., 2, 2] = cf * ct
    return out


def euler_rate_matrix_inv_dot(euler_rad, euler_rate_rps):
    """d/dt Psi(eta) along eta_dot (needed by C of (5))."""
    e = np.asarray(euler_rad, dtype=float)
    ed = np.asarray(euler_rate_rps, dtype=float)
    sf, cf = np.sin(e[..., 0]), np.cos(e[..., 0])
    st, ct = np.sin(e[..., 1]), np.cos(e[..., 1])
    fd, td = ed[..., 0], ed[..., 1]
    out = np.zeros(e.shape[:-1] + (3, 3))
    out[..., 0, 2] = -ct * td
    out[..., 1, 1] = -sf * fd
    out[..., 1, 2] = cf * ct * fd - sf * st * td
    out[..., 2, 1] = -cf * fd
    out[..., 2, 2] = -sf * ct * fd - cf * st * td
    return out


def wrap_angle(a):
    """Wrap to (-pi, pi]: a yaw error of 350 deg is -10 deg."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)


def sig(x, power):
    """sig^zeta(x) of Remark 5: sign(x) |x|^zeta componentwise."""
    return np.sign(x) * np.abs(x) ** power


def attitude_error(euler_rad, euler_des_rad):
    """eta_tilde of (28), yaw wrapped."""
    err = np.asarray(euler_rad, dtype=float) - euler_des_rad
    err[..., 2] = wrap_angle(err[..., 2])
    return err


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
    eta = np.asarray(euler_rad, dtype=float)
    omega = np.asarray(omega_rps, dtype=float)
    j = np.asarray(inertia_kgm2, dtype=float)
    kp = np.asarray(kp, dtype=float)[..., None]
    kd = np.asarray(kd, dtype=float)[..., None]
    phi = euler_rate_matrix(eta)
    eta_dot = np.einsum("...ij,...j->...i", phi, omega)
    rate_des = np.zeros_like(eta) if euler_rate_des_rps is None else euler_rate_des_rps
    acc_des = np.zeros_like(eta) if euler_acc_des_rps2 is None else euler_acc_des_rps2
    e = attitude_error(eta, euler_des_rad)
    e_dot = eta_dot - rate_des
    if law == "finite_time":
        zeta2 = 2 * zeta1 / (1 + zeta1)
        v = -kp * sig(e, zeta1) - kd * sig(e_dot, zeta2) + acc_des
    else:
        v = -kp * e - kd * e_dot + acc_des
    psi = euler_rate_matrix_inv(eta)
    psi_dot = euler_rate_matrix_inv_dot(eta, eta_dot)
    omega_dot_des = (np.einsum("...ij,...j->...i", psi, v)
                     + np.einsum("...ij,...j->...i", psi_dot, eta_dot))
    return j * omega_dot_des + np.cross(omega, j * omega)
