"""PARDISO reproducibility: what the reproducible mode (``iparm[33]``) costs, and that it works.

On the real Stokes matrix (SolCx at viscosity contrast 1e6, point sampling, assembled and
equilibrated as :class:`fdmm.stokes.StokesSolver` factorises it), at 101, 201 and 401 nodes a
side, this times two PARDISO settings, interleaved so that both see the same machine load:

* ``dynamic``: ``reproducible=False`` (``iparm[33] = 0``, MKL's default parallel METIS
  ordering ``iparm[1] = 3``), the setting before the reproducible mode became the default;
* ``reproducible``: ``reproducible=True``, fdmm's default (``iparm[33]`` = the MKL thread
  count, METIS ordering ``iparm[1] = 2``).

For each it prints the best time of analysis + factorisation + solve (``factorize`` +
``solve``, a time step after a checkpoint) and of factorisation + solve with the analysis
reused (``refactorize`` + ``solve``, every other time step), the ratios reproducible /
dynamic, and how many different solutions (bit patterns) the repeats gave: 1 means
reproducible. Every number comes from this one run. Target: the reproducible mode costs
less than 20 % (ratio < 1.2) on both times at every size.

Run with the thread count to measure, e.g.
``MKL_NUM_THREADS=2 OMP_NUM_THREADS=2 python benchmarks/pardiso_determinism.py
[--sizes 101 201 401] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import time

import numpy as np

from fdmm.linalg.mkl_binding import load_mkl, mkl_max_threads
from fdmm.linalg.pardiso import PardisoSolver
from fdmm.stokes import StokesAssembler
from fdmm.verification.cases import get as get_case
from fdmm.verification.fd import grid_materials

SETTINGS = {"dynamic": {"reproducible": False}, "reproducible": {"reproducible": True}}
TARGET = 1.2


def stokes_matrix(n: int) -> tuple:
    """The equilibrated SolCx Stokes matrix and right-hand side at ``n`` nodes a side."""
    case = get_case("solcx")
    grid = case.grid(n)
    m = grid_materials(case, grid, "point")
    system = StokesAssembler(grid).assemble(m["eta_s"], m["eta_n"], m["rho_vx"], m["rho_vy"])
    A, sc = system.equilibrated()
    return A, sc * system.rhs


def digest(x: np.ndarray) -> str:
    """A short hash of the bits of ``x``."""
    return hashlib.sha1(np.ascontiguousarray(x).tobytes()).hexdigest()[:12]


def measure(A, b, repeat: int) -> dict:
    """Per setting: best full and refactorisation times, and the set of solution digests."""
    out = {k: {"full": [], "refac": [], "digests": set()} for k in SETTINGS}
    for _ in range(repeat):
        for name, kwargs in SETTINGS.items():  # interleaved: both settings see the same load
            with PardisoSolver(symmetric=True, **kwargs) as s:
                t = time.perf_counter()
                s.factorize(A)
                x = s.solve(b)
                out[name]["full"].append(time.perf_counter() - t)
                out[name]["digests"].add(digest(x))
                t = time.perf_counter()
                s.refactorize(A)
                x = s.solve(b)
                out[name]["refac"].append(time.perf_counter() - t)
                out[name]["digests"].add(digest(x))
                out[name]["cnr_threads"] = s.cnr_threads
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[101, 201, 401])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    lib, reason = load_mkl()
    if reason is not None:
        raise SystemExit(f"PARDISO is not available: {reason}")
    print(f"MKL threads: {mkl_max_threads(lib)} (MKL_NUM_THREADS={os.environ.get('MKL_NUM_THREADS', 'unset')}), "
          f"load average before: {os.getloadavg()[0]:.1f}; best of {args.repeat}, seconds")
    print(f"{'nodes':>6} {'unknowns':>9} {'setting':>13} {'iparm33':>8} {'factor+solve':>13} "
          f"{'refactor+solve':>15} {'solutions':>10}")
    ratios = {}
    for n in args.sizes:
        A, b = stokes_matrix(n)
        res = measure(A, b, args.repeat)
        for name, r in res.items():
            print(f"{n:>6} {A.shape[0]:>9} {name:>13} {r['cnr_threads']:>8} {min(r['full']):>13.3f} "
                  f"{min(r['refac']):>15.3f} {len(r['digests']):>10}")
        ratios[n] = tuple(min(res["reproducible"][k]) / min(res["dynamic"][k]) for k in ("full", "refac"))
        print(f"{n:>6} {'':>9} {'ratio':>13} {'':>8} {ratios[n][0]:>13.2f} {ratios[n][1]:>15.2f}")
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    worst = max(max(r) for r in ratios.values())
    print(f"target: reproducible / dynamic < {TARGET} at every size: worst {worst:.2f} -> "
          f"{'PASS' if worst < TARGET else 'FAIL'}")


if __name__ == "__main__":
    main()
