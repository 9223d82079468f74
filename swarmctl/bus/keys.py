"""Key expressions of the bus: one builder per key, and ``parse_key``.

No Zenoh import here, so the pure modules (codec, filters) stay importable
and testable without it.  ``swarmctl.bus.session`` re-exports all of this.

Key space (ids and swarm names are ``[A-Za-z0-9_-]{1,64}``)::

    swarmctl/<swarm>/vehicles/<id>/state     binary VehicleState
    swarmctl/<swarm>/vehicles/<id>/status    JSON VehicleStatus
    swarmctl/<swarm>/obstacles/<id>          binary ObstacleState
    swarmctl/<swarm>/health                  JSON SwarmHealth
    swarmctl/<swarm>/cmd/<target>/<command>  queryable: CommandRequest -> CommandReply
"""
from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "swarmctl"
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _name(x: object, what: str) -> str:
    s = str(x)
    if not _NAME_RE.match(s):
        raise ValueError(f"{what} {s!r} is not a key-safe name [A-Za-z0-9_-]{{1,64}}")
    return s


# ------------------------------------------------------------------ keys
def state_key(swarm: str, vehicle_id: int) -> str:
    """Key of vehicle ``vehicle_id``'s binary state."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/{_name(int(vehicle_id), 'id')}/state"


def status_key(swarm: str, vehicle_id: int) -> str:
    """Key of vehicle ``vehicle_id``'s JSON status."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/{_name(int(vehicle_id), 'id')}/status"


def obstacle_key(swarm: str, obstacle_id: str) -> str:
    """Key of obstacle ``obstacle_id``'s binary state."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/obstacles/{_name(obstacle_id, 'obstacle id')}"


def health_key(swarm: str) -> str:
    """Key of the swarm-level health line."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/health"


def cmd_key(swarm: str, target: int | str, command: str) -> str:
    """Key of a command; ``target`` is a vehicle id, ``"*"`` for every agent."""
    t = "*" if target == "*" else _name(target, "target")
    return f"{ROOT}/{_name(swarm, 'swarm')}/cmd/{t}/{_name(command, 'command')}"


def all_states_key(swarm: str) -> str:
    """Key expression matching every vehicle state of the swarm."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/*/state"


def all_status_key(swarm: str) -> str:
    """Key expression matching every vehicle status of the swarm."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/*/status"


def all_obstacles_key(swarm: str) -> str:
    """Key expression matching every obstacle of the swarm."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/obstacles/*"


def target_cmd_key(swarm: str, target: int | str) -> str:
    """Key expression an agent's command queryable serves (any command)."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/cmd/{_name(target, 'target')}/*"


@dataclass(frozen=True)
class ParsedKey:
    """A concrete bus key split into its parts (``kind`` in state, status,
    obstacle, health, cmd)."""

    swarm: str
    kind: str
    ident: str = ""
    command: str = ""


def parse_key(key: str) -> ParsedKey | None:
    """Parse a concrete key; ``None`` when it is not one of ours."""
    parts = str(key).split("/")
    if len(parts) < 3 or parts[0] != ROOT or not _NAME_RE.match(parts[1]):
        return None
    swarm, rest = parts[1], parts[2:]
    if len(rest) == 3 and rest[0] == "vehicles" and rest[2] in ("state", "status"):
        if rest[1].isdigit() and len(rest[1]) <= 10:
            return ParsedKey(swarm, rest[2], rest[1])
        return None
    if len(rest) == 2 and rest[0] == "obstacles" and _NAME_RE.match(rest[1]):
        return ParsedKey(swarm, "obstacle", rest[1])
    if rest == ["health"]:
        return ParsedKey(swarm, "health")
    if len(rest) == 3 and rest[0] == "cmd" and all(_NAME_RE.match(r) for r in rest[1:]):
        return ParsedKey(swarm, "cmd", rest[1], rest[2])
    return None
