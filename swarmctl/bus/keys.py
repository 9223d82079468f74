"""Key expressions of the bus: one builder per key, and ``parse_key``.

No Zenoh import here, so the pure modules (codec, filters) stay importable
and testable without it.  ``swarmctl.bus.session`` re-exports all of this.

Key space (ids and swarm names are ``[A-Za-z0-9_-]{1,64}``)::

    swarmctl/<swarm>/vehicles/<id>/state     binary VehicleState (flat layout, bus.spatial off)
    swarmctl/<swarm>/cells/<cx>_<cy>_<cz>/vehicles/<id>/state
                                             binary VehicleState (spatial layout, bus.spatial on:
                                             the cell of swarm.cells holding the position)
    swarmctl/<swarm>/vehicles/<id>/status    JSON VehicleStatus
    swarmctl/<swarm>/obstacles/<id>          binary ObstacleState
    swarmctl/<swarm>/health                  JSON SwarmHealth
    swarmctl/<swarm>/cmd/<target>/<command>  queryable: CommandRequest -> CommandReply
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass

ROOT = "swarmctl"
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_CELL_INDEX_RE = re.compile(r"^-?[0-9]{1,9}$")


def _name(x: object, what: str) -> str:
    s = str(x)
    if not _NAME_RE.fullmatch(s):
        raise ValueError(f"{what} {s!r} is not a key-safe name [A-Za-z0-9_-]{{1,64}}")
    return s


# ------------------------------------------------------------------ keys
def state_key(swarm: str, vehicle_id: int) -> str:
    """Key of vehicle ``vehicle_id``'s binary state."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/vehicles/{_name(int(vehicle_id), 'id')}/state"


def cell_name(cell) -> str:
    """``<cx>_<cy>_<cz>``: the key part of a cell (signed integer indices)."""
    cx, cy, cz = (int(k) for k in cell)
    return f"{cx}_{cy}_{cz}"


def parse_cell(part: str) -> tuple[int, int, int] | None:
    """The cell of a ``<cx>_<cy>_<cz>`` key part; ``None`` when it is not one."""
    xs = part.split("_")
    if len(xs) != 3 or not all(_CELL_INDEX_RE.fullmatch(x) for x in xs):
        return None
    return int(xs[0]), int(xs[1]), int(xs[2])


def cell_state_key(swarm: str, cell, vehicle_id: int) -> str:
    """Key of vehicle ``vehicle_id``'s binary state published from ``cell`` (spatial layout)."""
    return (f"{ROOT}/{_name(swarm, 'swarm')}/cells/{cell_name(cell)}/vehicles/"
            f"{_name(int(vehicle_id), 'id')}/state")


def cell_states_key(swarm: str, cell) -> str:
    """Key expression matching every vehicle state published from ``cell``."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/cells/{cell_name(cell)}/vehicles/*/state"


def all_cell_states_key(swarm: str) -> str:
    """Key expression matching every vehicle state of the swarm's spatial layout (all cells)."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/cells/*/vehicles/*/state"


def every_state_key(swarm: str) -> str:
    """Key expression matching every vehicle state of the swarm in either layout (flat and
    every cell): what hears everyone (a monitor, an agent with bus.spatial off)."""
    return f"{ROOT}/{_name(swarm, 'swarm')}/**/vehicles/*/state"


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
    """Key expression matching every vehicle state of the swarm's flat layout (see
    ``every_state_key`` for both layouts)."""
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
    obstacle, health, cmd; ``cell`` of a state of the spatial layout)."""

    swarm: str
    kind: str
    ident: str = ""
    command: str = ""
    cell: tuple[int, int, int] | None = None


def parse_key(key: str) -> ParsedKey | None:
    """Parse a concrete key; ``None`` when it is not one of ours.  Cached: a receiver meets
    the same few keys (one per sender and cell) at every control period."""
    return _parse_key(str(key))


@functools.lru_cache(maxsize=8192)
def _parse_key(key: str) -> ParsedKey | None:
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != ROOT or not _NAME_RE.fullmatch(parts[1]):
        return None
    swarm, rest = parts[1], parts[2:]
    if len(rest) == 5 and rest[0] == "cells" and rest[2] == "vehicles" and rest[4] == "state":
        cell = parse_cell(rest[1])
        if cell is not None and rest[3].isdigit() and len(rest[3]) <= 10:
            return ParsedKey(swarm, "state", rest[3], cell=cell)
        return None
    if len(rest) == 3 and rest[0] == "vehicles" and rest[2] in ("state", "status"):
        if rest[1].isdigit() and len(rest[1]) <= 10:
            return ParsedKey(swarm, rest[2], rest[1])
        return None
    if len(rest) == 2 and rest[0] == "obstacles" and _NAME_RE.fullmatch(rest[1]):
        return ParsedKey(swarm, "obstacle", rest[1])
    if rest == ["health"]:
        return ParsedKey(swarm, "health")
    if len(rest) == 3 and rest[0] == "cmd" and all(_NAME_RE.fullmatch(r) for r in rest[1:]):
        return ParsedKey(swarm, "cmd", rest[1], rest[2])
    return None
