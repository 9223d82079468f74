"""The take-off join in the agent (agent/join.py): what it takes from what it hears.

Facts: a vehicle counts as through a stage only when heard at that stage's end
point after the ones before, in order (climbing past the start point it will
later descend onto is not being there); ready at its start point (FLAG_READY) it
is through all; a vehicle begins a stage when the vehicles the plan makes it wait
for are through the one before, not before. The moving reference runs along the
leg at the plan's speed and stops at its end. A join that cannot go on holds the
vehicle (JOIN_TIMEOUT: takeoff -> hold).
"""
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl import config
from swarmctl.agent.join import Progress, reference, tolerance_m
from swarmctl.agent.lifecycle import Event, Phase, next_phase
from swarmctl.bus.codec import FLAG_READY
from swarmctl.domain.takeoff import plan_from_config


def heard(p, flags=0):
    return NS(state=NS(position_enu_m=np.asarray(p, float), flags=flags))


@pytest.fixture
def plan():
    return plan_from_config(config.load("configs/takeoff-join.yaml"), 0.0)


def test_stage_ends_count_in_order(plan):
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    # heard at its final point before its layer (as a vehicle climbing through the
    # start point it will descend onto would be): not through anything yet
    pr.hear({2: heard(w[3, 1])})
    assert pr.done[1] == 0
    pr.hear({2: heard(w[1, 1] + [0.3, 0, 0])})          # at its layer, within 0.5 m
    assert pr.done[1] == 1
    assert pr.may_begin(1, 0)                           # vehicle 1 may cross now
    pr.hear({2: heard(w[2, 1])})
    assert pr.done[1] == 2


def test_a_vehicle_waits_for_the_climber_it_would_meet(plan):
    pr = Progress(plan, [1, 2, 3], 0.5)
    assert plan.waits[1][0] == (1,)           # vehicle 1 crosses vehicle 2's climb
    assert not pr.may_begin(1, 0) and pr.missing(1, 0) == [2]
    assert pr.may_begin(1, 2)                 # vehicle 3 crosses above every climb
    pr.hear({2: heard([8.0, 0.0, 6.0])})      # still climbing
    assert not pr.may_begin(1, 0)


def test_ready_at_its_start_is_through_every_stage(plan):
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard([8.0, 12.0, 5.0], FLAG_READY)})
    assert pr.done[1] == plan.stages


def test_the_reference_runs_along_the_leg_and_stops_at_its_end():
    p0, p1 = np.zeros(3), np.array([6.0, 8.0, 0.0])
    p, v = reference(p0, p1, 2.0, 1.0)
    assert p == pytest.approx([1.2, 1.6, 0]) and v == pytest.approx([1.2, 1.6, 0])
    p, v = reference(p0, p1, 2.0, 9.0)
    assert p == pytest.approx(p1) and not v.any()


def test_tolerance_is_half_the_margin_at_most():
    cfg = config.load("configs/takeoff-join.yaml")
    assert 2 * tolerance_m(cfg) <= cfg.mission.takeoff_margin_m


def test_a_join_that_cannot_go_on_holds():
    assert next_phase(Phase.TAKEOFF, Event.JOIN_TIMEOUT) == Phase.HOLD
    assert next_phase(Phase.FORMATION, Event.JOIN_TIMEOUT) == Phase.FORMATION
