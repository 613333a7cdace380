"""Compile CasADi Functions to shared libraries, cached between runs.

:func:`compile_function` turns a :class:`casadi.Function` (normally evaluated
by CasADi's virtual machine) into C with :class:`casadi.CodeGenerator`,
compiles it with ``gcc -shared -fPIC`` and loads it back with
:func:`casadi.external`. The result is a drop-in ``casadi.Function`` with the
same inputs and outputs (names, shapes, sparsity).

Cache
-----
Artefacts live in one directory (first of):

1. the ``cache_dir`` argument;
2. ``$LBGNN_CACHE_DIR``;
3. ``$XDG_CACHE_HOME/lbgnn-sym``, else ``~/.cache/lbgnn-sym``.

The key is the SHA-256 of the generated C source, the compiler (resolved path
and its ``-dumpfullversion`` output), the flags, the CasADi version and the
machine architecture, so a change to any of them builds a new library and an
unchanged configuration is never compiled twice. Per key the directory holds
``<name>_<key>.c``, ``<name>_<key>.so`` and ``<name>_<key>.json`` (metadata
with the library's own SHA-256). A library whose digest does not match its
metadata (truncated, overwritten, half-written) is rebuilt, not loaded.

Every file is written to a temporary file in the cache directory and moved
into place with :func:`os.replace`, which is atomic on POSIX: two processes
that compile the same key concurrently both succeed and one of the two
identical libraries wins; no process ever loads a partial file.

Timing
------
:class:`CompileInfo` records code generation (``codegen_time_s``: building the
C source from the Function) and compilation (``compile_time_s``: the compiler
process) separately, plus loading, and whether the library came from the
cache. It is attached to the returned Function as ``fn.compile_info`` and
returned by :func:`compile_info`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import casadi as ca

__all__ = ["CompileInfo", "compile_function", "compile_functions", "compile_info", "default_cache_dir", "MODES"]

MODES = ("compiled", "vm")
CACHE_ENV = "LBGNN_CACHE_DIR"


@dataclass(frozen=True)
class CompileInfo:
    """How a Function was obtained from :func:`compile_function`.

    Attributes
    ----------
    name : str              the Function's name (symbol in the library)
    mode : str              ``"compiled"`` or ``"vm"`` (returned unchanged)
    cached : bool           the library was loaded from the cache (no compiler run)
    key : str               hex SHA-256 cache key ("" in vm mode)
    library : str           path of the shared library ("" in vm mode)
    compiler : str          resolved compiler path ("" in vm mode)
    flags : tuple[str, ...] compiler flags used
    source_bytes : int      size of the generated C source
    codegen_time_s : float  C code generation (s)
    compile_time_s : float  compiler process (s; 0 on a cache hit)
    load_time_s : float     dlopen via casadi.external (s)
    rebuilt_reason : str    why an existing cache entry was not used ("" if none)
    """

    name: str
    mode: str
    cached: bool
    key: str = ""
    library: str = ""
    compiler: str = ""
    flags: tuple[str, ...] = ()
    source_bytes: int = 0
    codegen_time_s: float = 0.0
    compile_time_s: float = 0.0
    load_time_s: float = 0.0
    rebuilt_reason: str = ""

    @property
    def total_time_s(self) -> float:
        return self.codegen_time_s + self.compile_time_s + self.load_time_s

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["flags"] = list(self.flags)
        d["total_time_s"] = self.total_time_s
        return d


def default_cache_dir() -> Path:
    """``$LBGNN_CACHE_DIR``, else ``$XDG_CACHE_HOME/lbgnn-sym``, else ``~/.cache/lbgnn-sym``."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "lbgnn-sym"


def _cache_root(cache_dir: str | os.PathLike[str] | None) -> Path:
    """The cache directory, created if needed; ``ValueError`` naming where it came from when it cannot be used.

    A path that exists but is not a directory (e.g. ``LBGNN_CACHE_DIR`` pointing at a file), one
    that cannot be created (a parent is a file, no permission) or one that is not writable is bad
    input, reported before any code is generated.
    """
    if cache_dir is not None:
        root, source = Path(cache_dir).expanduser(), "cache_dir"
    else:
        root = default_cache_dir()
        source = (
            CACHE_ENV
            if os.environ.get(CACHE_ENV)
            else ("XDG_CACHE_HOME" if os.environ.get("XDG_CACHE_HOME") else "the default cache directory")
        )
    if root.exists() and not root.is_dir():
        raise ValueError(f"{source}: {str(root)!r} exists and is not a directory (the compile cache must be one)")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{source}: cannot create the compile cache {str(root)!r}: {exc.strerror or exc}") from exc
    if not os.access(root, os.W_OK | os.X_OK):
        raise ValueError(f"{source}: the compile cache {str(root)!r} is not writable")
    return root


