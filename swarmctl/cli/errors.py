"""The CLI's own error (kept apart from main.py so `python -m swarmctl.cli.main`,
which loads main.py as __main__, raises and catches the same class)."""


class UsageError(Exception):
    """A bad argument, found after parsing (exit 2)."""
