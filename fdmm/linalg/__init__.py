"""Sparse direct solvers for the Stokes and energy systems.

One small interface, :class:`DirectSolver`, with interchangeable backends:

* ``pardiso`` (:mod:`fdmm.linalg.pardiso`): Intel oneMKL PARDISO
  (``pip install 'fdmm[pardiso]'``), parallel; symmetric indefinite LDL^T for the
  Stokes saddle point (``symmetric=True``); :meth:`~DirectSolver.refactorize`
  reuses the symbolic analysis.
* ``umfpack`` (:mod:`fdmm.linalg.umfpack`): SuiteSparse UMFPACK, only if
  ``scikits.umfpack`` is importable.
* ``superlu`` (:mod:`fdmm.linalg.superlu`): SuperLU through
  :func:`scipy.sparse.linalg.splu`, always there; serial, no symbolic reuse.
* ``petsc`` (:mod:`fdmm.linalg.petsc`): PETSc's MUMPS (or SuperLU_dist), serial or
  distributed over the ranks of ``mpiexec -n N fdmm ...`` (``pip install 'fdmm[mpi]'``);
  reuses the symbolic analysis.
* ``petsc-iterative``: PETSc FGMRES with a Schur complement fieldsplit and algebraic
  multigrid on the velocities, for grids too large to factorise (docs/scaling.md). Never
  chosen by ``"auto"``.

The interface (:class:`DirectSolver` and the shared checks) is in
:mod:`fdmm.linalg.base`, the registry and the factory here.

Typical use in a time loop (the Stokes matrix keeps its sparsity pattern, only
the values change)::

    solver = make_solver("auto", symmetric=True)
    solver.factorize(A)               # first step: analysis + factorisation
    x = solver.solve(b)
    ...
    solver.refactorize(A_new)         # later steps: reuses the analysis
    x = solver.solve(b_new)

``make_solver("auto")`` picks the fastest installed backend (preference order
:data:`PREFERENCE`), unless the environment variable ``FDMM_SOLVER`` names one.
Every failure the solver can diagnose (singular matrix, non-finite entries or
result, empty rows or columns, a backend error) raises :class:`SolverError`
with a message saying which. See ``docs/solvers.md`` for measurements.
"""

from __future__ import annotations

import logging
import os
import warnings
from typing import Any

import numpy as np

from fdmm.linalg.base import (
    DirectSolver,
    SolverAccuracyWarning,
    SolverError,
    SolverFallbackWarning,
    _abs,
    _check_rhs,
    _residual,
)
from fdmm import parallel
from fdmm.linalg.pardiso import PardisoSolver
from fdmm.linalg.petsc import PetscIterativeSolver, PetscSolver
from fdmm.linalg.superlu import SuperLUSolver
from fdmm.linalg.umfpack import UmfpackSolver

__all__ = [
    "SolverError",
    "SolverFallbackWarning",
    "SolverAccuracyWarning",
    "DirectSolver",
    "PREFERENCE",
    "NAMES",
    "ENV_VAR",
    "available_backends",
    "make_solver",
    "solve",
]

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())  # a library: the application configures logging

#: Backend names in the order ``"auto"`` tries them (fastest first) in a serial run. Under MPI
#: (:func:`fdmm.parallel.size` > 1) ``"auto"`` takes ``"petsc"``, the only backend that uses the ranks.
PREFERENCE: tuple[str, ...] = ("pardiso", "petsc", "umfpack", "superlu")
#: Every backend name, including those ``"auto"`` never picks.
NAMES: tuple[str, ...] = (*PREFERENCE, "petsc-iterative")

#: Environment variable that selects the backend used for ``name="auto"``.
ENV_VAR = "FDMM_SOLVER"


_BACKENDS: dict[str, type[DirectSolver]] = {
    "pardiso": PardisoSolver,
    "umfpack": UmfpackSolver,
    "superlu": SuperLUSolver,
    "petsc": PetscSolver,
    "petsc-iterative": PetscIterativeSolver,
}


def available_backends() -> list[str]:
    """Names of the installed backends, fastest first.

    Returns
    -------
    list of str
        A sub-list of :data:`PREFERENCE`; always contains ``"superlu"``.
    """
    return [name for name in PREFERENCE if _BACKENDS[name].probe() is None]


def _valid_names() -> str:
    return ", ".join(repr(n) for n in ("auto", *NAMES))


