"""``lbgnn eig-bounds``: Lemma ``lambda-bounds`` (eigenvalue bounds of H, eq. ``graph-interaction-matrix``).

Modes (thin front end over :mod:`verification.eigen_bounds`):

* default: exhaustive over connected graphs on 1…``--n-max`` nodes × nonempty
  pin sets (plus the Kronecker and 𝒥 checks and the proof-step findings);
  ``--trees 8,10,12`` adds the tree-reduced proof of the lower bound for those N;
* ``--search --n 10,20,50 --seed 0 --budget 2000``: randomized + adversarial search;
* ``--graph path|ring|star|complete|tree|FILE --N 6 --pinned 0,2,4 [--n-dim 3]``
  or ``--graph6 STRING --pinned 0``: one configuration.

An option of another mode is bad input, not silently ignored. The last line is the
overall verdict, which combines every item printed — the proof steps included,
so the default run is ``violated`` (the paper's proof has wrong steps while the
bounds hold; ``bounds_verdict`` in the JSON) — and the exit status follows it.
Sizes are checked before the work: the memory of each mode and, for ``--trees``,
the number of trees (OEIS A000055); the tree enumeration and the search show
progress on stderr.
"""

from __future__ import annotations

import argparse
from typing import Any

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.commands import check_graph_size
from lbgnn_sym.graph import NAMED_GRAPHS, graph_from_spec, parse_node_list
from lbgnn_sym.validation import check_int, check_memory
from lbgnn_sym.verdict import combine, jsonable
from verification import eigen_bounds as eb
from verification.eigen_bounds.trees import check_tree_sizes

__all__ = ["COMMANDS", "EIG_BOUNDS"]


