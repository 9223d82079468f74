"""The hand-over hold and the agent's own invariant checks (agent/handover.py).

Facts: at the hold point and at rest the hold asks for exactly m g, level, at the
given heading; displaced, it pushes back toward the point (a restoring horizontal
force of kp m per metre, through a tilt toward it); and the breach lines name what
Theorem 1 (2)/(3) or the floor forbids, at or inside the bound (equality breaches),
with the distance, the bound and by how much.
"""
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl.agent.handover import HOVER_HOLD_KP, hold_setpoint, invariant_breaches, step_due
from swarmctl.config import G_MPS2

M = 1.5
LIMITS = (0.0, 2 * M * G_MPS2, np.radians(35))


def test_at_the_hold_point_at_rest_it_asks_for_m_g_level():
    f, euler = hold_setpoint([1, 2, 3], [0, 0, 0], np.array([1.0, 2, 3]), M, 0.4, LIMITS)
    assert f == pytest.approx([0, 0, M * G_MPS2])
    assert euler == pytest.approx([0, 0, 0.4])


def test_displaced_east_it_pushes_west_by_kp_m_per_metre():
    f, euler = hold_setpoint([0.5, 0, 0], [0, 0, 0], np.zeros(3), M, 0.0, LIMITS)
    assert f[0] == pytest.approx(-HOVER_HOLD_KP * M * 0.5)
    assert f[1] == pytest.approx(0) and f[2] == pytest.approx(M * G_MPS2)
    assert euler[1] < 0          # pitch of (27) at yaw 0 tilts the thrust west (ENU/FLU)


def test_far_off_the_tilt_is_saturated_like_the_law():
    _, euler = hold_setpoint([100, 0, 0], [0, 0, 0], np.zeros(3), M, 0.0, LIMITS)
    assert abs(euler[1]) <= np.radians(35) + 1e-9


def test_breaches_at_or_inside_the_bounds_only():
    nbs = [NS(vehicle_id=2, p_enu_m=(5.0, 0, 0)), NS(vehicle_id=3, p_enu_m=(5.01, 0, 0))]
    obs = [NS(obstacle_id="o1", p_enu_m=(0, 4.0, 0))]
    out = invariant_breaches(1, (0, 0, 0), nbs, obs, 5.0, 4.0, 0.5, 2.0)
    assert [b.text for b in out] == ["pair 1-2 at 5.00 m <= delta 5.00 m (by 0.00 m)",
                                     "obstacle o1 at 4.00 m <= delta_o 4.00 m (by 0.00 m)"]
    floor = invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, -0.3, 2.0)
    assert [b.text for b in floor] == [
        "floor: 1.70 m above home <= min_height_m 2.00 m (by 0.30 m)"]


def test_a_ceiling_breach_names_what_set_the_ceiling():
    """At 32.4 m above home under a ceiling of 32 m: the line names the autopilot's fence
    when it set the ceiling, the config's field otherwise."""
    kw = dict(ceiling_margin_m=-0.4, max_height_m=32.0)
    (fence,) = invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, 30.0, 2.0,
                                  ceiling_source="FENCE_ALT_MAX", **kw)
    assert fence.text == "ceiling: 32.40 m above home >= FENCE_ALT_MAX 32.00 m (by 0.40 m)"
    (cfg,) = invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, 30.0, 2.0, **kw)
    assert cfg.text == "ceiling: 32.40 m above home >= mission.max_height_m 32.00 m (by 0.40 m)"


def test_a_breach_names_what_by_how_much():
    """The brief's line: an obstacle 4.62 m away with delta_o = 5 m is 0.38 m inside."""
    (b,) = invariant_breaches(1, (0, 0, 0), [], [NS(obstacle_id="op1", p_enu_m=(4.62, 0, 0))],
                              5.0, 5.0, 10.0, 2.0)
    assert (b.kind, b.other, b.value_m, b.limit_m) == ("obstacle", "op1", 4.62, 5.0)
    assert b.by_m == pytest.approx(0.38)
    assert b.text == "obstacle op1 at 4.62 m <= delta_o 5.00 m (by 0.38 m)"


