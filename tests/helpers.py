"""Helpers shared by the tests (importable as ``helpers``: the test path is on ``pythonpath``)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import networkx as nx
import numpy as np

from lbgnn_sym.graph import as_adjacency, named_graph
from sims.model.config import SimConfig
from sims.solve.result import SimResult

__all__ = ["SMALL_LOOP", "lbgnn_argv", "random_connected_graph", "random_states", "synthetic"]

#: A closed loop small enough for fast formulation tests (SimConfig keywords).
SMALL_LOOP = dict(n_agents=5, hidden_gnn=(4, 3), hidden_dnn=(3, 4, 2))


def lbgnn_argv(command: str) -> list[str]:
    """``lbgnn …`` as printed -> the argv of the installed entry point (or ``python -m lbgnn_sym.cli``)."""
    words = shlex.split(command)
    assert words[0] == "lbgnn", command
    script = Path(sys.executable).with_name("lbgnn")
    head = [str(script)] if script.exists() else [sys.executable, "-m", "lbgnn_sym.cli"]
    return [*head, *words[1:]]


def random_connected_graph(n: int, seed: int) -> np.ndarray:
    """A connected graph on n nodes from a seeded networkx generator."""
    rng = np.random.default_rng(seed)
    for _attempt in range(100):
        g = nx.gnp_random_graph(n, float(rng.uniform(0.3, 0.7)), seed=int(rng.integers(1 << 30)))
        if nx.is_connected(g):
            return as_adjacency(g)
    return named_graph("path", n)


def synthetic(t_final=60.0, dt=0.5, topology="path", interaction="regularized", **arrays):
    """A SimResult with zero states unless given (N = 6, p1 = p2 = 4)."""
    cfg = SimConfig(topology=topology, t_final=t_final, dt_out=dt, interaction=interaction)
    t = np.linspace(0.0, t_final, int(round(t_final / dt)) + 1)
    K, N = t.size, cfg.n_agents
    status = arrays.pop("status", "completed")
    base = {name: np.zeros((K, N, 3)) for name in ("q", "qd", "qhat0", "qhat0d", "u", "phi1", "phi2")}
    base.update(
        q0=np.zeros((K, 3)),
        q0d=np.zeros((K, 3)),
        theta1=np.zeros((K, N, 4)),
        theta2=np.zeros((K, N, 4)),
        projection_active=np.zeros((K, N, 2), bool),
    )
    for k, v in arrays.items():
        base[k] = v(t) if callable(v) else v
    return SimResult(config=cfg, t=t, adjacency=cfg.adjacency(), b=cfg.pin_vector(), status=status, message="", **base)


def random_states(loop, seed, count=3):
    """x(0) perturbed: positions/velocities O(1), weights with std 0.3 (tanh far from saturation and from 0)."""
    rng = np.random.default_rng(seed)
    x0 = loop.initial_state()
    n_small = loop.layout.theta1.start
    out = []
    for _ in range(count):
        x = x0.copy()
        x[:n_small] += rng.normal(size=n_small)
        x[n_small:] = 0.3 * rng.normal(size=x.size - n_small)
        out.append(x)
    return out
