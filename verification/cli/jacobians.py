"""``lbgnn check-jacobians``: thin front end of :mod:`verification.jacobian_lemma`."""

from __future__ import annotations

import argparse

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.limits import check_count
from lbgnn_sym.verdict import combine

__all__ = ["COMMANDS", "CHECK_JACOBIANS"]


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def _words(text: str) -> tuple[str, ...]:
    return tuple(w.strip() for w in text.split(",") if w.strip())


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--arch", choices=("gnn", "gat", "dnn"), default="gnn", help="architecture (default gnn)")
    p.add_argument("--graphs", type=int, default=50, help="number of random cases (default 50)")
    p.add_argument("--seed", type=int, default=0, help="seed; case c is reproducible from (seed, c) (default 0)")
    p.add_argument(
        "--replay",
        type=int,
        default=None,
        metavar="CASE",
        help="evaluate only case CASE of this seed and of these --arch, --n-min, --n-max, --depths, --max-width "
        "and print its full record",
    )
    p.add_argument("--n-min", type=int, default=2, help="smallest N (default 2)")
    p.add_argument("--n-max", type=int, default=8, help="largest N (default 8)")
    p.add_argument("--depths", type=_ints, default=(1, 2, 3), help="depths k to draw from (default 1,2,3)")
    p.add_argument("--max-width", type=int, default=4, help="largest hidden width (default 4)")
    p.add_argument("--tol", type=float, default=1e-8, help="relative tolerance closed form vs AD (default 1e-8)")
    p.add_argument(
        "--variants",
        type=_words,
        default=("printed", "corrected"),
        help="closed-form readings (default printed,corrected; also appendix)",
    )
    p.add_argument("--quick", action="store_true", help="at most 10 cases (as used by lbgnn audit)")


def _run(args) -> Report:
    from verification.jacobian_lemma import JacobianCheckConfig, check_jacobians

    check_count(args.graphs, "graphs")  # the config calls it n_graphs
    if args.replay is not None:
        check_count(args.replay, "replay", minimum=0)
    try:
        config = _config(args, JacobianCheckConfig)
    except ValueError as exc:
        text = str(exc)
        raise ValueError("graphs:" + text[len("n_graphs:") :] if text.startswith("n_graphs:") else text) from exc
    result = check_jacobians(config, quick=args.quick, replay=args.replay)
    return _report(args, result)


def _config(args, cls):
    """The :class:`verification.jacobian_lemma.JacobianCheckConfig` of the options (validated, sizes bounded)."""
    return cls(
        arch=args.arch,
        n_graphs=args.graphs,
        seed=args.seed,
        n_min=args.n_min,
        n_max=args.n_max,
        depths=args.depths,
        max_width=args.max_width,
        tol=args.tol,
        variants=args.variants,
    )


def _report(args, result) -> Report:
    """The printed summary and the data of a finished check, with the overall verdict of every check."""
    summary = result.summary()
    if args.replay is not None and result.cases:
        rec = result.cases[0]
        lines = [summary, f"case {args.replay}: {rec['case']}"]
        for v, rows in rec["closed_form"].items():
            for row in rows:
                lines.append(
                    f"  [{v}] j={row['j']}: " + ", ".join(f"{k} {e:.3g}" for k, e in row["block_errors"].items())
                )
        summary = "\n".join(lines)
    # every check printed counts, the readings other than the deciding one included
    overall = combine(result.checks)
    data = result.to_dict()
    data["lemma_verdict"], data["verdict"] = data["verdict"], overall.value
    summary += f"\noverall verdict: {overall.value}"
    return Report(summary, data, exit_status(overall))


CHECK_JACOBIANS = Command(
    "check-jacobians",
    "Tables I/II closed form vs exact AD and finite differences over random graphs; locality, zero blocks, ranks "
    "(Lemmas deep-jacobian, deep-gat-jacobian)",
    _configure,
    _run,
    order=30,
)

COMMANDS = [CHECK_JACOBIANS]
