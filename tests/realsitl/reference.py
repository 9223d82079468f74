"""One reference flight per autopilot, shared by the tests of its module."""
from __future__ import annotations

from pathlib import Path

from flight import FlightRecord, fly, reference_config
from harness import REPO, Swarm

ORIGIN = (47.397742, 8.545594, 488.0)
HOME_ALT_M = 458.0        # the formation's z = 0 is 30 m above every home
HOMES_EN_M = [(-40.0, -30.0), (-15.0, -40.0), (0.0, -40.0)]   # below start_enu_m


# The config's airframe (configs/paper-6dof.yaml: 0.5 kg, 2 m g, 35 deg, drag 0.01) is
# what the law compensates; the lag, thrust, tilt limit and drag the barriers plan with are
# identified from the autopilot (docs/paper-mapping.md item 31). The presets px4-sih and
# arducopter-sitl are the bridge's models of these vehicles, not the agents': their drag
# (ArduCopter SITL's is quadratic, linearised at 15 m/s) compensated in the law makes the
# common mode run away.
AIRFRAME = {"px4": None, "ardupilot": None}
BRAKE_FRACTION = 0.9


def flown(flavour: str, workdir: Path, speed: float = 1.0, extra_parm: str | None = None,
          **mission) -> FlightRecord:
    cfg = workdir / "swarm.yaml"
    workdir.mkdir(parents=True, exist_ok=True)
    reference_config(REPO / "configs" / "paper-6dof.yaml", cfg, AIRFRAME[flavour],
                     BRAKE_FRACTION, **mission)
    swarm = Swarm(flavour, workdir, cfg, HOMES_EN_M, ORIGIN, HOME_ALT_M, speed=speed,
                  extra_parm=extra_parm)
    return fly(swarm, FlightRecord())


WIND_PARM = "SIM_WIND_SPD 8\nSIM_WIND_DIR 270\nSIM_WIND_TURB 2\n"   # 8 m/s from the west
# the autopilots' own altitude fence 39 m above home (report only: what keeps the vehicles
# under it is the agents' ceiling, read from FENCE_ALT_MAX at connect, not a fence action)
FENCE_PARM = "FENCE_ENABLE 1\nFENCE_TYPE 1\nFENCE_ALT_MAX 39\nFENCE_ACTION 0\n"
FENCE_M = 39.0
BAND_M = (25.0, 35.0)
CONFIG_CEILING_M = 60.0        # mission.max_height_m, above the fence: the fence is lower


def flown_in_wind(workdir: Path):
    """ArduCopter SITL in its own wind model (SIM_WIND_SPD 8, SIM_WIND_TURB 2) and with
    its altitude fence on (FENCE_PARM), the formation in its altitude band."""
    from flight import WindRecord, fly_wind
    cfg = workdir / "swarm.yaml"
    workdir.mkdir(parents=True, exist_ok=True)
    reference_config(REPO / "configs" / "paper-6dof.yaml", cfg, AIRFRAME["ardupilot"],
                     BRAKE_FRACTION, formation={"altitude_band_m": list(BAND_M)},
                     max_height_m=CONFIG_CEILING_M)
    swarm = Swarm("ardupilot", workdir, cfg, HOMES_EN_M, ORIGIN, HOME_ALT_M,
                  extra_parm=WIND_PARM + FENCE_PARM)
    return fly_wind(swarm, WindRecord())
