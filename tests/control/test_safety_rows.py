"""Every row of the safety layer (swarmctl/control/safety.py) against an independent
reference: each vehicle's filtered u is the closest point to u_nom of the half-spaces
written from the barriers' physics (tests/control/safety_reference.py) and the envelope,
found by brute force. The scenes give each row kind something to do: separation and
connectivity rows of pairs with different braking (the split in proportion to it),
the floor, the ceiling and the fence, a lookahead, a known disturbance, per-axis drag,
the hear range, the order in which rows give way when they cannot all hold, and the
floor-and-ceiling-only filter of the paper's law."""
import numpy as np
import pytest

import safety_reference as ref
from swarmctl.control import safety

G = 9.81
M = np.array([0.5, 0.6, 0.55, 0.45])
T_MIN, T_MAX = 0.05 * M * G, 2.0 * M * G
TILT = np.radians([35.0, 28.0, 32.0, 30.0])
DRAG = np.array([[0.01, 0.02, 0.03], [0.02, 0.01, 0.015], [0.012, 0.018, 0.02],
                 [0.015, 0.01, 0.025]])
NO_OBS = np.zeros((0, 3))


def _params(**kw):
    base = dict(comm_limit_m=40.0, separation_m=6.0, obstacle_clearance_m=5.4, gamma_ps=1.5,
                brake_fraction=0.6, lookahead_s=0.2, hear_range_m=45.0, floor_margin_m=1.0)
    return safety.SafetyParams(**{**base, **kw})


def _brakes(params, n=3):
    """alpha_i, alpha_up_i: brake_fraction of the envelope's omnidirectional and upward
    accelerations (module doc)."""
    omni, up = safety.envelope_accel_mps2(M[:n], T_MIN[:n], T_MAX[:n], TILT[:n])
    return params.brake_fraction * omni, params.brake_fraction * up


def _reference(p, v, u_nom, pairs, attract, params, floor=None, ceiling=None, dist=None,
               look=None, comm=None, brakes=None):
    """Per vehicle: (u*, active rows, infeasible code) of the layer, from the physics.

    Barriers are judged at p + look v (every position, the other vehicle's too, with the
    solved vehicle's lookahead). Rows: connectivity (initial edges heard), the ceiling and
    the fence, then separation (every pair heard), then the floor; a known force f moves
    each barrier's bound by -g . f. When the set is empty, the connectivity rows go first
    (code 1), then the ceiling and fence (3); still empty: 2."""
    p, v, u_nom = (np.asarray(x, float) for x in (p, v, u_nom))
    n = len(p)
    alpha, alpha_up = _brakes(params, n) if brakes is None else brakes
    gap = params.floor_margin_m
    out = []
    for k in range(n):
        lk = params.lookahead_s if look is None else look[k]
        q = p + lk * v
        connect_rows, high_rows, low_rows = [], [], []
        for e, (i, j) in enumerate(zip(*pairs)):
            if k not in (i, j):
                continue
            hear = params.hear_range_m if comm is None else comm[e]
            if np.linalg.norm(p[i] - p[j]) >= hear:
                continue
            o = j if i == k else i
            if attract[e]:
                limit = params.comm_limit_m if comm is None else \
                    comm[e] - (params.hear_range_m - params.comm_limit_m)
                connect_rows.append(ref.pair_row(q[k], v[k], q[o], v[o], limit, alpha[k],
                                                 alpha[o], params.gamma_ps, M[k], DRAG[k],
                                                 True))
            low_rows.append(ref.pair_row(q[k], v[k], q[o], v[o], params.separation_m,
                                         alpha[k], alpha[o], params.gamma_ps, M[k], DRAG[k],
                                         False))
        if ceiling is not None and np.isfinite(ceiling[k]):
            high_rows.append(ref.ceiling_row(q[k, 2], v[k, 2], ceiling[k] - gap, alpha[k],
                                             params.gamma_ps, M[k], DRAG[k, 2]))
        if np.isfinite(params.fence_radius_m):
            high_rows.append(ref.fence_row(q[k], v[k], params.fence_centre_m,
                                           params.fence_radius_m - gap, alpha[k],
                                           params.gamma_ps, M[k], DRAG[k]))
        if floor is not None and np.isfinite(floor[k]):
            low_rows.append(ref.floor_row(q[k, 2], v[k, 2], floor[k] + gap, alpha_up[k],
                                          params.gamma_ps, M[k], DRAG[k, 2]))
        f = np.zeros(3) if dist is None else np.asarray(dist[k], float)
        shift = [(g, c - g @ f) for g, c in connect_rows + high_rows + low_rows]
        envelope = ref.envelope_rows(M[k], T_MIN[k], T_MAX[k], TILT[k])
        nc, nh = len(connect_rows), len(high_rows)
        if all(g @ u_nom[k] <= c + 1e-7 for g, c in shift):
            out.append((u_nom[k], (), None))      # u_nom is safe: passed as it is
            continue
        for code, rows in ((0, shift), (1, shift[nc:]), (3, shift[nc + nh:])):
            if code == 1 and not nc or code == 3 and not nh:
                continue
            got = ref.closest_feasible_or_none(u_nom[k], rows + envelope)
            if got is not None:
                out.append((got[0], got[1], code))
                break
        else:
            out.append((None, (), 2))
    return out


def _layer(p, v, u_nom, pairs, attract, params, floor=None, ceiling=None, dist=None,
           look=None, comm=None, brakes=None, n_solve=None, obs=(NO_OBS, NO_OBS)):
    n = len(p)
    return safety.safety_filter(
        np.array(p, float), np.array(v, float), np.array(u_nom, float),
        np.array(pairs[0], int), np.array(pairs[1], int), np.array(attract, bool),
        obs[0], obs[1], np.full(n, np.nan) if floor is None else np.asarray(floor, float),
        M[:n], DRAG[:n], T_MIN[:n], T_MAX[:n], TILT[:n], params, n_solve=n_solve,
        brake_mps2=brakes, comm_radius_m=comm, disturbance_n=dist, lookahead_s=look,
        ceiling_z_m=ceiling)


def _check(out, want, n_active=None):
    """The layer's answer is the reference's; ``n_active``: how many rows each vehicle's
    optimum has active (the scene is the one it says)."""
    for k, (u, rows, code) in enumerate(want):
        assert out.infeasible[k] == (0 if code is None else code), k
        assert out.active[k] == (code is not None), k
        if u is not None:
            np.testing.assert_allclose(out.u_n[k], u, atol=2e-5, err_msg=f"vehicle {k}")
        if n_active is not None:
            assert len(rows) == n_active[k], (k, rows)


