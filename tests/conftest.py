"""Shared fixtures (helpers to import live in ``tests/helpers.py``)."""

import pytest

from lbgnn_sym.graph import named_graph


@pytest.fixture
def path6():
    return named_graph("path", 6)
