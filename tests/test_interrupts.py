"""Interrupts: the two-stage handlers, and real signals sent to a real ``lbgnn simulate``.

The first SIGINT/SIGTERM stops a cooperative command at its next check and
keeps what it computed (exit 130/143, ``status = "interrupted"``); a second
one aborts; a non-cooperative command is aborted by the first.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from lbgnn_sym.interrupts import Interrupted, StopFlag, stop_on_signals


def test_first_signal_sets_the_flag_second_aborts():
    before = signal.getsignal(signal.SIGINT)  # default_int_handler, or SIG_IGN under a background shell
    with stop_on_signals() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.requested and stop.signum == signal.SIGINT and stop.exit_status == 130
        with pytest.raises(Interrupted) as info:
            os.kill(os.getpid(), signal.SIGTERM)
        assert info.value.exit_status == 130  # the first signal names the stop
    assert signal.getsignal(signal.SIGINT) is before  # restored


def test_immediate_flag_aborts_on_the_first_signal_and_is_not_an_exception():
    with pytest.raises(Interrupted) as info, stop_on_signals(StopFlag(immediate=True)):
        os.kill(os.getpid(), signal.SIGTERM)
    assert info.value.exit_status == 143
    assert not isinstance(info.value, Exception)  # `except Exception` never swallows it


def test_check_raises_once_requested():
    flag = StopFlag()
    flag.check()
    flag.request(signal.SIGTERM)
    with pytest.raises(Interrupted):
        flag.check()


LONG_RUN = """
[run]
n_agents = 4
hidden_gnn = [4, 3]
phi1 = "gnn"
phi2 = "gnn"
t_final = 2000.0
chunk_time = 0.2
"""


class _Run:
    """``lbgnn simulate`` on :data:`LONG_RUN` in a subprocess, its stderr collected by a thread."""

    def __init__(self, tmp_path: Path):
        spec = tmp_path / "run.toml"
        spec.write_text(LONG_RUN)
        self.out = tmp_path / "out"
        env = {**os.environ, "LBGNN_PROGRESS": "1"}
        cmd = [sys.executable, "-m", "lbgnn_sym.cli", "simulate", "--config", str(spec), "--no-plots"]
        self.proc = subprocess.Popen(
            [*cmd, "--out", str(self.out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env
        )
        self.stderr = b""
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        while chunk := os.read(self.proc.stderr.fileno(), 4096):
            self.stderr += chunk

    def wait_for_integration(self, timeout: float = 60.0) -> None:
        """Until the progress bar shows integration under way (its "steps N" appears after a chunk)."""
        deadline = time.monotonic() + timeout
        while b"steps" not in self.stderr:
            assert self.proc.poll() is None, f"lbgnn simulate ended early: {self.stderr.decode()}"
            assert time.monotonic() < deadline, f"no progress within {timeout} s: {self.stderr.decode()[-500:]}"
            time.sleep(0.1)

    def finish(self, timeout: float = 30.0) -> str:
        assert self.proc.stdout is not None
        stdout = self.proc.stdout.read().decode()
        self.proc.wait(timeout=timeout)
        self._reader.join(timeout=5)
        return stdout


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_simulate_and_keeps_the_partial_run(tmp_path, signum, status):
    from sims.analysis.outputs import run_is_complete
    from sims.solve.result import SimResult

    run = _Run(tmp_path)
    run.wait_for_integration()
    sent = time.monotonic()
    run.proc.send_signal(signum)
    stdout = run.finish()
    out = run.out
    assert run.proc.returncode == status, run.stderr.decode()[-2000:]
    assert time.monotonic() - sent < 10.0
    assert "interrupted" in stdout
    result = SimResult.load(out)
    assert result.status == "interrupted" and 0 < result.t[-1] < 2000.0
    assert not [p.name for p in out.iterdir() if ".tmp" in p.name]
    assert run_is_complete(out) is False  # a resume runs it again


def test_a_second_signal_aborts_at_once(tmp_path):
    run = _Run(tmp_path)
    run.wait_for_integration()
    run.proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    run.proc.send_signal(signal.SIGINT)
    run.finish()
    assert run.proc.returncode == 130, run.stderr.decode()[-2000:]
    out = run.out
    if out.exists():  # whatever was written is whole: no temporaries
        assert not [p.name for p in out.iterdir() if ".tmp" in p.name]


BATCH_RUN = """
[run]
n_agents = 4
hidden_gnn = [4, 3]
phi1 = "gnn"
phi2 = "gnn"
chunk_time = 0.2
t_final = 300.0
rhs = "monolithic"
"""
# monolithic through the Python callback: slow enough that a run is still in flight when the signal arrives


def _lbgnn(*args: str) -> list[str]:
    return [sys.executable, "-m", "lbgnn_sym.cli", *args]


def _interrupt_after(cmd: list[str], seconds: float, signum: int) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``cmd``, send ``signum`` after ``seconds``; returns the finished process and the seconds it took to exit."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(seconds)
    assert proc.poll() is None, "the command ended before the signal; make the runs longer"
    sent = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err), time.monotonic() - sent


def test_reproduce_stops_on_sigint_keeps_what_finished_and_resumes(tmp_path):
    from sims.solve.result import SimResult

    spec = tmp_path / "run.toml"
    spec.write_text(BATCH_RUN)
    out = tmp_path / "t3"
    args = ["reproduce", "--config", str(spec), "--topologies", "path,ring,star", "--pairs", "gnn+gnn"]
    cmd = _lbgnn(*args, "--jobs", "2", "--no-rerun", "--no-plots", "--out", str(out))
    done, took = _interrupt_after(cmd, 4.0, signal.SIGINT)
    assert done.returncode == 130, done.stderr[-2000:]
    assert took < 10.0
    assert "2 interrupted, 1 not started" in done.stdout and "Traceback" not in done.stderr
    assert (out / "table3.md").exists() and (out / "table3.json").exists()
    stopped = [d for d in out.iterdir() if d.is_dir()]
    assert len(stopped) == 2
    for d in stopped:
        assert SimResult.load(d).status == "interrupted"
        assert not [p.name for p in d.iterdir() if p.name.startswith(".lbgnn-tmp-")]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 1, again.stderr[-2000:]  # completed, certificates violated (not holds)
    assert "3 run, 0 already complete, 0 failed" in again.stdout
    assert all(SimResult.load(out / d).status == "completed" for d in ("path-gnn-gnn", "ring-gnn-gnn", "star-gnn-gnn"))


def test_sweep_stops_on_sigterm_and_resumes(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text(BATCH_RUN.replace("[run]", "[base]") + "\n[grid]\nseed = [0, 1, 2]\n")
    out = tmp_path / "sw"
    cmd = _lbgnn("sweep", "--spec", str(spec), "--out", str(out), "--sequential")
    done, took = _interrupt_after(cmd, 4.0, signal.SIGTERM)
    assert done.returncode == 143, done.stderr[-2000:]
    assert took < 10.0
    assert "1 interrupted, 2 not started" in done.stdout
    assert (out / "results.csv").exists() and (out / "summary.md").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)  # the resume
    assert again.returncode == 1, again.stderr[-2000:]  # completed; the certificates are not "holds"
    assert "3 run, 0 already complete, 0 failed" in again.stdout


def test_audit_stops_on_sigterm_with_the_finished_sections(tmp_path):
    done, took = _interrupt_after(_lbgnn("audit", "--out", str(tmp_path / "a")), 2.0, signal.SIGTERM)
    assert done.returncode == 143, done.stderr[-2000:]
    assert took < 10.0
    assert "stopped by SIGTERM" in done.stdout
    report = (tmp_path / "a" / "report.md").read_text()
    assert "interrupted by SIGTERM" in report


def test_a_signal_stops_certify_theorem_and_keeps_the_synthesis(tmp_path):
    """SIGINT during the run: exit 130, theorem.json written with the gains and the run marked interrupted."""
    import json

    out = tmp_path / "th"
    env = {**os.environ, "LBGNN_PROGRESS": "1"}
    cmd = [*_lbgnn("certify-theorem", "--t-final", "5000", "--no-plots", "--out", str(out))]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    seen = b""

    def read() -> None:
        nonlocal seen
        assert proc.stderr is not None
        while chunk := os.read(proc.stderr.fileno(), 4096):
            seen += chunk

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while b"steps" not in seen:
        assert proc.poll() is None, seen.decode()[-2000:]
        assert time.monotonic() < deadline, seen.decode()[-2000:]
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    reader.join(timeout=5)
    assert proc.returncode == 130, seen.decode()[-2000:]
    data = json.loads((out / "theorem.json").read_text())
    assert data["run"]["status"] == "interrupted" and "gains" in data["synthesis"]
    assert not [p.name for p in out.iterdir() if ".tmp" in p.name]


def test_an_abort_that_surfaces_as_another_exception_still_exits_with_the_signal():
    """A second signal inside a C extension's callback can come back as e.g. SystemError: still 130, no traceback."""
    from lbgnn_sym.cli import Command, main

    def run(args):
        args.stop.request(signal.SIGINT)
        args.stop.request(signal.SIGINT)  # the second signal: what handle_signal records before raising
        raise SystemError("<method 'get' of 'dict' objects> returned a result with an exception set")

    cmd = Command("boom", "raises after an abort", lambda p: None, run, cooperative=True)
    assert main(["boom"], commands=[cmd]) == 130


def test_an_exception_without_an_abort_is_not_hidden():
    from lbgnn_sym.cli import Command, main

    def run(args):
        raise SystemError("a real bug")

    cmd = Command("bug", "raises", lambda p: None, run, cooperative=True)
    with pytest.raises(SystemError, match="a real bug"):
        main(["bug"], commands=[cmd])
