"""The hold law (H1) and the hold step through the safety layer (H2)
(control/hold.py, agent/hold_law.py hold_step; docs/paper-mapping.md item 30).

Facts: at the hold point and at rest (H1) asks for nothing; near it, it is the PD law
-kp e - kd v; far from it the vehicle is sent back no faster than v_max; u_nom
compensates the drag. Through the safety layer: with nothing heard the hold step is
(H1) saturated, at the hold heading; an obstacle closing head-on is side-stepped
(H3); a point-mass flight of the step keeps D_o from
obstacles flown through the hold point and returns to it; a neighbour inside D_s pushes the vehicle away from it, and
no connectivity row pulls it toward a far initial neighbour; in the paper's mode
(no layer in formation) the hold still filters.
"""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.controller import AgentController, HeardNeighbour, HeardObstacle
from swarmctl.agent.hold_law import hold_step
from swarmctl.config import G_MPS2
from swarmctl.control.hold import HOLD_GAINS, HoldGains, hold_accel_mps2, hold_input_n

PAPER6 = "configs/paper-6dof.yaml"


def test_at_the_point_at_rest_nothing_near_it_the_pd_law():
    assert hold_accel_mps2([1, 2, 3], [0, 0, 0], [1, 2, 3]) == pytest.approx([0, 0, 0])
    g = HOLD_GAINS
    a = hold_accel_mps2([0.2, 0, -0.1], [0.1, 0, 0.3], [0, 0, 0])
    assert a == pytest.approx([-g.kp_ps2 * 0.2 - g.kd_ps * 0.1, 0, g.kp_ps2 * 0.1 - g.kd_ps * 0.3])


def test_far_off_it_returns_at_v_max_at_most():
    g = HoldGains(kp_ps2=4.0, kd_ps=4.0, speed_max_mps=2.0)
    # 10 m east, already flying back at 2 m/s: no more push toward the point
    assert hold_accel_mps2([10, 0, 0], [-2, 0, 0], [0, 0, 0], g) == pytest.approx([0, 0, 0])
    # at rest: the push is kd * v_max, not kp * 10 m
    assert hold_accel_mps2([0, 10, 0], [0, 0, 0], [0, 0, 0], g) == pytest.approx([0, -8.0, 0])


def test_u_nom_compensates_drag():
    u = hold_input_n([0, 0, 0], [1, 0, 0], [0, 0, 0], 2.0, [0.5, 0.5, 0.5])
    assert u == pytest.approx(2.0 * hold_accel_mps2([0, 0, 0], [1, 0, 0], [0, 0, 0]) + [0.5, 0, 0])


@pytest.fixture(scope="module")
def ctl():
    cfg = config.load(PAPER6, overrides=["obstacles=[]"])
    return AgentController(cfg, 1)


def test_nothing_heard_is_the_hold_law_at_the_hold_heading(ctl):
    sp = hold_step(ctl, [0.3, 0, 0], [0, 0, 0], np.zeros(3), 0.7, [], [])
    assert not sp.safety_active
    assert sp.u_n == pytest.approx(hold_input_n([0.3, 0, 0], [0, 0, 0], np.zeros(3),
                                                ctl.mass_kg, ctl.drag_nspm))
    assert sp.euler_des_rad[2] == pytest.approx(0.7)
    assert sp.s_mps == pytest.approx([0, 0, 0]) and sp.linked_ids == ()


def test_a_head_on_obstacle_is_side_stepped_and_the_layer_guards_it(ctl):
    ob = HeardObstacle("op1", (7.0, 0, 0), (-3.0, 0, 0))     # 7 m east, closing at 3 m/s
    sp = hold_step(ctl, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [], [ob])
    assert sp.u_n[2] > 0.1 * ctl.mass_kg * G_MPS2 and sp.u_n[0] <= 1e-9   # up, never toward it


