"""Tests of lbgnn_sym.progress: the bar is off on a pipe, where ``announce=True`` prints a start and an end line."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from lbgnn_sym.progress import Progress


def test_announce_prints_a_working_and_a_done_line_with_the_elapsed_time_on_a_pipe(monkeypatch, capsys):
    monkeypatch.delenv("LBGNN_PROGRESS", raising=False)
    with Progress(2, "some work", announce=True) as bar:
        bar.update(1)
        bar.update(2)
    err = capsys.readouterr().err
    assert re.fullmatch(r"working: some work …\nsome work: done in \d+\.\d s\n", err), err
    with Progress(2, "quiet work") as bar:  # without announce a pipe stays silent
        bar.update(2)
    assert capsys.readouterr().err == ""


def test_announce_says_stopped_when_the_work_raises(monkeypatch, capsys):
    monkeypatch.delenv("LBGNN_PROGRESS", raising=False)
    try:
        with Progress(1, "failing work", announce=True):
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert re.fullmatch(r"working: failing work …\nfailing work: stopped after \d+\.\d s\n", capsys.readouterr().err)


def test_lbgnn_progress_0_silences_the_working_line_and_1_shows_the_bar(monkeypatch, capsys):
    monkeypatch.setenv("LBGNN_PROGRESS", "0")
    with Progress(1, "work", announce=True) as bar:
        bar.update(1)
    assert capsys.readouterr().err == ""
    monkeypatch.setenv("LBGNN_PROGRESS", "1")
    with Progress(1, "work", announce=True) as bar:
        bar.update(1)
    err = capsys.readouterr().err
    assert "working:" not in err and "work [" in err


def test_check_algebra_is_not_silent_on_a_pipe():
    env = {k: v for k, v in os.environ.items() if k != "LBGNN_PROGRESS"}
    done = subprocess.run(
        [sys.executable, "-m", "lbgnn_sym.cli", "check-algebra", "--samples", "20", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr  # the paper's V̇ sign error
    assert re.fullmatch(r"working: check-algebra \(.*\) …\ncheck-algebra \(.*\): done in \d+\.\d s\n", done.stderr), (
        done.stderr
    )
    assert done.stdout.lstrip().startswith("{")  # --json output is untouched
