"""The largest viscosity contrast each backend solves to tolerance: the falling block's first Stokes solve.

For every backend, grid size and block-to-mantle viscosity contrast (mantle 1e21 Pa s), prints:

- ``estimate``: the Stokes solver's estimate of its velocities' relative error (``max|dv|/max|v|``
  of a refinement correction; "-" when the residual was at rounding level and none was needed);
- ``error``: the relative error of those velocities (max norm) against a reference solution:
  the same system refined with residuals in extended precision (``numpy.longdouble``) from the
  SuperLU factorisation, with the reference's own accuracy in brackets; "-" where that refinement
  does not converge (the system is beyond double precision there: no reference exists);
- ``ok``: whether the solve met the default tolerance (``solver.tolerance = 1e-5``), or why not:
  the estimate missed it, the backend's own checks refused the factorisation, or the model refused
  the viscosity span before solving (beyond 1/eps).

Run: ``python benchmarks/viscosity_contrast.py [--sizes 51 101 201] [--contrasts 1e6 1e9 ...]``
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from fdmm import linalg
from fdmm.config import load_model
from fdmm.materials import ViscosityRangeError
from fdmm.stepping import Model
from fdmm.stokes import StokesSolveError, StokesSolver


def reference(system) -> tuple[np.ndarray | None, float]:
    """The system's solution by extended-precision refinement and its accuracy, or ``(None, accuracy)``.

    Ten refinement steps with ``numpy.longdouble`` residuals from the SuperLU factorisation; the
    corrections shrink to a noise level (1e-14 at a 1e6 contrast, 1e-11 at 1e8, 1e-9 at 1e10, at
    51 x 51 nodes), which is the reference's own accuracy: the largest of the last three. Above
    1e-3 there is no reference.
    """
    A, b = system.matrix, system.rhs
    As, sc = system.equilibrated()
    lin = linalg.make_solver("superlu", symmetric=True, max_residual=None)
    lin.factorize(As)
    x = (sc * lin.solve(sc * b)).astype(np.longdouble)
    Al, vel = A.astype(np.longdouble), system.velocity_mask
    changes = []
    for _ in range(10):
        dx = sc * lin.apply_inverse(sc * (b - Al @ x).astype(np.float64))
        x += dx
        changes.append(float(np.abs(dx[vel]).max() / np.abs(x[vel].astype(float)).max()))
    accuracy = max(changes[-3:])
    return (x.astype(np.float64) if accuracy < 1e-3 else None), accuracy


def one(nodes: int, contrast: float, backends: list[str]) -> list[str]:
    cfg = load_model("falling-block", overrides=[f"domain.nx={nodes}", f"domain.ny={nodes}", "markers.per_cell=9",
                                                 f"materials.block.viscosity={1e21 * contrast}"])
    m = Model(cfg)
    try:
        props = m.marker_properties()
    except ViscosityRangeError:  # beyond 1/eps the model refuses before any solve
        return [f"| {backend} | {nodes} | {contrast:.0e} | - | - | no (span refused) |" for backend in backends]
    f = m.grid_fields(props)
    args = (f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, cfg.physics.gravity)
    system = m.stokes.assembler.assemble(*args)
    ref, accuracy = reference(system)
    lines = []
    for backend in backends:
        solver = StokesSolver(m.grid, cfg.velocity_bcs(0.0), backend=backend)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sol = solver.solve(*args)
                ok, est = "yes", sol.info["error_estimate"]
                v = np.concatenate([sol.vx.ravel(), sol.vy.ravel()])
            except StokesSolveError as exc:
                why = "missed" if exc.estimate is not None else "backend refused"
                ok, est, v = f"no ({why})", exc.estimate, None
        err = "-"
        if ref is not None and v is not None:
            rvx, rvy, _ = system.unpack(ref)
            rv = np.concatenate([rvx.ravel(), rvy.ravel()])
            err = f"{np.abs(v - rv).max() / np.abs(rv).max():.1e} (+-{accuracy:.0e})"
        est_s = "-" if est is None else f"{est:.1e}"
        lines.append(f"| {backend} | {nodes} | {contrast:.0e} | {est_s} | {err} | {ok} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[51, 101, 201])
    ap.add_argument("--contrasts", type=float, nargs="+", default=[1e6, 1e9, 1e12, 1e15, 1e18])
    ap.add_argument("--backends", nargs="+", default=linalg.available_backends())
    args = ap.parse_args()
    print("| backend | nodes | contrast | estimate | error | ok |")
    print("|---|---|---|---|---|---|")
    for nodes in args.sizes:
        for c in args.contrasts:
            for line in one(nodes, c, args.backends):
                print(line, flush=True)


if __name__ == "__main__":
    main()
