"""Network-kernel benchmark: Φ's forward pass and the summed products in several formulations.

Products (signatures of :class:`lbgnn_sym.networks.Network`):

* ``phi``  : Φ(κ, θ), d_out x N (``Network.function``);
* ``svjp`` : [(Σ_j ∇_{θ_j}φ_i)ᵀ w_i]_i, p x N (``summed_vjp_function``, update laws ``aleph-1-i``/``aleph-2-i``);
* ``sjvp`` : [(Σ_j ∇_{θ_j}φ_i) v_i]_i, d_out x N (``summed_jvp_function``, the correction in
  ``observer``/``controller``);
* ``terms``: everything the closed loop needs from one network, ``sims.model.control.network_terms``:
  (Φ, [Σ_{j∈N_i} ∇_{θ_j}φ_i (θ_i − θ_j)]_i, [(Σ_j ∇_{θ_j}φ_i)ᵀ w_i]_i) from (κ, θ, w).

Formulations:

* ``sx-vm``         one monolithic SX Function per product, CasADi's virtual machine (the reference);
* ``sx-gcc``        the same Functions compiled by :func:`lbgnn_sym.compiled.compile_function`;
* ``mx-map-vm``     per-node SX layer kernels ``map``-ped over the agents in an MX graph, AD through MX
                    (:func:`benchmarks.formulations.pernode_functions`), evaluated by the VM;
* ``mx-map-thread`` the same with CasADi's ``thread`` map on 2 threads;
* ``mx-map-gcc``    the serial MX graph compiled;
* ``local-vm``      ``terms`` only: one SX kernel per agent computing all three terms on its closed
                    neighbourhood (:mod:`benchmarks.local_kernel`), mapped over the agents, VM;
* ``local-thread``  the same with the ``thread`` map on 2 threads;
* ``local-gcc``     the same compiled;
* ``jax``           the JAX peer (``jit``; ``vjp``/``jvp``/``vmap``), when jax is importable.

Every candidate is checked against ``sx-vm`` on two random input sets (max
abs error ≤ 1e-10 · max(1, |ref|)) before it is timed; a failed check is
reported and the candidate is not timed.
"""

from __future__ import annotations

import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from lbgnn_sym.compiled import compile_function, compile_info
from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network

from .formulations import jax_available, jax_functions, pernode_functions
from .harness import TOLERANCE, median_time, peak_rss_mib, relative_error
from .local_kernel import local_terms_function, reference_terms_function

__all__ = ["KernelCase", "PAPER_CASES", "PRODUCTS", "FORMULATIONS", "run_kernels", "random_inputs", "agreement"]

PRODUCTS = ("phi", "svjp", "sjvp", "terms")
FORMULATIONS = (
    "sx-vm",
    "sx-gcc",
    "mx-map-vm",
    "mx-map-thread",
    "mx-map-gcc",
    "local-vm",
    "local-thread",
    "local-gcc",
    "jax",
)
LOCAL = ("local-vm", "local-thread", "local-gcc")
MX_MAP = ("mx-map-vm", "mx-map-thread", "mx-map-gcc")


@dataclass(frozen=True)
class KernelCase:
    """One network of the paper's runs: role, architecture, input size (N = 6, hidden (24, 24), d_out = 3)."""

    label: str
    arch: str
    d_in: int
    n_agents: int = 6
    hidden: tuple[int, ...] = (24, 24)
    topology: str = "path"

    def network(self):
        return make_network(self.arch, named_graph(self.topology, self.n_agents), self.d_in, 3, self.hidden)


# Φ1 takes Q̂0,i (2n = 6 entries); Φ2 takes R_i (2nN = 36 entries). GAT+GNN uses phi1-gat and
# phi2-gnn, GNN+GNN uses phi1-gnn and phi2-gnn.
PAPER_CASES = (
    KernelCase("phi1-gat", "gat", 6),
    KernelCase("phi1-gnn", "gnn", 6),
    KernelCase("phi2-gnn", "gnn", 36),
)


