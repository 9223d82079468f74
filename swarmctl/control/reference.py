"""The virtual leader: a shared reference r(t) for the formation's centroid, and the law of
(8)-(12) written in the frame that moves with it (docs/paper-mapping.md items 22-23).

No leader vehicle: every agent computes the same r(t), r'(t), r''(t) from the same
time-stamped command (start point, waypoints, speed, start time), so the reference is
common knowledge without any exchange. A route is a polyline from the start point
through the waypoints, its corners rounded by circular arcs, flown with a trapezoidal
speed profile along its arc length:

* along the path the speed ramps at ``a_max/sqrt(2)``; on an arc of radius R the
  lateral acceleration is v^2/R <= a_max/sqrt(2), so |r''| <= a_max everywhere;
* R = V^2 / (a_max/sqrt(2)) at each corner, smaller where the legs are too short
  for it (the arc's tangent length is at most half of each leg), and the cruise
  speed is then lowered to sqrt(a_lat R) so the bound holds there too;
* a ``loop`` route closes on itself after the first waypoint and never stops.

The limits (:func:`reference_limits`) come from the actuator envelope the safety layer
plans with: it reserves ``brake_fraction`` of the omnidirectional acceleration for its
barriers, so the feed-forward m r'' may use only the rest, and the formation's speed must
let the barriers' braking stop it within the obstacle detection range.

:func:`moving_frame_step` is the law in the moving frame q_i = p_i - r(t): the sliding
variable uses p'_i - r', obstacles move at v^o_k - r', the slot term pulls each vehicle
weakly toward r + c_i, the feed-forward is m_i r'', with ``level`` the distance
potentials act on horizontal distances while a PD law holds each altitude, and without it
an altitude band (:mod:`swarmctl.control.band`) pulls each height back into its band. Pure: numpy,
no I/O, no clock; the simulator and every agent call the same function.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .band import AltitudeBand, band_gradient
from .path import MIN_LEG_M, Line, ReferenceError, piece_state, pieces
from .position import ControlGains, ControlOutput, Geometry, control_step


# --- limits ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceLimits:
    speed_max_mps: float
    accel_max_mps2: float


def reference_limits(accel_omni_mps2, brake_fraction: float, detect_range_m: float,
                     obstacle_clearance_m: float) -> ReferenceLimits:
    """Speed and acceleration bounds of r(t) that keep the safety layer's margins.

    ``accel_omni_mps2``: each airframe's acceleration available in every direction from
    hover (the envelope the barriers plan with). The barriers assume alpha =
    brake_fraction * a_omni for braking, so the feed-forward may take a_max =
    (1 - brake_fraction) min a_omni. Speed: braking at alpha from v must stop short of an
    obstacle first seen at the detection range R: v^2 / (2 alpha) <= R - D_o.
    """
    a = float(np.min(np.atleast_1d(accel_omni_mps2)))
    alpha = brake_fraction * a
    a_max = (1.0 - brake_fraction) * a if brake_fraction < 1.0 else 0.0
    room = max(detect_range_m - obstacle_clearance_m, 0.0)
    return ReferenceLimits(math.sqrt(2.0 * alpha * room), a_max)


def check_speed(speed_mps: float, limits: ReferenceLimits) -> None:
    """Refuse a speed above the limit, with the reason in one line."""
    if not (math.isfinite(speed_mps) and speed_mps > 0):
        raise ReferenceError(f"speed {speed_mps!r} must be a positive number")
    if speed_mps > limits.speed_max_mps + 1e-9:
        raise ReferenceError(
            f"speed {speed_mps:g} m/s exceeds {limits.speed_max_mps:.2f} m/s, the most the safety "
            f"layer's braking can stop within the obstacle detection range")
    if limits.accel_max_mps2 <= 0:
        raise ReferenceError("no acceleration left for the reference (safety.brake_fraction = 1)")


def brake_to_rest(start_enu_m, velocity_enu_mps, accel_max_mps2: float):
    """Where and when r(t), at ``start_enu_m`` moving at ``velocity_enu_mps``, comes to rest
    braking in a straight line at ``accel_max_mps2``: (stop point, brake time s). At rest
    already: (the start, 0)."""
    p = np.asarray(start_enu_m, float)
    v = np.asarray(velocity_enu_mps, float)
    speed = float(np.linalg.norm(v))
    if not speed > _MIN_SPEED_MPS:
        return p.copy(), 0.0
    t_b = speed / accel_max_mps2
    return p + 0.5 * v * t_b, t_b


_MIN_SPEED_MPS = 1e-9


@dataclass(frozen=True)
class Route:
    """A reference route: start point, waypoints, cruise speed, start time (vehicle time).

    ``start_velocity_enu_mps`` (a route that replaces a moving one): at ``t_start_s`` r(t)
    is on the start moving at this velocity; it first brakes in a straight line at
    ``accel_max_mps2`` to rest (r and r' continuous, |r''| <= a_max), then flies the
    waypoints from that stop point. Without waypoints the route is that stop alone (or,
    from rest, a hold on the start)."""

    start_enu_m: tuple
    waypoints_enu_m: tuple
    speed_mps: float
    t_start_s: float
    loop: bool
    accel_max_mps2: float
    start_velocity_enu_mps: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if self.accel_max_mps2 <= 0 or self.speed_mps <= 0:
            raise ReferenceError("speed and acceleration must be positive")
        v0 = np.asarray(self.start_velocity_enu_mps, float).reshape(3)
        if not np.all(np.isfinite(v0)):
            raise ReferenceError("the start velocity must be finite")
        a_lat = self.accel_max_mps2 / math.sqrt(2.0)
        r_turn = self.speed_mps ** 2 / a_lat
        p_stop, t_brake = brake_to_rest(self.start_enu_m, v0, self.accel_max_mps2)
        wps = [np.asarray(w, float) for w in self.waypoints_enu_m]
        if self.loop and len(wps) < 2:
            raise ReferenceError("a loop needs at least two waypoints")
        if not wps:
            lead, cycle, radii = [], [], []
        elif self.loop:
            # lead-in: start -> w1 -> middle of w1 w2 (the corner at w1 rounded as in the loop
            # would not join the lead-in); then the closed polygon from that middle point
            mid = 0.5 * (wps[0] + wps[1])
            on_first = float(np.linalg.norm(wps[0] - p_stop)) < MIN_LEG_M
            lead, r_lead = pieces([p_stop, mid] if on_first else [p_stop, wps[0], mid],
                                   r_turn, closed=False)
            cycle, r_cyc = pieces(wps, r_turn, closed=True)
            radii = r_lead + r_cyc
        else:
            lead, radii = pieces([p_stop] + wps, r_turn, closed=False)
            cycle = []
        speed = self.speed_mps
        for r in radii:
            speed = min(speed, math.sqrt(a_lat * r))
        object.__setattr__(self, "_lead", lead)
        object.__setattr__(self, "_cycle", cycle)
        object.__setattr__(self, "_lead_len", float(sum(p.length for p in lead)))
        object.__setattr__(self, "_cycle_len", float(sum(p.length for p in cycle)))
        object.__setattr__(self, "_v", speed)
        object.__setattr__(self, "_a", a_lat)     # along-path ramp, the same share of a_max
        object.__setattr__(self, "_v0", v0)
        object.__setattr__(self, "_stop", p_stop)
        object.__setattr__(self, "_t_brake", t_brake)
        object.__setattr__(self, "_brake_len", 0.5 * float(np.linalg.norm(v0)) * t_brake)

    @property
    def cruise_speed_mps(self) -> float:
        """The speed flown: the requested one, or less where a corner's arc had to shrink."""
        return self._v

    @property
    def stop_enu_m(self) -> np.ndarray:
        """Where the brake from ``start_velocity_enu_mps`` ends (the start, from rest)."""
        return self._stop.copy()

    @property
    def brake_s(self) -> float:
        """How long r(t) brakes before the waypoints (0 from rest)."""
        return self._t_brake

    @property
    def brake_m(self) -> float:
        """How far r(t) brakes before the waypoints (0 from rest)."""
        return self._brake_len

    @property
    def length_m(self) -> float:
        """Path length: the brake, then the waypoints (a loop: the lead-in plus one lap)."""
        return self._brake_len + self._lead_len + self._cycle_len

    @property
    def duration_s(self) -> float:
        """Time from start to rest at the goal (inf for a loop)."""
        if self.loop:
            return math.inf
        v, a, L = self._v, self._a, self._lead_len
        if L <= 0.0:
            return self._t_brake
        if L >= v * v / a:
            return self._t_brake + L / v + v / a
        return self._t_brake + 2.0 * math.sqrt(L / a)

    @property
    def end_s(self) -> float:
        return self.t_start_s + self.duration_s

    def _profile(self, tau):
        """(s, s', s'') of the trapezoidal speed profile at tau >= 0 after the start."""
        v, a = self._v, self._a
        if self.loop:
            t1 = v / a
            if tau < t1:
                return 0.5 * a * tau * tau, a * tau, a
            return 0.5 * v * t1 + v * (tau - t1), v, 0.0
        L = self._lead_len
        if L >= v * v / a:
            t1, t2 = v / a, L / v
            if tau < t1:
                return 0.5 * a * tau * tau, a * tau, a
            if tau < t2:
                return 0.5 * v * t1 + v * (tau - t1), v, 0.0
            tt = min(tau, t2 + t1) - t2
            return 0.5 * v * t1 + v * (t2 - t1) + v * tt - 0.5 * a * tt * tt, max(v - a * tt, 0.0), \
                (-a if tau < t2 + t1 else 0.0)
        th = math.sqrt(L / a)
        if tau < th:
            return 0.5 * a * tau * tau, a * tau, a
        tt = min(tau, 2.0 * th) - th
        return 0.5 * a * th * th + a * th * tt - 0.5 * a * tt * tt, max(a * (th - tt), 0.0), \
            (-a if tau < 2.0 * th else 0.0)

    def _locate(self, s):
        if s < self._lead_len or not self._cycle:
            parts, s = self._lead, min(s, self._lead_len)
        else:
            parts, s = self._cycle, (s - self._lead_len) % self._cycle_len
        for pc in parts:
            if s <= pc.length:
                return pc, s
            s -= pc.length
        return parts[-1], parts[-1].length

    def _brake_state(self, tau):
        """(r, r', r'') of the brake at tau < brake_s after the start (before the start: on
        its way to the start at the start velocity)."""
        p0, v0 = np.asarray(self.start_enu_m, float), self._v0
        if tau <= 0.0:
            return p0 + v0 * tau, v0.copy(), np.zeros(3)
        dec = -self.accel_max_mps2 * v0 / float(np.linalg.norm(v0))
        return p0 + v0 * tau + 0.5 * dec * tau * tau, v0 + dec * tau, dec

    def state(self, t_s: float):
        """(r, r', r'') at vehicle time ``t_s``: at rest on the start before t_start_s (a
        braking route: arriving there at its start velocity), at rest on the goal after
        the end."""
        tau = t_s - self.t_start_s
        if self._t_brake > 0.0:
            if tau < self._t_brake:
                return self._brake_state(tau)
            tau -= self._t_brake
        if tau <= 0.0 or not (self._lead or self._cycle):
            return self._stop.copy(), np.zeros(3), np.zeros(3)
        s, sd, sdd = self._profile(tau)
        pc, s_local = self._locate(s)
        p, t, k = piece_state(pc, s_local)
        return p, t * sd, t * sdd + k * sd * sd

    def progress_m(self, t_s: float) -> float:
        """Arc length r(t) has flown at ``t_s`` (0 before the start, ``length_m`` at the
        goal; a loop counts on past one lap)."""
        tau = t_s - self.t_start_s
        if tau <= 0.0:
            return 0.0
        if self._t_brake > 0.0:
            if tau < self._t_brake:
                return float(np.linalg.norm(self._brake_state(tau)[0] - np.asarray(
                    self.start_enu_m, float)))
            tau -= self._t_brake
        if tau <= 0.0 or not (self._lead or self._cycle):
            return self._brake_len
        s = self._profile(tau)[0]
        return self._brake_len + (s if self.loop else min(s, self._lead_len))

    def points_enu_m(self, step_m: float = 5.0) -> np.ndarray:
        """The path as a polyline (K,3): start, (the brake's stop point,) every ``step_m``
        of arc length (finer on the arcs), goal; a loop: the lead-in and one lap."""
        out = [np.asarray(self.start_enu_m, float)]
        if self._t_brake > 0.0:
            out.append(self._stop.copy())
        for pc in list(self._lead) + list(self._cycle):
            step = step_m if isinstance(pc, Line) else min(step_m, 0.2 * pc.radius)
            k = max(int(math.ceil(pc.length / max(step, 1e-3))), 1)
            out += [piece_state(pc, pc.length * q / k)[0] for q in range(1, k + 1)]
        return np.array(out)

    def spec(self) -> dict:
        """The constructor's arguments as plain JSON types (:func:`route_from_spec` rebuilds
        the same route: what an observer needs to compute the same r(t))."""
        return {"start_enu_m": [float(x) for x in self.start_enu_m],
                "waypoints_enu_m": [[float(x) for x in w] for w in self.waypoints_enu_m],
                "speed_mps": float(self.speed_mps), "t_start_s": float(self.t_start_s),
                "loop": bool(self.loop), "accel_max_mps2": float(self.accel_max_mps2),
                "start_velocity_enu_mps": [float(x) for x in self._v0]}


@dataclass(frozen=True)
class Hold:
    """The reference at rest at one point (before any route, or after a velocity command)."""

    point_enu_m: tuple

    def state(self, t_s: float):
        return np.asarray(self.point_enu_m, float), np.zeros(3), np.zeros(3)

    @property
    def end_s(self) -> float:
        return -math.inf

    length_m = 0.0
    loop = False

    def progress_m(self, t_s: float) -> float:
        return 0.0

    def points_enu_m(self, step_m: float = 5.0) -> np.ndarray:
        return np.asarray(self.point_enu_m, float).reshape(1, 3)


def route_from_spec(spec: dict) -> Route:
    """The Route of :meth:`Route.spec` (raises ReferenceError / KeyError / TypeError /
    ValueError on a malformed one; no start velocity: from rest)."""
    return Route(tuple(float(x) for x in spec["start_enu_m"]),
                 tuple(tuple(float(x) for x in w) for w in spec["waypoints_enu_m"]),
                 float(spec["speed_mps"]), float(spec["t_start_s"]), bool(spec["loop"]),
                 float(spec["accel_max_mps2"]),
                 tuple(float(x) for x in spec.get("start_velocity_enu_mps") or (0.0, 0.0, 0.0)))


def velocity_route(start_enu_m, velocity_enu_mps, duration_s: float, t_start_s: float,
                   accel_max_mps2: float, start_velocity_enu_mps=(0.0, 0.0, 0.0)) -> Route:
    """``formation velocity``: move at ``velocity_enu_mps`` for ``duration_s`` (at cruise
    speed; the ramps add |v|/a), i.e. a straight route to p + v duration, p the start (or,
    replacing a moving reference, where its brake from ``start_velocity_enu_mps`` ends)."""
    v = np.asarray(velocity_enu_mps, float)
    speed = float(np.linalg.norm(v))
    if not speed > 0:
        raise ReferenceError("velocity must not be zero")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ReferenceError("duration must be a positive number of seconds")
    stop, _ = brake_to_rest(start_enu_m, start_velocity_enu_mps, accel_max_mps2)
    goal = stop + v * duration_s
    return Route(tuple(start_enu_m), (tuple(goal),), speed, t_start_s, False, accel_max_mps2,
                 tuple(float(x) for x in start_velocity_enu_mps))


# --- the law in the moving frame ------------------------------------------------------------
@dataclass(frozen=True)
class MissionParams:
    """Options of :func:`moving_frame_step` (from ``formation`` of the config)."""

    level: bool = False                # plane horizontal: one altitude, potentials horizontal
    band: AltitudeBand | None = None   # heights above home (P^B, control/band.py; item 34)
    omega_rps: float = 1.0             # PD altitude law: omega^2 e + 2 omega e'
    altitude_sat_m: float = 3.0
    slot_gain_n_per_m: float = 0.0     # k_c of P^c = sum_i k_c H(q_i - c_i)
    slot_sat_m: float = 10.0           # H: quadratic within this error, linear beyond
    # centroid anchor (item 32): P^A = N k_A H(c - r), c the centroid of what is heard;
    # only without a slot term (which anchors each vehicle already)
    anchor_gain_n_per_m: float = 0.0
    anchor_sat_m: float = 3.0


def slot_gradient(p_enu_m, target_enu_m, k_n_per_m: float, sat_m: float, horizontal: bool):
    """grad_{p_i} P^c of the slot potential k H(p_i - tau_i) (Huber: quadratic within
    ``sat_m``, linear beyond, so the force is continuous and at most k sat_m). NaN targets
    (no slot) give zero."""
    e = np.asarray(p_enu_m, float) - np.asarray(target_enu_m, float)
    e = np.where(np.isnan(e), 0.0, e)
    if horizontal:
        e[:, 2] = 0.0
    norm = np.linalg.norm(e, axis=1, keepdims=True)
    scale = np.where(norm > sat_m, sat_m / np.maximum(norm, 1e-12), 1.0)
    return k_n_per_m * e * scale


def slot_potential(p_enu_m, target_enu_m, k_n_per_m: float, sat_m: float, horizontal: bool):
    """P^c = sum_i k H(|p_i - tau_i|) (for tests: its gradient is :func:`slot_gradient`)."""
    e = np.asarray(p_enu_m, float) - np.asarray(target_enu_m, float)
    e = np.where(np.isnan(e), 0.0, e)
    if horizontal:
        e[:, 2] = 0.0
    x = np.linalg.norm(e, axis=1)
    h = np.where(x <= sat_m, 0.5 * x * x, sat_m * (x - 0.5 * sat_m))
    return float(k_n_per_m * h.sum())


def altitude_force(z_m, vz_mps, z_cmd_m, vz_ref_mps, az_ref_mps2, mass_kg, drag_z, mp: MissionParams):
    """u_z of the PD altitude law: m (r''_z - omega^2 sat(e) - 2 omega (z' - r'_z)) + D_z z',
    e = z - z_cmd (the drag cancelled as (12) cancels it)."""
    w = mp.omega_rps
    e = np.clip(np.asarray(z_m, float) - z_cmd_m, -mp.altitude_sat_m, mp.altitude_sat_m)
    return mass_kg * (az_ref_mps2 - w * w * e - 2.0 * w * (vz_mps - vz_ref_mps)) + drag_z * vz_mps


def moving_frame_step(p_enu_m, v_enu_mps, h_mps, h_slot_mps, obs_p_enu_m, obs_v_enu_mps,
                      pairs_i, pairs_j, desired_m, attract, drag_nspm, mass_kg, dt_s,
                      gains: ControlGains, geom: Geometry, ref, slots_enu_m, mp: MissionParams,
                      s_override=None, comm_radius_m=None, centroid_enu_m=None, home_z_m=None):
    """(8)-(13) in the frame moving with r(t), for every listed vehicle.

    ``ref`` = (r, r', r'') (3-vectors), ``slots_enu_m`` (N,3) slot offsets c_i (NaN rows or
    None: no slot term), ``h_slot_mps`` the filter state (13) of the slot term's share of
    v_hat (None: starts at its input). Returns (ControlOutput with u of the moving-frame law,
    next h_slot). With ``mp.level`` the potentials see horizontal distances (P o Pi) and u_z
    is the PD altitude law toward r_z. Otherwise ``mp.band`` adds the band potential P^B of
    each height above ``home_z_m`` (scalar or (N,); None: no band) to the slot or anchor
    term, in v_hat and u alike (item 34).
    ``comm_radius_m`` (E,): each pair's Delta_ij of a mixed fleet (None: the one Delta).
    Without a slot term and with ``mp.anchor_gain_n_per_m`` > 0 the centroid anchor
    grad_{p_i} P^A = k_A sat(c_i - r) takes the slot term's place (item 32); c_i is
    ``centroid_enu_m`` (N,3; NaN rows: no anchor) or, None, the mean of the listed rows.
    """
    p = np.asarray(p_enu_m, float)
    v = np.asarray(v_enu_mps, float)
    n = p.shape[0]
    r, rd, rdd = (np.asarray(x, float).reshape(3) for x in ref)
    mass = np.broadcast_to(np.asarray(mass_kg, float), (n,))
    drag = np.broadcast_to(np.asarray(drag_nspm, float), (n, 3))
    obs_p = np.asarray(obs_p_enu_m, float).reshape(-1, 3)
    obs_v = np.asarray(obs_v_enu_mps, float).reshape(-1, 3)
    no_slot = slots_enu_m is None or mp.slot_gain_n_per_m <= 0
    if no_slot:
        g_slot = np.zeros((n, 3))
    else:
        g_slot = slot_gradient(p, r + np.asarray(slots_enu_m, float), mp.slot_gain_n_per_m,
                               mp.slot_sat_m, mp.level)
    if mp.anchor_gain_n_per_m > 0 and no_slot:
        c = (np.broadcast_to(p.mean(axis=0), (n, 3)) if centroid_enu_m is None
             else np.asarray(centroid_enu_m, float).reshape(n, 3))
        g_slot = slot_gradient(c, np.broadcast_to(r, (n, 3)), mp.anchor_gain_n_per_m,
                               mp.anchor_sat_m, mp.level)
    if mp.band is not None and not mp.level and home_z_m is not None:
        g_slot = g_slot + band_gradient(p[:, 2], home_z_m, mp.band)
    h_slot = -g_slot if h_slot_mps is None else np.where(np.isnan(h_slot_mps), -g_slot, h_slot_mps)
    # the kernel's s = v_k - h is then p' - r' - h_slot - h_P: (8) in the moving frame with
    # the slot term's share of v_hat filtered as (13) filters the rest
    v_k = v - rd - h_slot
    p_k = p
    if mp.level:
        # P o Pi: every vehicle and every obstacle seen at the reference height r_z, so the
        # pair and obstacle potentials act on horizontal distances and velocities (item 27:
        # an obstacle above or below the plane is kept delta_o away horizontally)
        p_k = p.copy()
        p_k[:, 2] = r[2]
        obs_p = obs_p.copy()
        obs_p[:, 2] = r[2]
        obs_v = obs_v.copy()
        obs_v[:, 2] = rd[2]          # moving-frame velocity v^o - r': no vertical part
    out = control_step(p_k, v_k, h_mps, obs_p, obs_v - rd, pairs_i, pairs_j, desired_m, attract,
                       drag, dt_s, gains, geom, s_override=s_override, comm_radius_m=comm_radius_m)
    u = out.u_n - g_slot + drag * (v - v_k) + mass[:, None] * rdd
    if mp.level:
        u[:, 2] = altitude_force(p[:, 2], v[:, 2], r[2], rd[2], rdd[2], mass, drag[:, 2], mp)
    k = 1.0 - math.exp(-dt_s / gains.filter_lambda_s)
    h_slot_next = h_slot + k * (-g_slot - h_slot)
    return ControlOutput(u, out.s_mps, out.h_next_mps, out.v_hat_mps, out.field), h_slot_next


__all__ = ["Hold", "MissionParams", "brake_to_rest", "ReferenceError", "ReferenceLimits", "Route",
           "altitude_force", "check_speed", "moving_frame_step", "reference_limits",
           "route_from_spec", "slot_gradient", "slot_potential", "velocity_route"]
