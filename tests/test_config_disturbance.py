"""controller.disturbance_observer resolved (swarmctl/config/disturbance.py, item 32): None is
on for the 6-DOF model unless the safety layer is in paper mode; true / false as given."""
from pathlib import Path

import pytest

from swarmctl import config
from swarmctl.config.disturbance import observer_on

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _cfg(name, *overrides):
    return config.load(CONFIGS / name, overrides=["obstacles=[]", *overrides])


def test_default_is_on_for_the_6dof_model_with_the_barrier_layer():
    assert observer_on(_cfg("paper-6dof.yaml")) is True
    assert observer_on(_cfg("paper-6dof.yaml"), "point-mass") is False
    assert observer_on(_cfg("paper-6dof.yaml", "sim.model=point-mass")) is False
    assert observer_on(_cfg("paper-6dof.yaml", "sim.model=point-mass"), "6dof") is True
    assert observer_on(_cfg("paper-6dof.yaml", "controller.safety.mode=paper")) is False


@pytest.mark.parametrize("value", [True, False])
def test_an_explicit_setting_wins(value):
    for name in ("paper-6dof.yaml", "paper.yaml"):
        for model in (None, "6dof", "point-mass"):
            cfg = _cfg(name, f"controller.disturbance_observer={str(value).lower()}")
            assert observer_on(cfg, model) is value
