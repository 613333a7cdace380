"""Checks of the paper's lemmas and gain conditions; each returns a :class:`lbgnn_sym.Check`."""