# three vehicles: 0-1 an initial edge opening near R_c, 0-2 closing near D_s (not an
# initial edge), 1-2 an initial edge; 0 sinking toward its floor
P3 = np.array([[0.0, 0.0, 4.0], [36.0, 2.0, 8.0], [3.0, 9.0, 4.0]])
V3 = np.array([[-2.0, 1.0, -5.0], [3.0, 0.5, 1.0], [0.0, -9.0, 0.5]])
U3 = np.array([[-1.0, 0.5, 0.2], [0.8, 0.0, 0.3], [0.0, -0.5, 0.5]])
PAIRS3, ATTRACT3 = ([0, 0, 1], [1, 2, 2]), [True, False, True]
FLOOR3 = np.array([0.0, 0.0, 0.0])


def test_pairs_and_floor_each_vehicle_gets_the_closest_safe_input():
    """0: its initial edge to 1 opening near R_c, 2 closing on it fast and its floor
    below (three rows active); 1: the edge to 0; 2: its separation from 0. Different
    tilts give different alpha_i, so each pair row is split alpha_i/(alpha_i + alpha_j)."""
    params = _params()
    out = _layer(P3, V3, U3, PAIRS3, ATTRACT3, params, floor=FLOOR3)
    _check(out, _reference(P3, V3, U3, PAIRS3, ATTRACT3, params, floor=FLOOR3), (3, 1, 1))
    assert out.floor_margin_m == pytest.approx(P3[:, 2] - FLOOR3)
    assert np.isinf(out.ceiling_margin_m).all()


# every pair an initial edge, a floor, a ceiling and the fence for each vehicle: 0 climbs
# under its ceiling and flies out toward the fence, 1 sinks toward a raised floor
PA = np.array([[20.0, 15.0, 18.0], [8.0, 0.0, 12.0], [-10.0, -5.0, 25.0]])
VA = np.array([[4.0, 5.0, 3.5], [-1.0, 0.5, -4.0], [-4.0, 0.0, 2.0]])
UA = np.array([[0.5, 0.4, 0.8], [0.0, 0.0, -0.3], [-0.6, 0.2, 0.4]])
FLOOR_A, CEILING_A = np.array([0.0, 5.0, 0.0]), np.array([24.0, 40.0, 30.0])
DIST_A = np.array([[0.1, -0.2, 0.05], [0.0, 0.15, -0.1], [0.2, 0.0, 0.1]])
LOOK_A = np.array([0.15, 0.3, 0.1])
FENCE = dict(fence_centre_m=(5.0, -3.0), fence_radius_m=30.0)


@pytest.mark.parametrize("brakes, n_active", [
    (None, (3, 0, 1)),
    ((np.array([3.0, 2.5, 2.0]), np.array([4.0, 3.5, 3.0])), (3, 1, 1))])
def test_ceiling_fence_lookahead_and_a_known_force_each_vehicle_gets_the_closest_input(
        brakes, n_active):
    """Vehicle 0 has an initial edge, its ceiling (1 m margin) and the fence (R = 30 m, 1 m
    inside) active at once; rows judged at p + tau_i v with each vehicle's own lookahead
    and with the known force f_i in the acceleration (u - D v + f)/m. ``brakes``: the
    layer's (alpha, alpha_up) given, not derived from the envelope (vehicle 1's floor then
    binds)."""
    params = _params(**FENCE)
    kw = dict(floor=FLOOR_A, ceiling=CEILING_A, dist=DIST_A, look=LOOK_A, brakes=brakes)
    out = _layer(PA, VA, UA, ([0, 0, 1], [1, 2, 2]), [True] * 3, params, **kw)
    _check(out, _reference(PA, VA, UA, ([0, 0, 1], [1, 2, 2]), [True] * 3, params, **kw),
           n_active)
    assert out.ceiling_margin_m == pytest.approx(CEILING_A - PA[:, 2])
    assert out.floor_margin_m == pytest.approx(PA[:, 2] - FLOOR_A)


def test_only_the_first_n_solve_vehicles_are_filtered():
    """n_solve = 2: rows for vehicles 0 and 1 only (2 still counts as their neighbour)."""
    params = _params(**FENCE)
    kw = dict(floor=FLOOR_A, ceiling=CEILING_A, dist=DIST_A, look=LOOK_A)
    out = _layer(PA, VA, UA, ([0, 0, 1], [1, 2, 2]), [True] * 3, params, n_solve=2,
                 **{**kw, "look": LOOK_A[:2]})
    assert out.u_n.shape == (2, 3) and out.active.shape == (2,)
    want = _reference(PA, VA, UA, ([0, 0, 1], [1, 2, 2]), [True] * 3, params, **kw)
    _check(out, want[:2])


@pytest.mark.parametrize("dz_m, heard", [(36.0, False), (35.99, True)])
def test_a_pair_is_heard_only_inside_the_hear_range(dz_m, heard):
    """Delta = 45 m: a pair exactly 45 m apart (27 m east, 36 m up) is not heard (no row, u
    passes); 1 cm closer it is, and its connectivity barrier (beyond R_c = 40 m) brakes
    the opening along the line between them."""
    p = [[0.0, 10.0, 10.0], [27.0, 10.0, 10.0 + dz_m]]
    n = np.array([27.0, 0.0, dz_m]) / np.hypot(27.0, dz_m)
    v = [-n, n]
    u = np.zeros((2, 3))
    out = _layer(p, v, u, ([0], [1]), [True], _params(lookahead_s=0.0))
    assert out.active.tolist() == [heard, heard]
    if heard:
        assert out.u_n[0] @ n > 0.5 and out.u_n[1] @ n < -0.5       # toward each other
    else:
        assert np.array_equal(out.u_n, u)


def test_per_pair_delta_sets_each_pairs_hearing_and_connectivity_limit():
    """Delta_ij per pair (35, 50, 50 m) with Delta = 45 m and R_c = 40 m: each pair is heard
    within its own Delta_ij and its barrier sits the same 5 m below it (30, 45, 45 m)."""
    params = _params()
    p = np.array([[0.0, 0.0, 10.0], [27.0, 3.0, 10.0], [-20.0, 30.0, 12.0]])
    v = np.array([[-1.0, 0.5, 0.0], [2.5, 0.0, 0.5], [-4.95, 7.47, 0.0]])
    u = np.array([[-0.2, 0.1, 0.0], [0.3, 0.0, 0.0], [0.0, 0.3, 0.1]])
    comm = np.array([35.0, 50.0, 50.0])
    pairs = ([0, 0, 1], [1, 2, 2])
    out = _layer(p, v, u, pairs, [True] * 3, params, comm=comm)
    want = _reference(p, v, u, pairs, [True] * 3, params, comm=comm)
    _check(out, want, (2, 1, 1))
    one = _layer(p, v, u, pairs, [True] * 3, params)           # the one Delta: 40 m for all
    _check(one, _reference(p, v, u, pairs, [True] * 3, params))
    assert not np.allclose(one.u_n, out.u_n, atol=1e-3)


