"""Thin command-line front ends of ``sims`` (parse, call the library, format)."""
