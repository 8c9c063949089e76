"""Stokes assembly and solve timings: SolCx at viscosity contrast 1e6.

Prints, at 101, 201 and 401 nodes a side, the assembly time (including the symmetric
equilibration; first call, which builds the sparsity pattern, and a repeat, as in a time loop), the default backend's solve
time (analysis + factorisation + solve, and a refactorisation that reuses the
analysis) and their ratio, then the solve time of every installed backend on the same
matrix. Every number comes from this one run; the targets are checked on ratios.

Targets: assembly below 15% of the default solve at 201 and 401; the default backend
within 1.3x of the fastest installed one at 201; one SolVI solve from scratch at 201 within 1 s.

Run: ``python benchmarks/stokes.py [--sizes 101 201 401] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdmm import linalg
from fdmm.stokes import StokesAssembler
from fdmm.verification.cases import get as get_case
from fdmm.verification.fd import grid_materials


def best_of(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[101, 201, 401])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-slow-backends-above", type=int, default=401,
                    help="skip backends other than the default above this size")
    args = ap.parse_args()

    case = get_case("solcx")
    backends = linalg.available_backends()
    default = linalg.make_solver("auto", symmetric=True).name
    print(f"installed backends: {', '.join(backends)}; default: {default}")
    header = (f"{'nodes':>6} {'unknowns':>9} {'asm first':>10} {'asm again':>10} {'solve':>8} {'refactor':>9} "
              f"{'asm/solve':>10} {'asm/refac':>10} {'residual':>9}")
    print(header)
    results = {}
    for n in args.sizes:
        grid = case.grid(n)
        m = grid_materials(case, grid, "point")
        asm = StokesAssembler(grid)
        def assemble():
            # What StokesSolver factorises: the assembled system after its symmetric equilibration.
            system = asm.assemble(m["eta_s"], m["eta_n"], m["rho_vx"], m["rho_vy"])
            As, sc = system.equilibrated()
            return As, sc * system.rhs

        t = time.perf_counter()
        assemble()
        t_first = time.perf_counter() - t
        t_again, (A, b) = best_of(assemble, args.repeat)
        per_backend = {}
        for name in backends:
            if name != default and n > args.skip_slow_backends_above:
                continue
            solver = linalg.make_solver(name, symmetric=True)

            def full():
                solver.factorize(A)
                return solver.solve(b)

            def refac():
                solver.refactorize(A)
                return solver.solve(b)

            t_full, x = best_of(full, 1 if n >= 401 and name == "superlu" else args.repeat)
            t_refac, x = best_of(refac, 1 if n >= 401 and name == "superlu" else args.repeat)
            res = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))
            per_backend[name] = (t_full, t_refac, res)
            solver.close()
        t_full, t_refac, res = per_backend[default]
        results[n] = (t_first, t_again, per_backend)
        print(f"{n:>6} {A.shape[0]:>9} {t_first:>10.3f} {t_again:>10.3f} {t_full:>8.3f} {t_refac:>9.3f} "
              f"{t_first / t_full:>10.1%} {t_again / t_refac:>10.1%} {res:>9.1e}")
    print("\nper backend: analysis + factorisation + solve / refactorisation + solve (s), residual")
    for n, (_, _, per_backend) in results.items():
        cells = "  ".join(f"{k}: {v[0]:.3f} / {v[1]:.3f} ({v[2]:.0e})" for k, v in per_backend.items())
        print(f"{n:>6}  {cells}")
    print("\ntargets")
    for n in (201, 401):
        if n in results:
            t_first, t_again, pb = results[n]
            ratio = t_again / pb[default][0]
            print(f"  assembly / default solve at {n}: {ratio:.1%} (repeat assembly; first call {t_first / pb[default][0]:.1%})"
                  f" -> {'PASS' if ratio < 0.15 else 'FAIL'} (< 15%)")
    if 201 in results:
        pb = results[201][2]
        fastest = min(pb, key=lambda k: pb[k][0])
        ratio = pb[default][0] / pb[fastest][0]
        print(f"  default ({default}) / fastest ({fastest}) at 201: {ratio:.2f}x -> "
              f"{'PASS' if ratio <= 1.3 else 'FAIL'} (<= 1.3x)")
    t = solvi_from_scratch(201, args.repeat)
    print(f"  one SolVI solve from scratch at 201 (assembly, analysis, factorisation, solve, checks; "
          f"best of {args.repeat}): {t:.3f} s -> {'PASS' if t <= 1.0 else 'FAIL'} (<= 1 s)")


def solvi_from_scratch(n: int, repeat: int) -> float:
    """Best time of a fresh :class:`fdmm.stokes.StokesSolver` solving SolVI (harmonic sampling) at ``n`` nodes,
    as ``fdmm verify solvi`` does: the issue's comparison point with a C code's first solve."""
    from fdmm.stokes import StokesSolver
    from fdmm.verification.fd import velocity_bcs

    case = get_case("solvi")
    p = case.params()
    grid = case.grid(n, n)
    m = grid_materials(case, grid, "harmonic", **p)
    best = float("inf")
    for _ in range(max(repeat, 1)):
        t = time.perf_counter()
        StokesSolver(grid, velocity_bcs(case, **p)).solve(m["eta_s"], m["eta_n"], m["rho_vx"], m["rho_vy"],
                                                          case.gravity)
        best = min(best, time.perf_counter() - t)
    return best


if __name__ == "__main__":
    main()