def test_connectivity_gives_way_first_when_a_pair_squeezes_a_vehicle():
    """Vehicle 0 opens away from 1 at 6 m/s near R_c (its edge needs a pull toward 1) while
    2 closes on it from 1's side at 6 m/s 8 m away (separation needs a push away from 1):
    no u holds both, the edge's row is dropped (code 1) and the separation row holds."""
    params = _params(lookahead_s=0.0)
    p = [[0.0, 0.0, 10.0], [38.0, 0.0, 10.0], [8.0, 0.0, 10.0]]
    v = [[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], [-9.0, 0.0, 0.0]]
    u = np.zeros((3, 3))
    out = _layer(p, v, u, ([0, 0], [1, 2]), [True, False], params)
    want = _reference(p, v, u, ([0, 0], [1, 2]), [True, False], params)
    assert want[0][2] == 1
    _check(out, want)
    assert out.u_n[0, 0] < -0.5                          # away from 2, though it loses 1


def test_the_ceiling_and_fence_give_way_before_a_separation_row():
    """Vehicle 0 flies out toward the fence (R = 30 m) at 6 m/s and its barrier needs an
    inward pull, while 1 closes on it from inside at 6 m/s: the fence row is dropped
    (code 3), the separation row holds. A third vehicle squeezed between two closing
    pairs has nothing to drop: code 2."""
    params = _params(lookahead_s=0.0, fence_centre_m=(0.0, 0.0), fence_radius_m=30.0)
    p = [[26.0, 0.0, 10.0], [18.0, 0.0, 10.0]]
    v = [[6.0, 0.0, 0.0], [12.0, 0.0, 0.0]]
    u = np.zeros((2, 3))
    out = _layer(p, v, u, ([0], [1]), [False], params)
    want = _reference(p, v, u, ([0], [1]), [False], params)
    assert want[0][2] == 3
    _check(out, want)
    squeeze = _layer([[0.0, 0.0, 10.0], [8.0, 0.0, 10.0], [-8.0, 0.0, 10.0]],
                     [[0.0, 0.0, 0.0], [-9.0, 0.0, 0.0], [9.0, 0.0, 0.0]], np.zeros((3, 3)),
                     ([0, 0], [1, 2]), [True, False], _params(lookahead_s=0.0))
    assert squeeze.infeasible[0] == 2 and squeeze.active[0]


def test_on_the_fence_axis_the_fence_row_has_no_direction_and_the_floor_still_holds():
    """At the fence's centre (horizontal distance 0, at rest horizontally) the fence row is
    0 . u <= c with c > 0: it asks nothing, and the floor row after it still brakes a
    descent, solved (code 0), a_z = need of the floor barrier."""
    params = _params(lookahead_s=0.0, fence_centre_m=(5.0, -3.0), fence_radius_m=30.0)
    p, v, u = [[5.0, -3.0, 6.0]], [[0.0, 0.0, -6.0]], [[0.0, 0.0, 0.0]]
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]))
    alpha, alpha_up = _brakes(params, 1)
    floor_row = ref.floor_row(6.0, -6.0, 1.0, alpha_up[0], params.gamma_ps, M[0], DRAG[0, 2])
    want, rows = ref.closest_feasible(u[0], [floor_row] + ref.envelope_rows(M[0], T_MIN[0],
                                                                            T_MAX[0], TILT[0]))
    assert rows == (0,) and out.active[0] and out.infeasible[0] == 0
    np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)
    assert out.u_n[0, 2] > 0.5


def test_the_floor_and_ceiling_filter_keeps_the_height_band_and_nothing_else():
    """floor_ceiling_filter (the paper's law flown with the height band kept): each vehicle
    on its own, only its floor and ceiling rows, with the given brakes and lookahead;
    a neighbour 1 m away changes nothing. Vehicle 0 sinks toward its floor with a nominal
    push beyond the tilt envelope (the floor and a side of the envelope meet), 1 climbs
    under its ceiling."""
    params = _params()
    p = np.array([[0.0, 0.0, 5.0], [1.0, 0.0, 19.0]])
    v = np.array([[0.5, 0.0, -5.0], [-0.5, 0.0, 3.5]])
    u = np.array([[5.0, 0.0, 0.0], [0.0, 0.1, 0.2]])
    floor, ceiling = np.array([0.0, 0.0]), np.array([40.0, 24.0])
    brakes = (np.array([3.0, 2.5]), np.array([4.0, 3.5]))
    look = np.array([0.1, 0.25])
    out = safety.floor_ceiling_filter(p, v, u, floor, M[:2], DRAG[:2], T_MIN[:2], T_MAX[:2],
                                      TILT[:2], params, brakes, lookahead_s=look,
                                      ceiling_z_m=ceiling)
    want = _reference(p, v, u, ((), ()), [], params, floor=floor, ceiling=ceiling, look=look,
                      brakes=brakes)
    _check(out, want, (2, 1))
    assert max(want[0][1]) >= 2                       # an envelope row is active for 0
    assert out.u_n[0, 2] > 0.0 and out.u_n[1, 2] < 0.0
    assert out.floor_margin_m == pytest.approx([5.0, 19.0])
    assert out.ceiling_margin_m == pytest.approx([35.0, 5.0])


def _obstacle_answer(p, v, u, op, ov, params, floor=np.nan, ceiling=np.nan, flat=False):
    """Vehicle 0's answer with obstacle rows: each obstacle heard (within
    obstacle_range_m at the lookahead) gives the obstacle row of
    swarmctl.control.safety_obstacle for r and w at p + look v (horizontal when flat,
    with the floor's and ceiling's room then infinite)."""
    alpha, alpha_up = _brakes(params, 1)
    lk, gap = params.lookahead_s, params.floor_margin_m
    q = np.asarray(p[0], float) + lk * np.asarray(v[0], float)
    rows = []
    for o, w_o in zip(op, ov):
        r = q - (np.asarray(o, float) + lk * np.asarray(w_o, float))
        if np.linalg.norm(r) > params.obstacle_range_m:
            continue
        w = np.asarray(v[0], float) - np.asarray(w_o, float)
        room = q[2] - floor - gap if np.isfinite(floor) else np.inf
        room_up = ceiling - gap - q[2] if np.isfinite(ceiling) else np.inf
        if flat:
            r[2], w[2], room, room_up = 0.0, 0.0, np.inf, np.inf
        g0, g1, g2, c = safety._obstacle_row(*r, *w, params.obstacle_clearance_m, alpha[0],
                                             params.gamma_ps, M[0], DRAG[0],
                                             np.asarray(v[0], float), room, flat, room_up)
        rows.append((np.array([g0, g1, g2]), c))
    if np.isfinite(floor):
        rows.append(ref.floor_row(q[2], v[0][2], floor + gap, alpha_up[0], params.gamma_ps,
                                  M[0], DRAG[0, 2]))
    return rows, ref.closest_feasible(u[0], rows + ref.envelope_rows(M[0], T_MIN[0], T_MAX[0],
                                                                     TILT[0]))


