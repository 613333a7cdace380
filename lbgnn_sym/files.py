"""Durable output files: atomic writes, an output folder checked before the work, and manifests.

* :func:`atomic_path` yields a temporary name in the target's own directory;
  the file is renamed onto the target only when the block succeeds, and the
  temporary is removed on any failure (a full disk, an interrupt), so a
  final name never holds a half-written file and no temporary is left behind.
  :func:`write_text` and :func:`write_json` are built on it.
* :func:`check_output_dir` is the storage check of every command that
  writes: before anything is created it refuses an empty name, a name or
  path longer than the file system allows, a path through a file, a
  read-only or unwritable folder and too little room for the expected size;
  then it creates the folder and probes it. It raises ``ValueError`` naming
  the argument, which the ``lbgnn`` command reports as bad input (exit 2).
* :func:`output_dir` is that check plus :class:`OutputLock` held for a
  ``with`` block: one writer per output folder. The lock file
  (:data:`LOCK`, holding the writer's pid and host) is locked with
  ``fcntl.flock`` (created with ``O_CREAT | O_EXCL`` where ``fcntl`` is
  missing); a second writer is refused with ``ValueError`` naming the folder,
  and a lock left by a process that no longer runs is taken over with a
  message on stderr. Locks are re-entrant within a process.
* :func:`write_manifest` records, last, the files of a finished piece of work
  with their sizes and SHA-256 digests; :func:`read_manifest` returns it only
  when every listed file still matches, so a folder whose files were
  partly overwritten is never taken for a finished one.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import socket
import sys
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
    "output_dir",
    "OutputLock",
    "LOCK",
    "file_digest",
    "write_manifest",
    "read_manifest",
    "remove_manifest",
    "MANIFEST",
]

#: The manifest's file name inside an output folder.
MANIFEST = "manifest.json"
#: The lock file's name inside an output folder (:class:`OutputLock`).
LOCK = ".lbgnn.lock"
#: Room (characters) kept below the file system's path limit for the names written inside a folder.
PATH_MARGIN = 96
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


def _nearest_existing(path: Path) -> Path:
    """The deepest of ``path`` and its parents that exists (``.`` for a relative path with none)."""
    for p in (path, *path.parents):
        try:
            os.stat(p)
        except OSError:  # missing, through a file, or a name too long: look further up
            continue
        return p
    return Path(".")


def _check_name_lengths(path: Path, existing: Path, name: str) -> None:
    """ValueError when a component of ``path`` or the whole path is longer than ``existing``'s file system allows."""
    try:
        name_max = os.pathconf(existing, "PC_NAME_MAX")
        path_max = os.pathconf(existing, "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):  # no pathconf (Windows) or no answer
        name_max, path_max = 255, 4096
    for part in path.parts:
        n = len(os.fsencode(part))
        if part not in ("/", "") and name_max and n > name_max:
            raise ValueError(
                f"{name}: cannot write to {path}: the name {part[:24]}… has {n} bytes, "
                f"longer than the {name_max} this file system allows"
            )
    full = len(os.fsencode(os.path.abspath(path)))
    if path_max and full + PATH_MARGIN > path_max:
        raise ValueError(
            f"{name}: cannot write to {path}: the path has {full} bytes; with the files written inside it "
            f"it would pass the {path_max} this file system allows"
        )


def _read_only(existing: Path) -> bool:
    """``existing`` lies on a file system mounted read-only."""
    try:
        return bool(os.statvfs(existing).f_flag & getattr(os, "ST_RDONLY", 1))
    except (OSError, AttributeError):
        return False


def check_output_dir(path: StrPath, *, needed_bytes: int = 0, name: str = "out") -> Path:
    """The storage check of a command that writes into the folder ``path``: create it if needed; returns it.

    ``ValueError`` naming ``name``, before anything is created, when ``path``
    is empty, a component is longer than the file system's name limit or the
    path (with room for the files written inside it) longer than its path
    limit, a part of it is a file, the nearest existing folder is read-only
    (a read-only file system, or no write permission) or has less free space
    than ``needed_bytes``; after creating the folder, when a probe file cannot
    be created and removed in it.
    """
    if not str(path).strip():
        raise ValueError(f"{name}: expected a folder path, got {str(path)!r}")
    path = Path(path)
    existing = _nearest_existing(path)
    _check_name_lengths(path, existing, name)
    if existing == path and not path.is_dir():
        raise ValueError(f"{name}: {path} exists and is not a directory")
    if not existing.is_dir():
        raise ValueError(f"{name}: cannot write to {path}: {existing} is not a directory")
    if _read_only(existing):
        raise ValueError(f"{name}: cannot write to {path}: Read-only file system ({existing} is mounted read-only)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{name}: cannot write to {path}: Permission denied ({existing} is not writable)")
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


def _pid_alive(pid: int) -> bool:
    """A process ``pid`` exists on this host (a zombie counts as ended)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _lock_holder(text: str) -> tuple[int, str]:
    """(pid, host) recorded in a lock file's ``text``; (0, "?") when it does not parse."""
    try:
        data = json.loads(text)
        return int(data["pid"]), str(data["host"])
    except (ValueError, KeyError, TypeError):
        return 0, "?"


#: Locks held by this process: resolved folder → the outermost lock (the one that releases it).
_HELD: dict[str, OutputLock] = {}


class OutputLock:
    """The exclusive lock of one output folder (the file :data:`LOCK` inside it, with pid and host).

    :meth:`acquire` raises ``ValueError`` naming ``name`` and the folder when
    a live process holds it; a lock whose holder no longer runs is taken over
    with a message on stderr. With ``fcntl`` the lock is ``flock`` on the
    file, released by the system when the holder dies; without it the file is
    created with ``O_CREAT | O_EXCL`` and a holder is judged by its pid. Within
    one process acquiring a held folder again nests (:meth:`release` undoes
    one level); processes forked while it is held share it.
    """

    def __init__(self, directory: StrPath, *, name: str = "out") -> None:
        self.directory = Path(directory)
        self.path = self.directory / LOCK
        self.name = name
        self._fd: int | None = None
        self._owner = 0

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()

    @property
    def _key(self) -> str:
        return os.path.realpath(self.directory)

    def acquire(self) -> OutputLock:
        """Take the lock (see the class docstring); returns ``self``."""
        held = _HELD.get(self._key)
        if held is not None:
            self._fd, self._owner = held._fd, -1  # nested: the outer lock does the release
            return self
        try:
            import fcntl
        except ImportError:  # pragma: no cover - no fcntl (Windows)
            self._acquire_exclusive()
        else:
            self._acquire_flock(fcntl)
        self._owner = os.getpid()
        _HELD[self._key] = self
        return self

    def _record(self) -> bytes:
        return (json.dumps({"pid": os.getpid(), "host": socket.gethostname()}) + "\n").encode()

    def _refuse(self, text: str) -> ValueError:
        pid, host = _lock_holder(text)
        who = f"pid {pid} on {host}" if pid else "another process"
        return ValueError(
            f"{self.name}: {self.directory} is being written by another lbgnn command ({who}); "
            f"wait until it ends or choose another folder"
        )

    def _stale_message(self, text: str) -> None:
        pid, host = _lock_holder(text)
        if pid and pid != os.getpid():
            gone = "no longer runs" if host != socket.gethostname() or not _pid_alive(pid) else "no longer holds it"
            print(
                f"lbgnn: {self.directory}: taking over the stale lock of pid {pid} on {host} ({gone})",
                file=sys.stderr,
            )

    def _acquire_flock(self, fcntl: Any) -> None:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                text = _read_fd(fd)
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise self._refuse(text) from None
                raise ValueError(f"{self.name}: cannot lock {self.directory}: {exc.strerror or exc}") from exc
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the previous holder removed the file between our open and flock: lock the new one
                os.close(fd)
                continue
            self._stale_message(_read_fd(fd))
            os.ftruncate(fd, 0)
            os.pwrite(fd, self._record(), 0)
            self._fd = fd
            return

    def _acquire_exclusive(self) -> None:  # pragma: no cover - exercised only without fcntl
        for _ in range(5):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                try:
                    text = self.path.read_text(encoding="utf-8")
                except OSError:
                    continue
                pid, host = _lock_holder(text)
                if host == socket.gethostname() and not _pid_alive(pid):
                    self._stale_message(text)
                    with contextlib.suppress(FileNotFoundError):
                        self.path.unlink()
                    continue
                raise self._refuse(text) from None
            os.write(fd, self._record())
            self._fd = fd
            return
        raise ValueError(f"{self.name}: cannot lock {self.directory}: its lock file keeps changing")

    def release(self) -> None:
        """Undo one :meth:`acquire`; the outermost one removes the lock file and unlocks it."""
        if self._owner == -1:  # a nested acquire
            self._owner = 0
            return
        if self._fd is None or self._owner != os.getpid():  # not held, or inherited by a forked process
            return
        _HELD.pop(self._key, None)
        with contextlib.suppress(OSError):
            self.path.unlink()  # removed while still locked: a waiting opener sees the inode change
        with contextlib.suppress(OSError):
            os.close(self._fd)
        self._fd = None


def _read_fd(fd: int) -> str:
    try:
        return os.pread(fd, 4096, 0).decode("utf-8", errors="replace")
    except OSError:
        return ""


@contextlib.contextmanager
def output_dir(path: StrPath, *, needed_bytes: int = 0, name: str = "out") -> Iterator[Path]:
    """:func:`check_output_dir`, then hold the folder's :class:`OutputLock` for the block; yields the folder."""
    directory = check_output_dir(path, needed_bytes=needed_bytes, name=name)
    with OutputLock(directory, name=name):
        yield directory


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
