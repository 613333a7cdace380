"""Bad input and the exit-status rule, through the real command (``python -m lbgnn_sym.cli``).

* Every argument check: exit 2, the argument's name in ``lbgnn <cmd>: error: <name>: …`` on stderr,
  no traceback. Sizes are chosen so that the memory estimates exceed any real machine
  (N = 10^7 is an 800 TB adjacency), so the refusals do not depend on this one.
* The exit-status table: one holding, one violated and one inconclusive case of each verification
  command (where the command can produce it); the printed overall verdict (the last line) and
  the status agree: 0 exactly when it is ``holds``.

The subprocesses run concurrently in one module fixture, so the file takes about as long as
its slowest few runs.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

BIG = "10000000"  # 10^7 nodes: a dense adjacency of 800 TB


def _edge_list(tmp: Path, name: str, text: str) -> str:
    path = tmp / name
    path.write_text(text)
    return str(path)


def _bad_cases(tmp: Path) -> dict[str, tuple[list[str], str, dict]]:
    """id -> (argv, the argument named in the error, extra environment)."""
    big_label = _edge_list(tmp, "big.txt", "0 1000000000\n")
    three_columns = _edge_list(tmp, "three.txt", "0 1 2.5\n1 2 1.0\n")
    a_file = _edge_list(tmp, "not-a-dir", "x")
    no_programs = tmp / "no-programs"
    no_programs.mkdir(exist_ok=True)
    out = str(tmp / "out")
    refused = str(tmp / "refused")  # no refused command line may create it (test_refusals_create_nothing)
    gap_label = _edge_list(tmp, "gap.txt", "0 30000\n")
    toml = {
        key: _edge_list(tmp, f"{key}.toml", text)
        for key, text in {
            "phi1-list": "[run]\nphi1 = [0, 2, 4]\n",
            "n-agents-huge": "[run]\nn_agents = 9223372036854775807\n",
            "gains-3": "[run]\ngains = 3\n",
            "gains-list": "[run]\ngains = [0.0]\n",
            "spec-datetime": "[base]\nt_final = 1979-05-27T07:32:00Z\n[grid]\nseed = [0]\n",
            "spec-gains-3": "[base]\ngains = 3\n[grid]\nseed = [0]\n",
            "spec-gains-list": "[base]\ngains = [0.0]\n",
            "spec-pair-list": "[grid]\npair = [[1]]\n",
            "spec-empty": "",
            "spec-ok": "[grid]\nseed = [0]\n",
        }.items()
    }
    deep = "/".join([str(tmp / "deep")] + ["d"] * 2000)
    cases: dict[str, tuple[list[str], str, dict]] = {
        # sizes bounded before allocation (lbgnn_sym.limits), overflowing numbers, TOML types
        "jacobians-depths-huge": (
            ["check-jacobians", "--graphs", "2", "--n-max", "4", "--depths", "100000"],
            "depths",
            {},
        ),
        "jacobians-graphs-2^31": (["check-jacobians", "--graphs", "2147483648"], "graphs", {}),
        "jacobians-graphs-10^20": (["check-jacobians", "--graphs", "99999999999999999999"], "graphs", {}),
        "algebra-samples-2^31": (["check-algebra", "--samples", "2147483648"], "samples", {}),
        "info-edge-list-gap": (["info", "--graph", gap_label], "graph", {}),
        "jacobian-edge-list-gap": (["jacobian", "--graph", gap_label], "graph", {}),
        "theorem-t-final-1e5": (["certify-theorem", "--t-final", "1e5", "--out", refused], "t_final", {}),
        "theorem-t-final-1e308": (["certify-theorem", "--t-final", "1e308", "--out", refused], "t_final", {}),
        "theorem-t-final-nan": (["certify-theorem", "--t-final", "nan", "--out", refused], "t_final", {}),
        "simulate-t-final-1e308": (["simulate", "--t-final", "1e308", "--out", refused], "t_final", {}),
        "simulate-dt-out-1e-320": (["simulate", "--dt-out", "1e-320", "--out", refused], "dt_out", {}),
        "simulate-save-weights-1e308": (
            ["simulate", "--save-weights", "every:1e308", "--out", refused],
            "save_weights",
            {},
        ),
        "simulate-n-agents-huge": (["simulate", "--config", toml["n-agents-huge"], "--out", refused], "n_agents", {}),
        "simulate-phi1-list": (["simulate", "--config", toml["phi1-list"], "--out", refused], "phi1", {}),
        "simulate-gains-3": (["simulate", "--config", toml["gains-3"], "--out", refused], "gains", {}),
        "simulate-gains-list": (["simulate", "--config", toml["gains-list"], "--out", refused], "gains", {}),
        "sweep-datetime": (["sweep", "--spec", toml["spec-datetime"], "--out", refused], "base", {}),
        "sweep-gains-3": (["sweep", "--spec", toml["spec-gains-3"], "--out", refused], "base", {}),
        "sweep-gains-list": (["sweep", "--spec", toml["spec-gains-list"], "--out", refused], "base", {}),
        "sweep-pair-list": (["sweep", "--spec", toml["spec-pair-list"], "--out", refused], "grid", {}),
        "sweep-empty": (["sweep", "--spec", toml["spec-empty"], "--out", refused], "spec", {}),
        "audit-only-bogus": (["audit", "--only", "bogus", "--out", refused], "only", {}),
        "reproduce-jobs-0": (["reproduce", "--jobs", "0", "--out", refused], "jobs", {}),
        "simulate-out-deep": (["simulate", "--out", deep], "out", {}),
        "theorem-out-deep": (["certify-theorem", "--out", deep], "out", {}),
        "audit-out-deep": (["audit", "--out", deep], "out", {}),
        "reproduce-out-deep": (["reproduce", "--out", deep], "out", {}),
        "sweep-out-deep": (["sweep", "--spec", toml["spec-ok"], "--out", deep], "out", {}),
        # info / jacobian (lbgnn_sym.commands)
        "info-N-0": (["info", "--N", "0"], "N", {}),
        "info-N-huge": (["info", "--N", BIG], "N", {}),
        "info-ring-2": (["info", "--graph", "ring", "--N", "2"], "N", {}),
        "info-edge-label-huge": (["info", "--graph", big_label], "graph", {}),
        "info-edge-three-columns": (["info", "--graph", three_columns], "graph", {}),
        "info-d-in-0": (["info", "--d-in", "0"], "d_in", {}),
        "jacobian-tol-nan": (["jacobian", "--tol", "nan"], "tol", {}),
        "jacobian-tol-inf": (["jacobian", "--tol", "inf"], "tol", {}),
        "jacobian-tol-negative": (["jacobian", "--tol", "-1"], "tol", {}),
        "jacobian-tol-0": (["jacobian", "--tol", "0"], "tol", {}),
        "jacobian-theta-std-nan": (["jacobian", "--theta-std", "nan"], "theta_std", {}),
        "jacobian-theta-std-negative": (["jacobian", "--theta-std", "-1"], "theta_std", {}),
        "jacobian-kappa-scale-inf": (["jacobian", "--kappa-scale", "inf"], "kappa_scale", {}),
        "jacobian-seed-negative": (["jacobian", "--seed", "-1"], "seed", {}),
        "jacobian-N-huge": (["jacobian", "--N", BIG], "N", {}),
        "jacobian-hidden-huge": (["jacobian", "--hidden", "100000,100000"], "hidden", {}),
        "jacobian-j-out-of-range": (["jacobian", "--j", "6"], "j", {}),
        # verify-gains, check-algebra
        "gains-N-0": (["verify-gains", "--N", "0"], "N", {}),
        "gains-N-beyond-2^53": (["verify-gains", "--N", str(10**23)], "N", {}),
        "gains-graph-N-huge": (["verify-gains", "--graph", "path", "--N", BIG], "N", {}),
        "gains-ring-2": (["verify-gains", "--graph", "ring", "--N", "2"], "N", {}),
        "gains-L-nan": (["verify-gains", "--L", "nan"], "L", {}),
        "gains-k1-inf": (["verify-gains", "--k1", "inf"], "k1", {}),
        "gains-gamma-0": (["verify-gains", "--gamma", "0"], "gamma1", {}),
        "gains-rho-nan": (["verify-gains", "--rho", "1,nan"], "rho[1]", {}),
        "algebra-samples-0": (["check-algebra", "--samples", "0"], "samples", {}),
        "algebra-samples-negative": (["check-algebra", "--samples", "-5"], "samples", {}),
        "algebra-seed-negative": (["check-algebra", "--seed", "-1"], "seed", {}),
        # eig-bounds
        "eig-trees-200": (["eig-bounds", "--n-max", "2", "--trees", "200"], "trees", {}),
        "eig-trees-30": (["eig-bounds", "--n-max", "2", "--trees", "8,30"], "trees", {}),
        "eig-trees-0": (["eig-bounds", "--n-max", "2", "--trees", "0"], "trees", {}),
        "eig-n-max-10": (["eig-bounds", "--n-max", "10"], "n_max", {}),
        "eig-search-n-huge": (["eig-bounds", "--search", "--n", BIG, "--budget", "10"], "n", {}),
        "eig-graph-N-huge": (["eig-bounds", "--graph", "path", "--N", BIG], "N", {}),
        "eig-n-dim-huge": (["eig-bounds", "--graph", "path", "--N", "6", "--n-dim", BIG], "n_dim", {}),
        "eig-search-option-without-search": (["eig-bounds", "--n", "5"], "n", {}),
        "eig-trees-with-search": (["eig-bounds", "--search", "--trees", "5"], "trees", {}),
        "eig-N-with-graph6": (["eig-bounds", "--graph6", "Ch", "--N", "4"], "N", {}),
        # check-jacobians
        "jacobians-tol-nan": (["check-jacobians", "--tol", "nan"], "tol", {}),
        "jacobians-graphs-0": (["check-jacobians", "--graphs", "0"], "graphs", {}),
        "jacobians-n-max-huge": (["check-jacobians", "--n-max", BIG], "n_max", {}),
        "jacobians-max-width-huge": (["check-jacobians", "--max-width", "100000"], "max_width", {}),
        # remainder
        "remainder-theta-bar-huge": (["remainder", "--theta-bar", "1e300"], "theta_bar", {}),
        "remainder-theta-bar-nan": (["remainder", "--theta-bar", "nan"], "theta_bar", {}),
        "remainder-kappa-max-inf": (["remainder", "--kappa-max", "inf"], "kappa_max", {}),
        "remainder-kappa-max-huge": (["remainder", "--kappa-max", "1e300"], "kappa_max", {}),
        "remainder-samples-0": (["remainder", "--samples", "0"], "samples", {}),
        "remainder-N-huge": (["remainder", "--N", BIG], "N", {}),
        "remainder-hidden-huge": (["remainder", "--hidden", "1000000"], "hidden", {}),
        "remainder-ring-2": (["remainder", "--graph", "ring", "--N", "2"], "N", {}),
        # audit
        "audit-L-inf": (["audit", "--L", "inf", "--out", out], "L", {}),
        "audit-only-empty": (["audit", "--only", ",", "--out", out], "only", {}),
        # the compile cache (lbgnn_sym.compiled), reached through simulate's compiled right-hand side
        "cache-dir-is-a-file": (
            ["simulate", "--rhs", "local-compiled", "--t-final", "0.1", "--out", out],
            "LBGNN_CACHE_DIR",
            {"LBGNN_CACHE_DIR": a_file},
        ),
        # a compiled right-hand side asked for on a machine without gcc (an empty PATH)
        "compiled-without-gcc": (
            ["simulate", "--rhs", "batched-compiled", "--t-final", "0.1", "--out", out + "-gcc"],
            "rhs",
            {"PATH": str(no_programs)},
        ),
    }
    return cases


#: one holding, one violated and one inconclusive case per command; None where the command cannot produce it
#: from the command line (check-algebra and audit check the paper, whose algebra has a sign error;
#: check-jacobians has no option that makes its derivatives non-finite)
HAND_GAINS = [
    "verify-gains",
    *("--N 1 --n 1 --alpha1 1 --alpha2 1 --k1 40 --k2 10 --k3 0.2 --k4 0.4 --gamma 0.5".split()),
    *("--eps1 4 --eps2 0.5 --eps3 4 --eps-bar1 1 --eps-bar2 2 --theta-bar 1 --eps4 1 --lambda4 0.05".split()),
    *("--rho 0.01,0.001".split()),
]
TABLE: dict[str, dict[str, list[str] | None]] = {
    "jacobian": {
        "holds": ["jacobian"],
        "violated": "jacobian --arch gat --graph ring --N 4 --hidden 3,3 --variant printed".split(),
        "inconclusive": "jacobian --hidden none --theta-std 1e300 --kappa-scale 1e300".split(),
    },
    "verify-gains": {
        "holds": HAND_GAINS,
        "violated": ["verify-gains"],
        "inconclusive": "verify-gains --k1 2e6 --k2 20".split(),  # printed inconclusive and exited 0 before
    },
    "check-algebra": {"holds": None, "violated": "check-algebra --samples 40".split(), "inconclusive": None},
    "eig-bounds": {
        "holds": "eig-bounds --n-max 4 --no-proof-steps".split(),
        "violated": "eig-bounds --n-max 4".split(),  # the proof steps; exited 0 before
        "inconclusive": "eig-bounds --search --n 6 --budget 100".split(),
    },
    "check-jacobians": {
        "holds": "check-jacobians --graphs 3".split(),
        "violated": "check-jacobians --arch gat --graphs 3".split(),
        "inconclusive": None,
    },
    "remainder": {
        "holds": "remainder --N 1 --quick --upper".split(),  # sampled growth alone can only be inconclusive
        "violated": "remainder --quick".split(),
        "inconclusive": "remainder --N 1 --quick --theta-bar 1e150".split(),
    },
    "audit": {"holds": None, "violated": ["audit", "--only", "gains,claims"], "inconclusive": None},
}

VERDICT_LINE = re.compile(r"(?:overall verdict: |-> )(holds|violated|inconclusive)\b")


def _run(argv: list[str], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "LBGNN_PROGRESS": "0", **env}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "lbgnn_sym.cli", *argv],
        capture_output=True,
        text=True,
        env=full_env,
        cwd=cwd,
        timeout=300,
    )
    done.seconds = time.perf_counter() - start  # type: ignore[attr-defined]
    return done


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("bad_input")
    jobs: dict[str, tuple[list[str], dict]] = {}
    for key, (argv, _name, env) in _bad_cases(tmp).items():
        jobs[f"bad:{key}"] = (argv, env)
    for cmd, row in TABLE.items():
        for verdict, argv in row.items():
            if argv is not None:
                if cmd == "audit":
                    argv = [*argv, "--out", str(tmp / f"audit-{verdict}")]
                jobs[f"table:{cmd}:{verdict}"] = (argv, {})
    with ThreadPoolExecutor(max_workers=max(2, min(6, os.cpu_count() or 2))) as pool:
        futures = {key: pool.submit(_run, argv, env, tmp) for key, (argv, env) in jobs.items()}
        results = {key: f.result() for key, f in futures.items()}
    return {"tmp": tmp, "results": results}


def _bad_ids() -> list[str]:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return list(_bad_cases(Path(d)).keys())


@pytest.mark.parametrize("key", _bad_ids())
def test_bad_input_exits_2_naming_the_argument(runs, key):
    argv, name, _env = _bad_cases(runs["tmp"])[key]
    p = runs["results"][f"bad:{key}"]
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == 2, (argv, p.returncode, p.stdout[-500:], p.stderr[-500:])
    assert f"error: {name}:" in p.stderr, p.stderr
    assert p.stdout == "", "bad input prints no report"


def test_refusals_create_nothing(runs):
    """No refused command line created its output folder (or any part of a deep one)."""
    assert not (runs["tmp"] / "refused").exists()
    assert not (runs["tmp"] / "deep").exists()


def test_refusals_come_within_seconds(runs):
    """Sizes are refused from the arguments, before any work: each refusal takes the interpreter's start-up."""
    slow = {k: round(p.seconds, 1) for k, p in runs["results"].items() if k.startswith("bad:") and p.seconds > 60}
    assert not slow, slow


