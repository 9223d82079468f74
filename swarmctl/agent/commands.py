"""Operator commands an agent answers (over a Zenoh queryable).

Every request gets an accept or a refusal with the reason.
"""
from __future__ import annotations

from ..bus.codec import CommandReply, CommandRequest
from .lifecycle import Event, Phase

_LIFECYCLE = {"hold": Event.CMD_HOLD, "land": Event.CMD_LAND, "resume": Event.CMD_RESUME,
              "takeoff": Event.CMD_TAKEOFF}


def handle_command(agent, req: CommandRequest) -> CommandReply:
    """Lifecycle commands; everything else is refused as unknown."""
    ev = _LIFECYCLE.get(req.command)
    if ev is None:
        return CommandReply(False, f"unknown command {req.command!r}")
    before = agent.phase
    after = agent.fire(ev)
    if after == before:
        return CommandReply(False, f"{req.command} does not apply in phase {before.value}",
                            data={"phase": before.value})
    agent._log("command", f"{req.command} from {req.sender}: {before.value} -> {after.value}")
    return CommandReply(True, "", data={"phase": after.value})


__all__ = ["handle_command", "Phase"]
