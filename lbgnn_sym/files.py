"""Durable output files: atomic writes, an output folder checked before the work, and manifests.

* :func:`atomic_path` yields a temporary name in the target's own directory;
  the file is renamed onto the target only when the block succeeds, and the
  temporary is removed on any failure (a full disk, an interrupt), so a
  final name never holds a half-written file and no temporary is left behind.
  :func:`write_text` and :func:`write_json` are built on it.
* :func:`check_output_dir` creates an output folder and checks that it is
  writable and has room for the expected size, before any long work starts;
  it raises ``ValueError`` naming the argument, which the ``lbgnn`` command
  reports as bad input (exit 2).
* :func:`write_manifest` records, last, the files of a finished piece of work
  with their sizes and SHA-256 digests; :func:`read_manifest` returns it only
  when every listed file still matches, so a folder whose files were
  partly overwritten is never taken for a finished one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from .verdict import jsonable

__all__ = [
    "atomic_path",
    "write_text",
    "write_json",
    "check_output_dir",
    "file_digest",
    "write_manifest",
    "read_manifest",
    "remove_manifest",
    "MANIFEST",
]

#: The manifest's file name inside an output folder.
MANIFEST = "manifest.json"
_TMP_PREFIX = ".lbgnn-tmp-"

#: What the functions here accept as a path.
StrPath = str | os.PathLike[str]


@contextlib.contextmanager
def atomic_path(path: StrPath) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``, on failure remove it.

    The temporary keeps ``path``'s suffix (writers such as ``numpy.savez`` or
    matplotlib choose the format from it).
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=_TMP_PREFIX, suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the result gets the usual permissions
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: StrPath, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_json(path: StrPath, data: object) -> Path:
    """Strict JSON (non-finite numbers as strings, :func:`lbgnn_sym.verdict.jsonable`), written atomically."""
    return write_text(path, json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")


def check_output_dir(path: StrPath, *, needed_bytes: int = 0, name: str = "out") -> Path:
    """Create the folder ``path`` if needed and check it can take ``needed_bytes`` more; returns it.

    ``ValueError`` naming ``name`` when the path is a file, cannot be created,
    is not writable (a probe file is created and removed) or has less free
    space than ``needed_bytes``.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{name}: {path} exists and is not a directory")
    existing = next((p for p in (path, *path.parents) if p.exists()), Path("."))
    if not existing.is_dir():
        raise ValueError(f"{name}: cannot write to {path}: {existing} is not a directory")
    free = shutil.disk_usage(existing).free
    if needed_bytes > free:  # checked before anything is created
        raise ValueError(
            f"{name}: {path} has {free / 1e6:.1f} MB free, the outputs need about {needed_bytes / 1e6:.1f} MB"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(prefix=_TMP_PREFIX, dir=path):
            pass
    except OSError as exc:
        raise ValueError(f"{name}: cannot write to {path}: {exc.strerror or exc}") from exc
    return path


def file_digest(path: StrPath, chunk: int = 1 << 20) -> str:
    """SHA-256 of the file at ``path`` (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def remove_manifest(directory: StrPath) -> None:
    """Remove ``directory``'s manifest (first step before its files are rewritten)."""
    with contextlib.suppress(FileNotFoundError):
        (Path(directory) / MANIFEST).unlink()


def write_manifest(directory: StrPath, files: Iterable[StrPath], **fields: Any) -> Path:
    """Write ``directory/manifest.json``: ``fields`` plus each file of ``files`` with its size and digest.

    ``files``: paths inside ``directory`` (absolute or relative to it). Call it
    after every listed file is written: the manifest is the mark of a
    finished folder.
    """
    directory = Path(directory)
    listed: dict[str, dict[str, int | str]] = {}
    for f in files:
        p = Path(f) if Path(f).is_absolute() else directory / f
        listed[p.name] = {"bytes": p.stat().st_size, "sha256": file_digest(p)}
    return write_json(directory / MANIFEST, {**fields, "files": listed})


def read_manifest(directory: StrPath) -> dict | None:
    """The manifest of ``directory`` when it parses and every file it lists has its recorded size and digest.

    None otherwise (no manifest, unreadable, a file missing or changed).
    """
    directory = Path(directory)
    try:
        data = json.loads((directory / MANIFEST).read_text(encoding="utf-8"))
        listed = data["files"]
        for fname, rec in listed.items():
            p = directory / fname
            if p.stat().st_size != rec["bytes"] or file_digest(p) != rec["sha256"]:
                return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return data if isinstance(data, dict) else None
