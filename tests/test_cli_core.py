"""The lbgnn dispatcher and the core subcommands."""

import json
import re
import subprocess
import sys
from pathlib import Path

from lbgnn_sym.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_info_json(capsys):
    assert main(["info", "--arch", "gat", "--graph", "path", "--N", "6", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["network"]["n_params"] == 939
    assert data["network"]["p_attention"] == 96
    assert [b["name"] for b in data["network"]["blocks"]] == ["W^(0)", "W^(1)", "W^(2)", "a^(0)", "a^(1)"]


def test_info_text(capsys):
    assert main(["info", "--arch", "gnn", "--d-in", "36"]) == 0
    assert "p per node = 1563" in capsys.readouterr().out


def test_bad_input_exits_2(capsys):
    assert main(["info", "--graph", "nonexistent-file.txt"]) == 2
    assert "graph" in capsys.readouterr().err


def test_console_script_installed():
    out = subprocess.run(
        [sys.executable, "-m", "lbgnn_sym.cli", "--help"], capture_output=True, text=True, check=True
    ).stdout
    assert "info" in out and "jacobian" in out


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"pip install '\.\[test\]' && (.+)", readme)
    assert block, "README must show the test command"
    ci = (ROOT / ".ci" / "run").read_text()
    assert block.group(1).strip() in ci.splitlines()


def test_jacobian_command_printed_gat_is_flagged(capsys):
    # the corrected closed form agrees with AD; Table II as printed (the default) does not (lbgnn_sym.closed_form)
    corrected = ["--variant", "corrected"]
    assert (
        main(["jacobian", "--arch", "gat", "--graph", "ring", "--N", "4", "--hidden", "3,3", *corrected, "--json"]) == 0
    )
    good = json.loads(capsys.readouterr().out)
    assert good["verdict"] == "holds" and good["max_rel_error_paper"] < 1e-10
    assert (
        main(
            [
                "jacobian",
                "--arch",
                "gat",
                "--graph",
                "ring",
                "--N",
                "4",
                "--hidden",
                "3,3",
                "--variant",
                "printed",
                "--json",
            ]
        )
        == 1
    )
    bad = json.loads(capsys.readouterr().out)
    assert bad["verdict"] == "violated" and bad["max_rel_error_paper"] > 0.1
