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

from swarmctl.agent.handover import HOVER_HOLD_KP, hold_setpoint, invariant_breaches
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
