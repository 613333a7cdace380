"""A signal while ``lbgnn`` still imports its subcommands exits 130/143, not with the system's default action."""

from __future__ import annotations

import os
import signal
import time

import pytest

from lbgnn_sym import cli
from lbgnn_sym.interrupts import SIGNALS, Interrupted, install_early_handlers


@pytest.fixture
def saved_handlers():
    before = {s: signal.getsignal(s) for s in SIGNALS}
    yield
    for s, h in before.items():
        signal.signal(s, h)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_the_early_handlers_abort_with_the_signals_status(saved_handlers, signum, status):
    install_early_handlers()
    with pytest.raises(Interrupted) as info:
        os.kill(os.getpid(), signum)
        time.sleep(5)  # the handler raises before this ends
    assert info.value.exit_status == status


def test_the_console_script_installs_them_before_the_subcommands_load(saved_handlers, monkeypatch, capsys):
    def loading(**kwargs):  # a signal while main() discovers and imports the subcommands
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
        return 0

    monkeypatch.setattr(cli, "main", loading)
    with pytest.raises(SystemExit) as info:
        cli.run()
    assert info.value.code == 143
    assert "interrupted by SIGTERM" in capsys.readouterr().err


def test_the_console_script_module_loads_without_casadi():
    """``lbgnn`` reaches its early handlers before CasADi loads: the package's names are imported on first use."""
    import subprocess
    import sys

    code = (
        "import sys, lbgnn_sym.cli; light = 'casadi' not in sys.modules; "
        "from lbgnn_sym import GNN, Verdict; print(light, 'casadi' in sys.modules, GNN.__module__, Verdict.HOLDS)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "True", "lbgnn_sym.networks", "holds"]