def test_a_neighbour_inside_d_s_pushes_it_away_no_link_pulls_it(ctl):
    near = HeardNeighbour(2, (-5.2, 0, 0), (1.0, 0, 0), (0, 0, 0))    # closing, 5.2 m west
    sp = hold_step(ctl, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [near], [])
    assert sp.safety_active and sp.u_n[0] > 0
    # an initial neighbour (vehicle 2) near Delta, flying away: no connectivity row in hold
    far = HeardNeighbour(2, (-49.5, 0, 0), (-1.0, 0, 0), (0, 0, 0))
    sp = hold_step(ctl, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [far], [])
    assert not sp.safety_active and sp.u_n == pytest.approx([0, 0, 0])


def test_the_paper_mode_still_filters_on_hold():
    cfg = config.load(PAPER6, overrides=["obstacles=[]", "controller.safety.mode=paper"])
    c = AgentController(cfg, 1)
    assert c.safety is None and c.hold_safety is not None
    near = HeardNeighbour(2, (-5.2, 0, 0), (1.0, 0, 0), (0, 0, 0))
    assert hold_step(c, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [near], []).safety_active


def test_the_hold_point_steps_aside_for_an_approaching_path_and_back_after_it():
    from swarmctl.control.hold import yield_offset_m
    c = 6.4
    # dead ahead, 30 m away, closing at 3 m/s: up by c
    assert yield_offset_m([0, 0, 0], [[-30, 0, 0]], [[3, 0, 0]], c) == pytest.approx([0, 0, c])
    # a path passing 2 m south: north and up (leaning up), until the path clears by c
    off = yield_offset_m([0, 0, 0], [[-30, -2, 0]], [[3, 0, 0]], c)
    assert off[0] == pytest.approx(0) and off[1] > 0 and off[2] > 0
    assert np.hypot(off[1] + 2, off[2]) == pytest.approx(c)
    # a path 2 cm to either side: nearly the same step (no flip of side)
    a = yield_offset_m([0, 0, 0], [[-30, 0.02, 0]], [[3, 0, 0]], c)
    b = yield_offset_m([0, 0, 0], [[-30, -0.02, 0]], [[3, 0, 0]], c)
    assert np.linalg.norm(a - b) < 0.5 and a[2] > 6.0 and b[2] > 6.0
    # a path passing 7 m away, or one receding 7 m past the point: nothing
    assert not yield_offset_m([0, 0, 0], [[-30, 7, 0]], [[3, 0, 0]], c).any()
    assert not yield_offset_m([0, 0, 0], [[7, 0, 0]], [[3, 0, 0]], c).any()
    # receding a m past: sqrt(c^2 - a^2), continuous with c at a = 0
    assert yield_offset_m([0, 0, 0], [[3, 0, 0]], [[3, 0, 0]], c)[2] == pytest.approx(
        np.sqrt(c * c - 9))
    assert yield_offset_m([0, 0, 0], [[1e-9, 0, 0]], [[3, 0, 0]], c)[2] == pytest.approx(c)
    # a static obstacle 4.5 m east: the point moves to c from it (west, leaning up)
    off = yield_offset_m([0, 0, 0], [[4.5, 0, 0]], [[0, 0, 0]], c)
    assert off[0] < 0 and np.linalg.norm(off - [4.5, 0, 0]) == pytest.approx(c)
    # level flight: dead ahead to the left of its velocity, in the plane
    assert yield_offset_m([0, 0, 0], [[-30, 0, 1]], [[3, 0, 0]], c, horizontal=True) == \
        pytest.approx([0, c, 0])


