"""vehicles[].home_enu_m: where a vehicle stands before take-off.

Facts: homes default to the ground below the start points (the paper configs
unchanged); given, they are finite [E, N] or [E, N, U] and pairwise at least
min_separation_m apart on the ground, else one line naming the vehicles or the
field; the simulated autopilot boots there and reports it as its GPS home (the
home of GLOBAL_POSITION_INT's relative altitude, as PX4/ArduPilot take it where
they arm); a height off the bridge's one ground plane is refused by `swarmctl run`.
"""
import numpy as np
import pytest

from swarmctl import config
from swarmctl.config import ConfigError
from sitl_bridge.from_config import bridge_vehicle_specs


def tree(**homes):
    vehicles = [{"id": 1, "start_enu_m": [16.0, 12.0, 5.0]},
                {"id": 2, "start_enu_m": [8.0, 12.0, 5.0]}]
    for k, h in homes.items():
        vehicles[int(k[1:]) - 1]["home_enu_m"] = h
    return {"geometry": {"comm_radius_m": 25.0, "min_separation_m": 5.0,
                         "obstacle_min_separation_m": 3.0, "obstacle_active_m": 10.0},
            "formation": {"desired_m": 8.0}, "vehicles": vehicles,
            "sim": {"ground_z_m": 0.0}}


def one_line(exc) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_default_homes_are_below_the_start_points():
    cfg = config.from_tree(tree())
    assert not cfg.has_homes
    assert cfg.home_positions(-3.0) == pytest.approx(np.array([[16, 12, -3], [8, 12, -3.0]]))
    paper = config.load("configs/paper.yaml")
    assert not paper.has_homes


def test_homes_two_or_three_numbers():
    cfg = config.from_tree(tree(v1=[0.0, 0.0], v2=[8.0, 0.0, 0.0]))
    assert cfg.home_positions(0.5) == pytest.approx(np.array([[0, 0, 0.5], [8, 0, 0.0]]))


@pytest.mark.parametrize("home, words", [
    # 4.5 m from vehicle 2's default home (8, 12), below its start point
    ([3.5, 12.0], "vehicles: 1 and 2 have homes (home_enu_m) 4.50 m apart on the ground"),
    ([float("nan"), 0.0], "vehicles.0.home_enu_m.0 (vehicle id 1): nan is not a finite number"),
    ([1.0, 2.0, 3.0, 4.0], "vehicles.0.home_enu_m (vehicle id 1): give [E, N] or [E, N, U]"),
    ([1.0], "vehicles.0.home_enu_m (vehicle id 1): give [E, N] or [E, N, U]"),
])
def test_bad_homes_are_one_line_naming_the_field(home, words):
    with pytest.raises(ConfigError) as e:
        config.from_tree(tree(v1=home))
    assert words in one_line(e)


def test_takeoff_speeds_within_the_airframe():
    t = tree(v1=[0.0, 0.0])
    t["airframe"] = {"max_speed_mps": 2.0}
    with pytest.raises(ConfigError) as e:
        config.from_tree(t)
    assert "mission: takeoff_speed_mps" in one_line(e)


def test_the_bridge_boots_each_vehicle_at_its_home():
    from sitl_bridge.bridge import Bridge
    from sitl_bridge.spec import BridgeOptions
    cfg = config.from_tree(tree(v1=[0.0, 0.0]))
    specs = bridge_vehicle_specs(cfg, 0.0, ports="auto")
    assert [s.home_enu_m for s in specs] == [(0.0, 0.0, 0.0), (8.0, 12.0, 0.0)]
    bridge = Bridge(specs, [], BridgeOptions(ground_z_m=0.0))
    assert bridge.state.p_enu_m[0] == pytest.approx([0, 0, 0])
    assert bridge.home_enu_m[0] == pytest.approx([0, 0, 0])
    assert bridge.state.on_ground.all()


def test_a_home_off_the_simulated_ground_is_refused():
    cfg = config.from_tree(tree(v2=[8.0, 0.0, 3.0]))
    with pytest.raises(ConfigError) as e:
        bridge_vehicle_specs(cfg, 0.0, ports="auto")
    assert "vehicles.1.home_enu_m (vehicle id 2): U = 3 m is not on the simulated ground" \
        in one_line(e)
