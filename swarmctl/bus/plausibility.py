"""Plausibility of heard vehicle states: pure, per-sender memory, receiver clock given.

What a heard state may claim (``PlausibilityParams``, from the airframes of the
config): a speed the sender's airframe can fly, a position no farther from its
last accepted one than it can fly in the time between them, and a sample not
delivered much later than that sender's samples usually are (stale). The
receive pipeline (``filters.NeighbourTable``) asks ``check`` and, once the
sample passed, ``record``s it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .codec import VehicleState

# Drop reasons of this stage.
STALE = "stale"                    # delivered > max_delay_s later than that sender's fastest
IMPLAUSIBLE_SPEED = "implausible_speed"   # |v| beyond the sender airframe's top speed
IMPLAUSIBLE_JUMP = "implausible_jump"     # moved farther than v_max dt + margin


@dataclass(frozen=True)
class PlausibilityParams:
    """What a heard vehicle state may claim (the airframes of the config).

    ``v_max_mps``: top speed of any airframe (``v_max_by_id`` per sender id, if
    known). A state is dropped if ``|v| > v_max + margin_mps`` (speed), if
    ``|p - p_prev| > v_max (t - t_prev) + margin_m`` against that sender's last
    accepted state (jump; the margin covers position noise), or if its
    delivery delay ``now - t`` exceeds the smallest one seen from that sender by
    more than ``max_delay_s`` (stale; sender and receiver clocks need not agree,
    only run at about the same rate: ``drift`` s/s of slack is allowed).
    """

    v_max_mps: float
    margin_m: float = 2.0
    margin_mps: float = 1.0
    max_delay_s: float = 1.0
    drift: float = 1e-3
    v_max_by_id: tuple[tuple[int, float], ...] = ()

    def __post_init__(self) -> None:
        vals = (self.v_max_mps, self.margin_m, self.margin_mps, self.max_delay_s, self.drift,
                *(v for _, v in self.v_max_by_id))
        if not all(math.isfinite(x) and x >= 0 for x in vals) or not self.v_max_mps > 0:
            raise ValueError("plausibility limits must be finite, >= 0 (v_max_mps > 0)")


def plausibility_from_config(cfg) -> PlausibilityParams | None:
    """From a ``swarmctl.config.ScenarioCfg``: each airframe's ``max_speed_mps`` and
    the ``bus.plausibility*`` / ``bus.max_delay_s`` settings (None: switched off)."""
    b = cfg.bus
    if not b.plausibility:
        return None
    by_id = tuple((v.id, cfg.airframe_of(v).max_speed_mps) for v in cfg.vehicles)
    return PlausibilityParams(v_max_mps=max(v for _, v in by_id), v_max_by_id=by_id,
                              margin_m=b.plausibility_margin_m, max_delay_s=b.max_delay_s)


class Plausibility:
    """Per-sender memory of the plausibility checks (pure; receiver clock given)."""

    def __init__(self, params: PlausibilityParams, forget_after_s: float) -> None:
        self.params = params
        self.forget_after_s = float(forget_after_s)
        self._v_max = dict(params.v_max_by_id)    # once: per sample it cost O(N)
        # sender -> (t_s, p, smallest delay seen, receiver time of the last accepted)
        self._last: dict[int, tuple[float, tuple, float, float]] = {}

    def check(self, st: VehicleState, now_s: float) -> str | None:
        return self._judge(st, now_s)[0]

    def record(self, st: VehicleState, now_s: float) -> None:
        self._remember(st, now_s, self._in_force(st.vehicle_id, now_s))

    def admit(self, st: VehicleState, now_s: float) -> str | None:
        """``check``, then ``record`` if it passed: the drop reason, or None (recorded).
        One look-up of the sender's memory for both (the receive path's form)."""
        why, last = self._judge(st, now_s)
        if why is None:
            self._remember(st, now_s, last)
        return why

    def _in_force(self, vid: int, now_s: float):
        last = self._last.get(vid)
        return None if last is None or now_s - last[3] > self.forget_after_s else last

    def _judge(self, st: VehicleState, now_s: float):
        """(drop reason or None, the sender's memory in force or None)."""
        pp = self.params
        v_max = self._v_max.get(st.vehicle_id, pp.v_max_mps)
        if math.hypot(*st.velocity_enu_mps) > v_max + pp.margin_mps:
            return IMPLAUSIBLE_SPEED, None
        last = self._in_force(st.vehicle_id, now_s)
        if last is None:
            return None, None
        t0, p0, best, rx0 = last
        if (now_s - st.t_s) - (best + pp.drift * (now_s - rx0)) > pp.max_delay_s:
            return STALE, last
        if math.dist(st.position_enu_m, p0) > v_max * max(st.t_s - t0, 0.0) + pp.margin_m:
            return IMPLAUSIBLE_JUMP, last
        return None, last

    def _remember(self, st: VehicleState, now_s: float, last) -> None:
        delay = now_s - st.t_s
        if last is not None:
            delay = min(delay, last[2] + self.params.drift * (now_s - last[3]))
        self._last[st.vehicle_id] = (st.t_s, st.position_enu_m, delay, now_s)
