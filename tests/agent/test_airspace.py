"""The ceiling an agent flies under (swarmctl/agent/airspace.py): the lower of the config's
mission.max_height_m and the autopilot's altitude fence read at connect, with what set it;
a fence that leaves the floor or the altitude band no room refuses the preflight in one
line naming both."""
from pathlib import Path

import pytest

from swarmctl import config
from swarmctl.agent.airspace import CONFIG_SOURCE, Ceiling, ceiling_at_connect, effective_ceiling
from swarmctl.link.flavours import SetpointSemantics, VehicleConfigError

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper-6dof.yaml"


def _sem(fence_m=None, param=None):
    return SetpointSemantics(0.5, fence_ceiling_m=fence_m, fence_param=param)


@pytest.mark.parametrize("config_m, fence_m, want", [
    (None, None, Ceiling()),
    (40.0, None, Ceiling(40.0, CONFIG_SOURCE)),
    (None, 60.0, Ceiling(60.0, "FENCE_ALT_MAX")),
    (40.0, 60.0, Ceiling(40.0, CONFIG_SOURCE)),          # the config's is lower
    (80.0, 60.0, Ceiling(60.0, "FENCE_ALT_MAX")),        # the fence is lower
    (60.0, 60.0, Ceiling(60.0, CONFIG_SOURCE)),
])
def test_the_lower_ceiling_wins_and_says_where_it_came_from(config_m, fence_m, want):
    assert effective_ceiling(config_m, fence_m, "FENCE_ALT_MAX") == want


def test_the_fence_read_at_connect_becomes_the_ceiling():
    cfg = config.load(PAPER, overrides=["mission.max_height_m=80"])
    c = ceiling_at_connect(cfg, _sem(45.0, "GF_MAX_VER_DIST"))
    assert c == Ceiling(45.0, "GF_MAX_VER_DIST")
    assert c.text() == "ceiling 45 m above home from GF_MAX_VER_DIST"
    assert ceiling_at_connect(cfg, _sem()) == Ceiling(80.0, CONFIG_SOURCE)


@pytest.mark.parametrize("overrides, fence_m, names", [
    ([], 2.5, ("FENCE_ALT_MAX = 2.5 m", "mission.min_height_m = 2 m")),
    (["formation.altitude_band_m=[25,35]"], 35.5, ("FENCE_ALT_MAX = 35.5 m",
                                                   "formation.altitude_band_m [25.0, 35.0]")),
])
def test_a_fence_with_no_room_for_the_floor_or_the_band_refuses_the_preflight(
        overrides, fence_m, names):
    cfg = config.load(PAPER, overrides=overrides)
    with pytest.raises(VehicleConfigError) as exc:
        ceiling_at_connect(cfg, _sem(fence_m, "FENCE_ALT_MAX"))
    assert "\n" not in str(exc.value) and all(n in str(exc.value) for n in names), exc.value