def random_inputs(net, seed: int) -> dict[str, np.ndarray]:
    """κ ~ N(0, 1), θ ~ N(0, 0.3²), w ~ N(0, 1), v ~ N(0, 1) with the network's shapes."""
    rng = np.random.default_rng(seed)
    N, p = net.n_nodes, net.n_params
    return {
        "kappa": rng.standard_normal((net.d_in, N)),
        "theta": 0.3 * rng.standard_normal((p, N)),
        "w": rng.standard_normal((net.d_out, N)),
        "v": rng.standard_normal((p, N)),
    }


def _args(product: str, x: dict) -> tuple:
    if product == "phi":
        return x["kappa"], x["theta"]
    return x["kappa"], x["theta"], (x["w"] if product in ("svjp", "terms") else x["v"])


def _outputs(result) -> list[np.ndarray]:
    if isinstance(result, (list, tuple)):
        return [np.asarray(r, dtype=float) for r in result]
    return [np.asarray(result, dtype=float)]


def agreement(ref, cand, product: str, net, seeds=(11, 12)) -> float:
    """Largest :func:`benchmarks.harness.relative_error` over random inputs (numpy in, numpy out); NaN if any is NaN."""
    worst = 0.0
    for seed in seeds:
        args = _args(product, random_inputs(net, seed))
        refs, cands = _outputs(ref(*args)), _outputs(cand(*args))
        if len(refs) != len(cands):
            return float("inf")
        for r, c in zip(refs, cands, strict=True):  # equal lengths: checked above
            if r.shape != c.shape:
                return float("inf")
            err = relative_error(c, r)
            if err != err:  # NaN: max() would silently keep the previous value
                return err
            worst = max(worst, err)
    return worst


def _reference_functions(net) -> dict:
    return {
        "phi": net.function,
        "svjp": net.summed_vjp_function,
        "sjvp": net.summed_jvp_function,
        "terms": lambda: reference_terms_function(net),
    }


def run_kernels(
    cases=PAPER_CASES,
    products=PRODUCTS,
    formulations=FORMULATIONS,
    *,
    budget_s: float = 0.5,
    compile_products=PRODUCTS,
    optimization: str = "-O1",
    cache_dir=None,
    log=print,
) -> list[dict]:
    """Time every (case, product, formulation); one dict per row (see the module docstring).

    ``compile_products`` limits which products are compiled for ``sx-gcc``
    and ``mx-map-gcc`` (the monolithic SX sources are large and slow to
    compile; docs/performance.md). ``cache_dir=None`` compiles into a fresh
    temporary directory, so "cold" is a real cold cache; "warm" is a second
    :func:`compile_function` call on the same directory.
    """
    rows: list[dict] = []
    with _compile_cache(cache_dir) as where:
        settings = _Settings(
            budget_s=budget_s,
            compile_products=tuple(compile_products),
            optimization=optimization,
            cache_dir=where,
            use_jax="jax" in formulations and jax_available(),
        )
        for case in cases:
            rows += _case_rows(case, products, formulations, settings, log)
    _add_ratios(rows)
    return rows


@contextmanager
def _compile_cache(cache_dir):
    """``cache_dir`` itself, or a fresh temporary directory removed afterwards (a real cold cache)."""
    if cache_dir is not None:
        yield cache_dir
        return
    with tempfile.TemporaryDirectory(prefix="lbgnn-bench-cache-") as where:
        yield where


@dataclass(frozen=True)
class _Settings:
    """How every row of one :func:`run_kernels` call is timed and compiled."""

    budget_s: float
    compile_products: tuple[str, ...]
    optimization: str
    cache_dir: str
    use_jax: bool


