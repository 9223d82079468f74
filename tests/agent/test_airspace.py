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


def test_no_config_ceiling_and_no_fence_is_no_ceiling():
    cfg = config.load(PAPER)                       # mission.max_height_m not set
    c = ceiling_at_connect(cfg, _sem())
    assert c == Ceiling() and c.height_m is None and c.source is None
    assert c.text() == "no ceiling (mission.max_height_m not set, no altitude fence enabled)"


@pytest.mark.parametrize("fence_m, refused", [(3.0, True), (3.01, False)])
def test_the_fence_must_sit_strictly_above_the_floor_and_its_barrier(fence_m, refused):
    """mission.min_height_m = 2 m, barrier gap max(margin 0.3, 1.0) = 1 m: the fence must
    be above 3 m."""
    cfg = config.load(PAPER)
    if refused:
        with pytest.raises(VehicleConfigError, match="leaves no room above"):
            ceiling_at_connect(cfg, _sem(fence_m, "FENCE_ALT_MAX"))
    else:
        assert ceiling_at_connect(cfg, _sem(fence_m, "FENCE_ALT_MAX")) == Ceiling(fence_m,
                                                                                  "FENCE_ALT_MAX")


@pytest.mark.parametrize("fence_m, refused", [(35.99, True), (36.0, False)])
def test_the_band_top_may_reach_the_ceiling_barrier_but_not_beyond(fence_m, refused):
    """Band [25, 35] m, gap 1 m: refused while 35 > fence - 1."""
    cfg = config.load(PAPER, overrides=["formation.altitude_band_m=[25,35]"])
    if refused:
        with pytest.raises(VehicleConfigError, match="is below the top of"):
            ceiling_at_connect(cfg, _sem(fence_m, "FENCE_ALT_MAX"))
    else:
        assert ceiling_at_connect(cfg, _sem(fence_m, "FENCE_ALT_MAX")).height_m == fence_m


def _st(z=None, rel=None):
    from types import SimpleNamespace
    return SimpleNamespace(p_enu_m=None if z is None else (0.0, 0.0, z), rel_alt_m=rel)


def test_home_floor_and_ceiling_in_the_swarm_frame():
    """At z = 32 m, 30 m above home: home at z = 2; floor 2 + 2; ceiling 2 + 45."""
    import math
    from swarmctl.agent.airspace import ceiling_z_m, floor_z_m, home_z_m
    cfg = config.load(PAPER)
    st = _st(32.0, 30.0)
    assert home_z_m(st) == 2.0 and type(home_z_m(st)) is float
    assert floor_z_m(cfg, st) == 4.0
    assert ceiling_z_m(Ceiling(45.0, "FENCE_ALT_MAX"), st) == 47.0
    assert math.isnan(ceiling_z_m(Ceiling(), st))
    for unknown in (_st(32.0, None), _st(None, 30.0), _st()):
        assert math.isnan(home_z_m(unknown)) and math.isnan(floor_z_m(cfg, unknown))
        assert math.isnan(ceiling_z_m(Ceiling(45.0, "x"), unknown))