@functools.lru_cache(maxsize=16)
def _compiler_identity(path: str, mtime_ns: int) -> str:
    """``<path> <version>`` of a compiler (cached per path and modification time)."""
    try:
        out = subprocess.run([path, "-dumpfullversion"], capture_output=True, text=True, timeout=30)
        version = (out.stdout or out.stderr).strip().splitlines()[0] if (out.stdout or out.stderr).strip() else ""
    except (OSError, subprocess.SubprocessError):
        version = ""
    return f"{path} {version}"


def _resolve_compiler(compiler: str) -> str:
    if not isinstance(compiler, str) or not compiler:
        raise ValueError(f"compiler: expected a compiler name or path such as 'gcc', got {compiler!r}")
    found = shutil.which(compiler)
    if found is None:
        raise RuntimeError(
            f"compiler: {compiler!r} was not found on PATH (install it, pass compiler=<path>, "
            f"or use mode='vm' to evaluate the Function in CasADi's virtual machine)"
        )
    return os.path.realpath(found)


def _check_flags(optimization: str, extra_flags: Iterable[str]) -> tuple[str, ...]:
    if not isinstance(optimization, str) or not optimization.startswith("-O"):
        raise ValueError(f"optimization: expected a flag like '-O0', '-O1', '-O2', '-O3', got {optimization!r}")
    extra = tuple(extra_flags)
    for fl in extra:
        if not isinstance(fl, str):
            raise ValueError(f"extra_flags: expected strings, got {fl!r}")
    return (optimization, "-shared", "-fPIC", *extra)


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _cache_entry_problem(lib: Path, meta: Path) -> str:
    """'' if ``lib`` is a complete library matching its metadata, else why not."""
    if not lib.exists():
        return "missing"
    if not meta.exists():
        return "metadata missing"
    try:
        recorded = json.loads(meta.read_text())["library_sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        return "metadata unreadable"
    if _sha256_file(lib) != recorded:
        return "library digest does not match its metadata (corrupted)"
    return ""


def _generate_source(functions: Sequence[ca.Function], declared: dict[str, ca.Sparsity]) -> str:
    cg = ca.CodeGenerator(f"{functions[0].name()}.c", {"with_header": False})
    for f in functions:
        cg.add(f)
    source = cg.dump()
    for name, sparsity in declared.items():
        source += _jacobian_sparsity_source(name, sparsity)
    return source


def _jacobian_sparsity_source(name: str, sparsity: ca.Sparsity) -> str:
    """C for ``jac_<name>_sparsity_out``: the symbol :func:`casadi.external` reads as the Jacobian's pattern.

    CasADi's ``External::init`` calls ``jac_<name>_sparsity_out(0)`` when the
    library exports it and uses the returned compressed column storage
    ``[nrow, ncol, colind[ncol+1], row[nnz]]`` as the Function's Jacobian
    sparsity instead of deriving it (dense for an opaque library). A square
    diagonal pattern is filled by a loop on the first call, so the C source
    stays small however many states there are (a literal array would grow
    with the state count); any other pattern is written out as a literal.
    """
    n = sparsity.size1()
    if sparsity.is_square() and sparsity.is_diag() and sparsity.nnz() == n:
        size = 2 + (n + 1) + n
        return (
            f"\nstatic casadi_int lbgnn_declared_jac_sp_{name}[{size}];\n"
            f"CASADI_SYMBOL_EXPORT const casadi_int* jac_{name}_sparsity_out(casadi_int i) {{\n"
            f"  casadi_int k, *sp = lbgnn_declared_jac_sp_{name};\n"
            f"  if (i != 0) return 0;\n"
            f"  if (sp[0] == 0) {{  /* diagonal {n} x {n}: colind = 0..n, row = 0..n-1 */\n"
            f"    for (k = 0; k <= {n}; ++k) sp[2 + k] = k;\n"
            f"    for (k = 0; k < {n}; ++k) sp[{n + 3} + k] = k;\n"
            f"    sp[1] = {n};\n    sp[0] = {n};\n  }}\n"
            f"  return sp;\n}}\n"
        )
    data = [sparsity.size1(), sparsity.size2(), *sparsity.colind(), *sparsity.row()]
    body = ",".join(str(int(v)) for v in data)
    return (
        f"\nstatic const casadi_int lbgnn_declared_jac_sp_{name}[{len(data)}] = {{{body}}};\n"
        f"CASADI_SYMBOL_EXPORT const casadi_int* jac_{name}_sparsity_out(casadi_int i) {{\n"
        f"  return i == 0 ? lbgnn_declared_jac_sp_{name} : 0;\n}}\n"
    )


def compile_function(f: ca.Function, **kwargs: Any) -> ca.Function:
    """Compiled (and cached) equivalent of the CasADi Function ``f``.

    ``compile_functions([f], **kwargs)[0]``; see :func:`compile_functions`
    for the parameters (``declared_jacobian_sparsity`` here is a single
    :class:`casadi.Sparsity` for ``f``).
    """
    declared = kwargs.pop("declared_jacobian_sparsity", None)
    if declared is not None and isinstance(f, ca.Function):
        declared = {f.name(): declared}
    return compile_functions([f], declared_jacobian_sparsity=declared, **kwargs)[0]


def compile_functions(
    functions: Sequence[ca.Function],
    *,
    cache_dir: str | os.PathLike[str] | None = None,
    optimization: str = "-O2",
    compiler: str = "gcc",
    extra_flags: Iterable[str] = (),
    force: bool = False,
    mode: str = "compiled",
    timeout_s: float | None = None,
    declared_jacobian_sparsity: Mapping[str, ca.Sparsity] | None = None,
    load_options: dict[str, Any] | None = None,
) -> list[ca.Function]:
    """Compiled (and cached) equivalents of CasADi Functions, built into one library.

    One C file and one compiler run for all of ``functions``; Functions they
    call in common (e.g. the per-agent kernels of a right-hand side and of
    its signals) are generated once.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Any code-generatable Functions (SX, MX, map, …) with distinct names.
    cache_dir : path-like, optional
        Cache directory (default :func:`default_cache_dir`); created if needed. One that is a
        file, cannot be created or is not writable is a ``ValueError`` naming ``cache_dir`` or
        ``LBGNN_CACHE_DIR``.
    optimization : str
        Optimisation flag passed to the compiler (``"-O0"`` … ``"-O3"``).
    compiler : str
        Compiler name on PATH or a path (gcc-compatible command line).
    extra_flags : sequence of str
        Further compiler flags (part of the cache key).
    force : bool
        Recompile even when a valid cached library exists.
    mode : ``"compiled"`` or ``"vm"``
        ``"vm"`` returns ``f`` itself (with a :class:`CompileInfo` of mode vm),
        for machines without a compiler.
    timeout_s : float, optional
        Kill the compiler after this many seconds (RuntimeError).
    declared_jacobian_sparsity : dict name -> casadi.Sparsity, optional
        Per Function, a pattern (``nnz_out x nnz_in`` of a one-input, one-output Function) that
        the library declares as its Jacobian sparsity, read by CasADi when it loads the library
        (part of the cache key). Without it CasADi takes an opaque library's Jacobian as dense,
        an n x n pattern for n states that every integrator forms at set-up. A declaration is a
        promise: solvers that use the Jacobian's values (direct Newton solvers) will get them
        wrong if it is not a superset of the true pattern; explicit methods (Adams with
        functional iteration, RK4) never use it.
    load_options : dict, optional
        Options for :func:`casadi.external` (e.g. ``{"enable_fd": True}``, so
        that integrators can form their — never evaluated — Jacobian
        functions from an opaque library).

    Returns
    -------
    list of casadi.Function, each with the signature of its source; the
    :class:`CompileInfo` (shared by the library) is ``result.compile_info``
    (see :func:`compile_info`).

    Raises
    ------
    ValueError for bad arguments; RuntimeError naming the compiler when it is
    missing or fails (with its stderr).
    """
    functions, names, declared = _checked_arguments(functions, mode, declared_jacobian_sparsity, load_options)
    if mode == "vm":
        return _as_vm(functions)
    flags = _check_flags(optimization, extra_flags)
    compiler_path = _resolve_compiler(compiler)
    root = _cache_root(cache_dir)
    source, codegen_time = _timed_source(functions, declared)
    target = _library_target(root, names, source, flags, compiler_path)
    problem = "forced" if force else _cache_entry_problem(target.lib, target.meta)
    compile_time = _build_library(target, compiler, timeout_s) if problem else 0.0
    loaded, load_time = _load_library(target, load_options)
    info = _library_info(target, problem, codegen_time, compile_time, load_time)
    for out in loaded:
        _attach_compile_info(out, info)
    return loaded


def _timed_source(functions: Sequence[ca.Function], declared: dict[str, ca.Sparsity]) -> tuple[str, float]:
    """The library's C source (:func:`_generate_source`) and the seconds it took to generate."""
    t0 = time.perf_counter()
    return _generate_source(functions, declared), time.perf_counter() - t0


def _checked_arguments(
    functions: Sequence[ca.Function],
    mode: str,
    declared_jacobian_sparsity: Mapping[str, ca.Sparsity] | None,
    load_options: dict[str, Any] | None,
) -> tuple[list[ca.Function], list[str], dict[str, ca.Sparsity]]:
    """Validate the arguments of :func:`compile_functions`; return ``(functions, names, declared)``."""
    functions = list(functions) if isinstance(functions, (list, tuple)) else functions
    if not isinstance(functions, list) or not functions:
        raise ValueError(f"functions: expected a non-empty list of casadi.Function, got {type(functions).__name__}")
    for f in functions:
        if not isinstance(f, ca.Function):
            raise ValueError(f"f: expected a casadi.Function, got {type(f).__name__}")
    names = [f.name() for f in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"functions: names must be distinct, got {names}")
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    declared = dict(declared_jacobian_sparsity or {})
    _check_declared_sparsity(declared, dict(zip(names, functions, strict=True)))
    if load_options is not None and not isinstance(load_options, dict):
        raise ValueError(f"load_options: expected a dict, got {type(load_options).__name__}")
    return functions, names, declared


def _check_declared_sparsity(declared: dict[str, ca.Sparsity], by_name: dict[str, ca.Function]) -> None:
    """Each declared pattern names one of the Functions, has one input and one output, and is nnz_out x nnz_in."""
    names = list(by_name)
    for name, sparsity in declared.items():
        if name not in by_name:
            raise ValueError(f"declared_jacobian_sparsity: {name!r} is not one of the functions {names}")
        f = by_name[name]
        if not isinstance(sparsity, ca.Sparsity):
            raise ValueError(
                f"declared_jacobian_sparsity: expected a casadi.Sparsity for {name!r}, got {type(sparsity).__name__}"
            )
        if f.n_in() != 1 or f.n_out() != 1:
            raise ValueError(
                f"declared_jacobian_sparsity: needs a Function with one input and one output, "
                f"{name!r} has {f.n_in()} and {f.n_out()}"
            )
        want = (f.nnz_out(0), f.nnz_in(0))
        if sparsity.shape != want:
            raise ValueError(
                f"declared_jacobian_sparsity: expected shape {want} (nnz_out x nnz_in) for {name!r}, "
                f"got {sparsity.shape}"
            )


def _as_vm(functions: list[ca.Function]) -> list[ca.Function]:
    """Mode ``"vm"``: the Functions themselves, each tagged with a vm :class:`CompileInfo`."""
    for f in functions:
        _attach_compile_info(f, CompileInfo(name=f.name(), mode="vm", cached=False))
    return functions


def _attach_compile_info(fn: Any, info: CompileInfo) -> None:
    """Set ``fn.compile_info``: SWIG proxies accept new attributes, casadi's stub does not declare this one."""
    fn.compile_info = info


def _casadi_version() -> str:
    return ca.__version__  # type: ignore[attr-defined]  # casadi's stubs omit __version__


@dataclass(frozen=True)
class _LibraryTarget:
    """One library's identity (cache key and what it is built from) and the paths of its files."""

    root: Path
    names: list[str]
    source: str
    flags: tuple[str, ...]
    compiler_path: str
    ident: str
    key: str

    @property
    def stem(self) -> str:
        return f"{self.names[0]}_{self.key[:20]}"

    @property
    def lib(self) -> Path:
        return self.root / f"{self.stem}.so"

    @property
    def meta(self) -> Path:
        return self.root / f"{self.stem}.json"

    @property
    def src(self) -> Path:
        return self.root / f"{self.stem}.c"


def _library_target(
    root: Path, names: list[str], source: str, flags: tuple[str, ...], compiler_path: str
) -> _LibraryTarget:
    """The cache key: SHA-256 of the compiler identity, flags, CasADi version, architecture, names and source."""
    ident = _compiler_identity(compiler_path, os.stat(compiler_path).st_mtime_ns)
    key_material = "\n".join(
        [
            "lbgnn-sym compiled v1",
            ident,
            " ".join(flags),
            _casadi_version(),
            platform.machine(),
            "+".join(names),
            source,
        ]
    )
    key = hashlib.sha256(key_material.encode()).hexdigest()
    return _LibraryTarget(root, names, source, flags, compiler_path, ident, key)


def _build_library(target: _LibraryTarget, compiler: str, timeout_s: float | None) -> float:
    """Write the source, compile it to a temporary library, move it into place, write the metadata.

    Returns the compiler's run time (s).
    """
    _atomic_write(target.src, target.source.encode())
    fd, tmp_lib = tempfile.mkstemp(dir=target.root, prefix=f".{target.stem}.", suffix=".so.tmp")
    os.close(fd)
    cmd = [target.compiler_path, *target.flags, str(target.src), "-o", tmp_lib, "-lm"]
    compile_time = _run_compiler(cmd, compiler, target.src, tmp_lib, timeout_s)
    digest = _sha256_file(Path(tmp_lib))
    os.replace(tmp_lib, target.lib)
    _write_metadata(target, digest, compile_time)
    return compile_time


def _run_compiler(cmd: list[str], compiler: str, src: Path, tmp_lib: str, timeout_s: float | None) -> float:
    """Run the compiler command; on any failure remove ``tmp_lib`` and raise RuntimeError. Returns its run time (s)."""
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired as exc:
        os.unlink(tmp_lib)
        raise RuntimeError(f"compiler {compiler!r} timed out after {timeout_s} s on {src}") from exc
    except OSError as exc:
        os.unlink(tmp_lib)
        raise RuntimeError(f"compiler {compiler!r} could not be run: {exc}") from exc
    compile_time = time.perf_counter() - t0
    if proc.returncode != 0:
        os.unlink(tmp_lib)
        raise RuntimeError(
            f"compiler {compiler!r} failed (exit {proc.returncode}) on {src}: {proc.stderr.strip()[:2000]}"
        )
    return compile_time


def _write_metadata(target: _LibraryTarget, digest: str, compile_time: float) -> None:
    """``<stem>.json`` beside the library, with the library's SHA-256 that :func:`_cache_entry_problem` checks."""
    record = {
        "name": target.names[0],
        "functions": target.names,
        "key": target.key,
        "library_sha256": digest,
        "compiler": target.ident,
        "flags": list(target.flags),
        "casadi": _casadi_version(),
        "source_bytes": len(target.source),
        "compile_time_s": compile_time,
    }
    _atomic_write(target.meta, json.dumps(record, indent=1).encode())


def _load_library(target: _LibraryTarget, load_options: dict[str, Any] | None) -> tuple[list[ca.Function], float]:
    """Every Function of the library via :func:`casadi.external`, and the time that took (s)."""
    t0 = time.perf_counter()
    loaded = [ca.external(name, str(target.lib), dict(load_options or {})) for name in target.names]
    return loaded, time.perf_counter() - t0


def _library_info(
    target: _LibraryTarget, problem: str, codegen_time: float, compile_time: float, load_time: float
) -> CompileInfo:
    """The :class:`CompileInfo` of a compiled library.

    ``problem`` is why the cache entry was not used ("" when it was loaded from the cache).
    """
    return CompileInfo(
        name=target.names[0],
        mode="compiled",
        cached=not problem,
        key=target.key,
        library=str(target.lib),
        compiler=target.compiler_path,
        flags=target.flags,
        source_bytes=len(target.source),
        codegen_time_s=codegen_time,
        compile_time_s=compile_time,
        load_time_s=load_time,
        rebuilt_reason="" if problem in ("", "missing") else problem,
    )


def compile_info(fn: ca.Function) -> CompileInfo:
    """The :class:`CompileInfo` of a Function returned by :func:`compile_function`."""
    info = getattr(fn, "compile_info", None)
    if not isinstance(info, CompileInfo):
        raise ValueError("fn: expected a Function returned by compile_function (it has no compile_info)")
    return info
