"""Independent Q2P-1 finite-element Stokes solvers for cross-checking the FD code.

Two implementations of the same discretisation (continuous biquadratic velocity,
discontinuous linear pressure on quadrilaterals), see ``docs/fe-crosscheck.md``:

* :mod:`verification.fe.skfem_q2p1` -- scikit-fem, in-process;
* :mod:`verification.fe.fenicsx_runner` -- DOLFINx 0.5 from Debian's
  ``python3-dolfinx-real``, run by the system Python as a subprocess
  (:mod:`verification.fe.fenicsx_q2p1` is the script it runs).

:func:`solve` gives both one calling convention and one result layout.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BACKENDS", "available", "solve"]

#: Names accepted by :func:`solve`.
BACKENDS = ("skfem", "fenicsx")


def available(backend: str) -> tuple[bool, str]:
    """Whether a backend can run here.

    Parameters
    ----------
    backend : {"skfem", "fenicsx"}

    Returns
    -------
    (bool, str)
        Availability and a reason.
    """
    if backend == "skfem":
        import skfem

        return True, f"scikit-fem {skfem.__version__}"
    if backend == "fenicsx":
        from .fenicsx_runner import available as fx_available

        return fx_available()
    raise ValueError(f"unknown backend {backend!r}; choose from {BACKENDS}")


def solve(backend: str, case: str, n: int, conforming: bool = False, points=None,
          mpi_ranks: int = 1, **params) -> dict:
    """Solve a benchmark with one of the two FE backends.

    Parameters
    ----------
    backend : {"skfem", "fenicsx"}
        Which implementation.
    case : str
        A registered case (:func:`verification.cases.available`).
    n : int
        Cells per side (see :func:`verification.fe.skfem_q2p1.solve`).
    conforming : bool, optional
        Interface-fitted mesh with cell-wise viscosity instead of viscosity
        sampled at quadrature points.
    points : optional
        ``(x, y)`` arrays where to evaluate the solution.
    mpi_ranks : int, optional
        MPI ranks (``"fenicsx"`` only).
    **params
        Case parameters, plus ``quad_degree`` / ``error_degree``.

    Returns
    -------
    dict
        ``"backend"``, ``"case"``, ``"n"``, ``"conforming"``, ``"params"``,
        ``"errors"`` (``{"vx"|"vy"|"p": {"L1", "L2", "Linf"}}``), ``"points"``
        (``{"x", "y", "vx", "vy", "p"}`` or ``None``), ``"ndofs"``,
        ``"pressure_mean"``, ``"boundary_max"``, ``"timings"`` and
        ``"solution"`` (the :class:`~verification.fe.skfem_q2p1.FESolution`
        for scikit-fem, ``None`` for DOLFINx).
    """
    if backend == "skfem":
        from .skfem_q2p1 import solve as sk_solve

        if mpi_ranks != 1:
            raise ValueError("the scikit-fem backend runs serially (mpi_ranks=1)")
        sol = sk_solve(case, n, conforming=conforming, **params)
        pv = None
        if points is not None:
            px, py = (np.asarray(v, dtype=float) for v in points)
            pv = {"x": px, "y": py, **sol.evaluate(px, py)}
        return {
            "backend": "skfem", "case": sol.case.name, "n": sol.n, "conforming": sol.conforming,
            "params": sol.params, "errors": sol.errors(), "points": pv,
            "ndofs": sum(sol.ndofs.values()), "pressure_mean": sol.pressure_mean(),
            "boundary_max": sol.boundary_normal_velocity(), "timings": sol.timings,
            "solution": sol,
        }
    if backend == "fenicsx":
        from .fenicsx_runner import solve as fx_solve

        r = fx_solve(case, n, mpi_ranks=mpi_ranks, points=points, conforming=conforming, **params)
        out = {k: r[k] for k in ("case", "n", "conforming", "params", "errors", "points",
                                 "ndofs", "pressure_mean", "boundary_max", "timings")}
        out.update(backend="fenicsx", solution=None)
        return out
    raise ValueError(f"unknown backend {backend!r}; choose from {BACKENDS}")
