"""Compare the data of two ``fdmm report`` runs: every number, to a relative tolerance.

Usage::

    python benchmarks/compare_report_data.py OLD_REPORT_DIR NEW_REPORT_DIR [--rtol 1e-10]

Reads ``data/*.csv`` and ``data/report.json`` of both folders. Rows of a CSV are matched by
their position and must agree in every text column; numbers must agree to ``rtol`` relative
to the larger magnitude. Timings (columns and keys ending in ``_s``, starting with ``t_``,
``timings``, ``wall``) and run metadata (``meta``, ``started``) are skipped. Solver residuals
(names containing ``residual``) are round-off of a direct solve, not results: they change
from run to run (multi-threaded factorisation) by several per cent at the 1e-13 level, so
they only have to stay below ``--residual-atol`` in both runs. Prints the largest relative
difference and the number of values compared; exits 1 on a mismatch.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

_SKIP_KEYS = {"meta", "timings", "started", "traceback", "wall"}


def _is_timing(name: str) -> bool:
    return name in _SKIP_KEYS or name.endswith("_s") or name.startswith("t_")


def _number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


class Comparison:
    """Running tally of compared values, the largest relative difference and the mismatches."""

    def __init__(self, rtol: float, residual_atol: float = 1e-10):
        self.rtol, self.residual_atol = rtol, residual_atol
        self.count, self.worst, self.where, self.problems = 0, 0.0, "", []
        self.residuals = 0

    def value(self, a, b, where: str) -> None:
        """Compare two leaves (numbers within ``rtol``, anything else equal)."""
        x, y = _number(a), _number(b)
        if isinstance(a, bool) or isinstance(b, bool) or x is None or y is None:
            if a != b:
                self.problems.append(f"{where}: {a!r} != {b!r}")
            return
        if "residual" in where.rsplit(".", 1)[-1].rsplit(":", 1)[-1]:
            self.residuals += 1
            if not (abs(x) <= self.residual_atol and abs(y) <= self.residual_atol):
                self.problems.append(f"{where}: residual {a!r} vs {b!r} above {self.residual_atol:g}")
            return
        self.count += 1
        if math.isnan(x) and math.isnan(y):
            return
        scale = max(abs(x), abs(y))
        rel = 0.0 if x == y else abs(x - y) / scale
        if rel > self.worst:
            self.worst, self.where = rel, where
        if not rel <= self.rtol:
            self.problems.append(f"{where}: {a!r} vs {b!r} (relative difference {rel:.3g})")

    def tree(self, a, b, where: str) -> None:
        """Compare two JSON trees, skipping timings and metadata."""
        if isinstance(a, dict) and isinstance(b, dict):
            if set(a) != set(b):
                self.problems.append(f"{where}: keys differ: {sorted(set(a) ^ set(b))}")
            for k in sorted(set(a) & set(b)):
                if not _is_timing(k):
                    self.tree(a[k], b[k], f"{where}.{k}")
        elif isinstance(a, list) and isinstance(b, list):
            if len(a) != len(b):
                self.problems.append(f"{where}: {len(a)} vs {len(b)} entries")
            for i, (u, v) in enumerate(zip(a, b)):
                self.tree(u, v, f"{where}[{i}]")
        else:
            self.value(a, b, where)

    def csv(self, a: Path, b: Path) -> None:
        """Compare two CSV files row by row."""
        with open(a, newline="") as fa, open(b, newline="") as fb:
            ra, rb = list(csv.reader(fa)), list(csv.reader(fb))
        if ra[0] != rb[0]:
            self.problems.append(f"{a.name}: headers differ")
            return
        if len(ra) != len(rb):
            self.problems.append(f"{a.name}: {len(ra) - 1} vs {len(rb) - 1} rows")
        for i, (u, v) in enumerate(zip(ra[1:], rb[1:]), start=2):
            for col, x, y in zip(ra[0], u, v):
                if not _is_timing(col):
                    self.value(x, y, f"{a.name}:{i}:{col}")


def compare(old: Path, new: Path, rtol: float = 1e-10, residual_atol: float = 1e-10) -> Comparison:
    """Compare the ``data`` folders of two reports.

    Parameters
    ----------
    old, new : pathlib.Path
        Report folders (each with ``data/``).
    rtol : float
        Relative tolerance.
    residual_atol : float
        Bound on the solver residuals of both runs.

    Returns
    -------
    Comparison
    """
    c = Comparison(rtol, residual_atol)
    names = sorted(p.name for p in (old / "data").glob("*.csv"))
    missing = set(names) ^ {p.name for p in (new / "data").glob("*.csv")}
    if missing:
        c.problems.append(f"CSV files in one report only: {sorted(missing)}")
    for name in names:
        if (new / "data" / name).exists():
            c.csv(old / "data" / name, new / "data" / name)
    load = lambda d: json.loads((d / "data" / "report.json").read_text(encoding="utf-8"))  # noqa: E731
    c.tree(load(old), load(new), "report.json")
    return c


def main(argv=None) -> int:
    """Command-line entry point; returns 0 when the reports agree."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--residual-atol", type=float, default=1e-10)
    args = ap.parse_args(argv)
    c = compare(args.old, args.new, args.rtol, args.residual_atol)
    print(f"{c.count} numbers compared; largest relative difference {c.worst:.3g}"
          f"{f' at {c.where}' if c.where else ''}; {c.residuals} solver residuals checked "
          f"(bound {c.residual_atol:g})")
    for p in c.problems[:40]:
        print(f"  MISMATCH {p}")
    if len(c.problems) > 40:
        print(f"  ... and {len(c.problems) - 40} more")
    return 1 if c.problems else 0


if __name__ == "__main__":
    sys.exit(main())
