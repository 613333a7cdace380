"""lbgnn_sym.files: atomic writes leave no temporaries, the output folder is checked first, manifests detect changes."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lbgnn_sym import files


def _leftovers(directory: Path) -> list[str]:
    return [p.name for p in directory.iterdir() if p.name.startswith(".lbgnn-tmp-") or ".tmp" in p.name]


def test_atomic_write_replaces_only_on_success_and_cleans_up_on_failure(tmp_path):
    target = tmp_path / "a.json"
    files.write_json(target, {"x": 1.0, "bad": float("nan")})
    assert target.read_text() == '{\n  "x": 1.0,\n  "bad": "nan"\n}\n'
    with pytest.raises(OSError), files.atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert '"x": 1.0' in target.read_text()  # the old file is untouched
    assert _leftovers(tmp_path) == []


def test_atomic_writes_get_the_usual_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        path = files.write_text(tmp_path / "r.txt", "x")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600


def test_atomic_path_keeps_the_suffix_for_format_sniffing_writers(tmp_path):
    np = pytest.importorskip("numpy")
    with files.atomic_path(tmp_path / "r.npz") as tmp:
        assert tmp.suffix == ".npz" and tmp.parent == tmp_path
        np.savez(tmp, a=np.arange(3))
    assert np.load(tmp_path / "r.npz")["a"].tolist() == [0, 1, 2]


def test_check_output_dir_refuses_a_file_an_uncreatable_path_and_too_little_space(tmp_path, monkeypatch):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="out: .* exists and is not a directory"):
        files.check_output_dir(f)
    with pytest.raises(ValueError, match="out: cannot write to"):
        files.check_output_dir(f / "sub")
    with pytest.raises(ValueError, match=r"runs: .* MB free, the outputs need about 1000000\.0 MB"):
        files.check_output_dir(tmp_path / "new", needed_bytes=10**12, name="runs")
    assert not (tmp_path / "new").exists()  # nothing is created before the space is known to suffice
    assert files.check_output_dir(tmp_path / "ok" / "deeper") == tmp_path / "ok" / "deeper"


def test_manifest_matches_only_unchanged_files(tmp_path):
    a = files.write_text(tmp_path / "a.txt", "one")
    b = files.write_text(tmp_path / "b.txt", "two")
    files.write_manifest(tmp_path, [a, b.name], status="completed")
    assert files.read_manifest(tmp_path)["status"] == "completed"
    b.write_text("TWO")  # same size, other content
    assert files.read_manifest(tmp_path) is None
    b.write_text("two")
    assert files.read_manifest(tmp_path) is not None
    a.unlink()
    assert files.read_manifest(tmp_path) is None
    files.remove_manifest(tmp_path)
    files.remove_manifest(tmp_path)  # idempotent
    assert not (tmp_path / files.MANIFEST).exists()


def _mount_tmpfs(where: Path, options: str):
    """Mount a tmpfs with ``options`` at ``where`` (root only; the test is skipped where mounting is not allowed)."""
    where.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    return where


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MB tmpfs."""
    yield _mount_tmpfs(tmp_path / "small", "size=1m")
    subprocess.run(["umount", str(tmp_path / "small")], check=False)


@pytest.fixture
def read_only_dir(tmp_path):
    """A read-only tmpfs (root ignores permission bits, not a read-only mount)."""
    yield _mount_tmpfs(tmp_path / "ro", "ro,size=100m")
    subprocess.run(["umount", str(tmp_path / "ro")], check=False)


def _simulate_into(out: Path) -> subprocess.CompletedProcess:
    """``lbgnn simulate`` for 2 s into ``out``, as a user would run it."""
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", "simulate", "--t-final", "2", "--no-plots", "--out", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_simulate_refuses_a_full_disk_before_integrating(small_disk):
    out = small_disk / "run"
    done = _simulate_into(out)
    assert done.returncode == 2, done.stderr
    assert "out:" in done.stderr and "MB free" in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()


def test_an_unwritable_out_is_refused_with_exit_2(tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a folder should be")
    done = _simulate_into(blocker / "run")
    assert done.returncode == 2 and "out: cannot write to" in done.stderr and "Traceback" not in done.stderr


def test_simulate_refuses_a_read_only_out_before_integrating(read_only_dir):
    done = _simulate_into(read_only_dir / "run")
    assert done.returncode == 2, done.stderr
    assert "out: cannot write to" in done.stderr and "Read-only file system" in done.stderr
    assert "Traceback" not in done.stderr
