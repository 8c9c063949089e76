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

logger = logging.getLogger(__name__)

#: MUMPS orderings (ICNTL(7)) by name. ``metis`` is the default: on SolCx (1e6) it gave 20-25 % fewer
#: factor entries than ``qamd`` and the fastest refactorisation at 201 and 401 nodes, while ``qamd``
#: analyses 2.2-2.5x faster (docs/scaling.md).
ORDERINGS: dict[str, int] = {"amd": 0, "amf": 2, "scotch": 3, "pord": 4, "metis": 5, "qamd": 6, "auto": 7}
#: Direct factorisation packages of the ``petsc`` backend.
PACKAGES: tuple[str, ...] = ("mumps", "superlu_dist")
#: Most FGMRES iterations of a correction (:meth:`PetscIterativeSolver.apply_inverse`).
CORRECTION_MAX_IT = 30
#: Data message tag of the array transfers between ranks.
DATA_TAG = 7302

_ids = itertools.count(1)
_parts: dict[int, _Part] = {}


def import_petsc() -> Any:
    """``petsc4py.PETSc``, with mpi4py imported first (binary builds link against mpi4py's MPI)."""
    from mpi4py import MPI  # noqa: F401

    from petsc4py import PETSc

    return PETSc


def probe() -> str | None:
    """``None`` when petsc4py imports with MUMPS, else why not."""
    try:
        PETSc = import_petsc()
    except ImportError as exc:
        return f"petsc4py/mpi4py not importable ({exc}); install with: pip install 'fdmm[mpi]' (Python >= 3.12)"
    except Exception as exc:  # a broken MPI/PETSc installation  # noqa: BLE001
        return f"petsc4py failed to initialise ({type(exc).__name__}: {exc})"
    if not PETSc.Sys.hasExternalPackage("mumps"):
        return "this PETSc was built without MUMPS"
    return None


def _reason_names(PETSc: Any) -> dict[int, str]:
    cls = PETSc.KSP.ConvergedReason
    return {int(getattr(cls, k)): k for k in dir(cls) if k.isupper() and isinstance(getattr(cls, k), int)}


# --------------------------------------------------------------------------
# One rank's part of a distributed system (the same code on every rank)
# --------------------------------------------------------------------------


class _Part:
    """The rows ``r0:r1`` of a system on this rank, its PETSc matrix and solver (collective methods)."""

    def __init__(self, settings: dict[str, Any]) -> None:
        self.settings = settings
        self.PETSc = import_petsc()
        self.world = parallel.comm()
        self.mat = self.ksp = self.schur = None
        self.flip = 1.0
        self.last: dict[str, Any] = {}

    def setup(self, n: int, rows: tuple[int, int], csr: tuple[np.ndarray, ...], split: dict[str, Any] | None) -> None:
        PETSc, s = self.PETSc, self.settings
        self.destroy()
        r0, r1 = rows
        indptr, indices, data = csr
        self.flip = -1.0 if split is not None and split["flip"] else 1.0
        m = r1 - r0
        self.mat = PETSc.Mat().createAIJ(size=((m, n), (m, n)), comm=self.world,
                                         csr=(indptr.astype(PETSc.IntType), indices.astype(PETSc.IntType),
                                              self.flip * data))
        self.mat.assemble()
        prefix = f"{s['role']}_" if s["role"] else "fdmm_"
        opts = PETSc.Options()
        for key, value in s["options"].items():
            opts[prefix + key] = value
        ksp = PETSc.KSP().create(self.world)
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(self.mat)
        if s["iterative"]:
            self._iterative(ksp, opts, prefix, rows, split)
        else:
            self._direct(ksp, opts, prefix)
        ksp.setFromOptions()
        self.ksp = ksp
        self._factor()

    def _direct(self, ksp: Any, opts: Any, prefix: str) -> None:
        s = self.settings
        ksp.setType("preonly")
        pc = ksp.getPC()
        if s["ldlt"]:
            self.mat.setOption(self.PETSc.Mat.Option.SYMMETRIC, True)
        pc.setType("cholesky" if s["ldlt"] else "lu")
        pc.setFactorSolverType(s["package"])
        if s["package"] == "mumps" and not opts.hasName(prefix + "mat_mumps_icntl_7"):
            opts[prefix + "mat_mumps_icntl_7"] = ORDERINGS[s["ordering"]]

    def _iterative(self, ksp: Any, opts: Any, prefix: str, rows: tuple[int, int], split: dict[str, Any] | None) -> None:
        PETSc, s = self.PETSc, self.settings
        ksp.setTolerances(rtol=s["rtol"], atol=0.0, max_it=s["max_it"])
        pc = ksp.getPC()
        if split is None:  # a scalar system (the energy equation)
            ksp.setType("gmres")
            pc.setType("gamg")
            return
        ksp.setType("fgmres")
        ksp.setGMRESRestart(s["restart"])
        r0 = rows[0]
        velocity = split["velocity"]
        iu = PETSc.IS().createGeneral((r0 + np.flatnonzero(velocity)).astype(PETSc.IntType), comm=self.world)
        ip = PETSc.IS().createGeneral((r0 + np.flatnonzero(~velocity)).astype(PETSc.IntType), comm=self.world)
        near = split.get("near_null")
        if near is not None and len(near):
            iu.compose("nearnullspace", self._near_null_space(near[:, velocity]))
        if split.get("null") is not None:  # a free pressure level: FGMRES works orthogonally to it
            null = self._near_null_space(split["null"][None, :])
            self.mat.setNullSpace(null)
            self.mat.setTransposeNullSpace(null)  # PETSc projects the right-hand side only with this one
        pc.setType("fieldsplit")
        pc.setFieldSplitIS(("u", iu), ("p", ip))
        pc.setFieldSplitType(PETSc.PC.CompositeType.SCHUR)
        pc.setFieldSplitSchurFactType(PETSc.PC.FieldSplitSchurFactType.UPPER)
        diag = self.flip * split["schur"]
        mp = diag.size
        start = self.world.exscan(mp) or 0
        total = self.world.allreduce(mp)
        self.schur = PETSc.Mat().createAIJ(
            size=((mp, total), (mp, total)), comm=self.world,
            csr=(np.arange(mp + 1, dtype=PETSc.IntType), (start + np.arange(mp)).astype(PETSc.IntType), diag))
        self.schur.assemble()
        pc.setFieldSplitSchurPreType(PETSc.PC.FieldSplitSchurPreType.USER, self.schur)
        defaults = {"fieldsplit_u_ksp_type": "cg", "fieldsplit_u_ksp_rtol": s["velocity_rtol"],
                    "fieldsplit_u_ksp_max_it": 200, "fieldsplit_u_pc_type": "gamg",
                    "fieldsplit_p_ksp_type": "preonly", "fieldsplit_p_pc_type": "jacobi"}
        for key, value in defaults.items():
            if not opts.hasName(prefix + key):
                opts[prefix + key] = value

    def _near_null_space(self, modes: np.ndarray) -> Any:
        """Orthonormalised (modified Gram-Schmidt, collective) near-null-space vectors of the velocity block."""
        PETSc = self.PETSc
        vecs = []
        for mode in modes:
            v = PETSc.Vec().createMPI((mode.size, None), comm=self.world)
            v.array[:] = mode
            for u in vecs:
                v.axpy(-v.dot(u), u)
            if v.norm() > 1e-12 * max(1.0, float(np.sqrt(self.world.allreduce(float(mode @ mode))))):
                v.normalize()
                vecs.append(v)
        return PETSc.NullSpace().create(vectors=vecs, comm=self.world)

    def update(self, data: np.ndarray) -> None:
        """New values in the same pattern: PETSc keeps the symbolic analysis (same non-zero state)."""
        self.mat.setValuesCSR(self._indptr, self._indices, self.flip * data)
        self.mat.assemble()
        self.ksp.setOperators(self.mat)
        self._factor()

    def _factor(self) -> None:
        t0 = time.perf_counter()
        self.ksp.setUp()
        pc = self.ksp.getPC()
        failed = pc.getFailedReason() if hasattr(pc, "getFailedReason") else 0
        self.last = {"setup_s": time.perf_counter() - t0}
        if int(failed) != 0:
            raise SolverError(f"factorisation failed ({self._factor_error(int(failed))})")

    def _factor_error(self, reason: int) -> str:
        names = {1: "structurally singular", 2: "numerically singular (zero pivot)", 3: "out of memory",
                 4: "other failure"}
        text = f"PETSc factor error {reason}: {names.get(reason, 'unknown')}"
        if self.settings["package"] == "mumps" and not self.settings["iterative"]:
            F = self.ksp.getPC().getFactorMatrix()
            text += f", MUMPS INFOG(1) = {F.getMumpsInfog(1)}, INFOG(2) = {F.getMumpsInfog(2)}"
        return text

    def solve(self, b: np.ndarray, rtol: float | None) -> np.ndarray:
        """Solve with the part ``b`` of the right-hand side; ``rtol``: a correction's looser tolerance.

        A correction that does not reach ``rtol`` within :data:`CORRECTION_MAX_IT` iterations is returned
        as it is: the caller judges it (the Stokes refinement keeps it only if it halves the residual).
        """
        PETSc = self.PETSc
        bv = self.mat.createVecLeft()
        xv = self.mat.createVecRight()
        bv.array[:] = self.flip * b
        if rtol is not None:
            self.ksp.setTolerances(rtol=rtol, max_it=CORRECTION_MAX_IT)
        try:
            t0 = time.perf_counter()
            self.ksp.solve(bv, xv)
            seconds = time.perf_counter() - t0
        finally:
            if rtol is not None:
                self.ksp.setTolerances(rtol=self.settings["rtol"], max_it=self.settings["max_it"])
        reason = int(self.ksp.getConvergedReason())
        its = int(self.ksp.getIterationNumber())
        self.last.update(iterations=its, converged_reason=_reason_names(PETSc).get(reason, str(reason)),
                         solve_s=seconds, residual_norm=float(self.ksp.getResidualNorm()))
        if reason < 0 and not (rtol is not None and reason == int(PETSc.KSP.ConvergedReason.DIVERGED_MAX_IT)):
            raise SolverError(f"{'FGMRES' if self.settings['iterative'] else 'the solve'} did not converge: "
                              f"{self.last['converged_reason']} after {its} iteration(s)"
                              f"{'; ' + self._factor_error(int(self.ksp.getPC().getFailedReason())) if reason == -11 else ''}")
        return xv.array.copy()

    @property
    def _indptr(self) -> np.ndarray:
        return self._csr_pattern[0]

    @property
    def _indices(self) -> np.ndarray:
        return self._csr_pattern[1]

    def keep_pattern(self, indptr: np.ndarray, indices: np.ndarray) -> None:
        PETSc = self.PETSc
        self._csr_pattern = (indptr.astype(PETSc.IntType), indices.astype(PETSc.IntType))

    def destroy(self) -> None:
        for obj in (self.ksp, self.mat, self.schur):
            if obj is not None:
                obj.destroy()
        self.ksp = self.mat = self.schur = None


