"""The obstacle rows of the safety layer (:mod:`swarmctl.control.safety`): the better of
braking along the line and side-stepping, per obstacle, as one half-space g . u <= c.

    brake         h = sqrt(2 alpha_i (d - D_o)) + d'
    side-step     h = m + k alpha_i tau^2 / 2 - D_o     (k = SIDE_STEP_SHARE)

A floor or a ceiling takes away the escapes that need it (docs/paper-mapping.md items
on the floor and the ceiling). Pure numba kernels, no I/O.
"""
from __future__ import annotations

import numba
import numpy as np

# the side-step barrier plans with this share of alpha, keeping the rest in hand for what
# the barrier does not model (the attitude loop's lag, the formation pulling back)
SIDE_STEP_SHARE = 0.5
# within this much of D_o an obstacle whose side-step looks easier than the distance it is
# at is kept off by distance (the brake row): the side-step judges only the closest approach
SLOW_BAND_M = 3.0


@numba.njit(cache=True, error_model="numpy")
def _side_step_h(r0, r1, r2, w0, w1, w2, alpha, clearance):
    """The side-step barrier of one obstacle (approaching: r.w < 0): (h, tau, r_perp (3)).

    h = m + k alpha tau^2 / 2 - D_o, m = |r_perp| the miss distance of the straight
    relative line, tau = -r.w/|w|^2 the time to it; k = SIDE_STEP_SHARE.
    """
    ww = w0 * w0 + w1 * w1 + w2 * w2
    tau = -(r0 * w0 + r1 * w1 + r2 * w2) / ww
    p0, p1, p2 = r0 + tau * w0, r1 + tau * w1, r2 + tau * w2
    miss = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    return miss + 0.5 * SIDE_STEP_SHARE * alpha * tau * tau - clearance, tau, p0, p1, p2


@numba.njit(cache=True, error_model="numpy")
def _side_step1(r0, r1, r2, w0, w1, w2, alpha, clearance, flat=False, no_up=False):
    """(h, dh/dw (3), dh/dr . w) of :func:`_side_step_h`: dh/dt = dh/dr . w + dh/dw . a.

    dh/dr . w = -k alpha tau, dh/dw = tau r^_perp - k alpha tau (r + 2 tau w)/|w|^2. A full
    push a = alpha r^_perp gives dh/dt = alpha tau (1 - k - k alpha m/|w|^2) >= 0 while
    |w|^2 >= alpha m k/(1 - k): the vehicle can hold the barrier with authority to spare.
    Dead ahead (m = 0) the push goes up (east for an obstacle moving vertically); ``flat``
    (level flight, r and w horizontal): to the left of w, in the plane. ``no_up`` (a
    ceiling): an escape that would be mostly upward (dead ahead, or the obstacle passing
    below more than beside) goes sideways instead, level and across w: to the side the
    miss already is, else north (east for w along north), so that two obstacles from
    opposite sides agree on it.
    """
    h, tau, p0, p1, p2 = _side_step_h(r0, r1, r2, w0, w1, w2, alpha, clearance)
    miss = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    ww_h = w0 * w0 + w1 * w1
    if no_up and not flat and ww_h > 1e-6 * (ww_h + w2 * w2) \
            and p2 >= np.sqrt(p0 * p0 + p1 * p1):
        wh = np.sqrt(ww_h)
        q0, q1 = -w1 / wh, w0 / wh          # level, across w
        side = q0 * p0 + q1 * p1
        if side < 0.0 or (side == 0.0 and (q1 < -1e-9 or (abs(q1) <= 1e-9 and q0 < 0.0))):
            q0, q1 = -q0, -q1
        p0, p1, p2 = q0, q1, 0.0
    elif miss < 1e-6:
        # dead ahead: up, away from the ground and common to every level obstacle (two from
        # opposite sides agree on it); for a vertical one, east
        if flat:
            wh = max(np.sqrt(ww_h), 1e-12)
            p0, p1, p2 = -w1 / wh, w0 / wh, 0.0
        elif ww_h > 1e-6 * (ww_h + w2 * w2):
            p0, p1, p2 = 0.0, 0.0, 1.0
        else:
            p0, p1, p2 = 1.0, 0.0, 0.0
    else:
        p0, p1, p2 = p0 / miss, p1 / miss, p2 / miss
    ww = w0 * w0 + w1 * w1 + w2 * w2
    ka = SIDE_STEP_SHARE * alpha
    c = ka * tau / ww
    return (h, tau * p0 - c * (r0 + 2.0 * tau * w0), tau * p1 - c * (r1 + 2.0 * tau * w1),
            tau * p2 - c * (r2 + 2.0 * tau * w2), -ka * tau)