def _int_list(text: str) -> list[int]:
    try:
        vals = [int(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one integer")
    return vals


#: options of each mode, with their defaults (None on the parser, so that a given option is recognised)
_EXHAUSTIVE: dict[str, Any] = {"n_max": 7, "n_min": 1, "prune": "auto", "trees": None, "no_proof_steps": False}
_SEARCH: dict[str, Any] = {"n": [10, 20, 50], "seed": 0, "budget": 2000}
_CONFIGURATION: dict[str, Any] = {"N": None, "pinned": "0", "n_dim": 1}
_OPTION = {
    "n_max": "--n-max",
    "n_min": "--n-min",
    "prune": "--prune",
    "trees": "--trees",
    "no_proof_steps": "--no-proof-steps",
    "n": "--n",
    "seed": "--seed",
    "budget": "--budget",
    "N": "--N",
    "pinned": "--pinned",
    "n_dim": "--n-dim",
}


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--n-max",
        type=int,
        default=None,
        help="exhaustive: largest N (≤ 7 with networkx, ≤ 9 with nauty-geng; default 7)",
    )
    p.add_argument("--n-min", type=int, default=None, help="exhaustive: smallest N (default 1)")
    p.add_argument(
        "--prune",
        choices=("auto", "yes", "no"),
        default=None,
        help="pin pruning by monotonicity (lemma P): auto = all pin sets when ≤ 2e6 configurations (default)",
    )
    p.add_argument(
        "--trees",
        type=_int_list,
        default=None,
        help="also prove the λ_min bound over trees with one pin for these N (e.g. 8,10,12; feasible to N ≈ 18)",
    )
    p.add_argument(
        "--no-proof-steps", action="store_true", default=None, help="skip the checks of the proof's individual steps"
    )
    p.add_argument(
        "--search", action="store_true", help="randomized + adversarial search instead of the exhaustive run"
    )
    p.add_argument("--n", type=_int_list, default=None, help="search: values of N (default 10,20,50)")
    p.add_argument("--seed", type=int, default=None, help="search: seed (default 0)")
    p.add_argument("--budget", type=int, default=None, help="search: eigenvalue evaluations per N (default 2000)")
    p.add_argument("--graph", default=None, help="one configuration: path|ring|star|complete|tree or an edge-list file")
    p.add_argument(
        "--graph6", default=None, help="one configuration given as a graph6 string (e.g. from a counterexample)"
    )
    p.add_argument(
        "--N",
        type=int,
        default=None,
        help="number of agents for a named --graph (default 6); for an edge-list file, pads with isolated nodes",
    )
    p.add_argument("--pinned", default=None, help="one configuration: pinned agents, comma separated (default 0)")
    p.add_argument("--n-dim", type=int, default=None, help="one configuration: spatial dimension n of H (default 1)")


def _mode_options(args, mode: str, used: dict) -> dict:
    """The options of ``mode`` with their defaults filled in; an option of another mode is bad input (not ignored)."""
    others = {"exhaustive": _EXHAUSTIVE, "search": _SEARCH, "configuration": _CONFIGURATION}
    for other, opts in others.items():
        if other == mode:
            continue
        for key in opts:
            if key not in used and getattr(args, key) is not None:
                where = {"exhaustive": "the default exhaustive run", "search": "--search"}.get(
                    other, "one configuration (--graph/--graph6)"
                )
                raise ValueError(f"{key}: {_OPTION[key]} is an option of {where}, not of this mode ({mode})")
    return {key: (getattr(args, key) if getattr(args, key) is not None else default) for key, default in used.items()}


def _overall(summary: list[str], data: dict, verdicts: list) -> Report:
    """Combine every item printed into the overall verdict, print it last, and exit accordingly."""
    verdict = combine(verdicts)
    data["verdict"] = verdict
    summary.append(f"overall verdict: {verdict.value}")
    return Report("\n".join(summary), jsonable(data), exit_status(verdict))


def _run(args) -> Report:
    if args.graph is not None or args.graph6 is not None:
        return _run_configuration(args)
    if args.search:
        o = _mode_options(args, "search", _SEARCH)
        found = eb.search_bounds(o["n"], o["seed"], o["budget"])
        return _overall([found.summary()], {"mode": "search", **found.to_dict()}, [found.verdict])
    o = _mode_options(args, "exhaustive", _EXHAUSTIVE)
    if o["trees"]:
        check_tree_sizes(o["trees"], name="trees")  # before the exhaustive part runs
    prune = {"auto": None, "yes": True, "no": False}[o["prune"]]
    res = eb.exhaustive_bounds(o["n_max"], n_min=o["n_min"], prune=prune)
    data = {"mode": "exhaustive", **res.to_dict()}
    summary = [res.summary()]
    verdicts = [res.verdict]
    if o["trees"]:
        trees = eb.tree_bounds(o["trees"])
        data["trees"] = [c.to_dict() for c in trees]
        verdicts += [c.verdict for c in trees]
        summary.append("Lower bound over trees with one pin (with lemmas E+P a proof for these N):")
        for c in trees:
            e = c.evidence
            summary.append(
                f"  N={e['n']}: {e['trees']} trees, min λ_min {e['extreme_lambda_min']:.10f} vs "
                f"{e['bound_float']:.10f}, tight {e['tight']}, minimiser is the path pinned at an end: "
                f"{e['minimiser_is_path_pinned_at_end']} -> {c.verdict.value}"
            )
    if not o["no_proof_steps"]:
        steps = eb.lemma_proof_steps()
        data["proof_steps"] = steps.to_dict()
        verdicts.append(steps.verdict)  # a step that does not establish its claim is a finding, and printed
        summary.append(steps.summary())
    data["bounds_verdict"] = combine(verdicts[: len(verdicts) - (0 if o["no_proof_steps"] else 1)])
    return _overall(summary, data, verdicts)


def _run_configuration(args) -> Report:
    if args.graph is not None and args.graph6 is not None:
        raise ValueError("graph: give either --graph or --graph6, not both")
    o = _mode_options(args, "configuration", _CONFIGURATION)
    n_dim = check_int(o["n_dim"], "n_dim", minimum=1)
    if args.graph6 is not None:
        if o["N"] is not None:
            raise ValueError("N: --N is not used with --graph6 (the graph6 string fixes N)")
        A = eb.adjacency_from_graph6(args.graph6)
    else:
        n_agents = o["N"] if o["N"] is not None else (6 if args.graph in NAMED_GRAPHS else None)
        check_graph_size(args.graph, n_agents)
        if n_agents is not None and args.graph in NAMED_GRAPHS:  # an edge list's N is checked by spectrum_report
            check_memory(
                eb.configuration_memory(n_agents, n_dim),
                "n_dim" if n_dim > 3 else "N",
                f"one configuration with N = {n_agents}, n_dim = {n_dim} (H = (L_G+B)⊗I_n: {n_agents * n_dim}² "
                f"floats, with its shuffle and eigendecomposition)",
                hint="use a smaller N or n_dim",
            )
        A = graph_from_spec(args.graph, n_agents)
    pins = parse_node_list(o["pinned"], A.shape[0])
    rep = eb.spectrum_report(A, pins, n_dim)
    return _overall([rep.summary()], {"mode": "configuration", **rep.to_dict()}, [rep.verdict])


EIG_BOUNDS = Command(
    "eig-bounds",
    "Lemma lambda-bounds: exhaustive / tree-reduced / randomized checks of "
    "λ_min(H) ≥ 2(1+cos(2Nπ/(2N+1))) and λ_max(H) ≤ N+1",
    _configure,
    _run,
    order=20,
)

COMMANDS = [EIG_BOUNDS]
