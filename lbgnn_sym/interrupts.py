"""Cooperative interrupts: SIGINT and SIGTERM stop long work at the next safe point.

Long computations (integrating a run, a batch of runs, an audit) check a
:class:`StopFlag` between units of work. :func:`stop_on_signals` installs
handlers for SIGINT and SIGTERM for the duration of a ``with`` block:

* the first signal only records itself (:attr:`StopFlag.signum`); the work
  stops at its next check, keeps what it computed and reports
  ``interrupted``;
* a second signal raises :class:`Interrupted` at once (an immediate abort:
  files are written atomically elsewhere, so none is left half-written).

The exit status of an interrupted command is 128 + the signal number: 130
for SIGINT, 143 for SIGTERM (:attr:`StopFlag.exit_status`).

:func:`install_early_handlers` covers the start of a command, before its
own handlers are installed (while the subcommands are imported and the
arguments parsed): a signal then aborts at once with the same statuses,
instead of ending the process with the system's default action.

Outside the main thread signal handlers cannot be installed; the flag then
stays unset unless :meth:`StopFlag.request` is called.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["Interrupted", "StopFlag", "stop_on_signals", "install_early_handlers", "SIGNALS"]

#: The signals that stop work: Ctrl-C and the polite termination request.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """Work was stopped by a signal; ``signum`` is the signal, ``exit_status`` 128 + signum.

    A :class:`KeyboardInterrupt`, so ``except Exception`` never swallows it.
    """

    def __init__(self, signum: int, message: str = "") -> None:
        self.signum = int(signum)
        super().__init__(message or f"interrupted by {signal.Signals(self.signum).name}")

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


class StopFlag:
    """Whether a stop was requested, by which signal, and how often.

    ``signum`` is None until a stop is requested. :meth:`check` raises
    :class:`Interrupted` once it is; :attr:`requested` only reads it. With
    ``immediate=True`` (for work that never checks the flag) already the first
    signal raises :class:`Interrupted`.
    """

    def __init__(self, *, immediate: bool = False) -> None:
        self.signum: int | None = None
        self.count = 0
        self.immediate = immediate

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def signal_name(self) -> str | None:
        return None if self.signum is None else signal.Signals(self.signum).name

    @property
    def aborted(self) -> bool:
        """A second signal arrived (or, with ``immediate``, the first): the work was aborted, not stopped."""
        return self.count >= 2 or (self.immediate and self.count >= 1)

    @property
    def exit_status(self) -> int | None:
        """130 after SIGINT, 143 after SIGTERM, None when no stop was requested."""
        return None if self.signum is None else 128 + self.signum

    def request(self, signum: int = signal.SIGINT) -> None:
        """Ask the work to stop (what the first signal does)."""
        if self.signum is None:
            self.signum = int(signum)
        self.count += 1

    def check(self) -> None:
        """Raise :class:`Interrupted` when a stop was requested."""
        if self.signum is not None:
            raise Interrupted(self.signum)

    def handle_signal(self, signum: int, frame: FrameType | None) -> None:
        """A ``signal.signal`` handler: the first signal requests the stop (or, with ``immediate``, aborts),
        a second one raises :class:`Interrupted`."""
        first = self.signum is None
        self.request(signum)
        if not first:  # the second signal: abort now
            raise Interrupted(self.signum if self.signum is not None else signum, "aborted by a second signal")
        if self.immediate:  # work that never checks the flag: the first signal aborts it
            raise Interrupted(signum)


@contextmanager
def stop_on_signals(flag: StopFlag | None = None, *, restore: bool = True) -> Iterator[StopFlag]:
    """Install the two-stage handlers of the module docstring on SIGINT and SIGTERM; yield the flag.

    The previous handlers are restored on exit (unless ``restore=False``). In a
    thread other than the main thread nothing is installed (Python allows
    handlers only there).
    """
    flag = StopFlag() if flag is None else flag
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, flag.handle_signal)
    try:
        yield flag
    finally:
        if restore:
            for s, handler in previous.items():
                signal.signal(s, handler)


def install_early_handlers() -> StopFlag:
    """Make the first SIGINT/SIGTERM raise :class:`Interrupted` until other handlers replace these; returns their flag.

    For a command's start, before the work has its own handlers (:func:`stop_on_signals`): there is
    nothing to keep yet, so the signal aborts at once and the status is still 130 or 143. Nothing is
    installed outside the main thread.
    """
    flag = StopFlag(immediate=True)
    if threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, flag.handle_signal)
    return flag