def test_memory_refusals_state_the_estimate(runs):
    for key in ("info-N-huge", "jacobian-hidden-huge", "eig-trees-200", "remainder-hidden-huge"):
        err = runs["results"][f"bad:{key}"].stderr
        assert "needs an estimated" in err and "available" in err, (key, err)
    assert "A000055" in runs["results"]["bad:eig-trees-200"].stderr


@pytest.mark.parametrize(
    "cmd,verdict", [(c, v) for c, row in TABLE.items() for v, argv in row.items() if argv is not None]
)
def test_exit_status_table(runs, cmd, verdict):
    p = runs["results"][f"table:{cmd}:{verdict}"]
    assert "Traceback" not in p.stderr, p.stderr
    last = p.stdout.rstrip().splitlines()[-1] if p.stdout.strip() else ""
    m = VERDICT_LINE.search(last)
    assert m, f"{cmd}: no overall verdict on the last line: {last!r} (stderr {p.stderr[-300:]!r})"
    printed = m.group(1)
    assert printed == verdict, (cmd, verdict, last)
    assert p.returncode == (0 if printed == "holds" else 1), (cmd, printed, p.returncode)


def test_table_has_every_verification_command():
    from verification.commands import COMMANDS

    assert {c.name for c in COMMANDS} | {"jacobian"} == set(TABLE)