@pytest.mark.parametrize("flat", [False, True])
def test_obstacle_rows_are_judged_at_the_lookahead_within_their_range(flat):
    """Two obstacles closing on a vehicle above its floor, a third beyond the obstacle
    range (60 m at the lookahead): the answer is the closest point to the rows of the two
    heard ones, r and w taken at p + look v and horizontal in level flight."""
    params = _params(obstacle_range_m=60.0, horizontal_obstacles=flat)
    p, v, u = [[0.0, 0.0, 4.0]], [[1.0, 0.5, -1.0]], [[0.2, 0.0, 0.1]]
    op = [[-25.0, 3.0, 5.0], [10.0, -12.0, 2.0], [70.0, 0.0, 4.0]]
    ov = [[14.0, -1.0, -0.5], [-5.0, 7.0, 0.5], [-20.0, 0.0, 0.0]]
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]),
                 obs=(np.array(op), np.array(ov)))
    rows, (want, active) = _obstacle_answer(p, v, u, op, ov, params, floor=0.0, flat=flat)
    assert len(rows) == 3 and active                   # two obstacles and the floor
    assert out.active[0] and out.infeasible[0] == 0
    np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)


def _assert_heard_or_passed(p, v, u, op, ov, params, heard):
    """A heard obstacle gets the answer of its own row; one not heard leaves u as it is."""
    out = _layer(p, v, u, ((), ()), [], params, obs=(np.array(op), np.array(ov)))
    assert out.active[0] == heard
    if heard:
        _, (want, _) = _obstacle_answer(p, v, u, op, ov, params)
        np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)
    else:
        assert out.u_n[0].tolist() == u[0]


@pytest.mark.parametrize("gap_m, heard", [(30.0, True), (30.001, False)])
def test_an_obstacle_is_heard_up_to_the_obstacle_range(gap_m, heard):
    """obstacle_range_m = 30 m: an obstacle closing at 20 m/s exactly 30 m away is heard
    (and side-stepped), 1 mm farther it is not (u passes)."""
    params = _params(obstacle_range_m=30.0, lookahead_s=0.0)
    p, v, u = [[0.0, 0.0, 20.0]], [[0.0, 0.0, 0.0]], [[0.1, 0.0, 0.0]]
    op, ov = [[-gap_m, 0.0, 20.0]], [[20.0, 0.0, 0.0]]
    _assert_heard_or_passed(p, v, u, op, ov, params, heard)


def test_an_obstacle_under_a_ceiling_is_judged_with_the_rooms_left():
    """Near both the floor and the ceiling (room 2 m above the floor barrier, 1.4 m below
    the ceiling's, at the lookahead) an obstacle from below: its row is the one with those
    rooms."""
    params = _params(lookahead_s=0.2)
    p, v, u = [[0.0, 0.0, 3.0]], [[0.0, 0.0, 0.5]], [[0.0, 0.0, 0.0]]
    op, ov = [[-8.0, 1.0, 1.5]], [[6.0, 0.0, 0.5]]
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]),
                 ceiling=np.array([5.5]), obs=(np.array(op), np.array(ov)))
    rows, _ = _obstacle_answer(p, v, u, op, ov, params, floor=0.0, ceiling=5.5)
    alpha = _brakes(params, 1)[0]
    rows.insert(0, ref.ceiling_row(3.1, 0.5, 4.5, alpha[0], params.gamma_ps, M[0], DRAG[0, 2]))
    want, active = ref.closest_feasible(u[0], rows + ref.envelope_rows(M[0], T_MIN[0],
                                                                       T_MAX[0], TILT[0]))
    assert active
    assert out.infeasible[0] == 0
    np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)


def test_a_nominal_input_one_newton_beyond_the_ceiling_row_is_put_on_it():
    """The ceiling row is 0 0 1 . u <= c: a nominal u_z exactly 1 N above c (the QP's first
    step is then exactly 1) comes back as u_z = c, x and y untouched."""
    params = _params(lookahead_s=0.0)
    alpha = _brakes(params, 1)[0]
    g, c = ref.ceiling_row(10.0, 2.0, 15.0, alpha[0], params.gamma_ps, M[0], DRAG[0, 2])
    u = np.array([[0.25, -0.5, c + 1.0]])
    assert (u[0, 2] - c) == 1.0
    out = _layer([[0.0, 0.0, 10.0]], [[0.0, 0.0, 2.0]], u, ((), ()), [], params,
                 ceiling=np.array([16.0]))
    assert out.active[0] and out.infeasible[0] == 0
    np.testing.assert_allclose(out.u_n[0], [0.25, -0.5, c], atol=1e-9)


def test_the_envelope_accel_is_limited_by_the_least_thrust_when_it_is_high():
    """An airframe whose least thrust is 0.6 m g can only accelerate down at 0.4 g: that is
    then its omnidirectional bound (below the side bound g sin(tilt) cos(pi/12))."""
    omni, up = safety.envelope_accel_mps2(0.5, 0.6 * 0.5 * G, 2.0 * 0.5 * G, np.radians(35.0))
    assert omni == pytest.approx(0.4 * G)
    assert up == pytest.approx(2.0 * G * np.cos(np.radians(35.0)) - G)


def test_a_pair_already_half_a_metre_apart_and_closing_is_pushed_apart_at_full_brake():
    """Far inside D_s and closing at 2 m/s, each vehicle's separation row asks for its full
    braking alpha_i along the line (the need is capped there): n . a_i = alpha_i, with
    n the unit vector between them (however close)."""
    params = _params(lookahead_s=0.0)
    p = [[0.0, 0.0, 10.0], [0.3, 0.4, 10.0]]          # 0.5 m apart along (0.6, 0.8, 0)
    v = [[1.2, 1.6, 0.0], [0.0, 0.0, 0.0]]
    u = np.zeros((2, 3))
    out = _layer(p, v, u, ([0], [1]), [False], params)
    alpha = _brakes(params, 2)[0]
    n = np.array([0.6, 0.8, 0.0])                      # from 0 to 1
    a0 = (out.u_n[0] - DRAG[0] * v[0]) / M[0]
    a1 = (out.u_n[1] - DRAG[1] * np.array(v[1])) / M[1]
    assert out.active.all() and (out.infeasible == 0).all()
    assert -n @ a0 == pytest.approx(alpha[0], rel=1e-6)
    assert n @ a1 == pytest.approx(alpha[1], rel=1e-6)


