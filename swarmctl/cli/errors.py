"""The CLI's own error and parser (kept apart from main.py so `python -m swarmctl.cli.main`,
which loads main.py as __main__, raises and catches the same class)."""
import argparse
import sys


class UsageError(Exception):
    """A bad argument, found after parsing (exit 2)."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose refusals are one line, ``swarmctl: error: <command>: <message>``
    (exit 2), never usage text; the subcommands' parsers are of this class too, and each
    reports its own unrecognized arguments (they would reach the top parser unnamed)."""

    def error(self, message):
        if message.endswith("expected one argument"):
            message += " (a value that starts with '-' and is not a point needs '=': --name=-value)"
        command = self.prog.split(" ", 1)[1] if " " in self.prog else ""
        print(f"swarmctl: error: {command + ': ' if command else ''}{message}", file=sys.stderr)
        sys.exit(2)

    def parse_known_args(self, args=None, namespace=None):
        ns, extras = super().parse_known_args(args, namespace)
        if extras and " " in self.prog:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras
