"""The ``petsc`` and ``petsc-iterative`` backends: PETSc through petsc4py, serial or distributed over MPI ranks.

``petsc`` factorises with MUMPS (LU, or LDL^T with ``ldlt=True``) or SuperLU_dist; a refactorisation
with an unchanged sparsity pattern reuses the symbolic analysis (PETSc keeps it while the matrix's
non-zero structure is unchanged). ``petsc-iterative`` solves a Stokes saddle point with FGMRES,
preconditioned by an upper block-triangular Schur complement factorisation: conjugate gradients with
smoothed-aggregation multigrid (GAMG, with the rigid-body modes as near-null space) on the velocity
block, and for the Schur complement the diagonal ``A_pp - diag(B diag(A_vv)^-1 B^T)``, a lumped
inverse-viscosity-weighted pressure mass matrix (May & Moresi 2008) computed from the matrix itself.
Systems without a velocity/pressure structure (the energy equation) get GMRES with GAMG.

Written against the petsc4py API that PETSc >= 3.18 has (conda-forge, a cluster's module, Debian, or
the ``fdmm[mpi]`` wheel). mpi4py is imported before petsc4py, as its binary builds need.

Under ``mpiexec -n N`` (:mod:`fdmm.parallel`) rank 0 holds the assembled matrix; each command here
sends every rank its block of rows, all ranks factorise or iterate together, and the solution is
gathered back to rank 0, where :class:`fdmm.linalg.DirectSolver` checks it as for every backend.

PETSc options: every solver object has the prefix ``<role>_`` (``stokes_``, ``energy_``; ``fdmm_``
without a role). Options given to the constructor (the model file's ``[solver] petsc``) and from the
``PETSC_OPTIONS`` environment variable override the defaults here, e.g.
``PETSC_OPTIONS="-stokes_ksp_monitor -stokes_fieldsplit_u_pc_gamg_threshold 0.02"``.
"""

from __future__ import annotations

import itertools
import logging
import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from fdmm import parallel
from fdmm.linalg.base import DirectSolver, SolverError
from fdmm.linalg.petsc_ranks import (DATA_TAG, ORDERINGS, PACKAGES, close_part, parts, post,
                                     setup_part, solve_part, update_part, probe)

logger = logging.getLogger(__name__)

_ids = itertools.count(1)
#: PETSc's error code for a failed allocation.
PETSC_ERR_MEM = 55
#: PETSc error codes a solve can end with, by meaning (petscerror.h).
PETSC_ERRORS: dict[int, str] = {55: "out of memory", 56: "operation not supported", 60: "nonconforming sizes",
                                62: "wrong argument", 71: "zero pivot: singular matrix",
                                72: "floating-point exception", 76: "error in a library PETSc calls (MUMPS, ...)",
                                77: "PETSc library generated inconsistent data", 82: "iterative method failed",
                                84: "integer overflow (too many entries for 32-bit indices)"}


# --------------------------------------------------------------------------
# The backends (rank 0)
# --------------------------------------------------------------------------