def test_a_hub_heard_by_three_and_a_pair_beyond_its_own_delta():
    """Four vehicles: the hub 3 is the second vehicle of three initial edges (its rows: three
    connectivity, three separation, ceiling, fence and floor, then the envelope), and the
    pair 0-1, 39.7 m apart, has Delta_01 = 35 m: not heard although Delta = 45 m would hear
    it. Each vehicle's answer is the reference's."""
    params = _params(**FENCE)
    p = np.array([[-18.0, -3.0, 8.0], [15.0, -25.0, 10.0], [5.0, 22.0, 12.0], [2.0, 3.0, 4.0]])
    v = np.array([[-2.0, 0.0, 0.0], [1.5, -2.0, 0.5], [0.0, 2.5, 0.0], [1.0, -1.0, -5.0]])
    u = np.array([[0.0, 0.1, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.1], [0.4, 0.3, 0.0]])
    pairs, attract = ([0, 1, 2, 0], [3, 3, 3, 1]), [True, True, True, True]
    comm = np.array([50.0, 50.0, 50.0, 35.0])
    floor, ceiling = np.zeros(4), np.full(4, 30.0)
    kw = dict(floor=floor, ceiling=ceiling, comm=comm)
    out = _layer(p, v, u, pairs, attract, params, **kw)
    want = _reference(p, v, u, pairs, attract, params, **kw)
    assert 35.0 < np.linalg.norm(p[0] - p[1]) < 45.0
    assert want[3][2] == 0 and want[3][1]         # the hub's rows are active, solved
    _check(out, want)


def test_the_fence_row_is_the_connectivity_barrier_to_the_axis_with_the_whole_brake():
    """25 m from the axis (barrier at 29 m) flying out at 4 m/s, pushed out at 0.3 N: the
    fence cannot brake, so the vehicle takes the whole condition, radial acceleration
    rho'' <= gamma h - alpha rho'/root with h = root - rho', root = sqrt(2 alpha 4 m)
    (-0.9 m/s^2 here: braking, but less than alpha)."""
    params = _params(lookahead_s=0.0, fence_centre_m=(5.0, -3.0), fence_radius_m=30.0)
    n = np.array([0.6, 0.8, 0.0])
    p, v, u = [[20.0, 17.0, 10.0]], [4.0 * n], [0.3 * n]
    out = _layer(p, v, u, ((), ()), [], params)
    _check(out, _reference(p, v, u, ((), ()), [], params), (1,))
    alpha = _brakes(params, 1)[0][0]
    root = np.sqrt(2 * alpha * 4.0)
    need = params.gamma_ps * (root - 4.0) - alpha * 4.0 / root
    a = (out.u_n[0] - DRAG[0] * v[0]) / M[0]
    assert -alpha < need < 0.0
    assert n @ a == pytest.approx(need, rel=1e-6)


def test_one_vehicle_with_its_own_lookahead():
    """A per-vehicle lookahead of one vehicle (0.3 s, the layer's own 0): the floor row is
    judged at z + 0.3 v_z."""
    params = _params(lookahead_s=0.0)
    p, v, u = [[0.0, 0.0, 6.0]], [[0.0, 0.0, -6.0]], [[0.0, 0.0, 0.0]]
    look = np.array([0.3])
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]), look=look)
    want = _reference(p, v, u, ((), ()), [], params, floor=np.array([0.0]), look=look)
    _check(out, want, (1,))
    same = _reference(p, v, u, ((), ()), [], params, floor=np.array([0.0]))
    assert not np.allclose(same[0][0], want[0][0], atol=1e-3)


def test_the_floor_and_ceiling_filter_keeps_u_inside_the_thrust_range():
    """The envelope's thrust rows bind in the floor-and-ceiling filter too: vehicle 0 at
    rest 10 m above its floor barrier is pushed down at -10 N (the floor alone would
    allow u_z down to -m gamma sqrt(2 alpha_up 10 m) = -6.7 N), vehicle 1 at rest 10 m
    below its ceiling barrier is pushed up at 8 N (the ceiling alone would allow up to
    m gamma sqrt(2 alpha 10 m) = 7.0 N): the closest inputs in the envelope are
    F_z = T_min (u_z = -4.66 N) and F_z = T_max cos(tilt_max) (u_z = 4.51 N), with
    u = F - m g e3, x and y untouched."""
    params = _params(lookahead_s=0.0)
    p = np.array([[0.0, 0.0, 11.0], [5.0, 0.0, 19.0]])
    v = np.zeros((2, 3))
    u = np.array([[0.0, 0.0, -10.0], [0.0, 0.0, 8.0]])
    floor, ceiling = np.array([0.0, np.nan]), np.array([np.nan, 30.0])
    brakes = (np.array([3.0, 3.0]), np.array([4.0, 4.0]))
    root_f, root_c = np.sqrt(2 * 4.0 * 10.0), np.sqrt(2 * 3.0 * 10.0)
    assert -M[0] * params.gamma_ps * root_f < -M[0] * G + T_MIN[0]          # the floor allows more
    assert M[1] * params.gamma_ps * root_c > T_MAX[1] * np.cos(TILT[1]) - M[1] * G
    out = safety.floor_ceiling_filter(p, v, u, floor, M[:2], DRAG[:2], T_MIN[:2], T_MAX[:2],
                                      TILT[:2], params, brakes, ceiling_z_m=ceiling)
    assert out.active.all() and (out.infeasible == 0).all()
    np.testing.assert_allclose(out.u_n[0], [0.0, 0.0, T_MIN[0] - M[0] * G], atol=1e-6)
    np.testing.assert_allclose(out.u_n[1], [0.0, 0.0, T_MAX[1] * np.cos(TILT[1]) - M[1] * G],
                               atol=1e-6)


@pytest.mark.parametrize("scale, heard", [(0.97, True), (1.03, False)])
def test_an_obstacle_off_every_axis_is_heard_by_its_3d_distance(scale, heard):
    """obstacle_range_m = 30 m: an obstacle at r = (20, 12, 20) m (29.46 m away) times
    0.97 is heard, times 1.03 (30.34 m) it is not, whichever of its components are large:
    the range is the 3-D distance, closing at 20 m/s along the line."""
    params = _params(obstacle_range_m=30.0, lookahead_s=0.0)
    r = scale * np.array([20.0, 12.0, 20.0]) * (30.0 / np.linalg.norm([20.0, 12.0, 20.0]))
    p, v, u = [[0.0, 0.0, 40.0]], [[0.0, 0.0, 0.0]], [[0.1, 0.0, 0.0]]
    op = [list(np.array(p[0]) - r)]
    ov = [list(20.0 * r / np.linalg.norm(r))]
    _assert_heard_or_passed(p, v, u, op, ov, params, heard)