# --------------------------------------------------------------------------
# Commands: the same operation on every rank (handlers for fdmm.parallel.serve)
# --------------------------------------------------------------------------


def _setup(sid: int, settings: dict[str, Any], n: int, rows: tuple[int, int], csr: tuple[np.ndarray, ...],
           split: dict[str, Any] | None) -> dict[str, Any]:
    def action() -> dict[str, Any]:
        part = _parts.get(sid) or _Part(settings)
        _parts[sid] = part
        part.keep_pattern(csr[0], csr[1])
        part.setup(n, rows, csr, split)
        return part.last
    return parallel.agree(action, (SolverError,))


def _update(sid: int, data: np.ndarray) -> dict[str, Any]:
    def action() -> dict[str, Any]:
        part = _parts[sid]
        part.update(data)
        return part.last
    return parallel.agree(action, (SolverError,))


def _solve(sid: int, b: np.ndarray, rtol: float | None) -> np.ndarray:
    return parallel.agree(lambda: _parts[sid].solve(b, rtol), (SolverError,))


def _close(sid: int) -> None:
    part = _parts.pop(sid, None)
    if part is not None:
        part.destroy()


def _recv_arrays(specs: list[tuple[str, tuple[int, ...]]]) -> list[np.ndarray]:
    world = parallel.comm()
    out = []
    for dtype, shape in specs:
        arr = np.empty(shape, dtype=np.dtype(dtype))
        world.Recv(arr, source=0, tag=DATA_TAG)
        out.append(arr)
    return out


def _post(dest: int, op: str, payload: dict[str, Any], arrays: list[np.ndarray]) -> None:
    world = parallel.comm()
    arrays = [np.ascontiguousarray(a) for a in arrays]
    world.send((op, dict(payload, specs=[(a.dtype.str, a.shape) for a in arrays])), dest=dest,
               tag=parallel.COMMAND_TAG)
    for a in arrays:
        world.Send(a, dest=dest, tag=DATA_TAG)


def _serve_setup(p: dict[str, Any]) -> None:
    arrays = _recv_arrays(p["specs"])
    split = None
    if p["split"] is not None:
        velocity, schur, *rest = arrays[3:]
        near = rest.pop(0) if p["split"]["near_null"] else None
        null = rest.pop(0) if p["split"]["null"] else None
        split = {"flip": p["split"]["flip"], "velocity": velocity.astype(bool), "schur": schur,
                 "near_null": near, "null": null}
    _setup(p["id"], p["settings"], p["n"], tuple(p["rows"]), tuple(arrays[:3]), split)


def _serve_update(p: dict[str, Any]) -> None:
    _update(p["id"], _recv_arrays(p["specs"])[0])


