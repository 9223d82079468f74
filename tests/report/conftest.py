"""Synthetic recordings on analytic trajectories with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from swarmctl.report import Recording

DT_S = 0.1
T_END_S = 20.0
DELTA_M = 50.0  # comm radius Delta
EPS_M = 0.5
SEP_M = 5.0  # delta_ij
OBS_SEP_M = 5.0  # delta^o
DESIRED_M = 40.0  # d_ij of every pair unless a fixture gives its own


def lambda2_band(p_enu_m: np.ndarray, comm_radius_m: float, min_sep_m: float, eps_m: float) -> np.ndarray:
    """Reference lambda2 of the graph of eq (6), per sample (eigvalsh)."""
    d = np.linalg.norm(p_enu_m[:, :, None, :] - p_enu_m[:, None, :, :], axis=-1)
    a = ((d > min_sep_m + eps_m) & (d < comm_radius_m - eps_m)).astype(float)
    lap = np.einsum("tij->ti", a)[:, :, None] * np.eye(a.shape[1]) - a
    return np.linalg.eigvalsh(lap)[:, 1]


def make_recording(p: np.ndarray, v: np.ndarray, *, obstacles: dict[str, np.ndarray] | None = None,
                   t: np.ndarray | None = None, ids: list[int] | None = None, case: str = "synthetic",
                   initial_edges=None, desired_m=None, sat_thrust=None, sat_tilt=None, events=None,
                   model: str = "6dof", lambda2=None) -> Recording:
    T, N, _ = p.shape
    t = np.arange(T) * DT_S if t is None else t
    ids = list(range(1, N + 1)) if ids is None else ids
    obstacles = obstacles or {}
    po = np.stack(list(obstacles.values()), axis=1) if obstacles else np.zeros((T, 0, 3))
    if initial_edges is None:
        d0 = np.linalg.norm(p[0][:, None] - p[0][None], axis=-1)
        initial_edges = [tuple(sorted((ids[i], ids[j]))) for i in range(N) for j in range(i + 1, N)
                         if SEP_M + EPS_M < d0[i, j] < DELTA_M - EPS_M]
    if desired_m is None:   # the design's d_ij, independent of the trajectory: 40 m for all
        desired_m = np.full((N, N), DESIRED_M) - DESIRED_M * np.eye(N)
    rng = np.random.default_rng(0)
    euler_des = 0.1 * np.sin(t)[:, None, None] * np.ones((T, N, 3))
    return Recording(
        case=case, model=model, vehicle_ids=ids, obstacle_ids=list(obstacles),
        t_s=t, p_enu_m=p, v_enu_mps=v, obstacle_p_enu_m=po,
        euler_rad=euler_des + 0.01 * rng.standard_normal((T, N, 3)) * np.exp(-t)[:, None, None],
        euler_des_rad=euler_des,
        thrust_n=9.81 * 1.5 + np.cos(t)[:, None] * np.ones((T, N)),
        torque_nm=0.05 * np.sin(3 * t)[:, None, None] * np.ones((T, N, 3)),
        u_n=np.zeros((T, N, 3)),
        sat_thrust=np.zeros((T, N), bool) if sat_thrust is None else sat_thrust,
        sat_tilt=np.zeros((T, N), bool) if sat_tilt is None else sat_tilt,
        lambda2=lambda2_band(p, DELTA_M, SEP_M, EPS_M) if lambda2 is None else lambda2,
        comm_radius_m=DELTA_M, min_separation_m=SEP_M, obstacle_min_separation_m=OBS_SEP_M, eps_m=EPS_M,
        desired_m=desired_m, initial_edges=initial_edges, wall_time_s=5.0,
        events=[{"t_s": 0.0, "kind": "command", "text": "takeoff"}] if events is None else events,
    )


@pytest.fixture
def separating() -> Recording:
    """3 UAVs. v1 fixed at (0,0,10); v2 = (10+3t, 0, 10) so ||p12|| = 10+3t reaches
    Delta-eps = 49.5 at t = 13.1667 s; v3 = (3, 20-1.5t, 10) so ||p13|| has min 3 m
    near t = 13.33 s and ||p13|| <= delta=5 for t in [10.667, 16]."""
    t = np.arange(int(round(T_END_S / DT_S)) + 1) * DT_S
    T = t.size
    p = np.zeros((T, 3, 3))
    v = np.zeros((T, 3, 3))
    p[:, 0] = [0, 0, 10]
    p[:, 1, 0], p[:, 1, 2], v[:, 1, 0] = 10 + 3 * t, 10, 3.0
    p[:, 2, 0], p[:, 2, 1], p[:, 2, 2], v[:, 2, 1] = 3, 20 - 1.5 * t, 10, -1.5
    sat_thrust = np.zeros((T, 3), bool)
    sat_thrust[:50, 0] = True  # 50 of 201 samples
    sat_tilt = np.zeros((T, 3), bool)
    sat_tilt[::4, 1] = True  # 51 of 201
    sat_tilt[:50, 0] = True  # overlaps thrust on v1 -> any = 50/201
    sat_tilt[150:, 0] = True  # v1 any = 101/201
    events = [{"t_s": 12.0, "kind": "alert", "text": "link degraded"},
              {"t_s": 1.0, "kind": "command", "text": "formation square"},
              {"t_s": 0.0, "kind": "command", "text": "takeoff"}]
    return make_recording(p, v, t=t, case="separating", sat_thrust=sat_thrust, sat_tilt=sat_tilt, events=events)


@pytest.fixture
def obstacle_pass() -> Recording:
    """3 UAVs translating at (2,0,0) m/s in a rigid triangle; x = -20 + 2t.
    Obstacle 'o1' fixed at (0,-7,10): v1 (y=0) passes it at min 7 m at t = 10 s.
    Obstacle 'o2' fixed at (0,33,10): v2 (y=30) passes it at min 3 m at t = 10 s,
    inside delta_o = 5 m for |x| <= 4, i.e. t in [8, 12] s."""
    t = np.arange(int(round(T_END_S / DT_S)) + 1) * DT_S
    T = t.size
    x = -20 + 2 * t
    p = np.zeros((T, 3, 3))
    for n, (dx, y) in enumerate([(0.0, 0.0), (0.0, 30.0), (20.0, 15.0)]):
        p[:, n, 0], p[:, n, 1], p[:, n, 2] = x + dx, y, 10.0
    v = np.zeros((T, 3, 3))
    v[:, :, 0] = 2.0
    o1 = np.tile([0.0, -7.0, 10.0], (T, 1))
    o2 = np.tile([0.0, 33.0, 10.0], (T, 1))
    # designed as the rigid triangle it flies: d12 = 30, d13 = d23 = 25 m
    desired = np.array([[0.0, 30.0, 25.0], [30.0, 0.0, 25.0], [25.0, 25.0, 0.0]])
    return make_recording(p, v, t=t, case="obstacle_pass", obstacles={"o1": o1, "o2": o2}, ids=[1, 2, 3],
                          desired_m=desired)


def regroup_x_m(t):
    """Vehicle 2's x in ``regrouping``: 30 m out to 60 m and back, at rest at both ends."""
    return 30.0 + 30.0 * np.sin(np.pi * np.asarray(t) / T_END_S) ** 2