def test_an_obstacle_out_of_range_does_not_hide_the_ones_after_it():
    """Obstacles are judged one by one: the first, 80 m away (beyond the 60 m range), is
    not heard, the second, 15 m away and closing at 12 m/s, still is: the answer is the
    closest input to its row alone."""
    params = _params(obstacle_range_m=60.0, lookahead_s=0.0)
    p, v, u = [[0.0, 0.0, 30.0]], [[0.0, 0.0, 0.0]], [[0.0, 0.2, 0.0]]
    op = [[80.0, 0.0, 30.0], [-15.0, 1.0, 30.0]]
    ov = [[-30.0, 0.0, 0.0], [12.0, 0.0, 0.0]]
    out = _layer(p, v, u, ((), ()), [], params, obs=(np.array(op), np.array(ov)))
    rows, (want, active) = _obstacle_answer(p, v, u, op, ov, params)
    assert len(rows) == 1 and active
    assert out.active[0] and out.infeasible[0] == 0
    np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)


def test_in_level_flight_an_obstacle_dead_ahead_is_escaped_in_the_plane():
    """Level flight (horizontal_obstacles): an obstacle closing dead ahead at 20 m/s is
    side-stepped to the left of w = v - v_o, in the plane (here -y): u_z stays the
    nominal's, since in level flight the altitude law holds z; the answer is the closest
    input to the level row."""
    params = _params(lookahead_s=0.0, horizontal_obstacles=True)
    p, v, u = [[0.0, 0.0, 20.0]], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.3]]
    op, ov = [[-25.0, 0.0, 20.0]], [[20.0, 0.0, 0.0]]
    out = _layer(p, v, u, ((), ()), [], params, obs=(np.array(op), np.array(ov)))
    _, (want, active) = _obstacle_answer(p, v, u, op, ov, params, flat=True)
    assert active and out.active[0] and out.infeasible[0] == 0
    np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)
    assert out.u_n[0, 2] == pytest.approx(0.3, abs=1e-9) and out.u_n[0, 1] < -0.1


def _qp(u0, rows):
    """The layer's QP solver on its own: min |u - u0|^2 s.t. g . u <= c for (g, c) rows;
    returns (u, worst remaining violation)."""
    g = np.array([r[0] for r in rows], float)
    c = np.array([r[1] for r in rows], float)
    out = np.empty(3)
    worst = safety._hildreth(np.asarray(u0, float), g, c, len(rows), np.empty(len(rows)), out)
    return out, worst


def test_the_qp_projects_onto_a_single_half_space_one_newton_away():
    """min |u - u0|^2 s.t. u_z <= 0 from u0 = (0.25, -0.5, 1): the projection (0.25, -0.5,
    0); the first step is exactly 1 N (the multiplier of a unit row 1 N violated)."""
    u, worst = _qp([0.25, -0.5, 1.0], [((0.0, 0.0, 1.0), 0.0)])
    assert worst <= 1e-7
    assert u.tolist() == [0.25, -0.5, 0.0]


def test_the_qp_releases_a_row_a_later_row_left_slack():
    """min |u|^2 s.t. u_x <= -0.5 and u_x + u_y <= -2: the optimum is the projection onto
    the second plane, (-1, -1, 0), where the first row is slack (multiplier 0). A first
    sweep leaves the first row's push of 0.5 in u ((-1.25, -0.75, 0): feasible, not the
    closest); the solver must go on until every row with a multiplier is tight."""
    u, worst = _qp([0.0, 0.0, 0.0], [((1.0, 0.0, 0.0), -0.5), ((1.0, 1.0, 0.0), -2.0)])
    assert worst <= 1e-7
    np.testing.assert_allclose(u, [-1.0, -1.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("dz_m, heard", [(36.0, False), (35.99, True)])
def test_a_pair_is_heard_by_its_3d_distance_wherever_it_is(dz_m, heard):
    """Delta = 45 m: the pair 27 m east and dz up of each other, at a height (30 m) other
    than its north coordinate (-7 m): 45 m apart it is not heard, 1 cm closer it is; the
    distance is |p_i - p_j| component by component."""
    p = [[0.0, -7.0, 30.0], [27.0, -7.0, 30.0 + dz_m]]
    n = np.array([27.0, 0.0, dz_m]) / np.hypot(27.0, dz_m)
    v = [-n, n]
    u = np.zeros((2, 3))
    out = _layer(p, v, u, ([0], [1]), [True], _params(lookahead_s=0.0))
    assert out.active.tolist() == [heard, heard]


def test_without_a_floor_the_floor_margin_is_infinite():
    """No floor (NaN): the height above it is reported as inf, for a vehicle the layer
    passes and for one it filters."""
    p = [[0.0, 0.0, 10.0], [0.3, 0.4, 10.0]]
    v = [[1.2, 1.6, 0.0], [0.0, 0.0, 0.0]]
    out = _layer(p, v, np.zeros((2, 3)), ([0], [1]), [False], _params(lookahead_s=0.0))
    assert out.active.all()
    assert np.isposinf(out.floor_margin_m).all() and np.isposinf(out.ceiling_margin_m).all()
    alone = _layer([[0.0, 0.0, 10.0]], [[0.0, 0.0, 0.0]], np.zeros((1, 3)), ((), ()), [],
                   _params())
    assert not alone.active[0] and np.isposinf(alone.floor_margin_m[0])


def test_half_a_metre_above_the_floor_barrier_the_floor_row_is_its_physics():
    """0.5 m above the floor barrier (floor 0, margin 1 m, z 1.5 m) sinking at 1 m/s: the
    row is h = sqrt(2 alpha_up x) + v_z with x = 0.5 m (no floor on x but 1e-4 m)."""
    params = _params(lookahead_s=0.0)
    p, v, u = [[0.0, 0.0, 1.5]], [[0.0, 0.0, -1.0]], [[0.1, 0.0, -0.5]]
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]))
    _check(out, _reference(p, v, u, ((), ()), [], params, floor=np.array([0.0])), (1,))


def test_one_vehicle_with_a_known_force_over_its_floor():
    """A single vehicle with a known downward force f = (0, 0, -0.4) N sinking toward its
    floor: the floor barrier judges (u - D v + f)/m, so the answer is the reference's
    with f, 0.4 N more u_z than without it."""
    params = _params(lookahead_s=0.0)
    p, v, u = [[0.0, 0.0, 4.0]], [[0.0, 0.0, -4.0]], [[0.0, 0.0, 0.0]]
    dist = np.array([[0.0, 0.0, -0.4]])
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]), dist=dist)
    _check(out, _reference(p, v, u, ((), ()), [], params, floor=np.array([0.0]), dist=dist),
           (1,))
    free = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]))
    assert out.u_n[0, 2] - free.u_n[0, 2] == pytest.approx(0.4, abs=1e-6)


