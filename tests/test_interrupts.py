"""Interrupts: the two-stage handlers, and real signals sent to real ``lbgnn`` commands.

The first SIGINT/SIGTERM stops a cooperative command at its next check and
keeps what it computed (exit 130/143, ``status = "interrupted"``); a second
one aborts; a non-cooperative command is aborted by the first. Pool workers
end when their parent is killed.

Every signal is sent when the child says its work is in flight (a progress
line, or a run's ``lbgnn: run <name> started (pid <pid>)`` line on stderr),
never after a fixed delay, so the tests do not depend on the machine's speed.
"""

from __future__ import annotations

import os
import re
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


#: What a batch run prints on stderr when it starts (with ``LBGNN_PROGRESS`` set).
STARTED = re.compile(rb"lbgnn: run (\S+) started \(pid (\d+)\)")


class _Child:
    """A command in a subprocess, its stdout and stderr collected by threads; :meth:`wait_for` a stderr line."""

    def __init__(self, cmd: list[str], *, progress: bool = True):
        env = dict(os.environ)
        if progress:
            env["LBGNN_PROGRESS"] = "1"
        else:
            env.pop("LBGNN_PROGRESS", None)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        self.out = {"stdout": b"", "stderr": b""}
        self._readers = [threading.Thread(target=self._read, args=(key,), daemon=True) for key in ("stdout", "stderr")]
        for t in self._readers:
            t.start()

    def _read(self, key: str) -> None:
        stream = getattr(self.proc, key)
        while chunk := os.read(stream.fileno(), 4096):
            self.out[key] += chunk

    @property
    def stderr(self) -> str:
        return self.out["stderr"].decode(errors="replace")

    def wait_for(self, pattern: re.Pattern, count: int = 1, timeout: float = 180.0) -> list[re.Match]:
        """Until ``pattern`` occurs ``count`` times on stderr (the child still running); returns the matches."""
        deadline = time.monotonic() + timeout
        while len(found := list(pattern.finditer(self.out["stderr"]))) < count:
            assert self.proc.poll() is None, f"the command ended before the signal: {self.stderr[-2000:]}"
            assert time.monotonic() < deadline, (
                f"not seen within {timeout} s: {pattern.pattern!r}: {self.stderr[-2000:]}"
            )
            time.sleep(0.05)
        return found[:count]

    def signal_and_finish(self, signum: int, timeout: float = 60.0) -> tuple[subprocess.CompletedProcess, float]:
        """Send ``signum``; the finished process (text output) and the seconds it took to exit."""
        sent = time.monotonic()
        self.proc.send_signal(signum)
        self.proc.wait(timeout=timeout)
        took = time.monotonic() - sent
        for t in self._readers:
            t.join(timeout=10)
        out, err = (self.out[k].decode(errors="replace") for k in ("stdout", "stderr"))
        return subprocess.CompletedProcess(self.proc.args, self.proc.returncode, out, err), took


def test_reproduce_stops_on_sigint_keeps_what_finished_and_resumes(tmp_path):
    from sims.solve.result import SimResult

    spec = tmp_path / "run.toml"
    spec.write_text(BATCH_RUN)
    out = tmp_path / "t3"
    args = ["reproduce", "--config", str(spec), "--topologies", "path,ring,star", "--pairs", "gnn+gnn"]
    cmd = _lbgnn(*args, "--jobs", "2", "--no-rerun", "--no-plots", "--out", str(out))
    child = _Child(cmd)
    child.wait_for(STARTED, count=2)  # both workers' runs in flight
    done, took = child.signal_and_finish(signal.SIGINT)
    assert done.returncode == 130, done.stderr[-2000:]
    assert took < 10.0
    assert "2 interrupted, 1 not started" in done.stdout and "Traceback" not in done.stderr
    assert (out / "table3.md").exists() and (out / "table3.json").exists()
    stopped = [d for d in out.iterdir() if d.is_dir()]
    assert len(stopped) == 2
    for d in stopped:
        assert SimResult.load(d).status == "interrupted"
        assert not [p.name for p in d.iterdir() if p.name.startswith(".lbgnn-tmp-")]
    assert not (out / ".lbgnn.lock").exists()  # released
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 1, again.stderr[-2000:]  # completed, certificates violated (not holds)
    assert "3 run, 0 already complete, 0 failed" in again.stdout
    assert all(SimResult.load(out / d).status == "completed" for d in ("path-gnn-gnn", "ring-gnn-gnn", "star-gnn-gnn"))


def test_sweep_stops_on_sigterm_and_resumes(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text(BATCH_RUN.replace("[run]", "[base]") + "\n[grid]\nseed = [0, 1, 2]\n")
    out = tmp_path / "sw"
    cmd = _lbgnn("sweep", "--spec", str(spec), "--out", str(out), "--sequential")
    child = _Child(cmd)
    child.wait_for(STARTED)  # the first run in flight
    done, took = child.signal_and_finish(signal.SIGTERM)
    assert done.returncode == 143, done.stderr[-2000:]
    assert took < 10.0
    assert "1 interrupted, 2 not started" in done.stdout
    assert (out / "results.csv").exists() and (out / "summary.md").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)  # the resume
    assert again.returncode == 1, again.stderr[-2000:]  # completed; the certificates are not "holds"
    assert "3 run, 0 already complete, 0 failed" in again.stdout


def _alive(pid: int) -> bool:
    """``pid`` runs (a zombie, dead but not yet reaped by its new parent, does not)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


def _children(pid: int) -> set[int]:
    """The pids whose parent is ``pid`` (a scan of /proc)."""
    kids = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as fh:
                    if int(fh.read().rsplit(")", 1)[-1].split()[1]) == pid:
                        kids.add(int(entry))
            except (OSError, IndexError, ValueError):
                continue
    return kids


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="scans /proc for the workers")
def test_pool_workers_die_with_a_killed_reproduce(tmp_path):
    """``kill -9`` of ``lbgnn reproduce --jobs 2`` while its runs are in flight: no worker is left running."""
    spec = tmp_path / "run.toml"
    spec.write_text(BATCH_RUN)
    out = tmp_path / "t3"
    args = ["reproduce", "--config", str(spec), "--topologies", "path,ring,star", "--pairs", "gnn+gnn"]
    child = _Child(_lbgnn(*args, "--jobs", "2", "--no-rerun", "--no-plots", "--out", str(out)))
    workers = {int(m.group(2)) for m in child.wait_for(STARTED, count=2)}
    assert workers <= _children(child.proc.pid), "the runs' pids are the pool's worker processes"
    child.proc.kill()
    child.proc.wait(timeout=30)
    deadline = time.monotonic() + 10.0
    while (left := {pid for pid in workers if _alive(pid)}) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid in left:  # do not leave them behind if the test fails
        os.kill(pid, signal.SIGKILL)
    assert not left, f"workers {sorted(left)} still alive 10 s after their parent was killed"


def test_audit_stops_on_sigterm_with_the_finished_sections(tmp_path):
    child = _Child(_lbgnn("audit", "--out", str(tmp_path / "a")), progress=False)  # "working: …" lines
    child.wait_for(re.compile(rb": done in "))  # a part finished, the audit still at work
    done, took = child.signal_and_finish(signal.SIGTERM)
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
