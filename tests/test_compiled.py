"""lbgnn_sym.compiled: compiled Functions agree with the VM, and the cache is used, validated and located right."""

from __future__ import annotations

import os
import shutil
import stat

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.compiled import CompileInfo, compile_function, compile_functions, compile_info, default_cache_dir
from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


@pytest.fixture(scope="module")
def small_net():
    return make_network("gat", named_graph("path", 3), 2, 2, (3,))


def _counting_compiler(tmp_path):
    """A gcc wrapper that appends one line to a log per compilation (not per version query)."""
    log = tmp_path / "calls.log"
    script = tmp_path / "cc-counting"
    script.write_text(f'#!/bin/sh\ncase "$*" in *-shared*) echo x >> "{log}";; esac\nexec gcc "$@"\n')
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return str(script), log


def _replace_file(path, data):
    """Corrupt a cached library on disk. A new inode: writing into the file in place
    would also corrupt the copy this process has mapped (SIGBUS), which is not the
    situation being tested (a damaged cache found by a later run)."""
    os.unlink(path)
    with open(path, "wb") as fh:
        fh.write(data)


def _calls(log):
    return len(log.read_text().splitlines()) if log.exists() else 0


def _random_args(fn, rng):
    return [rng.standard_normal(fn.size_in(k)) * 0.5 for k in range(fn.n_in())]


def test_compiled_agrees_with_vm(tmp_path, small_net):
    rng = np.random.default_rng(0)
    for vm in (small_net.function(), small_net.summed_vjp_function(), small_net.summed_jvp_function()):
        fast = compile_function(vm, cache_dir=tmp_path)
        assert fast.name_in() == vm.name_in() and fast.name_out() == vm.name_out()
        for _ in range(5):
            args = _random_args(vm, rng)
            ref = np.asarray(vm(*args))
            got = np.asarray(fast(*args))
            assert got.shape == ref.shape
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14 * max(1.0, np.abs(ref).max()))


def test_second_call_uses_cache_without_compiling(tmp_path, small_net):
    cc, log = _counting_compiler(tmp_path)
    cache = tmp_path / "cache"
    f = small_net.function()
    first = compile_function(f, cache_dir=cache, compiler=cc)
    info1 = compile_info(first)
    assert _calls(log) == 1 and not info1.cached and info1.compile_time_s > 0
    mtime = os.stat(info1.library).st_mtime_ns
    second = compile_function(f, cache_dir=cache, compiler=cc)
    info2 = compile_info(second)
    assert _calls(log) == 1, "the second call ran the compiler again"
    assert info2.cached and info2.compile_time_s == 0.0 and info2.library == info1.library
    assert os.stat(info2.library).st_mtime_ns == mtime
    # a different optimisation level is a different key
    compile_function(f, cache_dir=cache, compiler=cc, optimization="-O1")
    assert _calls(log) == 2
    compile_function(f, cache_dir=cache, compiler=cc, force=True)
    assert _calls(log) == 3


