"""formation.altitude_band_m checked at the edge (swarmctl/domain/airspace.py): a band the
formation cannot rest in is refused in one line naming the fields, and a route that puts
the centroid outside it is refused by the agents' admission."""
import subprocess
import sys
from pathlib import Path

import pytest

from swarmctl import config
from swarmctl.config import ConfigError
from swarmctl.domain.airspace import band_of, band_refusal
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
