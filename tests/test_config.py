"""Configs are validated once, at load, with errors naming the file and the field."""
import pytest

from swarmctl import config

PAPER = "configs/paper.yaml"


def test_paper_config_loads_with_both_cases():
    a = config.load(PAPER, case="connectivity")
    b = config.load(PAPER, case="comparison")
    assert a.controller.connectivity_preservation and not b.controller.connectivity_preservation
    assert a.geometry.comm_radius_m == 50.0 and a.formation.desired_m == 40.0
    assert a.vehicle_ids == [1, 2, 3]


@pytest.mark.parametrize("override, field", [
    ("airframe.mass_kg=-1", "airframe.mass_kg"),
    ("geometry.comm_radius_m=nan", "geometry"),
    ("vehicles.0.start_enu_m=[1,2]", "vehicles.0.start_enu_m"),
    ("controller.potential_shape=smooth", "controller.potential_shape"),
    ("geometry.comm_radius_m=20;formation.desired_m=10", "not connected"),  # Assumption 1
    ("formation.desired_m=4", "Assumption 2"),                # d_ij > delta
    ("formation.desired_m=55", "Assumption 2"),               # d_ij < Delta
    ("vehicles.1.start_enu_m=[-40,-30,2]", "inside min_separation_m"),
    ("controller.bogus=1", "controller.bogus"),
])
def test_bad_config_is_refused_naming_file_and_field(override, field):
    with pytest.raises(config.ConfigError) as exc:
        config.load(PAPER, overrides=override.split(";"))
    msg = str(exc.value)
    assert msg.startswith(PAPER) and field in msg


def test_unknown_case_and_missing_file():
    with pytest.raises(config.ConfigError, match="case 'nope' not defined"):
        config.load(PAPER, case="nope")
    with pytest.raises(config.ConfigError, match="no such file"):
        config.load("configs/does-not-exist.yaml")


def test_bad_yaml(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("geometry: [1, 2\n")
    with pytest.raises(config.ConfigError, match="not valid YAML"):
        config.load(f)
