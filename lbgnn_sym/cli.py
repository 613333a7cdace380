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
Exit statuses, one rule for every subcommand (:func:`exit_status`):

======  ==============================================================
status  meaning
======  ==============================================================
0       every check holds (and every run completed)
1       something is violated or inconclusive, a run stopped, or a file
        could not be written once the work had started (message on stderr)
2       bad input (a ``ValueError``: message on stderr, no traceback)
130     interrupted by SIGINT (Ctrl-C)
143     interrupted by SIGTERM
======  ==============================================================

Interrupts (:mod:`lbgnn_sym.interrupts`): a subcommand declared
``cooperative`` receives a :class:`~lbgnn_sym.interrupts.StopFlag` as
``args.stop``; its first SIGINT/SIGTERM only sets the flag, so the work stops
at its next check and keeps what it computed; a second signal aborts. Other
subcommands are aborted by the first signal. Either way the status is 130
or 143.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib import metadata

from .interrupts import Interrupted, StopFlag, install_early_handlers, stop_on_signals
from .verdict import Verdict, jsonable

__all__ = [
    "Command",
    "Report",
    "main",
    "collect_commands",
    "exit_status",
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_BAD_INPUT",
]

EXIT_OK = 0
EXIT_FAILED = 1  # what was checked is violated or inconclusive, or a run stopped
EXIT_BAD_INPUT = 2


def exit_status(verdict: Verdict | str | None, *, completed: bool = True) -> int:
    """0 when ``verdict`` is ``holds`` and the work ``completed``, else 1 (``violated``, ``inconclusive``, stopped).

    ``verdict``: a :class:`~lbgnn_sym.verdict.Verdict`, its string, or None
    (nothing checked: 0 when completed).
    """
    value = getattr(verdict, "value", verdict)
    if value not in (None, "holds", "violated", "inconclusive"):
        raise ValueError(f"verdict: expected holds, violated or inconclusive, got {verdict!r}")
    return EXIT_OK if completed and value in (None, "holds") else EXIT_FAILED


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
    #: True when ``run`` checks ``args.stop`` and keeps its partial work on a first signal.
    cooperative: bool = False


def collect_commands(module_names: Iterable[str]) -> list[Command]:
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
    commands: list[Command] = []
    seen: set[str] = set()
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


def _version() -> str:
    from . import __version__

    return f"lbgnn-sym {__version__}"


def build_parser(commands: list[Command] | None = None) -> argparse.ArgumentParser:
    commands = _discover() if commands is None else commands
    parser = argparse.ArgumentParser(
        prog="lbgnn",
        description="Symbolic verification and stability analysis of Lyapunov-based GNN controllers.",
        epilog="exit status: 0 every check holds; 1 violated, inconclusive or a run stopped; 2 bad input; "
        "130/143 interrupted (SIGINT/SIGTERM)",
    )
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for cmd in commands:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of the summary")
        cmd.configure(p)
        p.set_defaults(_command=cmd)
    return parser


def _print_report(report: Report, as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(jsonable(report.data), indent=2, allow_nan=False) + "\n")
    else:
        sys.stdout.write(report.summary.rstrip("\n") + "\n")
    sys.stdout.flush()


def main(argv: list[str] | None = None, commands: list[Command] | None = None, *, restore_signals: bool = True) -> int:
    """Parse ``argv``, run the subcommand, print its report; returns the exit status (module docstring).

    ``restore_signals=False`` (the console script) leaves the interrupt handlers installed after the
    work, so a late signal cannot kill the process while it exits with the status already decided.
    """
    parser = build_parser(commands)
    args = parser.parse_args(argv)
    cmd: Command = args._command
    flag = StopFlag(immediate=not cmd.cooperative)
    with stop_on_signals(flag, restore=restore_signals) as stop:
        args.stop = stop
        return _run_command(cmd, args, stop)


def _run_command(cmd: Command, args: argparse.Namespace, stop: StopFlag) -> int:
    try:
        report = cmd.run(args)
    except Interrupted as exc:
        print(f"lbgnn {cmd.name}: {exc}", file=sys.stderr)
        return exc.exit_status
    except Exception as exc:
        return _failure_status(cmd, exc, stop)
    _print_report(report, args.json)
    if stop.exit_status is not None:  # stopped by a signal: the report holds what was done
        print(f"lbgnn {cmd.name}: interrupted by {stop.signal_name}", file=sys.stderr)
        return stop.exit_status
    return report.exit_code


def _failure_status(cmd: Command, exc: Exception, stop: StopFlag) -> int:
    """The exit status of a command that raised ``exc``: abort, bad input (2) or a failed write (1); else re-raise.

    A second signal aborts by raising :class:`Interrupted`; raised inside a C extension's
    callback it can surface as another exception (e.g. a SystemError from CasADi's buffer
    protocol), so once the flag says the work was aborted any exception is the abort.
    """
    if stop.aborted and stop.exit_status is not None:
        print(f"lbgnn {cmd.name}: aborted by a second signal ({type(exc).__name__})", file=sys.stderr)
        return stop.exit_status
    if isinstance(exc, ValueError):
        print(f"lbgnn {cmd.name}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if isinstance(exc, OSError):  # a file could not be written or read after the work started (e.g. a full disk)
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"lbgnn {cmd.name}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_FAILED
    raise exc


def run() -> None:
    """Console-script entry point: :func:`main`, then exit with its status; signals after the work are ignored.

    A signal before the subcommand's own handlers are in place (while the subcommands are imported
    and the arguments parsed) aborts at once with 130 or 143 (:func:`~lbgnn_sym.interrupts.install_early_handlers`).
    """
    import signal

    install_early_handlers()  # first: importing the subcommands takes a while
    try:
        code = main(restore_signals=False)
    except Interrupted as exc:  # a signal before the work started, or a second one while the report was printed
        print(f"lbgnn: {exc}", file=sys.stderr)
        code = exc.exit_status
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover - `python -m lbgnn_sym.cli`
    from lbgnn_sym.cli import run as _run  # the package's classes, not __main__'s copies

    _run()