@dataclass
class _CaseState:
    """One case's network, inputs and the Functions built so far, shared by its rows."""

    case: KernelCase
    net: Any
    x: dict[str, np.ndarray]
    refs: dict[str, Any] = field(default_factory=dict)  # product -> the sx-vm reference Function
    built: dict[str, Any] = field(default_factory=dict)  # map mode -> Functions built once for all products
    build_s: dict[str, float] = field(default_factory=dict)
    jax_funcs: dict | None = None


def _case_rows(case, products, formulations, settings: _Settings, log) -> list[dict]:
    """The rows of one case: every product in every formulation that provides it (sx-vm first: the reference)."""
    net = case.network()
    state = _CaseState(case=case, net=net, x=random_inputs(net, 0))
    rows = []
    for product in products:
        for form in formulations:
            row = _kernel_row(state, product, form, settings)
            if row is None:
                continue
            rows.append(row)
            if "median_s" in row:
                log(_fmt_row(row))
    return rows


def _kernel_row(state: _CaseState, product: str, form: str, settings: _Settings) -> dict | None:
    """One row: build, check against sx-vm, time; ``skipped`` with the reason instead; None if not provided."""
    net = state.net
    row = {
        "case": state.case.label,
        "arch": state.case.arch,
        "d_in": state.case.d_in,
        "n_params": net.n_params,
        "product": product,
        "formulation": form,
    }
    try:
        fn, timed_call = _prepare(form, product, state, row, settings)
    except _NotApplicable:
        return None
    except _Skip as skip:
        row["skipped"] = str(skip)
        return row
    if form != "sx-vm":
        err = agreement(state.refs[product], fn, product, net)
        row["max_rel_err"] = err
        if not err <= TOLERANCE:
            row["skipped"] = f"disagrees with sx-vm: {err:.3g} > {TOLERANCE}"
            return row
    row.update(median_time(timed_call, budget_s=settings.budget_s))
    row["peak_rss_mib"] = peak_rss_mib()
    return row


class _Skip(Exception):
    """The row exists but is not timed in this run (reason recorded)."""


class _NotApplicable(Exception):
    """The formulation does not provide this product (no row)."""


def _dm_call(fn, args):
    dms = [ca.DM(a) for a in args]
    return lambda: fn(*dms)


def _prepare(form: str, product: str, state: _CaseState, row: dict, settings: _Settings):
    """``(fn, timed_call)``: the candidate (numpy in, numpy out, for :func:`agreement`) and the call to time."""
    if form == "sx-vm":
        return _prepare_reference(product, state, row)
    if form == "sx-gcc":
        return _prepare_sx_gcc(product, state, row, settings)
    if form in LOCAL:
        return _prepare_local(form, product, state, row, settings)
    if form in MX_MAP:
        return _prepare_mx_map(form, product, state, row, settings)
    if form == "jax":
        return _prepare_jax(product, state, row, settings)
    raise _Skip(f"unknown formulation {form!r}")


def _prepare_reference(product: str, state: _CaseState, row: dict):
    """sx-vm: the monolithic SX Function, which the other formulations of the product are checked against."""
    t0 = time.perf_counter()
    fn = _reference_functions(state.net)[product]()
    row["build_s"] = time.perf_counter() - t0
    row["n_instructions"] = fn.n_instructions()
    state.refs[product] = fn
    return fn, _dm_call(fn, _args(product, state.x))


def _prepare_sx_gcc(product: str, state: _CaseState, row: dict, settings: _Settings):
    """sx-gcc: the reference Function compiled (cold, then warm cache)."""
    if product not in state.refs:
        raise _Skip("needs sx-vm first")
    fn = _compile(state.refs[product], product, settings, row)
    return fn, _dm_call(fn, _args(product, state.x))


def _built_once(state: _CaseState, key: str, build) -> tuple[Any, float]:
    """``build()`` on the first request for ``key`` in this case, with its build time; the same object after."""
    if key not in state.built:
        t0 = time.perf_counter()
        state.built[key] = build()
        state.build_s[key] = time.perf_counter() - t0
    return state.built[key], state.build_s[key]


