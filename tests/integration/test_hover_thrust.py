"""A wrong autopilot hover parameter, through the whole loop (lockstep).

ArduCopter SITL's MOT_THST_HOVER was 7 % above the true hover throttle
(../shared/protocol-notes.md). (12) has no integral action and almost no
velocity damping in the formation's common mode, so a thrust bias on every
vehicle moves the whole formation: the agents' in-flight hover estimate
(swarmctl/agent/hover.py) has to remove it.

The common mode of (12) (its sum over the vehicles: the consensus sums and
the pair gradients cancel, D p_dot cancels the drag) for a formation flown
without obstacles:

    m dv_cz/dt = -alpha4 v_cz - (beta/N) sum_i sgn(s_iz) + m g b,

with b = h_hat / h - 1 the relative force error of the agents' hover estimate
(an agent maps force to throttle with h_hat; the vehicle makes thrust with
the true h). beta/m = 0.2 m/s^2 brakes it only while every s_iz has the sign
of v_cz, and only against a bias below beta/(m g) = 2.04 %: a larger one
keeps the formation accelerating at g (b - 0.0204) or more. So the estimate
must be within 2.04 % of h once it has settled, and then the formation is
at rest: over the last 10 s of a 30 s flight the centroid moves less than
0.5 m (a bias just 0.1 % beyond the braking level moves it 0.5 m in 10 s).

What the test does not bound: the excursion before that. The hover before
the engagement (level, the estimate's throttle, no vertical feedback) leaves
each vehicle with the vertical speed it had (0.3 to 2.2 m/s in these
flights, bias or not), and how far the formation coasts on it depends on the
signs of the s_iz (beta/N when they disagree): a start-state property of the
engagement, not of the estimate.
"""
import numpy as np
import pytest

from swarmctl import config

pytestmark = [pytest.mark.integration, pytest.mark.slow]
PAPER = "configs/paper-6dof.yaml"
TRUE_H = 0.5
WRONG = ["airframe.hover_thrust=0.5", "airframe.hover_thrust_param=0.535"]   # +7 %
LEVEL = ["obstacles=[]", "vehicles.1.start_enu_m=[-15.0,-40.0,0.0]"]
G = 9.81
FLAVOURS = {"px4": [], "ardupilot": [f"vehicles.{k}.flavour=ardupilot" for k in range(3)]}


@pytest.mark.parametrize("flavour", sorted(FLAVOURS))
def test_hover_estimate_holds_the_formation_with_a_7_percent_wrong_parameter(fly, flavour):
    """PX4 MPC_THR_HOVER / ArduCopter MOT_THST_HOVER 7 % high: every agent's
    estimate is within beta/(m g) of the true 0.5 after the first 5 s of
    formation and ends within 1 %; over the last 10 s the formation's centroid
    moves less than 0.5 m (module docstring); the pair distances converge and
    the vehicles come to rest."""
    seen = {"t": [], "est": []}

    def hook(t, bridge, agents):
        seen["t"].append(t)
        seen["est"].append([a.stats.hover_estimate for a in agents])

    res = fly(PAPER, 30.0, overrides=WRONG + LEVEL + FLAVOURS[flavour], hooks=hook)
    cfg = config.load(PAPER)
    cfg_beta, mass = cfg.controller.beta_n, cfg.airframe.mass_kg
    t = np.array(seen["t"])
    est = np.array(seen["est"], float)
    bias = est / TRUE_H - 1.0
    assert np.all(np.abs(bias[-1]) < 0.01), est[-1]
    settle = t >= 5.0
    assert np.all(np.abs(bias[settle]) < cfg_beta / (mass * G)), np.abs(bias[settle]).max()
    rec = res.recording
    z = rec.p_enu_m[:, :, 2].mean(axis=1)
    last = rec.t_s >= rec.t_s[-1] - 10.0
    assert np.ptp(z[last]) < 0.5, np.ptp(z[last])         # no climb (or sink) left
    assert abs(rec.v_enu_mps[-1, :, 2].mean()) < 0.05
    p = res.recording.p_enu_m[-1]
    i, j = np.triu_indices(3, 1)
    assert np.all(np.abs(np.linalg.norm(p[i] - p[j], axis=1) - 40.0) < 1.5)
    assert np.all(np.linalg.norm(res.recording.v_enu_mps[-1], axis=1) < 0.3)


def test_without_the_estimate_the_formation_climbs_away(fly):
    """The same bias with the estimator off (and the disturbance observer, the other
    integral action, off too): 7 % is beyond what beta can brake (2.04 %), the common
    mode climbs at up to g (0.07 - 0.0204) = 0.48 m/s^2 on top of its speed at the
    engagement: tens of metres within 20 s."""
    res = fly(PAPER, 20.0, overrides=WRONG + ["mission.hover_estimator=false",
                                              "controller.disturbance_observer=false"])
    z = res.recording.p_enu_m[:, :, 2].mean(axis=1)
    assert z[-1] - z[0] > 30.0


def test_the_disturbance_observer_alone_holds_the_height_against_the_bias(fly):
    """The same 7 % bias with the hover estimator off but the disturbance observer on
    (the 6-DOF default): the observer takes the bias for a disturbance and rejects it,
    so the formation stays within a few metres of its height instead of climbing away."""
    res = fly(PAPER, 20.0, overrides=WRONG + ["mission.hover_estimator=false"])
    z = res.recording.p_enu_m[:, :, 2].mean(axis=1)
    assert abs(z[-1] - z[0]) < 5.0
