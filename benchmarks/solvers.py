"""Stokes solvers side by side: every backend, 1 and 2 MPI ranks, SolCx (1e6) and the falling block (1e6).

For each case, size and solver this starts a fresh process (``mpiexec -n 2`` for two ranks) that
assembles the system (grid-defined materials: SolCx's jump at x = 0.5 sampled harmonically, the
falling block's 100 km block of 1e27 Pa s in a 1e21 Pa s mantle), then times one solve from
scratch (analysis + factorisation + solve, as :class:`fdmm.stokes.StokesSolver` does it, including
its refinement) and a second solve of the same system (the refactorisation of a time loop), and
reports the process's peak memory (summed over ranks), the relative residual and, for the iterative
solver, its FGMRES iterations. "solver MB" is the peak less the peak of the assembly alone (one
assembly and equilibration before the timed solves; on rank 0). Every time is also printed as a ratio to the fastest direct solve of
the same case and size in this run.

Targets (issue "Distributed solves on PETSc"): the iterative solver converges in at most 100
iterations at every size, its iteration count grows at most 1.5x per doubling of the resolution,
its time per unknown from 401 to 1601 stays within 2x, and at 801 it is faster and smaller than
every direct solver measured.

Run: ``python benchmarks/solvers.py [--sizes 201 401 801] [--iterative-sizes 201 401 801 1601]
[--cases solcx falling-block] [--ranks 1 2] [--direct-max 801] [--superlu-max 401]``
(needs ``fdmm[mpi]`` for the petsc backends; about 20 min with the defaults on two cores).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time

import numpy as np

HERE = os.path.abspath(__file__)


def falling_block_fields(grid):
    """Grid-defined viscosity and density of falling-block-1e27 (nodes, centres, vx and vy points)."""
    def inside(X, Y):
        return (np.abs(X - 250e3) <= 50e3) & (np.abs(Y - 400e3) <= 50e3)

    def eta(location):
        X, Y = grid.coords(location)
        return np.where(inside(X, Y), 1e27, 1e21)

    def rho(location):
        X, Y = grid.coords(location)
        return np.where(inside(X, Y), 3300.0, 3200.0)

    return {"eta_s": eta("nodes"), "eta_n": eta("centres"), "rho_vx": rho("vx"), "rho_vy": rho("vy"),
            "gravity": (0.0, -9.81)}


def build(case: str, n: int):
    from fdmm.grid import Grid

    if case == "solcx":
        from fdmm.verification.cases import get as get_case
        from fdmm.verification.fd import grid_materials

        c = get_case("solcx")
        grid = c.grid(n)
        # 2 subsamples a side give the 8-subsample harmonic means to 3e-15 (odd n: the jump at x = 0.5 lies on
        # a node line, so only node control volumes are cut, in halves) at 1/16 of the memory
        m = grid_materials(c, grid, "harmonic", subsamples=2)
        return grid, {"eta_s": m["eta_s"], "eta_n": m["eta_n"], "rho_vx": m["rho_vx"], "rho_vy": m["rho_vy"],
                      "gravity": (0.0, -1.0)}
    grid = Grid(n, n, 0.0, 500e3, 0.0, 500e3)
    return grid, falling_block_fields(grid)


def worker(case: str, n: int, backend: str, out: str) -> int:
    """One measurement (in its own process, rank 0 of an MPI run or serial)."""
    from fdmm import parallel
    from fdmm.linalg import petsc_ranks
    from fdmm.stokes import StokesSolver

    def main() -> int:
        grid, f = build(case, n)
        solver = StokesSolver(grid, backend=backend)
        args = (f["eta_s"], f["eta_n"], f["rho_vx"], f["rho_vy"], f["gravity"])
        system = solver.assembler.assemble(*args)  # the assembly's own peak, to tell the solver's apart
        system.equilibrated()
        del system
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        t0 = time.perf_counter()
        sol = solver.solve(*args)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol2 = solver.solve(*args)
        again = time.perf_counter() - t0
        result = {"case": case, "n": n, "backend": backend, "ranks": parallel.size(), "unknowns": sol.info["unknowns"],
                  "first_s": first, "again_s": again, "residual": sol.residual, "iterations": sol.info.get("iterations"),
                  "refinements": sol.info.get("refinements"), "vrms": sol.vrms(), "vrms_again": sol2.vrms(),
                  "assembly_rss_mb": base / 1024.0,
                  "factor_s": solver.linear.timings.get("factor"), "solve_s": solver.linear.timings.get("solve")}
        with open(out, "w") as fh:
            json.dump(result, fh)
        return 0

    status = parallel.run(main, prepare=petsc_ranks.initialise)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    with open(f"{out}.rank{parallel.rank()}", "w") as fh:
        fh.write(f"{peak}\n")
    return status


def measure(case: str, n: int, backend: str, ranks: int, folder: str, timeout: float) -> dict | None:
    out = os.path.join(folder, f"{case}-{n}-{backend}-{ranks}.json")
    cmd = [sys.executable, HERE, "--worker", case, str(n), backend, out]
    if ranks > 1:
        mpiexec = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or "mpiexec"
        cmd = [mpiexec, "-n", str(ranks), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1") if ranks > 1 else dict(os.environ)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"case": case, "n": n, "backend": backend, "ranks": ranks, "failed": f"over {timeout:.0f} s"}
    if proc.returncode != 0 or not os.path.exists(out):
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        return {"case": case, "n": n, "backend": backend, "ranks": ranks, "failed": tail[0][:160]}
    with open(out) as fh:
        result = json.load(fh)
    peaks = []
    for r in range(ranks):
        with open(f"{out}.rank{r}") as fh:
            peaks.append(float(fh.read()))
    result["peak_mb"] = sum(peaks)
    return result


def table(results: list[dict]) -> None:
    print(f"{'case':<14}{'nodes':>6}{'unknowns':>10} {'solver':<17}{'ranks':>5}{'first s':>9}{'again s':>9}"
          f"{'peak MB':>9}{'solver MB':>10}{'residual':>10}{'its':>5}{'first/best':>11}{'again/best':>11}"
          f"{'mem/best':>9}")
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["case"], r["n"]), []).append(r)
    for (case, n), rows in groups.items():
        direct = [r for r in rows if "failed" not in r and r["backend"] != "petsc-iterative"]
        best_first = min((r["first_s"] for r in direct), default=None)
        best_again = min((r["again_s"] for r in direct), default=None)
        best_mem = min((r["peak_mb"] for r in direct), default=None)
        for r in rows:
            if "failed" in r:
                print(f"{case:<14}{n:>6}{'':>10} {r['backend']:<17}{r['ranks']:>5}  failed: {r['failed']}")
                continue
            def ratio(v, best):
                return f"{v / best:>11.2f}" if best else f"{'-':>11}"
            its = r["iterations"] if r["iterations"] is not None else "-"
            print(f"{case:<14}{n:>6}{r['unknowns']:>10} {r['backend']:<17}{r['ranks']:>5}{r['first_s']:>9.2f}"
                  f"{r['again_s']:>9.2f}{r['peak_mb']:>9.0f}{r['peak_mb'] - r['assembly_rss_mb']:>10.0f}"
                  f"{r['residual']:>10.1e}{its:>5}"
                  f"{ratio(r['first_s'], best_first)}{ratio(r['again_s'], best_again)}"
                  f"{(r['peak_mb'] / best_mem if best_mem else float('nan')):>9.2f}")


def targets(results: list[dict]) -> None:
    it = [r for r in results if r["backend"] == "petsc-iterative" and r["ranks"] == 1]
    for case in sorted({r["case"] for r in it}):
        rows = sorted((r for r in it if r["case"] == case and "failed" not in r), key=lambda r: r["n"])
        if not rows:
            continue
        its = [r["iterations"] for r in rows]
        growth = [b / a for a, b in zip(its, its[1:])]
        per = {r["n"]: r["first_s"] / r["unknowns"] * 1e6 for r in rows}
        print(f"{case}: iterations {its} at {[r['n'] for r in rows]} nodes (max {max(its)}, target <= 100); "
              f"growth per doubling {[f'{g:.2f}' for g in growth]} (target <= 1.5); "
              f"microseconds per unknown {', '.join(f'{n}: {v:.1f}' for n, v in per.items())}"
              + (f"; 1601/401 = {per[1601] / per[401]:.2f} (target <= 2)" if 1601 in per and 401 in per else ""))
        at801 = [r for r in results if r["case"] == case and r["n"] == 801 and "failed" not in r]
        itr = [r for r in at801 if r["backend"] == "petsc-iterative" and r["ranks"] == 1]
        direct = [r for r in at801 if r["backend"] != "petsc-iterative"]
        if itr and direct:
            fastest = min(direct, key=lambda r: r["first_s"])
            smallest = min(direct, key=lambda r: r["peak_mb"])
            print(f"  at 801: iterative {itr[0]['first_s']:.1f} s, {itr[0]['peak_mb']:.0f} MB; fastest direct "
                  f"{fastest['backend']} x{fastest['ranks']} {fastest['first_s']:.1f} s (ratio "
                  f"{itr[0]['first_s'] / fastest['first_s']:.2f}); smallest direct {smallest['backend']} "
                  f"{smallest['peak_mb']:.0f} MB (ratio {itr[0]['peak_mb'] / smallest['peak_mb']:.2f})")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        sys.exit(worker(sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[201, 401, 801])
    ap.add_argument("--iterative-sizes", type=int, nargs="+", default=[201, 401, 801, 1601])
    ap.add_argument("--iterative-max", nargs="+", default=["falling-block=401"],
                    help="CASE=N: largest size for the iterative solver on CASE (it does not converge on the "
                         "falling block beyond 201 nodes within its iteration limit: docs/scaling.md)")
    ap.add_argument("--cases", nargs="+", default=["solcx", "falling-block"])
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--backends", nargs="+", default=["pardiso", "petsc", "superlu", "petsc-iterative"])
    ap.add_argument("--superlu-max", type=int, default=401, help="largest size for SuperLU (serial, slow)")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds per measurement")
    ap.add_argument("--folder", default="solver-benchmark", help="where the per-run JSON files go")
    ap.add_argument("--json", help="write all results to this file")
    args = ap.parse_args()
    from fdmm import linalg

    installed = set(linalg.available_backends()) | ({"petsc-iterative"} if "petsc" in linalg.available_backends() else set())
    iterative_max = {k: int(v) for k, v in (item.split("=", 1) for item in args.iterative_max)}
    os.makedirs(args.folder, exist_ok=True)
    results = []
    for case in args.cases:
        for n in sorted(set(args.sizes) | set(args.iterative_sizes)):
            for backend in args.backends:
                if backend not in installed:
                    continue
                sizes = args.iterative_sizes if backend == "petsc-iterative" else args.sizes
                if n not in sizes or (backend == "superlu" and n > args.superlu_max):
                    continue
                if backend == "petsc-iterative" and n > iterative_max.get(case, n):
                    continue
                for ranks in args.ranks:
                    if ranks > 1 and not backend.startswith("petsc"):
                        continue
                    r = measure(case, n, backend, ranks, args.folder, args.timeout)
                    results.append(r)
                    print(json.dumps(r), flush=True, file=sys.stderr)
    table(results)
    targets(results)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