def test_the_safe_input_check_is_the_rows_dot_product():
    """Two vehicles at rest 10 m apart along (0.6, 0.8, 0) (D_s = 6 m): vehicle 0's
    separation row is g . u <= c with g = (0.6, 0.8, 0) toward 1 and c > 0 (room to close
    at rest). A nominal u = s (1, 1, 0) is safe while 1.4 s <= c: at s = c / 1.5 it passes
    unchanged; at s = c it is cut back onto the row (the closest input)."""
    params = _params(lookahead_s=0.0)
    p = [[0.0, 0.0, 10.0], [6.0, 8.0, 10.0]]
    v = np.zeros((2, 3))
    alpha = _brakes(params, 2)[0]
    g, c = ref.pair_row(p[0], v[0], p[1], v[1], 6.0, alpha[0], alpha[1], params.gamma_ps,
                        M[0], DRAG[0], False)
    np.testing.assert_allclose(g, [0.6, 0.8, 0.0], atol=1e-12)
    assert c > 0.0
    for s, cut in ((c / 1.5, False), (c, True)):
        u = np.array([[s, s, 0.0], [0.0, 0.0, 0.0]])
        out = _layer(p, v, u, ([0], [1]), [False], params)
        assert out.active.tolist() == [cut, False]
        if cut:
            want = ref.closest_feasible(u[0], [(g, c)] + ref.envelope_rows(
                M[0], T_MIN[0], T_MAX[0], TILT[0]))[0]
            np.testing.assert_allclose(out.u_n[0], want, atol=2e-5)
        else:
            assert np.array_equal(out.u_n, u)


def test_an_input_within_the_tolerance_of_its_row_passes_unchanged():
    """The floor row of a vehicle at rest 4 m above its barrier with alpha_up = 2 m/s^2,
    gamma 1.5, m 0.5 kg is exactly u_z >= -m gamma sqrt(2 alpha_up 4) = -3 N: a nominal
    u_z on it (-3 N) or beyond it by the QP's tolerance (1e-7 N) is safe and passes
    unchanged; 1e-6 N beyond it is filtered."""
    params = _params(lookahead_s=0.0)
    brakes = (np.array([3.0]), np.array([2.0]))
    for uz, safe in ((-3.0, True), (-(3.0 + 1e-7), True), (-(3.0 + 1e-6), False)):
        u = np.array([[0.2, 0.0, uz]])
        out = _layer([[0.0, 0.0, 5.0]], [[0.0, 0.0, 0.0]], u, ((), ()), [], params,
                     floor=np.array([0.0]), brakes=brakes)
        assert out.active[0] == (not safe), uz
        if safe:
            assert np.array_equal(out.u_n, u)


def test_a_mild_conflict_still_drops_the_connectivity_row():
    """The squeeze of test_connectivity_gives_way_first_when_a_pair_squeezes_a_vehicle
    with 2 closing at 1.5 m/s only: the edge needs u_x >= 1.6 N, the separation
    u_x <= 0.85 N, 0.75 N apart (less than 1 N): no u holds both, the edge's row is
    dropped (code 1) and u_nom = 0, safe for the separation row, passes."""
    params = _params(lookahead_s=0.0)
    p = [[0.0, 0.0, 10.0], [38.0, 0.0, 10.0], [8.0, 0.0, 10.0]]
    v = [[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], [-4.5, 0.0, 0.0]]
    u = np.zeros((3, 3))
    alpha = _brakes(params, 3)[0]
    _, c_edge = ref.pair_row(p[0], v[0], p[1], v[1], 40.0, alpha[0], alpha[1],
                             params.gamma_ps, M[0], DRAG[0], True)
    _, c_sep = ref.pair_row(p[0], v[0], p[2], v[2], 6.0, alpha[0], alpha[2],
                            params.gamma_ps, M[0], DRAG[0], False)
    assert 0.0 < -(c_edge + c_sep) < 1.0 and c_sep > 0.0
    out = _layer(p, v, u, ([0, 0], [1, 2]), [True, False], params)
    want = _reference(p, v, u, ([0, 0], [1, 2]), [True, False], params)
    assert want[0][2] == 1
    _check(out, want)
    np.testing.assert_allclose(out.u_n[0], 0.0, atol=1e-9)


def test_a_side_push_beyond_the_tilt_ends_on_the_12_gon():
    """A vehicle sinking toward its floor (the QP runs) with a nominal push of 5 N at 30
    degrees, beyond the tilt cone: the answer is the closest input in the 12-gon inscribed
    in the cone (sides normal to 0, 30, 60, ... degrees), on the side at 30 degrees: the
    push keeps its direction."""
    params = _params(lookahead_s=0.0)
    d = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0])
    p, v, u = [[0.0, 0.0, 5.0]], [[0.0, 0.0, -5.0]], [list(5.0 * d)]
    out = _layer(p, v, u, ((), ()), [], params, floor=np.array([0.0]))
    want = _reference(p, v, u, ((), ()), [], params, floor=np.array([0.0]))
    assert want[0][1] == (0, 4)        # the floor row, then T_min, T_max, the sides 0, 30, ...
    _check(out, want)
    xy = out.u_n[0, :2]
    assert xy @ d[:2] == pytest.approx(np.linalg.norm(xy), rel=1e-6)


def test_a_mild_fence_conflict_still_drops_the_fence_row():
    """The fence squeeze of test_the_ceiling_and_fence_give_way_before_a_separation_row
    with 1 closing at 1.5 m/s only: the fence needs an inward u_x <= -1.57 N, the
    separation u_x >= -0.83 N, 0.74 N apart (less than 1 N): the fence row is dropped
    (code 3) and u_nom = 0, safe for the separation row, passes."""
    params = _params(lookahead_s=0.0, fence_centre_m=(0.0, 0.0), fence_radius_m=30.0)
    p = [[26.0, 0.0, 10.0], [18.0, 0.0, 10.0]]
    v = [[6.0, 0.0, 0.0], [7.5, 0.0, 0.0]]
    u = np.zeros((2, 3))
    alpha = _brakes(params, 2)[0]
    _, c_fence = ref.fence_row(p[0], v[0], (0.0, 0.0), 29.0, alpha[0], params.gamma_ps,
                               M[0], DRAG[0])
    _, c_sep = ref.pair_row(p[0], v[0], p[1], v[1], 6.0, alpha[0], alpha[1],
                            params.gamma_ps, M[0], DRAG[0], False)
    assert 0.0 < -(c_fence + c_sep) < 1.0 and c_sep > 0.0
    out = _layer(p, v, u, ([0], [1]), [False], params)
    want = _reference(p, v, u, ([0], [1]), [False], params)
    assert want[0][2] == 3
    _check(out, want)
    np.testing.assert_allclose(out.u_n[0], 0.0, atol=1e-9)


