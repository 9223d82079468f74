"""Whether a config's law can fly a vehicle: what `swarmctl run` warns about and
`swarmctl agent` / `swarmctl fleet` refuse (docs/paper-mapping.md item 38).

Two findings, measured by flying the scenario of configs/paper.yaml through the
SITL bridge (`swarmctl run --lockstep`, 30-40 s of formation):

* ``controller.safety.mode: paper`` flies the law of (12) with no barrier layer. Its
  guarantees need unbounded force (item 16); under the airframe's thrust and tilt
  limits it lost edges for d_ij >= 46 m and let obstacles faster than 8 m/s inside
  delta_o, and configs/paper.yaml with it (printed potential and band) lost all three
  links and put every vehicle on the ground. The agents now keep its floor and
  ceiling, nothing else.
* The attitude loop of a simulated vehicle (the bridge flies the config's airframe)
  too slow for the position law: with the PD law (30) the attitude error obeys
  e'' + alpha6 e' + alpha5 e = 0. The printed alpha5 = 2, alpha6 = 3.5 decay at
  0.72 /s (the point-mass model of `swarmctl sim` has no attitude loop, so the
  paper never flies them): with everything else of configs/paper-6dof.yaml, 2 of 3
  links were lost at 0.72 /s and all 3 at 1 /s; at 2, 3 and 4 /s no link was lost
  but the formation still swung at 8.6, 4.1 and 3.7 m/s after 40 s; from 6 /s it
  held d_ij within 5 % (20 /s, configs/paper-6dof.yaml: at rest on d_ij).

Pure: a validated config in, one text per finding out.
"""
from __future__ import annotations

import math

# the slowest decay of the attitude error a simulated vehicle must have (1/s): below,
# the formation never settled in the measurements above
ATTITUDE_MIN_DECAY_PS = 5.0
FLIGHT_CONFIG = "configs/paper-6dof.yaml"


def attitude_decay_ps(att_kp: float, att_kd: float) -> float:
    """The slowest decay rate (1/s) of e'' + kd e' + kp e = 0: the PD attitude law (30)
    closed on the rigid body (its real part when under-damped)."""
    disc = att_kd * att_kd / 4.0 - att_kp
    return att_kd / 2.0 - math.sqrt(disc) if disc > 0.0 else att_kd / 2.0


def flight_law_problems(cfg, simulated: bool) -> list[str]:
    """Why ``cfg``'s law cannot fly a vehicle safely (empty: it can). ``simulated``: the
    vehicles are the bridge's, which fly the config's airframe (its attitude loop
    included); a real autopilot flies its own attitude loop."""
    out = []
    if cfg.controller.safety.mode == "paper":
        out.append("controller.safety.mode is paper: the law of (12) alone, without the "
                   "barrier layer, keeps neither the links nor the separations nor the "
                   "obstacle clearance under the airframe's thrust and tilt limits (flown "
                   "through the bridge, configs/paper.yaml lost all 3 links); the agents "
                   "keep only its floor and ceiling")
    if simulated:
        slow: dict[tuple, list[int]] = {}
        for v in cfg.vehicles:
            af = cfg.airframe_of(v)
            if af.att_law == "pd":
                rate = attitude_decay_ps(af.att_kp, af.att_kd)
                if rate < ATTITUDE_MIN_DECAY_PS:
                    slow.setdefault((af.att_kp, af.att_kd, rate), []).append(v.id)
        for (kp, kd, rate), ids in slow.items():
            who = "every vehicle" if len(ids) == len(cfg.vehicles) else \
                "vehicle" + ("s " if len(ids) > 1 else " ") + ", ".join(map(str, ids))
            out.append(f"airframe.att_kp = {kp:g}, att_kd = {kd:g} ({who}): the simulated "
                       f"attitude loop decays at {rate:.2f} /s, below "
                       f"{ATTITUDE_MIN_DECAY_PS:g} /s, too slow for the position law (the "
                       f"point-mass model never flies it)")
    return out
