"""The airspace checks of swarmctl/domain/airspace.py at their boundaries, on a stand-in of
the config (the fields these checks read): the floor and ceiling barriers sit max(margin,
1 m) inside min_height_m / max_height_m, the band's inner part is 5 % (at most 1 m) inside
it, and the fence's barrier that gap inside its radius."""
from types import SimpleNamespace as NS

import numpy as np
import pytest

from swarmctl.config import ConfigError
from swarmctl.control.band import AltitudeBand
from swarmctl.domain.airspace import (band_of, band_refusal, barrier_gap_m, check_band,
                                      check_fence, check_route_heights, fence_distance_m,
                                      fence_refusal)

STARTS = np.array([[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [0.0, 8.0, 10.0]])   # centroid (2, 8/3)


def _cfg(min_h=2.0, max_h=None, margin=0.3, mode="cbf", slots=None, plane="free", fence=None,
         route=None, starts=STARTS, homes=None, band=None, gain=0.3, sat=3.0):
    homes = starts if homes is None else homes
    return NS(mission=NS(min_height_m=min_h, max_height_m=max_h, fence=fence,
                         route=None if route is None else NS(waypoints_enu_m=route)),
              controller=NS(safety=NS(margin_m=margin, mode=mode)),
              formation=NS(plane=plane, altitude_band_m=band, altitude_band_gain_n_per_m=gain,
                           altitude_sat_m=sat),
              slot_offsets=lambda: slots, start_positions=lambda: np.array(starts, float),
              home_positions=lambda ground: np.array(homes, float),
              vehicles=[NS(id=k + 1) for k in range(len(starts))])


def _refusal(fn, *args, **kw) -> str:
    with pytest.raises(ConfigError) as exc:
        fn(*args, **kw)
    assert "\n" not in str(exc.value)
    return str(exc.value)


def test_band_of_the_config():
    assert band_of(_cfg()) is None
    b = band_of(_cfg(band=(10, 30), gain=0.5, sat=2.0))
    assert b == AltitudeBand(10.0, 30.0, 0.5, 2.0) and isinstance(b.lo_m, float)
    assert isinstance(b.hi_m, float)


@pytest.mark.parametrize("margin, gap", [(0.3, 1.0), (1.0, 1.0), (2.5, 2.5)])
def test_barrier_gap_is_the_margin_but_at_least_a_metre(margin, gap):
    assert barrier_gap_m(_cfg(margin=margin)) == gap


def test_band_bottom_must_clear_the_floor_barrier():
    """min_height_m 2 + gap 1: a band from 3 m is kept, from 2.9 m refused."""
    check_band(_cfg(), AltitudeBand(3.0, 20.0), None, (0, 0, 0))
    msg = _refusal(check_band, _cfg(), AltitudeBand(2.9, 20.0), None, (0, 0, 0), source="f.yaml")
    assert msg == ("f.yaml: formation.altitude_band_m [2.9, 20.0]: its bottom must be at least "
                   "1 m (the floor barrier's margin) above mission.min_height_m = 2 m")
    msg = _refusal(check_band, _cfg(margin=2.0), AltitudeBand(3.5, 20.0), None, (0, 0, 0))
    assert msg.startswith("<config>: ") and "at least 2 m" in msg


def test_band_top_must_stay_under_the_ceiling_barrier():
    """max_height_m 40 - gap 1: a band up to 39 m is kept, to 39.1 m refused; no ceiling: any."""
    check_band(_cfg(max_h=40.0), AltitudeBand(10.0, 39.0), None, (0, 0, 0))
    check_band(_cfg(), AltitudeBand(10.0, 900.0), None, (0, 0, 0))
    msg = _refusal(check_band, _cfg(max_h=40.0), AltitudeBand(10.0, 39.1), None, (0, 0, 0))
    assert msg == ("<config>: formation.altitude_band_m [10.0, 39.1]: its top must be at least "
                   "1 m (the ceiling barrier's margin) below mission.max_height_m = 40 m")


def test_a_shape_taller_than_the_inner_band_is_refused():
    """Slots from -10 to +10 m (20 m tall): the band [3, 25] holds 20 m inside its 1 m inset
    (kept), [3, 24] only 19 m (refused); level formations (plane horizontal) are not judged
    by their slots' heights."""
    slots = np.array([[0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    check_band(_cfg(slots=slots), AltitudeBand(3.0, 25.0), None, (0, 0, 0))
    msg = _refusal(check_band, _cfg(slots=slots), AltitudeBand(3.0, 24.0), None, (0, 0, 0))
    assert msg == ("<config>: formation.altitude_band_m [3.0, 24.0]: the shape's slots span "
                   "20.0 m of height, more than the band holds (19.0 m inside its 1 m inset)")
    check_band(_cfg(slots=slots, plane="horizontal"), AltitudeBand(3.0, 24.0), None, (0, 0, 0))


def test_the_start_and_each_waypoint_must_rest_inside_the_inner_band():
    """Ground at -30, band [10, 30] (inner [11, 29]): a centroid at -19 (11 m up) or -1 (29 m)
    rests in it; -19.1 m or -0.9 m does not; a waypoint the same, named by its index."""
    band, cfg = AltitudeBand(10.0, 30.0), _cfg()
    check_band(cfg, band, -30.0, (0, 0, -19.0), [(0, 0, -1.0), (5, 5, -10.0)])
    check_band(cfg, band, None, (0, 0, 100.0), [(0, 0, 500.0)])      # ground unknown: no check
    msg = _refusal(check_band, cfg, band, -30.0, (0, 0, -19.1))
    assert msg == ("<config>: formation.altitude_band_m [10.0, 30.0]: the start centroid (the "
                   "formation's hold point) is 10.9 m above the ground (sim.ground_z_m), "
                   "outside the band's [11, 29] m where the formation can rest")
    msg = _refusal(check_band, cfg, band, -30.0, (0, 0, -10.0), [(0, 0, -1.0), (0, 0, -0.9)])
    assert "mission.route waypoint 1 is 29.1 m above the ground" in msg


def test_route_heights_stay_off_the_floor_and_ceiling_barriers():
    """Ground -30, min_height 2, max_height 40, gap 1: a waypoint 3 m up or 39 m up is at a
    barrier (refused, naming waypoint k); 3.1 m and 38.9 m pass; no ground: no check."""
    cfg = _cfg(max_h=40.0)
    check_route_heights(cfg, -30.0, [(0, 0, -26.9), (0, 0, 8.9)])
    check_route_heights(cfg, None, [(0, 0, -100.0)])
    check_route_heights(_cfg(), -30.0, [(0, 0, 500.0)])                # no ceiling
    msg = _refusal(check_route_heights, cfg, -30.0, [(0, 0, 0.0), (0, 0, -27.0)], "f.yaml")
    assert msg == ("f.yaml: mission.route waypoint 1 is 3.0 m above the ground: at or below the "
                   "floor barrier, mission.min_height_m = 2 m + 1 m")
    msg = _refusal(check_route_heights, cfg, -30.0, [(0, 0, 9.0)])
    assert msg == ("<config>: mission.route waypoint 0 is 39.0 m above the ground: at or above "
                   "the ceiling barrier, mission.max_height_m = 40 m - 1 m")


def test_fence_distance_is_horizontal():
    fence = NS(centre_enu_m=(1.0, 2.0), radius_m=10.0)
    assert fence_distance_m(fence, (4.0, 6.0, -50.0)) == 5.0


def test_a_fence_needs_the_safety_layer():
    fence = NS(centre_enu_m=(2.0, 8 / 3), radius_m=50.0)
    check_fence(_cfg())                                                  # no fence
    check_fence(_cfg(mode="paper"))
    msg = _refusal(check_fence, _cfg(fence=fence, mode="paper"), "f.yaml")
    assert msg == ("f.yaml: mission.fence is kept by the safety layer, which "
                   "controller.safety.mode: paper turns off")


def test_every_start_and_home_must_be_inside_the_fences_barrier():
    """Centre (0, 0), radius 11, gap 1: the barrier at 10 m. A start at 10 m is refused, at
    9.9 m kept; a home (the take-off) the same; the refusal names the vehicle and field."""
    fence = NS(centre_enu_m=(0.0, 0.0), radius_m=11.0)
    starts = np.array([[0.0, 0.0, 0.0], [9.9, 0.0, 0.0], [0.0, -9.9, 0.0]])
    check_fence(_cfg(fence=fence, starts=starts))
    far = starts.copy()
    far[2, 1] = -10.0
    msg = _refusal(check_fence, _cfg(fence=fence, starts=far))
    assert msg == ("<config>: vehicles.2.start_enu_m (vehicle id 3) is 10.0 m from the fence's "
                   "centre, outside mission.fence (radius 11 m less the barrier's 1 m)")
    homes = starts.copy()
    homes[1] = (6.0, 8.0, 0.0)
    msg = _refusal(check_fence, _cfg(fence=fence, starts=starts, homes=homes))
    assert msg.startswith("<config>: vehicles.1.home_enu_m (vehicle id 2) is 10.0 m")


def test_a_route_must_leave_room_for_the_formations_width():
    """Starts (0,0), (6,0), (0,8): centroid (2, 8/3), the vehicles 3.33, 4.81 and 5.70 m from
    it: the formation is 5.70 m wide. Fence centre (0, 0), radius 31 (barrier at 30 m): a
    waypoint 30 - 5.70 m out reaches the barrier (refused), 1 cm less is kept."""
    fence = NS(centre_enu_m=(0.0, 0.0), radius_m=31.0)
    wide = float(np.hypot(-2.0, 16 / 3))
    ok = 30.0 - wide - 0.01
    check_fence(_cfg(fence=fence, route=[(0.0, 0.0, 10.0), (ok, 0.0, 10.0)]))
    check_fence(_cfg(fence=fence))                                       # no route
    msg = _refusal(check_fence, _cfg(fence=fence, route=[(0.0, 0.0, 10.0),
                                                         (0.0, 30.0 - wide, 10.0)]))
    assert msg == ("<config>: mission.route waypoint 1: the formation (5.7 m around its "
                   "centroid) would reach 30.0 m from the fence's centre, outside mission.fence "
                   "(radius 31 m less the barrier's 1 m)")


def test_fence_refusal_moves_each_vehicle_by_the_waypoints_offset():
    """Vehicle at (5, 0), route start (0, 0): a waypoint (4, 3) puts it at (9, 3), 9.49 m from
    the centre; the barrier of radius 11 with gap 1 is at 10 m: kept. (5, 0) puts it at
    (10, 0): refused; (5, 0, -99) too (heights do not matter)."""
    fence = NS(centre_enu_m=(0.0, 0.0), radius_m=11.0)
    assert fence_refusal(fence, 1.0, 4, (5.0, 0.0, 0.0), (0.0, 0.0, 0.0), [(4.0, 3.0, 0.0)]) is None
    why = fence_refusal(fence, 1.0, 4, (5.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                        [(4.0, 3.0, 0.0), (5.0, 0.0, -99.0)])
    assert why == ("vehicle 4 would fly 10.0 m from the fence's centre, outside mission.fence "
                   "(radius 11 m, its barrier 1 m inside)")
    assert fence_refusal(None, 1.0, 4, (5.0, 0.0, 0.0), (0, 0, 0), [(50.0, 0.0, 0.0)]) is None
    assert fence_refusal(fence, 1.0, 4, None, (0, 0, 0), [(50.0, 0.0, 0.0)]) is None
    # the start is subtracted: from (3, 0) a waypoint at (8, 0) is the same 5 m offset
    assert fence_refusal(fence, 1.0, 4, (5.0, 0.0, 0.0), (3.0, 1.0, 0.0),
                         [(7.9, 1.0, 0.0)]) is None
    assert fence_refusal(fence, 1.0, 4, (5.0, 0.0, 0.0), (3.0, 1.0, 0.0),
                         [(8.0, 1.0, 0.0)]) is not None
    assert fence_refusal(fence, 2.0, 4, (5.0, 0.0, 0.0), (0, 0, 0), [(4.0, 0.0, 0.0)]) is not None


def test_band_refusal_at_the_inner_bands_edges():
    """Band [10, 30], inner [11, 29], home at -30: a waypoint at -19 (11 m) or -1 (29 m) is
    admitted, -19.1 or -0.9 refused, naming the height and both bands."""
    band = AltitudeBand(10.0, 30.0)
    assert band_refusal(band, -30.0, [(0, 0, -19.0), (0, 0, -1.0)]) is None
    why = band_refusal(band, -30.0, [(0, 0, -19.0), (0, 0, -19.1)])
    assert why == ("the route puts the formation's centroid 10.9 m above home, outside "
                   "formation.altitude_band_m [10, 30] m (it rests within [11, 29] m)")
    assert band_refusal(band, -30.0, [(0, 0, -0.9)]).startswith("the route puts the formation's "
                                                                 "centroid 29.1 m above home")


def test_homes_given_on_the_ground_are_judged_by_the_real_config():
    """configs/paper-6dof.yaml with vehicle 1's home [E, N] = [-40, -60] on the ground, a
    fence around the start centroid (-18.33, -36.67) of radius 40 (barrier 39 m): the home
    is 31.8 m out (kept); at [-40, -75] it is 44.0 m out (refused)."""
    from pathlib import Path

    from swarmctl import config
    paper = Path(__file__).resolve().parents[2] / "configs" / "paper-6dof.yaml"
    fence = "mission.fence={centre_enu_m: [-18.33, -36.67], radius_m: 40}"
    check_fence(config.load(paper, overrides=["obstacles=[]", fence,
                                              "vehicles.0.home_enu_m=[-40, -60]"]))
    cfg = config.load(paper, overrides=["obstacles=[]", fence, "vehicles.0.home_enu_m=[-40, -75]"])
    msg = _refusal(check_fence, cfg)
    assert msg.startswith("<config>: vehicles.0.home_enu_m (vehicle id 1) is 44.0 m"), msg
