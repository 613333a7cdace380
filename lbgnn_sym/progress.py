"""A dependency-free progress display for long work (stderr, one updating line).

Shown only when stderr is a terminal or ``LBGNN_PROGRESS=1``; silent under
``LBGNN_PROGRESS=0``, in CI and in tests, so it never pollutes ``--json``
output (which goes to stdout). With ``announce=True`` a piped stderr (no
terminal, ``LBGNN_PROGRESS`` unset) gets two plain lines instead,
``working: <label> …`` when the work starts and ``<label>: done in <t> s``
(or ``stopped after``) when it ends, so that long work is never silent; each
is a whole line, so nested work (a section inside ``lbgnn audit``) reads in
order.
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["Progress"]


def _enabled() -> bool:
    flag = os.environ.get("LBGNN_PROGRESS")
    if flag is not None:
        return flag not in ("0", "", "false", "no")
    return sys.stderr.isatty()


def _plain_line_allowed() -> bool:
    """The one-line ``working: …`` form: only when stderr is not a terminal and LBGNN_PROGRESS is unset."""
    return os.environ.get("LBGNN_PROGRESS") is None and not sys.stderr.isatty()


class Progress:
    """``with Progress(total, "integrating", unit="s") as bar: bar.update(done)``.

    ``update`` takes the absolute amount done (e.g. simulated time) and
    prints the fraction, the rate (done per wall second) and an ETA, at most
    ``rate_limit`` times a second.
    """

    def __init__(
        self,
        total: float,
        label: str,
        unit: str = "",
        enabled: bool | None = None,
        rate_limit: float = 4.0,
        announce: bool = False,
    ) -> None:
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.enabled = _enabled() if enabled is None else enabled
        # the plain one-line form replaces the bar only where the bar is off by default (a pipe)
        self.announce = bool(announce) and enabled is None and not self.enabled and _plain_line_allowed()
        self._min_dt = 1.0 / rate_limit
        self._start = time.perf_counter()
        self._last = -1e9
        self.done = 0.0

    def __enter__(self) -> Progress:
        if self.announce:
            sys.stderr.write(f"working: {self.label} …\n")
            sys.stderr.flush()
        return self

    def update(self, done: float, extra: str = "") -> None:
        self.done = float(done)
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < self._min_dt and done < self.total:
            return
        self._last = now
        elapsed = now - self._start
        frac = min(self.done / self.total, 1.0) if self.total > 0 else 1.0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = (
            f"\r{self.label} [{bar}] {self.done:.4g}/{self.total:.4g}{self.unit} "
            f"{rate:.3g}{self.unit}/s elapsed {elapsed:.1f}s eta {eta:.0f}s {extra}"
        )
        sys.stderr.write(msg[:160])
        sys.stderr.flush()

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if self.announce:
            elapsed = time.perf_counter() - self._start
            sys.stderr.write(f"{self.label}: {'done in' if exc_type is None else 'stopped after'} {elapsed:.1f} s\n")
            sys.stderr.flush()
        if self.enabled:
            self.update(self.done)
            sys.stderr.write("\n")
            sys.stderr.flush()
