"""The airspace checked at the edge (swarmctl/domain/airspace.py): an altitude band
(formation.altitude_band_m) the formation cannot rest in, a config route through the floor
or the ceiling, a geofence (mission.fence) the swarm cannot start or fly in are refused in
one line naming the fields; a route that leaves the band or the fence is refused by the
agents' (and the CLI's) admission."""
import subprocess
import sys
from pathlib import Path

import pytest

from swarmctl import config
from swarmctl.config import ConfigError
from swarmctl.agent.handover import invariant_breaches
from swarmctl.domain.airspace import band_of, band_refusal, fence_refusal
from swarmctl.domain.mission import plan

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper-6dof.yaml"      # homes on sim.ground_z_m = -30 m


def _plan(*overrides):
    return plan(config.load(PAPER, overrides=["obstacles=[]", *overrides]), "paper-6dof.yaml")


@pytest.mark.parametrize("overrides, names", [
    # the floor barrier sits max(margin, 1 m) above min_height_m = 2 m: a band from 2.5 m
    (["formation.altitude_band_m=[2.5,40]"], ("altitude_band_m", "min_height_m")),
    (["formation.altitude_band_m=[25,39.5]", "mission.max_height_m=40"],
     ("altitude_band_m", "max_height_m")),
    # the take-off centroid rests 31.7 m above the ground: outside [10, 20]
    (["formation.altitude_band_m=[10,20]"], ("altitude_band_m", "start centroid")),
    (["formation.altitude_band_m=[25,35]",
      "mission.route={waypoints_enu_m: [[0, 0, 10]], speed_mps: 3}"],
     ("altitude_band_m", "mission.route waypoint 0")),
])
def test_a_band_the_formation_cannot_rest_in_is_refused_naming_the_fields(overrides, names):
    with pytest.raises(ConfigError) as exc:
        _plan(*overrides)
    text = str(exc.value)
    assert "\n" not in text and text.startswith("paper-6dof.yaml: formation.altitude_band_m")
    assert all(n in text for n in names), text


def test_a_level_formation_flies_its_altitude_inside_its_band():
    ring = ROOT / "configs" / "ring10.yaml"
    with pytest.raises(ConfigError, match=r"altitude_m 30 is outside altitude_band_m \[32"):
        config.load(ring, overrides=["formation.altitude_band_m=[32,40]"])
    assert plan(config.load(ring, overrides=["formation.altitude_band_m=[20,40]"])) is not None


def test_a_route_is_admitted_only_with_the_centroid_inside_the_inner_band():
    """The formation rests with its centroid on the goal and every vehicle inside the inner
    band [25.5, 34.5]: a goal outside it is never reached."""
    band = band_of(config.load(PAPER, overrides=["formation.altitude_band_m=[25,35]"]))
    assert band_refusal(band, -30.0, [(0.0, 0.0, 4.0)]) is None          # 34 m above home
    why = band_refusal(band, -30.0, [(0.0, 0.0, 0.0), (0.0, 0.0, 4.9)])
    assert "34.9 m above home" in why and "altitude_band_m [25, 35]" in why
    assert band_refusal(None, -30.0, [(0.0, 0.0, 50.0)]) is None
    assert band_refusal(band, None, [(0.0, 0.0, 50.0)]) is None         # home not known yet


def test_swarmctl_sim_says_so_in_one_line():
    r = subprocess.run([sys.executable, "-m", "swarmctl.cli.main", "sim", str(PAPER), "--out",
                        "/nonexistent/never-written", "--set", "formation.altitude_band_m=[10,20]"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "altitude_band_m" in lines[0] and "Traceback" not in r.stderr


@pytest.mark.parametrize("z, names", [(-29.0, ("waypoint 0", "min_height_m")),
                                      (9.5, ("waypoint 0", "max_height_m"))])
def test_a_config_route_through_the_floor_or_the_ceiling_is_refused(z, names):
    with pytest.raises(ConfigError) as exc:
        _plan("mission.max_height_m=40", f"mission.route={{waypoints_enu_m: [[0, 0, {z}]], "
              "speed_mps: 3}")
    assert all(n in str(exc.value) for n in names), exc.value


FENCE = "mission.fence={centre_enu_m: [-18.33, -36.67], radius_m: %s}"   # the start centroid


@pytest.mark.parametrize("overrides, names", [
    # vehicle 3 starts 19.0 m from the centroid: outside 20 m less the 1 m barrier margin
    ([FENCE % 19.5], ("vehicles.0.start_enu_m (vehicle id 1)", "mission.fence (radius 19.5 m")),
    ([FENCE % 60, "controller.safety.mode=paper"], ("mission.fence", "safety layer")),
    # the formation is 22.7 m wide around its centroid: a waypoint 30 m east reaches 52.7 m
    ([FENCE % 50, "mission.route={waypoints_enu_m: [[11.67, -36.67, 1.67]], speed_mps: 3}"],
     ("mission.route waypoint 0", "52.7 m from the fence's centre")),
])
def test_a_fence_the_swarm_cannot_start_or_fly_in_is_refused(overrides, names):
    with pytest.raises(ConfigError) as exc:
        _plan(*overrides)
    assert "\n" not in str(exc.value) and all(n in str(exc.value) for n in names), exc.value
    _plan(FENCE % 60)                                   # a fence that fits is accepted


def test_a_route_taking_a_vehicle_out_of_the_fence_is_refused_and_leaving_it_is_a_breach():
    fence = config.load(PAPER, overrides=[FENCE % 60]).mission.fence
    start = (-18.33, -36.67, 1.67)
    p3 = (0.0, -40.0, 0.0)                          # 18.6 m east of the centroid
    assert fence_refusal(fence, 1.0, 3, p3, start, [(-18.33 + 30.0, -36.67, 1.67)]) is None
    why = fence_refusal(fence, 1.0, 3, p3, start, [(-18.33 + 41.0, -36.67, 1.67)])
    assert why.startswith("vehicle 3 would fly 59.") and "mission.fence (radius 60 m" in why
    out = invariant_breaches(3, (41.7, -36.67, 0.0), [], [], 5.0, 5.0, 10.0, 2.0, fence=fence)
    assert [b.text for b in out] == ["fence: 60.03 m from its centre >= radius 60.00 m (by 0.03 m)"]