def test_a_head_on_obstacle_passes_the_held_vehicle_at_d_o_and_it_returns(ctl):
    """A point-mass flight of the hold step (the attitude loop ideal): obstacles flown
    through the hold point at 1..15 m/s pass beyond D_o (5.4 m here); 15 s after, the
    vehicle is back within 1 cm."""
    d_o = ctl.hold_safety.obstacle_clearance_m
    for speed in (1.0, 3.0, 8.0, 15.0):
        p, v, dt = np.zeros(3), np.zeros(3), 0.02
        o, ov = np.array([-40.0, 0, 0]), np.array([speed, 0, 0])
        closest = np.inf
        for k in range(int((80 / speed + 15) / dt)):
            op = o + ov * k * dt
            heard = [HeardObstacle("x", op, ov)] if np.linalg.norm(op - p) < 50 else []
            sp = hold_step(ctl, p, v, np.zeros(3), 0.0, [], heard)
            v = v + (sp.u_n - ctl.drag_nspm * v) / ctl.mass_kg * dt
            p = p + v * dt
            closest = min(closest, float(np.linalg.norm(p - op)))
        assert closest > d_o, speed
        assert np.linalg.norm(p) < 0.01, speed


def test_the_setpoint_at_hover_is_the_weight_at_the_hold_heading(ctl):
    """At the point at rest, nothing heard: thrust = m g, attitude level at yaw 0.7 rad,
    R_des = R_z(0.7); nothing saturated or infeasible; no floor or ceiling known: margins
    inf."""
    sp = hold_step(ctl, [0, 0, 10.0], [0, 0, 0], [0, 0, 10.0], 0.7, [], [])
    assert sp.thrust_n == pytest.approx(ctl.mass_kg * G_MPS2)
    assert sp.euler_des_rad == pytest.approx([0, 0, 0.7])
    c, s = np.cos(0.7), np.sin(0.7)
    assert sp.r_des_enu_flu == pytest.approx(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]))
    assert sp.thrust_saturated is False and sp.tilt_saturated is False
    assert sp.safety_infeasible == 0 and sp.obstacle_ids == ()
    assert sp.floor_margin_m == np.inf and sp.ceiling_margin_m == np.inf


def test_the_floor_and_ceiling_margins_are_the_ego_heights_to_them(ctl):
    """10 m up with the floor at 7 m and the ceiling at 20 m: 3 m above the floor, 10 m
    below the ceiling (the swarm frame's heights, as the monitor reports them)."""
    sp = hold_step(ctl, [0, 0, 10.0], [0, 0, 0], [0, 0, 10.0], 0.0, [], [], 7.0, 20.0)
    assert sp.floor_margin_m == pytest.approx(3.0)
    assert sp.ceiling_margin_m == pytest.approx(10.0)
    assert sp.safety_infeasible == 0


def test_the_floor_and_ceiling_rows_hold_the_vehicle_off_them(ctl):
    """A hold point below the floor (or above the ceiling), the vehicle 1.5 m inside:
    the hold law asks for 2 m/s toward it (u_z = -/+4 N at rest), the barrier of the floor
    (ceiling) 1 m inside it lets no more than braking allow: the vehicle is pushed away
    from the floor, not toward it."""
    down = hold_step(ctl, [0, 0, 10.0], [0, 0, -1.0], [0, 0, 0.0], 0.0, [], [], 8.5)
    assert down.safety_active and down.u_n[2] > 0
    up = hold_step(ctl, [0, 0, 10.0], [0, 0, 1.0], [0, 0, 20.0], 0.0, [], [],
                   float("nan"), 11.5)
    assert up.safety_active and up.u_n[2] < 0


def test_an_obstacle_heard_is_named_in_the_setpoint(ctl):
    ob = HeardObstacle("op1", (7.0, 0, 0), (-3.0, 0, 0))
    assert hold_step(ctl, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [], [ob]).obstacle_ids == ("op1",)


def test_a_fast_return_is_saturated_at_the_tilt_limit(ctl):
    """Flying away from the point at 15 m/s: (H1) asks a = -k_d (15 + v_max) = -68 m/s^2;
    the setpoint is cut at the airframe's tilt (35 deg): u_x = -m g tan 35 deg at
    thrust m g / cos 35 deg, tilt_saturated."""
    sp = hold_step(ctl, [0, 0, 10.0], [15.0, 0, 0], [0, 0, 10.0], 0.0, [], [])
    tilt = np.radians(35.0)
    w = ctl.mass_kg * G_MPS2
    assert sp.tilt_saturated is True and sp.thrust_saturated is False
    assert sp.u_n == pytest.approx([-w * np.tan(tilt), 0, 0])
    assert sp.thrust_n == pytest.approx(w / np.cos(tilt))


