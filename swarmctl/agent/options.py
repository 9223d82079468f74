"""The agent's options (what a caller sets), its clock adapter and its counters."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from ..link.vehicle import VehicleLink


class VehicleClock:
    """Vehicle time (s) of the autopilot's latest telemetry, for the bus' ages."""

    def __init__(self, link: VehicleLink):
        self._link = link
        self._wall0 = time.monotonic()

    def now_s(self) -> float:
        link = self._link
        if link.flavour is not None:
            t = link.vehicle_time_s()
            if t is not None:
                return t
        return time.monotonic() - self._wall0


@dataclass
class AgentStats:
    control_steps: int = 0
    saturated_steps: int = 0
    safety_active_steps: int = 0                    # steps the safety layer changed u
    setpoints_sent: int = 0
    hold_steps: int = 0                             # setpoints of the agent's own hold
    hold_safety_active_steps: int = 0               # of those, the safety layer changed u
    rate_holds: int = 0                             # handed to the autopilot: rate too low
    last_setpoint_wall_s: float | None = None
    hover_estimate: float | None = None             # in-flight hover throttle (agent/hover.py)
    latency_s: list = field(default_factory=list)   # state received -> setpoint sent (wall)
    compute_s: list = field(default_factory=list)   # agent woken -> setpoint sent (wall)


@dataclass(frozen=True)
class AgentOptions:
    mavlink_url: str
    allow_param_set: bool | None = None   # None: the config's mission.allow_param_set
    tlog_path: str | None = None
    connect_timeout_s: float = 30.0
    record_latency: bool = False
    link_timeout_s: float = 3.0          # s without HEARTBEAT = autopilot link lost
    baud: int = 57600                    # serial links only
    # the link's clock (seconds): wall time, or the simulator's time when the world
    # is simulated in the same process (`swarmctl run`)
    clock: Callable[[], float] = time.monotonic
    auto_arm: bool | None = None         # None: the config's mission.auto_arm, else off
    safe_exit: bool = False              # on exit: hold if airborne, disarm on the ground
    provision_signing: bool = False      # give the autopilot the signing key (SETUP_SIGNING)
    command_verifier: object = None      # security.signing.CommandVerifier: signed commands only
    # lockstep runs only (one simulated clock for all): wait up to this long (wall) for the
    # neighbours' states of the previous frame before each step (bus.wait_for_frame); 0: never
    bus_sync_s: float = 0.0
    # the process's FleetStepper (agent/fleet.py): the formation step batched with the
    # other agents of the process; None: this agent's own AgentController.step
    fleet: object = None
    # the process's bus.feed.StateFeed on this agent's session: one ring per key for all
    # of the process's agents, each state decoded once; None: the bus's own rings
    bus_feed: object = None
