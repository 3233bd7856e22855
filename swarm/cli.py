"""The `swarm` command: one entry point, subcommands contributed by the packages.

`swarm` registers its own subcommands; packages above it in the layers (``sim_harness``) add theirs
through the ``usv_swarm.commands`` entry-point group, each naming a ``register(subparsers)``
callable, so the command never imports upwards. Every subcommand sets ``handler(args) -> int``.

Exit codes: 0 success, 1 a failure while running, 2 bad input (flags, files), 130 interrupted.
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import signal
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points
from typing import Any, NoReturn

from formation_config import commands as formation_commands
from swarm.commands import analyze, apply, contact, gcs, hw, identify, nodes, operator, site, view
from vessel.errors import SwarmError

ENTRY_POINT_GROUP = "usv_swarm.commands"


_TYPE_NAMES = {"int": "an integer", "float": "a number"}


def _unquoted(choices: str) -> list[str]:
    return [c.strip().strip("'\"") for c in choices.split(",")]


def argument_sentence(message: str) -> str:
    """argparse's message for a bad command line as one plain sentence."""
    if m := re.fullmatch(r"argument (\S+): invalid (\w+) value: (.*)", message):
        flag, kind, value = m.groups()
        return f"{flag} must be {_TYPE_NAMES.get(kind, 'a valid value')}, not {value}"
    if m := re.fullmatch(r"argument (\S+): invalid choice: (.*) \(choose from (.*)\)", message):
        flag, value, choices = m.groups()
        names = _unquoted(choices)
        guess = difflib.get_close_matches(value.strip("'\""), names, n=1)
        hint = f"; did you mean '{guess[0]}'?" if guess else ""
        if flag.isupper():  # a subcommand's metavar: COMMAND, ANALYSIS
            return f"{value} is not a known {flag.lower()}; use one of {', '.join(names)}{hint}"
        return f"{flag} must be one of {', '.join(names)}, not {value}{hint}"
    if m := re.fullmatch(r"argument (\S+): (.*)", message):
        flag, rest = m.groups()
        if rest == "expected one argument":  # a value starting with '-' reads as an option
            return f"{flag} needs a value (write {flag}=VALUE for one that starts with '-')"
        if m2 := re.fullmatch(r"not allowed with argument (\S+)", rest):
            return f"{flag} cannot be given together with {m2.group(1)}"
        return f"{flag} {rest}" if rest.startswith(("must", "needs", "is ")) else f"{flag}: {rest}"
    if m := re.fullmatch(r"the following arguments are required: (.*)", message):
        names = m.group(1).split(", ")
        return f"{names[0]} is required" if len(names) == 1 else \
            f"{', '.join(names[:-1])} and {names[-1]} are required"
    if m := re.fullmatch(r"unrecognized arguments: (.*)", message):
        return f"'{m.group(1)}' is not an argument of this command"
    return message


class SwarmArgumentParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: what is wrong, and where to find the usage.

    Every subcommand's parser is one too (argparse makes subparsers of the parent's class), so
    `swarm sim run --seed abc` prints "swarm sim run: --seed must be an integer, not 'abc' (see
    'swarm sim run --help')" and exits 2. A command without subcommands refuses arguments it does
    not know itself, so the message names that command rather than `swarm`.
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {argument_sentence(message)} (see '{self.prog} --help')\n")

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        namespace, extras = super().parse_known_args(args, namespace)
        if extras and self._subparsers is None:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, extras


def build_parser() -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = SwarmArgumentParser(
        prog="swarm",
        description="Formation control for small unmanned surface vessels (Schoerling et al.).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    analyze.register(sub)
    apply.register(formation_commands.register(sub))
    nodes.register(sub)
    operator.register(sub)
    contact.register(sub)
    hw.register(sub)
    identify.register(sub)
    site.register(sub)
    view.register(sub)
    gcs.register(sub)
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        entry.load()(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (tests call this directly)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the usage error or the help
        return int(exc.code) if isinstance(exc.code, int) else 2
    try:
        return int(args.handler(args))
    except SwarmError as exc:
        print(f"swarm: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("swarm: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    """Console-script entry point."""
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:  # the reader of the output went away (`swarm ... | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # so the exit flush cannot fail
        code = 128 + signal.SIGPIPE
    sys.exit(code)
