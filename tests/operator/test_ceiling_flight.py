"""The ceiling (mission.max_height_m) in `swarmctl run` (bridge + agents + Zenoh + MAVLink,
the real CLI over Zenoh): a goto that would lift the formation through the ceiling is
refused with the reason. (The escape of a dead-ahead obstacle under the ceiling is pinned
by the kernel's tests, tests/control/test_ceiling.py.)"""

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
GROUND_Z = -30.0                       # sim.ground_z_m of paper-6dof: every home
MAX_HEIGHT_M = 40.0                    # conftest.ceiling_flight: 30-35 m above home at start


def test_a_goto_above_the_ceiling_is_refused_with_the_reason(ceiling_flight):
    f = ceiling_flight
    s = f.last()
    c = np.mean([s.p[i] for i in (1, 2, 3)], axis=0)
    goal = c + np.array([0.0, 0.0, 15.0])
    r = f.cli("formation", "goto", " " + ",".join(f"{x:.2f}" for x in goal))  # " -": not an option
    assert r.returncode != 0, r.stdout + r.stderr
    assert "max_height_m" in r.stdout + r.stderr, r.stdout + r.stderr
    f.finish()