def test_step_due_thins_telemetry_to_the_control_rate_with_a_quarter_period_of_slack():
    """A control period of 0.5 s (binary fractions: the boundaries are exact): the first
    sample steps and schedules the next at +dt; a sample a quarter period early (0.125 s)
    still steps, an earlier one does not and keeps the schedule; a step keeps the grid
    (next + dt, not t + dt) unless the sample is more than a period late, which restarts
    the grid at t + dt."""
    dt = 0.5
    assert step_due(1.0, None, dt) == (True, 1.5)
    assert step_due(1.3125, 1.5, dt) == (False, 1.5)             # too early: skipped
    assert step_due(1.375, 1.5, dt) == (True, 2.0)               # exactly a quarter early
    assert step_due(1.5625, 1.5, dt) == (True, 2.0)              # jitter late: grid kept
    assert step_due(2.0, 1.5, dt) == (True, 2.0)                 # one period late: kept
    assert step_due(2.0625, 1.5, dt) == (True, 2.5625)           # more: the grid restarts
    # telemetry at twice the control rate: every other sample steps
    nxt, steps = None, 0
    for k in range(100):
        due, nxt = step_due(k * 0.25, nxt, dt)
        steps += due
    assert steps == 50


def test_breaches_at_the_floor_ceiling_and_fence_boundaries_exactly():
    """Reaching a bound is a breach (margin 0, distance = radius), just inside is not; the
    ceiling needs a ceiling; the fence is horizontal distance to its centre (a 3-4-5
    triangle: 18 m east, 24 m north of the centre is 30 m whatever the height)."""
    fence = NS(centre_enu_m=(10.0, 20.0), radius_m=30.0)
    (b,) = invariant_breaches(1, (28.0, 44.0, 7.0), [], [], 5.0, 4.0, 10.0, 2.0, fence=fence)
    assert (b.kind, b.other, b.value_m, b.limit_m) == ("fence", "", 30.0, 30.0)
    assert b.text == "fence: 30.00 m from its centre >= radius 30.00 m (by 0.00 m)"
    assert invariant_breaches(1, (27.9, 44.0, 7.0), [], [], 5.0, 4.0, 10.0, 2.0,
                              fence=fence) == []
    assert invariant_breaches(1, (10.0, 50.0, -90.0), [], [], 5.0, 4.0, 10.0, 2.0,
                              fence=fence)[0].value_m == 30.0          # north only, any z
    (f,) = invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, 0.0, 2.0)
    assert (f.kind, f.other, f.value_m, f.limit_m) == ("floor", "", 2.0, 2.0)
    (c,) = invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, 10.0, 2.0, ceiling_margin_m=0.0,
                              max_height_m=40.0)
    assert (c.kind, c.value_m, c.limit_m) == ("ceiling", 40.0, 40.0)
    assert invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, 10.0, 2.0, ceiling_margin_m=0.5,
                              max_height_m=40.0) == []
    assert invariant_breaches(1, (0, 0, 0), [], [], 5.0, 4.0, 10.0, 2.0,
                              ceiling_margin_m=-1.0) == []               # no ceiling set


def test_the_hold_damps_a_vehicle_moving_through_its_hold_point():
    """At the hold point moving east at 1 m/s, the hold pushes west (the PD's -kd v), and
    the same from integer inputs."""
    u, _ = hold_setpoint(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.zeros(3), 1.0, 0.0, None)
    assert u[0] < 0.0 and abs(u[1]) < 1e-9
    u_int, _ = hold_setpoint([0, 0, 0], [1, 0, 0], np.zeros(3), 1.0, 0.0, None)
    assert np.allclose(u_int, u)
