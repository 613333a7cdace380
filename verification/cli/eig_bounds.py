"""``lbgnn eig-bounds``: Lemma ``lambda-bounds`` (eigenvalue bounds of H, eq. ``graph-interaction-matrix``).

Modes (thin front end over :mod:`verification.eigen_bounds`):

* default: exhaustive over connected graphs on 1…``--n-max`` nodes × nonempty
  pin sets (plus the Kronecker and 𝒥 checks and the proof-step findings);
  ``--trees 8,10,12`` adds the tree-reduced proof of the lower bound for those N;
* ``--search --n 10,20,50 --seed 0 --budget 2000``: randomized + adversarial search;
* ``--graph path|ring|star|complete|tree|FILE --N 6 --pinned 0,2,4 [--n-dim 3]``
  or ``--graph6 STRING --pinned 0``: one configuration.
"""

from __future__ import annotations

import argparse

from lbgnn_sym.cli import EXIT_FAILED, EXIT_OK, Command, Report
from lbgnn_sym.graph import NAMED_GRAPHS, graph_from_spec, parse_node_list
from lbgnn_sym.verdict import Verdict, combine, jsonable
from verification import eigen_bounds as eb

__all__ = ["COMMANDS", "EIG_BOUNDS"]


def _int_list(text: str) -> list[int]:
    try:
        vals = [int(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one integer")
    return vals


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--n-max", type=int, default=7, help="exhaustive: largest N (≤ 7 with networkx, ≤ 9 with nauty-geng; default 7)"
    )
    p.add_argument("--n-min", type=int, default=1, help="exhaustive: smallest N (default 1)")
    p.add_argument(
        "--prune",
        choices=("auto", "yes", "no"),
        default="auto",
        help="pin pruning by monotonicity (lemma P): auto = all pin sets when ≤ 2e6 configurations (default)",
    )
    p.add_argument(
        "--trees",
        type=_int_list,
        default=None,
        help="also prove the λ_min bound over trees with one pin for these N (e.g. 8,10,12)",
    )
    p.add_argument("--no-proof-steps", action="store_true", help="skip the checks of the proof's individual steps")
    p.add_argument(
        "--search", action="store_true", help="randomized + adversarial search instead of the exhaustive run"
    )
    p.add_argument("--n", type=_int_list, default=[10, 20, 50], help="search: values of N (default 10,20,50)")
    p.add_argument("--seed", type=int, default=0, help="search: seed (default 0)")
    p.add_argument("--budget", type=int, default=2000, help="search: eigenvalue evaluations per N (default 2000)")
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
    p.add_argument("--pinned", default="0", help="one configuration: pinned agents, comma separated (default 0)")
    p.add_argument("--n-dim", type=int, default=1, help="one configuration: spatial dimension n of H (default 1)")


def _exit(verdict: Verdict) -> int:
    return EXIT_OK if verdict is Verdict.HOLDS else EXIT_FAILED


def _run(args) -> Report:
    if args.graph is not None or args.graph6 is not None:
        if args.graph is not None and args.graph6 is not None:
            raise ValueError("graph: give either --graph or --graph6, not both")
        if args.graph6 is not None:
            A = eb.adjacency_from_graph6(args.graph6)
        else:
            n_agents = args.N if args.N is not None else (6 if args.graph in NAMED_GRAPHS else None)
            A = graph_from_spec(args.graph, n_agents)
        pins = parse_node_list(args.pinned, A.shape[0])
        rep = eb.spectrum_report(A, pins, args.n_dim)
        return Report(rep.summary(), {"mode": "configuration", **rep.to_dict()}, _exit(rep.verdict))
    if args.search:
        res = eb.search_bounds(args.n, args.seed, args.budget)
        return Report(res.summary(), {"mode": "search", **res.to_dict()}, _exit(res.verdict))
    prune = {"auto": None, "yes": True, "no": False}[args.prune]
    res = eb.exhaustive_bounds(args.n_max, n_min=args.n_min, prune=prune)
    data = {"mode": "exhaustive", **res.to_dict()}
    summary = [res.summary()]
    verdicts = [res.verdict]
    if args.trees:
        trees = eb.tree_bounds(args.trees)
        data["trees"] = [c.to_dict() for c in trees]
        verdicts += [c.verdict for c in trees]
        summary.append("Lower bound over trees with one pin (with lemmas E+P a proof for these N):")
        for c in trees:
            e = c.evidence
            summary.append(
                f"  N={e['n']}: {e['trees']} trees, min λ_min "
                f"{e['extreme_lambda_min']:.10f} vs {e['bound_float']:.10f}, tight {e['tight']}, minimiser is the path pinned at an end: "
                f"{e['minimiser_is_path_pinned_at_end']} -> {c.verdict.value}"
            )
    if not args.no_proof_steps:
        steps = eb.lemma_proof_steps()
        data["proof_steps"] = steps.to_dict()
        summary.append(steps.summary())
    verdict = combine(verdicts)
    data["verdict"] = verdict
    if verdict is not res.verdict:
        summary.append(f"overall verdict (bounds incl. trees): {verdict.value}")
    return Report("\n".join(summary), jsonable(data), _exit(verdict))


EIG_BOUNDS = Command(
    "eig-bounds",
    "Lemma lambda-bounds: exhaustive / tree-reduced / randomized checks of λ_min(H) ≥ 2(1+cos(2Nπ/(2N+1))) and λ_max(H) ≤ N+1",
    _configure,
    _run,
    order=20,
)

COMMANDS = [EIG_BOUNDS]
