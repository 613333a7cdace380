"""Closed-loop simulation of the paper's target-tracking study (Sections IV and VI)."""