def test_a_mild_squeeze_between_two_pairs_is_reported_infeasible():
    """Vehicle 0 at rest between 1 and 2, each 8 m away closing at 3 m/s: the two
    separation rows need u_x <= -0.23 N and u_x >= 0.19 N, 0.43 N apart (less than
    1 N); nothing can be dropped: code 2, the layer still active."""
    params = _params(lookahead_s=0.0)
    p = [[0.0, 0.0, 10.0], [8.0, 0.0, 10.0], [-8.0, 0.0, 10.0]]
    v = [[0.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]]
    alpha = _brakes(params, 3)[0]
    _, c1 = ref.pair_row(p[0], v[0], p[1], v[1], 6.0, alpha[0], alpha[1], params.gamma_ps,
                         M[0], DRAG[0], False)
    _, c2 = ref.pair_row(p[0], v[0], p[2], v[2], 6.0, alpha[0], alpha[2], params.gamma_ps,
                         M[0], DRAG[0], False)
    assert 0.0 < -(c1 + c2) < 1.0
    out = _layer(p, v, np.zeros((3, 3)), ([0, 0], [1, 2]), [False, False], params)
    want = _reference(p, v, np.zeros((3, 3)), ([0, 0], [1, 2]), [False, False], params)
    assert want[0][2] == 2
    _check(out, want)


def test_per_vehicle_arrays_are_taken_as_float64_and_broadcast():
    """The airframe arrays are read as float64 per vehicle: float32 copies (a config's
    or telemetry's) give bit for bit the answer of their float64 values, here with the
    envelope's rows (m g, T_min, the tilt's 12-gon) binding; and a quantity given once
    (shape (1,)) is every vehicle's."""
    params = _params(lookahead_s=0.0)
    d = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0])
    p = np.array([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0]])
    v = np.array([[0.0, 0.0, -5.0], [0.0, 0.0, -5.0]])
    u = np.array([5.0 * d, [0.0, 0.0, -10.0]])

    def run(m, tmin, tmax, tilt):
        return safety.safety_filter(p, v, u, np.zeros(0, int), np.zeros(0, int),
                                    np.zeros(0, bool), NO_OBS, NO_OBS, np.zeros(2), m,
                                    DRAG[:2], tmin, tmax, tilt, params)
    f32 = [np.asarray(x[:2], np.float32) for x in (M, T_MIN, T_MAX, TILT)]
    got = run(*f32)
    assert got.active.all()
    assert np.array_equal(got.u_n, run(*(x.astype(np.float64) for x in f32)).u_n)
    one = run(np.array([0.5]), np.array([T_MIN[0]]), np.array([T_MAX[0]]), np.array([TILT[0]]))
    each = run(np.full(2, 0.5), np.full(2, T_MIN[0]), np.full(2, T_MAX[0]), np.full(2, TILT[0]))
    assert np.array_equal(one.u_n, each.u_n)


def test_a_float32_delta_is_compared_in_double_precision():
    """Delta_ij given as float32 45.1 (= 45.0999984741 m): a pair 45.0999986 m apart,
    opening, is beyond it and not heard (the comparison is of the float64 values; in
    float32 the square of Delta_ij would round up past the pair's); 1 mm closer it is
    heard and its connectivity barrier acts."""
    params = _params(lookahead_s=0.0)
    delta = np.array([45.1], np.float32)
    for d, heard in ((45.099998614529014, False), (45.099, True)):
        out = _layer([[0.0, 0.0, 10.0], [d, 0.0, 10.0]], [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
                     np.zeros((2, 3)), ([0], [1]), [True], params, comm=delta)
        assert out.active.tolist() == [heard, heard], d


def test_a_per_pair_delta_without_a_finite_hear_range_is_refused():
    """Per-pair Delta_ij needs the fleet's Delta (hear_range_m) for the barrier's slack:
    without it the call is refused, saying so."""
    params = _params(hear_range_m=np.inf)
    with pytest.raises(ValueError,
                       match=r"^per-pair comm_radius_m needs a finite hear_range_m \(Delta\)$"):
        _layer([[0.0, 0.0, 10.0], [10.0, 0.0, 10.0]], np.zeros((2, 3)), np.zeros((2, 3)),
               ([0], [1]), [True], params, comm=np.array([40.0]))


def test_the_result_flags_are_bool_and_the_codes_integers():
    """SafetyResult: active is a bool array, infeasible an integer one (0, 1, 2, 3)."""
    out = _layer(P3, V3, U3, PAIRS3, ATTRACT3, _params(), floor=FLOOR3)
    assert out.active.dtype == np.bool_
    assert np.issubdtype(out.infeasible.dtype, np.integer)


def test_the_envelope_accel_of_float32_airframe_values_is_the_float64_one():
    """envelope_accel_mps2 reads its inputs as float64: float32 masses and tilts (a
    config's) give bit for bit the accelerations of their float64 values."""
    m32, tmin32, tmax32, tilt32 = (np.asarray(x, np.float32) for x in (M, T_MIN, T_MAX, TILT))
    got = safety.envelope_accel_mps2(m32, tmin32, tmax32, tilt32)
    want = safety.envelope_accel_mps2(*(x.astype(np.float64) for x in
                                        (m32, tmin32, tmax32, tilt32)))
    assert got[0].dtype == np.float64
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def test_float32_velocities_give_the_float64_answer():
    """Velocities as float32 (MAVLink's) are read as float64: a closing pair's relative
    velocity, 1.3 - (-1e-4) m/s, is the float64 difference of the float32 values, so the
    answer (both pushed toward each other, cut back by their separation rows, below the
    full brake) is bit for bit that of their float64 copies."""
    params = _params(lookahead_s=0.1)
    p = np.array([[0.0, 0.0, 10.0], [9.0, 0.3, 10.2]])
    v32 = np.array([[1.3, 0.01, -1e-4], [-1e-4, 0.07, 0.03]], np.float32)
    u = np.array([[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]])

    def run(v):
        return safety.safety_filter(p, v, u, np.array([0]), np.array([1]), np.array([False]),
                                    NO_OBS, NO_OBS, np.full(2, np.nan), M[:2], DRAG[:2],
                                    T_MIN[:2], T_MAX[:2], TILT[:2], params)
    got = run(v32)
    assert got.active.all()
    assert np.array_equal(got.u_n, run(v32.astype(np.float64)).u_n)


def test_float32_positions_are_compared_in_double_precision():
    """Positions as float32: east -0.2999992 m and 44.7000008 m (float32 values) are
    44.99999997 m apart, inside Delta = 45 m: the pair is heard and its opening braked
    (in float32 their difference would round to 45.0 m, not heard)."""
    p32 = np.array([[-0.2999992072582245, 0.0, 10.0], [44.70000076293945, 0.0, 10.0]],
                   np.float32)
    assert float(p32[1, 0]) - float(p32[0, 0]) < 45.0 <= np.float32(p32[1, 0] - p32[0, 0])
    v = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = safety.safety_filter(p32, v, np.zeros((2, 3)), np.array([0]), np.array([1]),
                               np.array([True]), NO_OBS, NO_OBS, np.full(2, np.nan), M[:2],
                               DRAG[:2], T_MIN[:2], T_MAX[:2], TILT[:2],
                               _params(lookahead_s=0.0))
    assert out.active.tolist() == [True, True]
