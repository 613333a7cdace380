"""lbgnn_sym.files: one writer per output folder, and the storage check every writing command runs first."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from lbgnn_sym import files


def _hold_lock_in_child(folder: Path) -> subprocess.Popen:
    """A child process that takes ``folder``'s lock, prints ``locked`` and waits for its stdin to close."""
    code = (
        "import sys\n"
        "from lbgnn_sym.files import OutputLock\n"
        f"with OutputLock({str(folder)!r}):\n"
        "    print('locked', flush=True)\n"
        "    sys.stdin.read()\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "locked", proc.stderr.read() if proc.stderr else ""
    return proc


def test_a_second_writer_is_refused_naming_the_folder_and_the_holder(tmp_path):
    folder = files.check_output_dir(tmp_path / "out")
    holder = _hold_lock_in_child(folder)
    try:
        record = json.loads((folder / files.LOCK).read_text())
        assert record == {"pid": holder.pid, "host": socket.gethostname()}
        with pytest.raises(
            ValueError, match=rf"out: {folder} is being written by another lbgnn command \(pid {holder.pid}"
        ):
            files.OutputLock(folder).acquire()
        with pytest.raises(ValueError, match="is being written by another"), files.output_dir(folder):
            pass
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
    with files.output_dir(folder) as out:  # released: free again
        assert (out / files.LOCK).exists()
    assert not (folder / files.LOCK).exists()  # removed on release


def test_a_stale_lock_is_taken_over_with_a_message(tmp_path, capsys):
    folder = files.check_output_dir(tmp_path / "out")
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (folder / files.LOCK).write_text(json.dumps({"pid": pid, "host": socket.gethostname()}))
    with files.OutputLock(folder):
        assert json.loads((folder / files.LOCK).read_text())["pid"] == os.getpid()
    err = capsys.readouterr().err
    assert f"taking over the stale lock of pid {pid}" in err and str(folder) in err


def test_the_lock_nests_within_a_process(tmp_path):
    folder = files.check_output_dir(tmp_path / "out")
    with files.OutputLock(folder), files.OutputLock(folder):
        assert (folder / files.LOCK).exists()
    assert not (folder / files.LOCK).exists()


def test_two_simulates_into_one_folder_one_is_refused(tmp_path):
    """Two ``lbgnn simulate`` at once into one folder: the second exits 2 naming it, the first's files are whole."""
    out = tmp_path / "same"
    holder = _hold_lock_in_child(files.check_output_dir(out))  # the first writer, at work
    try:
        cmd = [sys.executable, "-m", "lbgnn_sym.cli", "simulate", "--t-final", "1", "--no-plots", "--out", str(out)]
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
    assert second.returncode == 2, second.stderr
    assert f"out: {out} is being written by another lbgnn command" in second.stderr
    assert "Traceback" not in second.stderr
    assert sorted(p.name for p in out.iterdir()) == []  # the second wrote nothing


def test_the_storage_check_refuses_an_empty_name_and_too_long_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="out: expected a folder path, got ''"):
        files.check_output_dir("")
    with pytest.raises(ValueError, match="runs: expected a folder path"):
        files.check_output_dir("  ", name="runs")
    long = tmp_path / ("a" * 300) / "run"
    with pytest.raises(
        ValueError, match=r"out: cannot write to .*: the name a{24}… has 300 bytes, longer than the 255"
    ):
        files.check_output_dir(long)
    deep = tmp_path.joinpath(*(["b" * 200] * 21))
    with pytest.raises(ValueError, match="the path has .* bytes; with the files written inside it"):
        files.check_output_dir(deep)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing created


def test_the_storage_check_names_a_read_only_folder_before_its_free_space(tmp_path, monkeypatch):
    real = os.statvfs

    class _RO:
        def __init__(self, st):
            self.st = st
            self.f_flag = st.f_flag | os.ST_RDONLY

        def __getattr__(self, k):
            return getattr(self.st, k)

    monkeypatch.setattr(os, "statvfs", lambda p: _RO(real(p)))
    with pytest.raises(ValueError, match=r"out: cannot write to .*: Read-only file system"):
        files.check_output_dir(tmp_path / "new", needed_bytes=10**15)
    assert not (tmp_path / "new").exists()


WRITERS = [
    ["simulate", "--t-final", "1", "--no-plots"],
    ["reproduce", "--topologies", "path", "--pairs", "gnn+gnn", "--t-final", "1", "--no-plots", "--jobs", "1"],
    ["certify-theorem", "--t-final", "1", "--no-plots"],
    ["audit", "--only", "claims"],
    ["theorem-frontier", "--no-plots"],
]


def _lbgnn(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd)


@pytest.mark.parametrize("args", WRITERS, ids=lambda a: a[0])
def test_every_writing_command_refuses_an_empty_out_and_a_too_long_name_creating_nothing(tmp_path, args):
    for out, message in (("", "out: expected a folder path, got ''"), ("x" * 300, "255")):
        done = _lbgnn([*args, "--out", out], tmp_path)
        assert done.returncode == 2, done.stderr[-2000:]
        assert "out: " in done.stderr and message in done.stderr and "Traceback" not in done.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_sweep_refuses_an_empty_out_creating_nothing(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text("[base]\nt_final = 1.0\n[grid]\nseed = [0]\n")
    work = tmp_path / "work"
    work.mkdir()
    done = _lbgnn(["sweep", "--spec", str(spec), "--sequential", "--out", ""], work)
    assert done.returncode == 2 and "out: expected a folder path, got ''" in done.stderr, done.stderr[-2000:]
    assert list(work.iterdir()) == []
