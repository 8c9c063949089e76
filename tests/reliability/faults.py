"""Faults a run must survive or report: a second run in its folder, signals, a full disk."""

from reliability import Case, run_args

CASES = []
