"""``lbgnn theorem-frontier``: the frontier of Theorem 1's guarantee on the paper's graph.

Parses the options, calls :func:`sims.theorem.frontier.frontier` (for each network pair
and hidden width: the largest θ̄ with admissible gains and the largest start of the agents
at that θ̄ and below it, each bracketed by the largest value the synthesis' necessary
condition does not exclude), prints the frontier table and writes ``frontier.json``,
``frontier.md`` and ``frontier.png``/``.pdf`` under ``--out``.

``lbgnn certify-theorem --scenario frontier`` certifies the same scenario at one point (GAT+GNN
2 × 2, θ̄ = 10⁻³, start 1 cm) with a run; this command searches over θ̄, the start and the
widths without runs. Exit status 0 when every searched synthesis was decided (gains found, or none by the
necessary condition), 1 when one was inconclusive or the search stopped, 2 for bad input
(the argument named), 130/143 on SIGINT/SIGTERM (the files hold what was computed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lbgnn_sym.cli import Command, Report, exit_status
from lbgnn_sym.files import output_dir

__all__ = ["COMMANDS", "THEOREM_FRONTIER", "configure", "run", "frontier_options"]


def configure(p: argparse.ArgumentParser) -> None:
    """The frontier's options."""
    p.add_argument("--widths", default=None, help="hidden widths, comma-separated (default: 2,24)")
    p.add_argument("--pairs", default=None, help="network pairs, comma-separated (default: gnn+gnn,gat+gnn)")
    p.add_argument("--n-agents", type=int, default=None, help="agents on the path (default: 6)")
    p.add_argument("--depth", type=int, default=None, help="hidden layers of every network (default: 2)")
    p.add_argument("--out", default="runs/frontier", help="output folder (default: runs/frontier)")
    p.add_argument("--no-plots", action="store_true", help="no figure")


def frontier_options(args: argparse.Namespace):
    """The :class:`sims.theorem.frontier.FrontierConfig` of the parsed options (ValueError naming the option)."""
    from sims.theorem.frontier import FrontierConfig, parse_pairs, parse_widths

    fields: dict = {}
    if args.widths is not None:
        fields["widths"] = parse_widths(args.widths)
    if args.pairs is not None:
        fields["pairs"] = parse_pairs(args.pairs)
    for name in ("n_agents", "depth"):
        if getattr(args, name, None) is not None:
            fields[name] = getattr(args, name)
    return FrontierConfig(**fields)


def run(args: argparse.Namespace) -> Report:
    """Search the frontier, write the files, print the table; the exit status follows the printed verdict."""
    from sims.theorem.frontier import frontier, summary, write_files

    config = frontier_options(args)
    stop = getattr(args, "stop", None)
    with output_dir(args.out) as out:  # the storage check, then one writer until the files are written
        result = write_files(Path(out), frontier(config, stop=stop), plots=not args.no_plots)
    return Report(summary(result), result.to_dict(), exit_status(result.verdict, completed=not result.stopped))


THEOREM_FRONTIER = Command(
    "theorem-frontier",
    "the largest theta_bar and start for which Theorem 1's hypotheses admit gains, per network pair and width",
    configure,
    run,
    order=36,
    cooperative=True,
)

COMMANDS = [THEOREM_FRONTIER]