@pytest.fixture
def regrouping() -> Recording:
    """3 UAVs. v1 fixed at (0,0,10), v3 at (0,20,10); v2 = (x(t), 0, 10) with
    x = 30 + 30 sin^2(pi t / 20): 30 m -> 60 m at t = 10 s -> 30 m at t = 20 s, at rest at
    both ends. Edge 2-3 leaves the band (||p23|| >= 49.5) at x = sqrt(49.5^2 - 20^2) and 1-2
    at x = 49.5, so lambda2 is 0 in the middle and 3 (K3) again at the end; no pair comes
    within delta; the design's d_ij are the distances it ends at: only objective (1)
    fails, and only in the middle."""
    t = np.arange(int(round(T_END_S / DT_S)) + 1) * DT_S
    T = t.size
    p = np.zeros((T, 3, 3))
    v = np.zeros((T, 3, 3))
    p[:, 0] = [0.0, 0.0, 10.0]
    p[:, 2] = [0.0, 20.0, 10.0]
    p[:, 1, 0], p[:, 1, 2] = regroup_x_m(t), 10.0
    v[:, 1, 0] = 30.0 * np.pi / T_END_S * np.sin(2 * np.pi * t / T_END_S)
    d23 = float(np.hypot(30.0, 20.0))
    desired = np.array([[0.0, 30.0, 20.0], [30.0, 0.0, d23], [20.0, d23, 0.0]])
    return make_recording(p, v, t=t, case="regrouping", desired_m=desired)