@numba.njit(cache=True, error_model="numpy")
def _obstacle_row(r0, r1, r2, w0, w1, w2, clearance, alpha, gamma, mass, drag, v, room_m,
                  flat=False, room_up_m=np.inf):
    """The better of braking and side-stepping for one obstacle, as g . u <= c.

    ``room_m``: height left above the floor barrier (inf: no floor). The floor takes
    away the escapes that need it: braking away from an obstacle above means
    descending, and a vehicle descending with an obstacle (w small, the side-step
    looking easy) must stop at the floor, after which the obstacle closes at its own
    vertical speed. So with the floor that near the side-step is judged with the
    vehicle's descent stopped, and braking downward is not an option. ``room_up_m``:
    height left below the ceiling barrier (inf: no ceiling), the mirror: braking away
    from an obstacle below is not an option, the side-step is judged with the climb
    stopped and never escapes upward (:func:`_side_step1` ``no_up``). ``flat``: r and w
    are horizontal (level flight, docs/paper-mapping.md item 27).
    """
    d = max(np.sqrt(r0 * r0 + r1 * r1 + r2 * r2), 1e-9)
    n0, n1, n2 = r0 / d, r1 / d, r2 / d
    dd = n0 * w0 + n1 * w1 + n2 * w2
    ww = w0 * w0 + w1 * w1 + w2 * w2
    q = max(ww - dd * dd, 0.0) / d
    root = np.sqrt(2.0 * alpha * max(d - clearance, 1e-4))
    h_brake = root + dd
    brake_margin_m = (d - clearance) - (dd * dd / (2.0 * alpha) if dd < 0.0 else 0.0)
    ceiling = np.isfinite(room_up_m)
    if np.isfinite(room_m) and n2 < -0.5:
        brake_margin_m = -np.inf             # braking away would fly into the floor
    if ceiling and n2 > 0.5:
        brake_margin_m = -np.inf             # braking away would fly into the ceiling
    s0, s1, s2 = w0, w1, w2                  # the relative velocity the side-step is judged on
    if np.isfinite(room_m) and v[2] < 0.0:
        s2 = w2 - v[2]                       # the vehicle's descent stops at the floor
    if ceiling and v[2] > 0.0:
        s2 = w2 - v[2]                       # its climb stops at the ceiling
    ss = s0 * s0 + s1 * s1 + s2 * s2
    approaching = (r0 * s0 + r1 * s1 + r2 * s2) < 0.0
    if (approaching and ss > 1e-9) or brake_margin_m == -np.inf:
        if not (approaching and ss > 1e-9):
            s0, s1, s2, ss = w0, w1, w2, ww
        if ss > 1e-9 and (r0 * s0 + r1 * s1 + r2 * s2) < 0.0:
            h_side, g0, g1, g2, drift = _side_step1(r0, r1, r2, s0, s1, s2, alpha, clearance,
                                                    flat, ceiling)
            if s2 != w2:
                g2 = 0.0                     # the judged vertical velocity is the obstacle's
            # the escape with the larger clearance under a full push (tau from the same line)
            tau = -(r0 * s0 + r1 * s1 + r2 * s2) / ss
            full = h_side + 0.5 * (1.0 - SIDE_STEP_SHARE) * alpha * tau * tau
            # the side-step plans for the closest approach only: an obstacle that is already
            # nearer than that approach will be (slow, dead ahead: tau large) is kept off by
            # the distance itself, the brake row, while that is still an escape
            if full > brake_margin_m and not (h_side > d - clearance
                                              and brake_margin_m != -np.inf
                                              and d - clearance < SLOW_BAND_M):
                # dh/dt = drift + g . a >= -gamma h, a = (u - D v)/m, never asking for
                # more than a full push gives
                rhs = min(-drift - gamma * h_side,
                          alpha * np.sqrt(g0 * g0 + g1 * g1 + g2 * g2))
                gdv = g0 * drag[0] * v[0] + g1 * drag[1] * v[1] + g2 * drag[2] * v[2]
                return -g0, -g1, -g2, -(mass * rhs + gdv)
    need = min(-gamma * h_brake - alpha * dd / root - q, alpha)
    drag_n = n0 * drag[0] * v[0] + n1 * drag[1] * v[1] + n2 * drag[2] * v[2]
    return -n0, -n1, -n2, -(mass * need + drag_n)
