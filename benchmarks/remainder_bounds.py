"""``python -m benchmarks.remainder_bounds [--quick] [--json out.json]``: the bracket of sup‖∇²φ‖ at the paper's sizes.

For every case (path N = 6, hidden (24, 24), d_out = 3: Φ1 GAT and GNN with d_in = 6,
Φ2 GNN with d_in = 36, and a DNN of the same widths; the paper's 6 x 24 Lb-DNN, p = 3243, is left out:
its exact Hessian is too slow for the sampler, see docs/remainder-bounds.md) and θ̄ ∈ {50, 5}
(node ball ‖θ_j‖ ≤ θ̄, eq. ``proj``), at ‖κ‖ ∈ {1, 10, 100}: the attained value
(sampling + continuation + the GAT families; no IPOPT at these p), the certified upper
bound and its method, their ratio, the certified polynomial ρ(r), and the wall time of each
part (:func:`verification.remainder_bounds.compute_bracket`). Node i = z = 2 (an interior
node of the path: three nodes in N̄_i). The goal is a ratio ≤ 10 and < 2 min per
architecture; the measured table is in ``docs/remainder-bounds.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass

from .harness import machine, peak_rss_mib


@dataclass(frozen=True)
class BoundCase:
    """One network of the table: label, architecture, d_in, hidden widths."""

    label: str
    arch: str
    d_in: int
    hidden: tuple[int, ...] = (24, 24)


PAPER_BOUND_CASES = (
    BoundCase("phi1-gat", "gat", 6),
    BoundCase("phi1-gnn", "gnn", 6),
    BoundCase("phi2-gnn", "gnn", 36),
    BoundCase("dnn", "dnn", 6),
)
THETA_BARS = (50.0, 5.0)
RADII = (1.0, 10.0, 100.0)


def run_bounds(
    cases, theta_bars, radii, *, n_samples: int, n_nodes: int = 6, log=print, sink=None, reuse=None
) -> list[dict]:
    """One row per (case, θ̄, r) with lower, upper, method, ratio, ρ(r) and the case's timings (s).

    ``sink(rows)``, if given, is called with all rows so far after every (case, θ̄). ``reuse`` maps
    (case, θ̄, r) to an earlier run's row: its attained values (and their time) are taken over and
    only the certified bounds are computed.
    """
    from verification.remainder_bounds import BracketConfig, compute_bracket

    rows = []
    for case in cases:
        for theta_bar in theta_bars:
            config = BracketConfig(
                arch=case.arch,
                graph="path",
                n_nodes=n_nodes,
                d_in=case.d_in,
                d_out=3,
                hidden=case.hidden,
                theta_bar=theta_bar,
                ball="node",
                radii=tuple(radii),
                node_i=min(2, n_nodes - 1),
                n_samples=n_samples,
                n_starts=0,
            )
            found = [(reuse or {}).get((case.label, theta_bar, float(r))) for r in radii]
            old = [o for o in found if o is not None]
            reused = len(old) == len(radii)
            t0 = time.perf_counter()
            if reused:
                given = [
                    {
                        "hessian_fro": o["lower"],
                        "hessian_spec": o["lower_spec"],
                        "gradient_fro": o["lower_grad"],
                        "gradient_spec": o.get("lower_grad_spec", float("nan")),
                    }
                    for o in old
                ]
                res = compute_bracket(config, attained=given)
                res.timings["lower"] = old[0]["timings_s"]["lower"]
            else:
                res = compute_bracket(config)
            wall = time.perf_counter() - t0 + (res.timings["lower"] if reused else 0.0)
            for row in res.rows:
                rows.append(
                    {
                        "case": case.label,
                        "arch": case.arch,
                        "d_in": case.d_in,
                        "hidden": list(case.hidden),
                        "theta_bar": theta_bar,
                        "r": row["r"],
                        "lower": row["lower"]["hessian_fro"],
                        "upper": row["upper"]["hessian_fro"],
                        "method": row["upper_method"]["hessian_fro"],
                        "ratio": row["ratio"]["hessian_fro"],
                        "rho": row["rho"],
                        "rho_coefficients": res.polynomial.get("coefficients"),
                        "rho_degree": res.polynomial.get("degree"),
                        "claimed_degree": res.polynomial.get("claimed_degree"),
                        "lower_spec": row["lower"]["hessian_spec"],
                        "upper_spec": row["upper"]["hessian_spec"],
                        "lower_grad": row["lower"]["gradient_fro"],
                        "lower_grad_spec": row["lower"]["gradient_spec"],
                        "upper_grad": row["upper"]["gradient_fro"],
                        "verdict": res.verdict.value,
                        "interval": res.methods.get("interval", {}).get("status"),
                        "timings_s": {**res.timings, "total": wall},
                    }
                )
            if sink is not None:
                sink(rows)
            parts = ", ".join(f"{k} {v:.1f}" for k, v in res.timings.items())
            log(f"  {case.label} θ̄={theta_bar:g}: {wall:.1f} s ({parts})")
    return rows


def bounds_table(rows: list[dict]) -> str:
    """The measured table as Markdown."""
    head = (
        "| case | θ̄ | ‖κ‖ | attained sup‖∇²φ‖_F ≥ | certified ≤ | method | ratio | ρ(r) | time (s) |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['theta_bar']:g} | {r['r']:g} | {r['lower']:.4g} | {r['upper']:.4g} | {r['method']} | "
            f"{r['ratio']:.3g} | {r['rho']:.4g} | {r['timings_s']['total']:.1f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.remainder_bounds", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 3, hidden (4, 4), one θ̄, few samples")
    ap.add_argument("--json", metavar="PATH", help="also write the rows and the machine as JSON to PATH")
    ap.add_argument("--samples", type=int, default=12, help="random draws per radius (default 12)")
    ap.add_argument("--cases", default=None, help="comma list of case labels (default all)")
    ap.add_argument(
        "--reuse-lower",
        metavar="PATH",
        action="append",
        default=[],
        help="take the attained values (and their time) from an earlier --json file; only the bounds are computed",
    )
    args = ap.parse_args(argv)
    info = machine()
    print(json.dumps(info, default=str))

    def sink(rows):
        if args.json:
            with open(args.json, "w", encoding="utf-8") as fh:
                json.dump({"machine": info, "rows": rows}, fh, indent=1, default=str)

    reuse = {}
    for path in args.reuse_lower:
        with open(path, encoding="utf-8") as fh:
            for row in json.load(fh)["rows"]:
                reuse[(row["case"], float(row["theta_bar"]), float(row["r"]))] = row
    chosen: tuple[BoundCase, ...] = PAPER_BOUND_CASES
    if args.cases:
        want = args.cases.split(",")
        unknown = set(want) - {c.label for c in PAPER_BOUND_CASES}
        if unknown:
            print(f"--cases: unknown {sorted(unknown)}", file=sys.stderr)
            return 2
        chosen = tuple(c for c in PAPER_BOUND_CASES if c.label in want)
    if args.quick:
        cases = tuple(BoundCase(c.label, c.arch, min(c.d_in, 4), (4,) * len(c.hidden)) for c in PAPER_BOUND_CASES)
        rows = run_bounds(cases, THETA_BARS[1:], RADII, n_samples=4, n_nodes=3, log=lambda m: print(m, file=sys.stderr))
    else:
        rows = run_bounds(
            chosen,
            THETA_BARS,
            RADII,
            n_samples=args.samples,
            log=lambda m: print(m, file=sys.stderr),
            sink=sink,
            reuse=reuse,
        )
    print(bounds_table(rows))
    for case in dict.fromkeys(r["case"] for r in rows):
        for tb in dict.fromkeys(r["theta_bar"] for r in rows if r["case"] == case):
            r = next(x for x in rows if x["case"] == case and x["theta_bar"] == tb)
            cf = " + ".join(f"{c:.4g} r^{j}" for j, c in enumerate(r["rho_coefficients"] or []))
            print(f"{case} θ̄={tb:g}: ρ(r) = {cf} (degree {r['rho_degree']}, lemma {r['claimed_degree']})")
    print(f"peak RSS {peak_rss_mib():.0f} MiB")
    sink(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
