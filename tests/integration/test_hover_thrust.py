"""A wrong autopilot hover parameter, through the whole loop (lockstep).

ArduCopter SITL's MOT_THST_HOVER was 7 % above the true hover throttle
(../shared/protocol-notes.md). (12) has no integral action and almost no
velocity damping in the formation's common mode, so a thrust bias on every
vehicle moves the whole formation: the agents' in-flight hover estimate
(swarmctl/agent/hover.py) has to remove it.
"""
import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"
WRONG = ["airframe.hover_thrust=0.5", "airframe.hover_thrust_param=0.535"]   # +7 %


def _centroid_z(res):
    return res.recording.p_enu_m[:, :, 2].mean(axis=1)


def test_hover_estimate_holds_the_formation_with_a_7_percent_wrong_parameter(fly):
    """Both flavours (PX4 MPC_THR_HOVER, ArduCopter MOT_THST_HOVER) 7 % high: every
    agent's estimate ends within 1 % of the true 0.5; the centroid has no steady
    climb left (a bias would keep it at ~26 m/s) and stays within the few metres
    the formation's own common mode wanders with exact parameters (2-6 m here);
    the pair distances still converge."""
    res = fly(PAPER, 60.0, overrides=WRONG)
    est = [a.stats.hover_estimate for a in res.agents]
    assert all(e == pytest.approx(0.5, rel=0.01) for e in est), est
    z = _centroid_z(res)
    assert np.max(np.abs(z - z[0])) < 15.0
    assert abs(res.recording.v_enu_mps[-1, :, 2].mean()) < 0.1
    p = res.recording.p_enu_m[-1]
    i, j = np.triu_indices(3, 1)
    assert np.all(np.abs(np.linalg.norm(p[i] - p[j], axis=1) - 40.0) < 1.5)
    assert np.all(np.linalg.norm(res.recording.v_enu_mps[-1], axis=1) < 0.3)


def test_without_the_estimate_the_formation_climbs_away(fly):
    """The same bias with the estimator off: the formation's common mode has nothing
    to stop it, the centroid climbs tens of metres within 20 s."""
    res = fly(PAPER, 20.0, overrides=WRONG + ["mission.hover_estimator=false"])
    z = _centroid_z(res)
    assert z[-1] - z[0] > 30.0