def _prepare_local(form: str, product: str, state: _CaseState, row: dict, settings: _Settings):
    """local-vm/-thread/-gcc: the per-agent local kernels, ``terms`` only."""
    if product != "terms":
        raise _NotApplicable
    mode = "thread" if form == "local-thread" else "serial"
    fn, row["build_s"] = _built_once(state, "local_" + mode, lambda: local_terms_function(state.net, mode))
    if form == "local-gcc":
        fn = _compile(fn, product, settings, row)
    return fn, _dm_call(fn, _args(product, state.x))


def _prepare_mx_map(form: str, product: str, state: _CaseState, row: dict, settings: _Settings):
    """mx-map-vm/-thread/-gcc: mapped per-node kernels in an MX graph; every product but ``terms``."""
    if product == "terms":
        raise _NotApplicable
    mode = "thread" if form == "mx-map-thread" else "serial"
    funcs, row["build_s"] = _built_once(state, mode, lambda: pernode_functions(state.net, mode))  # all five together
    fn = funcs[product]
    if form == "mx-map-gcc":
        fn = _compile(fn, product, settings, row)
    return fn, _dm_call(fn, _args(product, state.x))


def _prepare_jax(product: str, state: _CaseState, row: dict, settings: _Settings):
    """jax: the jitted peer; its first call (tracing + XLA) is recorded as ``jit_compile_s``."""
    if not settings.use_jax:
        raise _Skip("jax not importable")
    import jax
    import jax.numpy as jnp

    if state.jax_funcs is None:
        t0 = time.perf_counter()
        state.jax_funcs = jax_functions(state.net)
        row["build_s"] = time.perf_counter() - t0
    jfn = state.jax_funcs[product]
    jargs = [jnp.asarray(a) for a in _args(product, state.x)]
    t0 = time.perf_counter()
    jax.block_until_ready(jfn(*jargs))
    row["jit_compile_s"] = time.perf_counter() - t0

    def numpy_call(*a):
        res = jfn(*[jnp.asarray(v) for v in a])
        return tuple(np.asarray(r) for r in res) if isinstance(res, tuple) else np.asarray(res)

    return numpy_call, (lambda: jax.block_until_ready(jfn(*jargs)))


def _compile(fn, product: str, settings: _Settings, row: dict):
    """``fn`` compiled on a cold cache and loaded again warm (the warm one is returned); times into ``row``."""
    if product not in settings.compile_products:
        raise _Skip("not compiled in this mode")
    kwargs = {"cache_dir": settings.cache_dir, "optimization": settings.optimization}
    cold = compile_info(compile_function(fn, **kwargs))
    warm_fn = compile_function(fn, **kwargs)
    warm = compile_info(warm_fn)
    row.update(
        {
            "codegen_s": cold.codegen_time_s,
            "compile_s": cold.compile_time_s,
            "cold_cached": cold.cached,
            "warm_load_s": warm.codegen_time_s + warm.load_time_s,
            "warm_cached": warm.cached,
            "source_mib": cold.source_bytes / 2**20,
            "optimization": settings.optimization,
        }
    )
    return warm_fn


def _add_ratios(rows):
    ref = {(r["case"], r["product"]): r["median_s"] for r in rows if r["formulation"] == "sx-vm" and "median_s" in r}
    for r in rows:
        base = ref.get((r["case"], r["product"]))
        if base and "median_s" in r:
            r["speedup_vs_sx_vm"] = base / r["median_s"]


def _fmt_row(r) -> str:
    extra = ""
    if "compile_s" in r:
        extra = f" compile {r['compile_s']:.1f}s (warm load {r['warm_load_s']:.2f}s)"
    return (
        f"  {r['case']:9s} {r['product']:5s} {r['formulation']:14s} {r['median_s'] * 1e3:9.3f} ms"
        f" {r['evals_per_s']:9.0f}/s{extra}"
    )