def test_corrupted_library_is_rebuilt(tmp_path, small_net):
    cc, log = _counting_compiler(tmp_path)
    f = small_net.summed_vjp_function()
    info = compile_info(compile_function(f, cache_dir=tmp_path, compiler=cc))
    data = bytearray(open(info.library, "rb").read())
    data[len(data) // 2 : len(data) // 2 + 9] = b"\x00garbage\x00"
    _replace_file(info.library, bytes(data))  # same size, wrong content
    again = compile_function(f, cache_dir=tmp_path, compiler=cc)
    info2 = compile_info(again)
    assert _calls(log) == 2 and not info2.cached and "corrupted" in info2.rebuilt_reason
    rng = np.random.default_rng(1)
    args = _random_args(f, rng)
    np.testing.assert_allclose(np.asarray(again(*args)), np.asarray(f(*args)), rtol=0, atol=1e-14)
    # truncated library and deleted metadata are rebuilt too
    _replace_file(info.library, b"\x7fELF")  # truncated
    assert not compile_info(compile_function(f, cache_dir=tmp_path, compiler=cc)).cached
    os.unlink(info.library[:-3] + ".json")
    assert not compile_info(compile_function(f, cache_dir=tmp_path, compiler=cc)).cached
    assert _calls(log) == 4
    assert compile_info(compile_function(f, cache_dir=tmp_path, compiler=cc)).cached


def test_env_var_and_xdg_locate_the_cache(tmp_path, monkeypatch, small_net):
    monkeypatch.setenv("LBGNN_CACHE_DIR", str(tmp_path / "env-cache"))
    assert default_cache_dir() == tmp_path / "env-cache"
    info = compile_info(compile_function(small_net.function()))
    assert os.path.dirname(info.library) == str(tmp_path / "env-cache")
    monkeypatch.delenv("LBGNN_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "lbgnn-sym"


def test_no_temporary_files_left(tmp_path, small_net):
    compile_function(small_net.function(), cache_dir=tmp_path)
    names = os.listdir(tmp_path)
    assert not [n for n in names if n.endswith(".tmp")]
    assert sorted(n.rsplit(".", 1)[1] for n in names) == ["c", "json", "so"]


def test_vm_mode_returns_f_and_bad_input(tmp_path, small_net):
    f = small_net.function()
    same = compile_function(f, mode="vm", cache_dir=tmp_path)
    assert same is f and compile_info(same).mode == "vm" and os.listdir(tmp_path) == []
    with pytest.raises(RuntimeError, match="no-such-cc"):
        compile_function(f, cache_dir=tmp_path, compiler="no-such-cc")
    with pytest.raises(ValueError, match="mode"):
        compile_function(f, mode="jit")
    with pytest.raises(ValueError, match="optimization"):
        compile_function(f, optimization="fast")
    with pytest.raises(ValueError, match="f: expected a casadi.Function"):
        compile_function(lambda x: x)
    with pytest.raises(ValueError, match="compile_info"):
        compile_info(ca.Function("g", [ca.SX.sym("x")], [ca.SX.sym("x") * 0]))
    assert isinstance(compile_info(same), CompileInfo)


def test_compiler_failure_names_the_compiler(tmp_path, small_net):
    bad = tmp_path / "cc-broken"
    bad.write_text("#!/bin/sh\necho 'boom' >&2\nexit 3\n")
    bad.chmod(bad.stat().st_mode | stat.S_IEXEC)
    with pytest.raises(RuntimeError, match="cc-broken.*exit 3.*boom"):
        compile_function(small_net.function(), cache_dir=tmp_path / "c", compiler=str(bad))
    assert not [n for n in os.listdir(tmp_path / "c") if n.endswith((".so", ".tmp"))]


def test_bundle_shares_one_library_and_declares_the_jacobian_pattern(tmp_path):
    x = ca.SX.sym("x", 4)
    f = ca.Function("bundle_f", [x], [ca.sin(x) * x[0]])  # true Jacobian: diagonal plus column 0
    g = ca.Function("bundle_g", [x], [ca.sum1(x), x[1] * x[2]])
    declared = ca.Sparsity.diag(4)
    cf, cg = compile_functions(
        [f, g], cache_dir=tmp_path, declared_jacobian_sparsity={"bundle_f": declared}, load_options={"enable_fd": True}
    )
    assert compile_info(cf).library == compile_info(cg).library and compile_info(cf).cached is False
    v = np.array([0.3, -1.2, 0.7, 2.0])
    np.testing.assert_allclose(np.asarray(cf(v)).ravel(), np.asarray(f(v)).ravel(), rtol=0, atol=1e-15)
    np.testing.assert_allclose([float(a) for a in cg(v)], [float(a) for a in g(v)], rtol=0, atol=1e-15)
    # CasADi reads the declaration instead of taking the opaque library's Jacobian as dense (16 entries)
    assert cf.jac_sparsity(0, 0).nnz() == 4 and cf.jac_sparsity(0, 0) == declared
    # and an integrator can be built on the opaque library (its Jacobian function is never evaluated here)
    X = ca.MX.sym("X", 4)
    F = ca.integrator(
        "I",
        "cvodes",
        {"x": X, "ode": -cf(X)},
        0.0,
        [0.1],
        {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"},
    )
    R = ca.integrator(
        "R",
        "cvodes",
        {"x": X, "ode": -f(X)},
        0.0,
        [0.1],
        {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"},
    )
    np.testing.assert_array_equal(np.asarray(F(x0=v)["xf"]), np.asarray(R(x0=v)["xf"]))
    # same functions again: one cache hit for both
    again = compile_functions([f, g], cache_dir=tmp_path, declared_jacobian_sparsity={"bundle_f": declared})
    assert all(compile_info(h).cached for h in again)


def test_bundle_argument_errors(tmp_path):
    x = ca.SX.sym("x", 2)
    f = ca.Function("errs_f", [x], [x * 2])
    two = ca.Function("errs_two", [x, ca.SX.sym("z", 2)], [x])
    with pytest.raises(ValueError, match="functions: expected a non-empty list"):
        compile_functions([], cache_dir=tmp_path)
    with pytest.raises(ValueError, match="names must be distinct"):
        compile_functions([f, f], cache_dir=tmp_path)
    with pytest.raises(ValueError, match="'nope' is not one of the functions"):
        compile_functions([f], cache_dir=tmp_path, declared_jacobian_sparsity={"nope": ca.Sparsity.diag(2)})
    with pytest.raises(ValueError, match=r"expected shape \(2, 2\)"):
        compile_function(f, cache_dir=tmp_path, declared_jacobian_sparsity=ca.Sparsity.diag(3))
    with pytest.raises(ValueError, match="one input and one output"):
        compile_function(two, cache_dir=tmp_path, declared_jacobian_sparsity=ca.Sparsity.diag(2))
    with pytest.raises(ValueError, match="load_options: expected a dict"):
        compile_function(f, cache_dir=tmp_path, load_options="fd")


def test_declared_non_diagonal_pattern_is_written_out(tmp_path):
    x = ca.SX.sym("x", 3)
    f = ca.Function("lower_f", [x], [ca.vertcat(x[0], x[0] + x[1], x[1] * x[2])])
    pattern = ca.Sparsity.lower(3)
    cf = compile_function(f, cache_dir=tmp_path, declared_jacobian_sparsity=pattern)
    assert cf.jac_sparsity(0, 0) == pattern


def test_unusable_cache_directory_is_a_value_error_naming_its_source(tmp_path, monkeypatch):
    x = ca.SX.sym("x", 2)
    f = ca.Function("cache_dir_f", [x], [2 * x])
    a_file = tmp_path / "not-a-dir"
    a_file.write_text("x")
    monkeypatch.setenv("LBGNN_CACHE_DIR", str(a_file))
    with pytest.raises(ValueError, match="LBGNN_CACHE_DIR: .* exists and is not a directory"):
        compile_function(f)
    monkeypatch.setenv("LBGNN_CACHE_DIR", str(a_file / "below"))
    with pytest.raises(ValueError, match="LBGNN_CACHE_DIR: cannot create the compile cache"):
        compile_function(f)
    with pytest.raises(ValueError, match="cache_dir: .* exists and is not a directory"):
        compile_function(f, cache_dir=a_file)
    assert not (a_file.parent / "below").exists() and a_file.read_text() == "x"
