"""Vehicle link: how one agent talks to ONE autopilot over MAVLink.

- :mod:`swarmctl.link.packets`  pure builders of MAVLink message objects
- :mod:`swarmctl.link.flavours` PX4 / ArduPilot differences (modes, params, thrust)
- :mod:`swarmctl.link.channel`  one pymavlink connection + reader thread + tlog
- :mod:`swarmctl.link.vehicle`  :class:`VehicleLink`, the async API agents use

See docs/link.md.
"""
import os

# pymavlink picks MAVLink 1 unless this is set before its first import.
os.environ.setdefault("MAVLINK20", "1")

from swarmctl.link.errors import (VehicleCommandError, VehicleConfigError,  # noqa: E402
                                  VehicleLinkError)
from swarmctl.link.flavours import FLAVOURS, Flavour, SetpointSemantics  # noqa: E402
from swarmctl.link.state import VehicleState  # noqa: E402
from swarmctl.link.vehicle import VehicleLink  # noqa: E402

__all__ = ["VehicleLink", "VehicleState", "VehicleLinkError", "VehicleCommandError",
           "VehicleConfigError", "Flavour", "SetpointSemantics", "FLAVOURS"]
