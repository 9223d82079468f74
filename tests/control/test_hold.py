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
from swarmctl.control.hold import HOLD_GAINS, HoldGains, hold_accel_mps2, hold_input_n
from swarmctl.config import G_MPS2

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