def make_solver(name: str = "auto", symmetric: bool = False, **options: Any) -> DirectSolver:
    """Create a direct solver.

    Parameters
    ----------
    name : str, default "auto"
        ``"pardiso"``, ``"umfpack"``, ``"superlu"`` or ``"auto"``. ``"auto"``
        uses the environment variable ``FDMM_SOLVER`` when it is set (to a
        backend name or ``"auto"``), otherwise the first installed backend of
        :data:`PREFERENCE`; when that is not the first preference a
        :class:`SolverFallbackWarning` says why and what is used instead.
        Case-insensitive.
    symmetric : bool, default False
        The matrix is symmetric (see :class:`DirectSolver`).
    **options
        Backend keyword arguments (e.g. ``max_residual``, ``permc_spec`` for
        SuperLU, ``refinement_steps`` for PARDISO).

    Returns
    -------
    DirectSolver

    Raises
    ------
    ValueError
        Unknown backend name (in ``name`` or ``FDMM_SOLVER``); the message
        lists the valid names.
    SolverError
        An explicitly requested backend is not installed.
    """
    key = str(name).strip().lower()
    source = "name"
    if key == "auto":
        env = os.environ.get(ENV_VAR, "").strip().lower()
        if env and env != "auto":
            key, source = env, ENV_VAR
    if key != "auto":
        if key not in _BACKENDS:
            where = f"{ENV_VAR}={os.environ.get(ENV_VAR)!r}" if source == ENV_VAR else repr(name)
            raise ValueError(f"unknown solver backend {where}; valid names: {_valid_names()}")
        cls = _BACKENDS[key]
        reason = cls.probe()
        if reason is not None:
            via = f" (selected by {ENV_VAR})" if source == ENV_VAR else ""
            raise SolverError(
                f"solver backend {key!r}{via} is not available: {reason}; "
                f"available: {available_backends()}"
            )
        logger.debug("solver backend %r selected by %s", key, source)
        return cls(symmetric, **options)

    skipped: list[str] = []
    order = PREFERENCE
    if parallel.size() > 1:  # only PETSc uses the other ranks
        order = ("petsc", *(n for n in PREFERENCE if n != "petsc"))
    for cand in order:
        reason = _BACKENDS[cand].probe()
        if reason is None:
            if skipped:
                msg = (
                    f"fdmm.linalg: using the {cand!r} solver backend because "
                    + "; ".join(skipped)
                    + ". Install the fast one with: pip install 'fdmm[pardiso]'"
                )
                logger.warning(msg)
                warnings.warn(msg, SolverFallbackWarning, stacklevel=2)
            else:
                logger.debug("solver backend %r selected automatically", cand)
            return _BACKENDS[cand](symmetric, **options)
        skipped.append(f"{cand!r} is unavailable ({reason})")
    raise SolverError("no solver backend available: " + "; ".join(skipped))  # pragma: no cover


def solve(
    A: Any,
    b: Any,
    backend: str = "auto",
    symmetric: bool = False,
    refine: int = 5,
    **options: Any,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Factorise ``A`` and solve ``A x = b`` in one call.

    Parameters
    ----------
    A : sparse matrix
        Square real matrix.
    b : array_like, shape (n,) or (n, k)
        Right-hand side(s).
    backend : str, default "auto"
        Backend name, see :func:`make_solver`.
    symmetric : bool, default False
        ``A`` is symmetric (see :class:`DirectSolver`).
    refine : int, default 5
        Maximum number of iterative refinement steps, done only while the
        backward error exceeds ``refine_tol`` (default 1e-14); see
        :class:`DirectSolver`.
    **options
        Passed to :func:`make_solver` (e.g. ``refine_tol``, ``max_residual``).

    Returns
    -------
    x : numpy.ndarray
        The solution, same shape as ``b``.
    info : dict
        ``"backend"``, ``"residual"`` (``max ||Ax-b|| / ||b||`` over columns),
        ``"backward_error"``, ``"refine_steps"``, ``"timings"`` (seconds per phase, see
        :attr:`DirectSolver.timings`) and the backend's other ``info`` entries
        (PARDISO: ``"perturbed_pivots"``, ``"refinement_steps"``, ...).

    Raises
    ------
    SolverError
        See :meth:`DirectSolver.factorize` and :meth:`DirectSolver.solve`.
    """
    solver = make_solver(backend, symmetric=symmetric, refine=refine, **options)
    try:
        solver.factorize(A)
        x = solver.solve(b)
        if solver.info.get("residual") is None:  # max_residual=None and refine=0
            Ac = solver._A
            assert Ac is not None
            _, res, bwe = _residual(Ac, _abs(Ac), x, _check_rhs(b, Ac.shape[0]))
            solver.info.update(residual=res, backward_error=bwe)
        info: dict[str, Any] = dict(solver.info)
        info.update(backend=solver.name, timings=dict(solver.timings))
        return x, info
    finally:
        solver.close()
