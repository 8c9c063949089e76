"""Cost of a nonlinear (Picard) iteration against one linear Stokes solve of the same grid.

The power-law channel of ``tests/test_nonlinear.py`` (dislocation creep, ``n = 3``; inflow and
outflow of the analytic profile) at ``--nodes`` x ``--nodes`` nodes with ``--per-cell`` markers per
cell (201 x 201 and 25: 1 M markers). One warm-up step (JIT compilation, the solver's analysis),
then one step with a fixed number of Picard iterations (``rtol`` unreachable, ``on_failure =
"continue"``): its ``t_solve`` divided by the number of Stokes solves is the time of one
iteration (the marker evaluation of the iterate, its interpolation to the grid, the assembly of
the system and its residual, the refactorisation and the solve). The reference is one linear
Stokes solve of the step's own fields with the analysis reused (assembly, refactorisation,
solve, refinement), the median of ``--repeats``. Prints the ratio and the target (at most 1.3x,
issue #13).

Run: ``python benchmarks/nonlinear.py [--nodes 201] [--per-cell 25] [--iterations 6]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tomllib
from pathlib import Path

from fdmm.config import load_model
from fdmm.stepping import Model

TARGET = 1.3


def channel_model(nodes: int, per_cell: int, iterations: int, backend: str) -> Model:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_nonlinear import channel  # the model file of the verification test

    text = channel(nodes, f"rtol = 1e-14\nmax_iterations = {iterations}\non_failure = \"continue\"")
    text = text.replace("per_cell = 16", f"per_cell = {per_cell}").replace('backend = "superlu"',
                                                                          f'backend = "{backend}"')
    return Model(load_model(tomllib.loads(text)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=201)
    ap.add_argument("--per-cell", type=int, default=25)
    ap.add_argument("--iterations", type=int, default=6, help="Stokes solves of the timed step")
    ap.add_argument("--repeats", type=int, default=3, help="linear solves timed for the reference")
    ap.add_argument("--backend", default="auto")
    args = ap.parse_args()
    import warnings

    from fdmm.nonlinear import NonlinearConvergenceWarning

    warnings.simplefilter("ignore", NonlinearConvergenceWarning)
    model = channel_model(args.nodes, args.per_cell, args.iterations, args.backend)
    model.advance()  # warm-up
    result = model.advance()
    solves = result.row["nonlinear_iterations"]
    per_iteration = result.row["t_solve"] / solves
    linear = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        model.solve_stokes(result.fields)
        linear.append(time.perf_counter() - t0)
    one = statistics.median(linear)
    ratio = per_iteration / one
    print(f"power-law channel, {args.nodes} x {args.nodes} nodes, {len(model.markers)} markers, "
          f"backend {model.stokes.linear.name}")
    print(f"  Picard step: {solves} Stokes solves in {result.row['t_solve']:.3f} s -> {per_iteration:.3f} s per iteration")
    print(f"  one linear Stokes solve (analysis reused, median of {args.repeats}): {one:.3f} s "
          f"(all: {', '.join(f'{t:.3f}' for t in linear)})")
    print(f"  iteration / linear solve: {ratio:.2f} -> {'PASS' if ratio <= TARGET else 'FAIL'} (<= {TARGET:g})")


if __name__ == "__main__":
    main()