def test_level_flight_yields_in_the_plane_on_hold():
    """In level flight (``stop`` levelling the formation) the hold point steps aside in the
    horizontal plane: an obstacle 4 m above, climbing through the point's column, counts as
    dead ahead and the vehicle is sent to the left of its path (north); in 3-D its path
    misses by 12.5 m and nothing moves."""
    cfg = config.load(PAPER6, overrides=["obstacles=[]"])
    ob = HeardObstacle("op1", (-20.0, 0, 14.0), (2.0, 0, 1.0))
    level = AgentController(cfg, 1)
    level.level_z_m = 10.0
    sp = hold_step(level, [0, 0, 10.0], [0, 0, 0], [0, 0, 10.0], 0.0, [], [ob])
    assert sp.u_n[1] > 0.5 * level.mass_kg * G_MPS2 and abs(sp.u_n[0]) < 0.1
    free = AgentController(cfg, 1)
    sp = hold_step(free, [0, 0, 10.0], [0, 0, 0], [0, 0, 10.0], 0.0, [], [ob])
    assert sp.u_n == pytest.approx([0, 0, 0])


def test_the_barriers_look_ahead_by_the_identified_lag():
    """12 m up, falling at 2 m/s toward a floor at 8 m (its barrier 1 m above): with the
    config's lookahead (0.1 s) the barrier is slack; once the vehicle's actuation lag of
    0.5 s is identified (``set_actuation``) it is judged 0.6 s ahead and brakes."""
    cfg = config.load(PAPER6, overrides=["obstacles=[]"])
    fresh, lagged = AgentController(cfg, 1), AgentController(cfg, 1)
    lagged.set_actuation(0.5)
    args = ([0, 0, 12.0], [0, 0, -2.0], [0, 0, 0.0], 0.0, [], [], 8.0)
    assert not hold_step(fresh, *args).safety_active
    sp = hold_step(lagged, *args)
    assert sp.safety_active and sp.u_n[2] > 0


MIXED = "configs/mixed-fleet.yaml"


def test_a_mixed_fleet_pair_is_heard_within_its_own_delta_ij():
    """configs/mixed-fleet.yaml: vehicle 1 (Delta 50 m) with long-range 2 and short-range 4
    (Delta_14 = min(50, 35) = 35 m). A neighbour 40 m west closing at 25 m/s is a
    separation threat for the pair 1-2 (the layer pushes 1 away, east), but 4 at 40 m is
    beyond Delta_14: the pair is not heard, no row."""
    c = AgentController(config.load(MIXED, overrides=["obstacles=[]"]), 1)
    for vid, active in ((2, True), (4, False)):
        nb = HeardNeighbour(vid, (-40.0, 0, 0), (25.0, 0, 0), (0, 0, 0))
        sp = hold_step(c, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [nb], [])
        assert sp.safety_active is active, vid
        assert bool(sp.u_n[0] > 0.5) is active


def test_a_neighbour_that_brakes_less_is_given_more_room():
    """The separation barrier budgets the pair's braking as the sum of both vehicles' own
    (brake_fraction x envelope): short-range 4 (0.35 kg, 30 deg tilt) brakes at 3.3 m/s^2,
    long-range 2 like vehicle 1 at 3.8: closing at 15 m/s from 30 m, 4 makes vehicle 1 push
    away harder than 2 does."""
    c = AgentController(config.load(MIXED, overrides=["obstacles=[]"]), 1)
    push = {}
    for vid in (2, 4):
        nb = HeardNeighbour(vid, (-30.0, 0, 0), (15.0, 0, 0), (0, 0, 0))
        sp = hold_step(c, [0, 0, 0], [0, 0, 0], np.zeros(3), 0.0, [nb], [])
        assert sp.safety_active, vid
        push[vid] = sp.u_n[0]
    assert push[4] > push[2] + 0.05 > 0.05
