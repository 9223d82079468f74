"""Errors and MAV_RESULT names of the vehicle link."""
from __future__ import annotations

from swarmctl.link.flavours import UnknownFlavourError, VehicleConfigError

__all__ = ["VehicleLinkError", "VehicleCommandError", "VehicleConfigError",
           "UnknownFlavourError", "MAV_RESULT_ACCEPTED", "MAV_RESULT_IN_PROGRESS", "result_name"]

MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS = 0, 5
_RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED",
                 4: "FAILED", 5: "IN_PROGRESS", 6: "CANCELLED"}


def result_name(result) -> str:
    """MAV_RESULT number -> name (``None``: no ACK)."""
    return "no ACK" if result is None else _RESULT_NAMES.get(result, str(result))


class VehicleLinkError(RuntimeError):
    """The link could not do what was asked (no autopilot, no answer, timeout)."""


class VehicleCommandError(VehicleLinkError):
    """A COMMAND_LONG was refused or never acknowledged. ``result`` is the
    MAV_RESULT (None: no ACK); ``statustext`` the autopilot's recent texts."""

    def __init__(self, msg: str, result: int | None = None, statustext: tuple[str, ...] = ()):
        super().__init__(msg)
        self.result = result
        self.statustext = statustext
