"""The ``lbgnn`` console script: a thin dispatcher over subcommands.

Subcommands are plug-ins registered under the entry-point group
``lbgnn.commands`` (see ``pyproject.toml``; each entry point names a
:class:`Command` or a list of them, e.g. ``verification.commands:COMMANDS``),
so that ``lbgnn_sym`` never
imports ``verification`` or ``sims``: dependencies flow one way.

A subcommand is a :class:`Command`: it adds its options to an
``argparse`` parser and turns the parsed arguments into a :class:`Report`
(a human summary, a JSON-serialisable dict and an exit status). This module
prints the summary, or with ``--json`` exactly one JSON object on stdout.
Bad input (``ValueError``) goes to stderr with exit status 2; a check that
does not hold exits with status 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata

from .verdict import jsonable

__all__ = ["Command", "Report", "main", "collect_commands", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT"]

EXIT_OK = 0
EXIT_FAILED = 1  # what was checked does not hold (or is inconclusive)
EXIT_BAD_INPUT = 2

ENTRY_POINT_GROUP = "lbgnn.commands"


@dataclass
class Report:
    """What a subcommand returns: ``summary`` for people, ``data`` for scripts."""

    summary: str
    data: dict = field(default_factory=dict)
    exit_code: int = EXIT_OK


@dataclass(frozen=True)
class Command:
    """A subcommand: ``configure(parser)`` adds options, ``run(args)`` returns a :class:`Report`."""

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], Report]
    order: int = 100


def collect_commands(module_names) -> list[Command]:
    """The ``COMMANDS`` lists of the named front-end modules, concatenated.

    A module that does not exist (a front end that is not installed) is skipped;
    any other import error is real and propagates.
    """
    from importlib import import_module

    out: list[Command] = []
    for name in module_names:
        try:
            mod = import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        out.extend(mod.COMMANDS)
    return out


def _discover() -> list[Command]:
    commands, seen = [], set()
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in seen:
            continue
        seen.add(ep.name)
        loaded = ep.load()
        for cmd in loaded if isinstance(loaded, (list, tuple)) else [loaded]:
            if not isinstance(cmd, Command):
                raise TypeError(f"entry point {ep.name!r} does not name lbgnn_sym.cli.Command objects")
            commands.append(cmd)
    return sorted(commands, key=lambda c: (c.order, c.name))


def build_parser(commands: list[Command] | None = None) -> argparse.ArgumentParser:
    commands = _discover() if commands is None else commands
    parser = argparse.ArgumentParser(
        prog="lbgnn",
        description="Symbolic verification and stability analysis of Lyapunov-based GNN controllers.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for cmd in commands:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of the summary")
        cmd.configure(p)
        p.set_defaults(_command=cmd)
    return parser


def main(argv: list[str] | None = None, commands: list[Command] | None = None) -> int:
    parser = build_parser(commands)
    args = parser.parse_args(argv)
    cmd: Command = args._command
    try:
        report = cmd.run(args)
    except ValueError as exc:
        print(f"lbgnn {cmd.name}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        sys.stdout.write(json.dumps(jsonable(report.data), indent=2, allow_nan=False) + "\n")
    else:
        sys.stdout.write(report.summary.rstrip("\n") + "\n")
    sys.stdout.flush()
    return report.exit_code


def run() -> None:  # console-script entry point
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover - `python -m lbgnn_sym.cli`
    from lbgnn_sym.cli import run as _run  # the package's classes, not __main__'s copies

    _run()
