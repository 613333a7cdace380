"""Thin command-line front ends of ``verification`` (parse, call the library, format)."""