def _serve_solve(p: dict[str, Any]) -> None:
    x = _solve(p["id"], _recv_arrays(p["specs"])[0], p["rtol"])
    parallel.comm().Send(np.ascontiguousarray(x), dest=0, tag=DATA_TAG)


parallel.register("petsc.setup", _serve_setup)
parallel.register("petsc.update", _serve_update)
parallel.register("petsc.solve", _serve_solve)
parallel.register("petsc.close", lambda p: _close(p["id"]))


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
            r0, r1 = self._rows[dest]
            arrays = [A.indptr[r0:r1 + 1] - A.indptr[r0], A.indices[A.indptr[r0]:A.indptr[r1]],
                      A.data[A.indptr[r0]:A.indptr[r1]]]
            meta = None
            if split is not None:
                arrays += [split["velocity"][r0:r1].astype(np.uint8), self._schur_part(split, r0, r1)]
                meta = {"flip": split["flip"], "near_null": split["near_null"] is not None,
                        "null": split["null"] is not None}
                if split["near_null"] is not None:
                    arrays.append(split["near_null"][:, r0:r1])
                if split["null"] is not None:
                    arrays.append(split["null"][r0:r1])
            _post(dest, "petsc.setup", {"id": self._sid, "settings": self.settings, "n": n, "rows": (r0, r1),
                                        "split": meta}, arrays)
        r0, r1 = self._rows[0]
        csr = (A.indptr[r0:r1 + 1] - A.indptr[r0], A.indices[A.indptr[r0]:A.indptr[r1]],
               A.data[A.indptr[r0]:A.indptr[r1]])
        mine = None if split is None else {
            "flip": split["flip"], "velocity": split["velocity"][r0:r1], "schur": self._schur_part(split, r0, r1),
            "near_null": None if split["near_null"] is None else split["near_null"][:, r0:r1],
            "null": None if split["null"] is None else split["null"][r0:r1]}
        last = self._collective(lambda: _setup(self._sid, self.settings, n, (r0, r1), csr, mine), "factorisation")
        self._finish_factor(time.perf_counter() - t0, last, analysed=True)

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
            _post(dest, "petsc.update", {"id": self._sid}, [A.data[A.indptr[r0]:A.indptr[r1]]])
        r0, r1 = self._rows[0]
        data = A.data[A.indptr[r0]:A.indptr[r1]]
        last = self._collective(lambda: _update(self._sid, data), "refactorisation")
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
            _post(dest, "petsc.solve", {"id": self._sid, "rtol": rtol}, [b[r0:r1]])
        r0, r1 = self._rows[0]
        x = np.empty_like(b)
        x[r0:r1] = self._collective(lambda: _solve(self._sid, b[r0:r1], rtol), "solve")
        for dest in range(1, len(self._rows)):
            r0, r1 = self._rows[dest]
            piece = np.empty(r1 - r0)
            world.Recv(piece, source=dest, tag=DATA_TAG)
            x[r0:r1] = piece
        part = _parts.get(self._sid)
        if part is not None and self.iterative:
            if rtol is None:
                self.info.update(iterations=part.last["iterations"], converged_reason=part.last["converged_reason"],
                                 correction_iterations=0)
            else:  # a correction (apply_inverse)
                self.info["correction_iterations"] = self.info.get("correction_iterations", 0) + part.last["iterations"]
        return x

    def _collective(self, action: Any, what: str) -> Any:
        try:
            return action()
        except parallel.CollectiveError as exc:
            raise SolverError(f"{self.name}: {what} failed: {exc}") from exc

    def _release(self) -> None:
        if self._sid is None:
            return
        for dest in range(1, len(self._rows)):
            _post(dest, "petsc.close", {"id": self._sid}, [])
        _close(self._sid)
        self._sid = None

    def close(self) -> None:
        """Destroy the PETSc objects on every rank."""
        self._release()
        super().close()

    def __del__(self) -> None:  # the waiting ranks keep their part until told
        try:
            if self._sid is not None and parallel.launched_size() <= 1:
                _close(self._sid)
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
        need only a few digits); at most :data:`CORRECTION_MAX_IT` iterations.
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

    def apply_inverse(self, b: Any) -> np.ndarray:
        """A correction to ``correction_rtol`` (see :meth:`DirectSolver.apply_inverse`)."""
        from fdmm.linalg.base import _check_rhs

        if self._A is None:
            raise SolverError("apply_inverse() called before a successful factorize()")
        b = _check_rhs(b, self._A.shape[0])
        self.counts["solve"] += 1
        return self._solve(b, self.correction_rtol)


def _option_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return str(value)
    raise ValueError(f"PETSc option values must be strings, numbers or booleans, got {value!r}")
