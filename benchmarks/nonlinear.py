"""Cost of a nonlinear (Picard) iteration against one linear Stokes solve; Newton against Picard.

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

Second part (``--skip-notch`` leaves it out): the built-in ``spiegelman-2016`` model at its
default 121 x 37 nodes and the three boundary velocities of Spiegelman, May & Wilson (2016), first
step, iterated by Picard (at most ``--picard-solves``) and by Newton (``nonlinear.method =
"newton"``, at most ``--newton-steps``), both to a relative nonlinear residual of ``1e-8``. Each
Stokes solve's start is timed (one solve per Picard iteration, one factorisation per Newton step:
its preconditioner; a residual is known when the next solve starts), so the table gives, per method, the solves, Newton's GMRES products, the final
residual, the time to ``1e-4``, the total time, and Newton's time to the residual Picard ended at
relative to Picard's total (the ratio Newton needs to beat: below 1).

Run: ``python benchmarks/nonlinear.py [--nodes 201] [--per-cell 25] [--iterations 6] [--skip-notch]``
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


NOTCH_VELOCITIES = (2.5, 5.0, 12.5)  # mm/yr, Spiegelman et al. (2016)


def notch_run(method: str, u0: float, max_iterations: int) -> dict:
    """The first step of ``spiegelman-2016`` at ``U0 = u0`` mm/yr by ``method`` to ``rtol = 1e-8``: its
    residual history, the time at which each residual was reached, the GMRES products and the total time."""
    model = Model(load_model("spiegelman-2016", [
        f"constants.U0={u0}", f"nonlinear.method={method}", "nonlinear.rtol=1e-8",
        f"nonlinear.max_iterations={max_iterations}", "nonlinear.on_failure=continue"]))
    stamps, solve = [], model.solve_stokes

    def timed(*args, **kwargs):
        stamps.append(time.perf_counter())  # the residuals before this solve are known
        return solve(*args, **kwargs)

    model.solve_stokes = timed
    t0 = time.perf_counter()
    result = model.advance()
    total = time.perf_counter() - t0
    nl = result.nonlinear
    # residuals[k] is known when the solve k + 2 starts (solve 1 is the step's viscous one), the last at the end.
    at = [s - t0 for s in stamps[1:]][: len(nl.residuals) - 1] + [total]
    return {"residuals": list(nl.residuals), "times": at, "total": total, "inner": sum(nl.inner),
            "converged": nl.converged}


def time_to(run: dict, tol: float) -> float | None:
    """Seconds from the start of the step to the first residual at or below ``tol`` (None: never)."""
    return next((t for r, t in zip(run["residuals"], run["times"]) if r <= tol), None)


def notch_table(picard_solves: int, newton_steps: int) -> None:
    notch_run("picard", 5.0, 2)  # warm-up: compilation, the solver's analysis
    print("spiegelman-2016, 121 x 37 nodes, first step, to a relative nonlinear residual of 1e-8")
    print("  U0 mm/yr | method | solves | GMRES products | final residual | to 1e-4 s | total s")
    for u0 in NOTCH_VELOCITIES:
        runs = {m: notch_run(m, u0, n) for m, n in (("picard", picard_solves), ("newton", newton_steps))}
        for m, run in runs.items():
            t4 = time_to(run, 1e-4)
            print(f"  {u0:8g} | {m:6s} | {len(run['residuals']):6d} | {run['inner']:14d} | "
                  f"{run['residuals'][-1]:14.2e} | {'-' if t4 is None else f'{t4:.1f}':>9s} | {run['total']:.1f}"
                  f"{'' if run['converged'] else ' (not converged)'}")
        reached = time_to(runs["newton"], runs["picard"]["residuals"][-1])
        if reached is not None:
            print(f"  {u0:8g} | Newton to Picard's final {runs['picard']['residuals'][-1]:.2e}: {reached:.1f} s, "
                  f"{reached / runs['picard']['total']:.2f} of Picard's time")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=201)
    ap.add_argument("--per-cell", type=int, default=25)
    ap.add_argument("--iterations", type=int, default=6, help="Stokes solves of the timed step")
    ap.add_argument("--repeats", type=int, default=3, help="linear solves timed for the reference")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--skip-notch", action="store_true", help="leave out the Newton-vs-Picard table")
    ap.add_argument("--picard-solves", type=int, default=100)
    ap.add_argument("--newton-steps", type=int, default=80)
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
    if not args.skip_notch:
        notch_table(args.picard_solves, args.newton_steps)


if __name__ == "__main__":
    main()
