"""The take-off join in the agent (agent/join.py): what it takes from what it hears.

Facts: a vehicle counts as through a stage when heard at that stage's end point
after the ones before, in order, or on a later leg and no earlier one (heard
first mid-crossing, it has climbed; climbing past the start point it will later
descend onto is not being there); ready at its start point (FLAG_READY) it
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
from swarmctl.domain.takeoff import JoinParams, plan_from_config, plan_join


def heard(p, flags=0):
    return NS(state=NS(position_enu_m=np.asarray(p, float), flags=flags))


@pytest.fixture
def plan():
    return plan_from_config(config.load("configs/takeoff-join.yaml"), 0.0)


def test_stage_ends_count_in_order():
    # vehicle 2 stands below its start point: it climbs through it to its layer and
    # later descends onto it
    homes = [[0.0, 0, 0], [8, 12, 0], [16, 0, 0]]
    starts = [[16.0, 12, 5], [8, 12, 5], [0, 12, 5]]
    plan = plan_join(homes, starts, JoinParams(5.0, 1.0, 3.0, 2.0))
    assert plan.kind == "layered"
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(w[3, 1])})                  # at its start point, climbing
    assert pr.done[1] == 0
    pr.hear({2: heard(w[1, 1] + [0, 0, -0.3])})   # at its layer, within 0.5 m
    assert pr.done[1] == 2                        # its transit is a point: through it too
    pr.hear({2: heard(w[3, 1])})                  # at its start point again, descended
    assert pr.done[1] == 3


def test_heard_only_on_its_way_it_is_through_the_stages_before(plan):
    """A vehicle that waits for nobody leaves its layer at once: heard first in the
    middle of its crossing, it has climbed (vehicle 1 may cross below it)."""
    w = plan.waypoints_enu_m
    pr = Progress(plan, [1, 2, 3], 0.5)
    pr.hear({2: heard(0.5 * (w[1, 1] + w[2, 1]))})
    assert pr.done[1] == 1 and pr.may_begin(1, 0)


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
