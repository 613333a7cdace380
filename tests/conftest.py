"""Shared fixtures (helpers to import live in ``tests/helpers.py``)."""

import pytest

from lbgnn_sym.graph import named_graph


@pytest.fixture(scope="session", autouse=True)
def compile_cache(tmp_path_factory):
    """``$LBGNN_CACHE_DIR`` for the whole session: compiled libraries (``rhs="auto"`` builds them for long runs)
    go to a fresh directory, not the user's cache, and are shared by the tests and their subprocesses."""
    with pytest.MonkeyPatch.context() as mp:
        path = tmp_path_factory.mktemp("lbgnn-cache")
        mp.setenv("LBGNN_CACHE_DIR", str(path))
        yield path


@pytest.fixture
def path6():
    return named_graph("path", 6)
