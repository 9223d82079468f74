"""Registration of the fleet commands (run, agent, operator commands)."""
from __future__ import annotations


def register(sub, add_scenario_args) -> None:
    """Add the fleet subcommands to the parser (filled in as they land)."""
    return None