class PetscSolver(DirectSolver):
    """PETSc direct solver: MUMPS (default) or SuperLU_dist, on every MPI rank of the run.

    Parameters
    ----------
    symmetric : bool, default False
        Checked as for every backend; the factorisation is LU unless ``ldlt``.
    package : {"mumps", "superlu_dist"}, default "mumps"
    ordering : str, default "metis"
        MUMPS fill-reducing ordering, a key of :data:`ORDERINGS` (``"qamd"`` analyses faster,
        ``"metis"`` refactorises faster and uses less memory: docs/scaling.md).
    ldlt : bool, default False
        MUMPS LDL^T (``symmetric=True`` only). Measured slower than LU on the Stokes saddle point
        (2.4-3.6 s against 1.6-2.0 s to refactorise SolCx at 401 nodes), so off.
    options : dict, optional
        PETSc options for this solver, without the leading ``-`` and without the prefix
        (``{"mat_mumps_icntl_14": 50}``); ``PETSC_OPTIONS`` applies on top.
    **kwargs
        ``check_symmetry``, ``max_residual``, ``max_backward_error``, ``refine``, ``refine_tol``,
        ``role``, see :class:`DirectSolver`.
    """

    name = "petsc"
    description = "PETSc: MUMPS (or SuperLU_dist) LU, distributed over the MPI ranks of the run"
    iterative = False

    def __init__(self, symmetric: bool = False, *, package: str = "mumps", ordering: str = "metis",
                 ldlt: bool = False, options: dict[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(symmetric, **kwargs)
        if package not in PACKAGES:
            raise ValueError(f"petsc package must be one of {', '.join(PACKAGES)}, got {package!r}")
        if ordering not in ORDERINGS:
            raise ValueError(f"petsc ordering must be one of {', '.join(ORDERINGS)}, got {ordering!r}")
        if ldlt and not symmetric:
            raise ValueError("petsc ldlt=True needs symmetric=True")
        self.settings: dict[str, Any] = {
            "package": package, "ordering": ordering, "ldlt": bool(ldlt), "iterative": self.iterative,
            "options": {str(k).lstrip("-"): _option_value(v) for k, v in (options or {}).items()},
            "role": self.role, "rtol": 1e-10, "max_it": 300, "restart": 30, "velocity_rtol": 1e-2,
        }
        self._sid: int | None = None
        self._rows: list[tuple[int, int]] = []
        self._structure: dict[str, Any] | None = None

    @staticmethod
    def probe() -> str | None:
        return probe()

    # -- distribution ------------------------------------------------------

    def _partition(self, n: int) -> list[tuple[int, int]]:
        ranks = parallel.size()
        bounds = [(k * n) // ranks for k in range(ranks + 1)]
        return [(bounds[k], bounds[k + 1]) for k in range(ranks)]

    def _split(self, A: sp.csr_matrix) -> dict[str, Any] | None:
        """Velocity mask, lumped Schur diagonal and sign of the system, for the iterative method."""
        if not self.iterative or self._structure is None:
            return None
        velocity = self._structure["velocity"]
        if velocity.shape != (A.shape[0],):
            raise SolverError(f"{self.name}: set_structure() was given {velocity.size} unknowns, the matrix has "
                              f"{A.shape[0]}")
        diag = A.diagonal()
        dv = diag[velocity]
        if not (np.all(dv < 0) or np.all(dv > 0)):
            raise SolverError(f"{self.name}: the velocity block's diagonal changes sign; the iterative method needs a "
                              "definite velocity block (use the direct 'petsc' backend)")
        B = A[~velocity][:, velocity]
        schur = diag[~velocity] - np.asarray(B.multiply(B) @ (1.0 / dv)).ravel()
        return {"flip": bool(dv[0] < 0), "velocity": velocity, "schur": schur,
                "near_null": self._structure.get("near_null"), "null": self._structure.get("null")}

    def _factorize(self, A: sp.csr_matrix) -> None:
        self._release()
        t0 = time.perf_counter()
        n = A.shape[0]
        self._rows = self._partition(n)
        split = self._split(A)
        self._sid = next(_ids)
        for dest in range(1, len(self._rows)):
            csr, part = self._rows_of(A, split, *self._rows[dest])
            arrays, meta = list(csr), None
            if part is not None:  # the receiver rebuilds the dict from meta's flags (serve_setup)
                arrays += [part["velocity"].astype(np.uint8), part["schur"]]
                arrays += [part[k] for k in ("near_null", "null") if part[k] is not None]
                meta = {"flip": part["flip"], "near_null": part["near_null"] is not None,
                        "null": part["null"] is not None}
            post(dest, "petsc.setup", {"id": self._sid, "settings": self.settings, "n": n,
                                        "rows": self._rows[dest], "split": meta}, arrays)
        csr, mine = self._rows_of(A, split, *self._rows[0])
        last = self._collective(lambda: setup_part(self._sid, self.settings, n, self._rows[0], csr, mine),
                                "factorisation")
        self._finish_factor(time.perf_counter() - t0, last, analysed=True)

    @classmethod
    def _rows_of(cls, A: sp.csr_matrix, split: dict[str, Any] | None, r0: int,
                 r1: int) -> tuple[tuple[np.ndarray, ...], dict[str, Any] | None]:
        """Rows ``r0:r1`` of ``A`` (local row pointers, global columns, values) and of ``split``."""
        lo, hi = A.indptr[r0], A.indptr[r1]
        csr = (A.indptr[r0:r1 + 1] - lo, A.indices[lo:hi], A.data[lo:hi])
        if split is None:
            return csr, None
        return csr, {"flip": split["flip"], "velocity": split["velocity"][r0:r1],
                     "schur": cls._schur_part(split, r0, r1),
                     "near_null": None if split["near_null"] is None else split["near_null"][:, r0:r1],
                     "null": None if split["null"] is None else split["null"][r0:r1]}

    @staticmethod
    def _schur_part(split: dict[str, Any], r0: int, r1: int) -> np.ndarray:
        velocity = split["velocity"]
        before = int(np.count_nonzero(~velocity[:r0]))
        return split["schur"][before:before + int(np.count_nonzero(~velocity[r0:r1]))]

    def _refactorize(self, A: sp.csr_matrix) -> None:
        if self._sid is None or (self.iterative and self._structure is not None):
            self._factorize(A)  # the Schur diagonal and the sign follow the values
            return
        t0 = time.perf_counter()
        for dest in range(1, len(self._rows)):
            r0, r1 = self._rows[dest]
            post(dest, "petsc.update", {"id": self._sid}, [A.data[A.indptr[r0]:A.indptr[r1]]])
        r0, r1 = self._rows[0]
        data = A.data[A.indptr[r0]:A.indptr[r1]]
        last = self._collective(lambda: update_part(self._sid, data), "refactorisation")
        self._finish_factor(time.perf_counter() - t0, last, analysed=False)

    def _finish_factor(self, seconds: float, last: dict[str, Any], analysed: bool) -> None:
        self.timings["analyse"] = 0.0  # inside PETSc's set-up, timed with the factorisation
        self.timings["factor"] = seconds
        self.counts["factor"] += 1
        if analysed:
            self.counts["analyse"] += 1
        self.info = {"ranks": len(self._rows), "setup_s": last.get("setup_s"), "analysis_reused": not analysed}

    def _solve(self, b: np.ndarray, rtol: float | None = None) -> np.ndarray:
        if b.ndim == 2:
            return np.column_stack([self._solve(b[:, k], rtol) for k in range(b.shape[1])])
        world = parallel.comm() if len(self._rows) > 1 else None
        for dest in range(1, len(self._rows)):
            r0, r1 = self._rows[dest]
            post(dest, "petsc.solve", {"id": self._sid, "rtol": rtol}, [b[r0:r1]])
        r0, r1 = self._rows[0]
        x = np.empty_like(b)
        x[r0:r1] = self._collective(lambda: solve_part(self._sid, b[r0:r1], rtol), "solve")
        for dest in range(1, len(self._rows)):
            r0, r1 = self._rows[dest]
            piece = np.empty(r1 - r0)
            world.Recv(piece, source=dest, tag=DATA_TAG)
            x[r0:r1] = piece
        part = parts.get(self._sid)
        if part is not None and self.iterative:
            if rtol is None:
                self.info.update(iterations=part.last["iterations"], converged_reason=part.last["converged_reason"],
                                 correction_iterations=0)
            else:  # a correction (apply_inverse)
                self.info["correction_iterations"] = self.info.get("correction_iterations", 0) + part.last["iterations"]
        return x

    def _collective(self, action: Any, what: str) -> Any:
        """Run a collective ``action`` (every rank's part of the ``what``) and name its failures.

        PETSc's own errors reach here in a serial run only (under MPI they abort every rank):
        out of memory (PETSc error 55) becomes :class:`MemoryError`, the others
        :class:`SolverError` with PETSc's error code.
        """
        try:
            return action()
        except parallel.CollectiveError as exc:
            raise SolverError(f"{self.name}: {what} failed: {exc}") from exc
        except RuntimeError as exc:  # petsc4py.PETSc.Error
            code = getattr(exc, "ierr", None)
            if code is None:
                raise
            if code == PETSC_ERR_MEM:
                raise MemoryError(f"{self.name}: PETSc ran out of memory in the {what}") from exc
            raise SolverError(f"{self.name}: {what} failed: PETSc error {code} "
                              f"({PETSC_ERRORS.get(code, 'see the PETSc message above')})") from exc

    def _release(self) -> None:
        if self._sid is None:
            return
        for dest in range(1, len(self._rows)):
            post(dest, "petsc.close", {"id": self._sid}, [])
        close_part(self._sid)
        self._sid = None

    def close(self) -> None:
        """Destroy the PETSc objects on every rank."""
        self._release()
        super().close()

    def __del__(self) -> None:  # the waiting ranks keep their part until told
        try:
            if self._sid is not None and parallel.launched_size() <= 1:
                close_part(self._sid)
        except Exception:  # noqa: BLE001  (interpreter shutdown)
            pass


class PetscIterativeSolver(PetscSolver):
    """PETSc FGMRES with a Schur complement fieldsplit (GAMG on the velocities) for the Stokes saddle point.

    Parameters
    ----------
    symmetric : bool, default False
    rtol : float, default 1e-10
        Relative tolerance of FGMRES on the (equilibrated) residual: tight enough that the Stokes
        solver's unscaled residual check (1e-10) needs no correction on SolCx and the falling block.
    max_it : int, default 300
        Iterations after which the solve fails with ``DIVERGED_ITS``.
    restart : int, default 100
        FGMRES restart length (memory: two vectors per iteration up to it). With 30 the falling block
        stagnated at every restart (300 iterations without converging at 201 nodes; 42 with 100).
    velocity_rtol : float, default 1e-2
        Tolerance of the inner conjugate-gradient solve of the velocity block.
    correction_rtol : float, default 1e-4
        Tolerance of :meth:`apply_inverse` (the corrections of the Stokes solver's refinement, which
        need only a few digits); at most :data:`fdmm.linalg.petsc_ranks.CORRECTION_MAX_IT` iterations.
    options : dict, optional
        PETSc options, as for :class:`PetscSolver`.
    **kwargs
        As for :class:`DirectSolver`; ``refine`` defaults to 0 here (each refinement would be a
        further iterative solve).

    Notes
    -----
    Call :meth:`set_structure` with the velocity mask (and the rigid-body modes) before
    :meth:`factorize`; the Stokes solver does. Without it the system is solved as a scalar one
    (GMRES + GAMG).
    """

    name = "petsc-iterative"
    description = "PETSc FGMRES + Schur fieldsplit (CG/GAMG velocity block, lumped inverse-viscosity pressure mass)"
    iterative = True
    uses_structure = True
    accuracy_warning = float("inf")  # judged by the iteration's own convergence test

    def __init__(self, symmetric: bool = False, *, rtol: float = 1e-10, max_it: int = 300, restart: int = 100,
                 velocity_rtol: float = 1e-2, correction_rtol: float = 1e-4, options: dict[str, Any] | None = None,
                 **kwargs: Any) -> None:
        kwargs.setdefault("refine", 0)
        super().__init__(symmetric, options=options, **kwargs)
        for name, value in (("rtol", rtol), ("velocity_rtol", velocity_rtol), ("correction_rtol", correction_rtol)):
            if not (0.0 < float(value) < 1.0):
                raise ValueError(f"petsc-iterative {name} must be in (0, 1), got {value!r}")
        if int(max_it) < 1 or int(restart) < 1:
            raise ValueError(f"petsc-iterative max_it and restart must be >= 1, got {max_it!r}, {restart!r}")
        self.settings.update(rtol=float(rtol), max_it=int(max_it), restart=int(restart),
                             velocity_rtol=float(velocity_rtol))
        self.correction_rtol = float(correction_rtol)

    def set_structure(self, velocity: np.ndarray, near_null: np.ndarray | None = None,
                      null: np.ndarray | None = None) -> None:
        """The velocity mask, rigid-body modes and null vector (see :meth:`DirectSolver.set_structure`)."""
        velocity = np.asarray(velocity, dtype=bool)
        near = None if near_null is None else np.atleast_2d(np.asarray(near_null, dtype=float))
        if near is not None and near.shape[1] != velocity.size:
            raise SolverError(f"{self.name}: near_null has {near.shape[1]} entries per vector, velocity {velocity.size}")
        null = None if null is None else np.asarray(null, dtype=float)
        if null is not None and null.shape != velocity.shape:
            raise SolverError(f"{self.name}: null has {null.size} entries, velocity {velocity.size}")
        self._structure = {"velocity": velocity, "near_null": near, "null": null}

    def _correct(self, b: np.ndarray) -> np.ndarray:
        """A correction to ``correction_rtol`` (:meth:`DirectSolver.apply_inverse`)."""
        return self._solve(b, self.correction_rtol)


def _option_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return str(value)
    raise ValueError(f"PETSc option values must be strings, numbers or booleans, got {value!r}")
