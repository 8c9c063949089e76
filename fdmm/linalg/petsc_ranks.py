"""What every rank does for the ``petsc`` backends: its rows of a system, its PETSc objects, the commands.

:mod:`fdmm.linalg.petsc` (the backends, on rank 0) sends each command here through
:mod:`fdmm.parallel`; ranks > 0 run the same functions from :func:`fdmm.parallel.serve`. Every
function with a PETSc collective inside runs through :func:`fdmm.parallel.agree`, so a failure that
all ranks detect alike (:class:`fdmm.linalg.SolverError`) is raised on all of them, and any other
error aborts every rank.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from fdmm import parallel
from fdmm.linalg.base import SolverError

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

parts: dict[int, _Part] = {}


def import_petsc() -> Any:
    """``petsc4py.PETSc``, with mpi4py imported first (binary builds link against mpi4py's MPI)."""
    from mpi4py import MPI  # noqa: F401

    from petsc4py import PETSc

    return PETSc


def initialise() -> None:
    """Initialise PETSc on every rank of an MPI run (collective) with this module's commands registered.

    Raises
    ------
    RuntimeError
        petsc4py is not importable although several ranks were started.
    """
    try:
        import_petsc()
    except ImportError as exc:
        raise RuntimeError(f"fdmm was started with {parallel.launched_size()} MPI ranks but petsc4py is not "
                           f"importable ({exc}); install the MPI extra: pip install 'fdmm[mpi]' (Python >= 3.12)") from exc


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


class _Scoped:
    """PETSc's global options database, with the values this solver adds taken out again afterwards.

    A value already in the database (from ``PETSC_OPTIONS``) wins over the solver's; what the solver
    adds is deleted by :meth:`restore`, so that one model's options never reach another solver.
    """

    def __init__(self, options: Any) -> None:
        self.options = options
        self.added: list[str] = []

    def hasName(self, name: str) -> bool:  # noqa: N802  (PETSc's spelling)
        return bool(self.options.hasName(name))

    def default(self, name: str, value: Any) -> None:
        if not self.options.hasName(name):
            self.options[name] = value
            self.added.append(name)

    def restore(self) -> None:
        for name in self.added:
            self.options.delValue(name)
        self.added.clear()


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
        #: The local pattern in PETSc's index type, cast once: the matrix's and every update's.
        self.pattern = (indptr.astype(PETSc.IntType), indices.astype(PETSc.IntType))
        self.flip = -1.0 if split is not None and split["flip"] else 1.0
        m = r1 - r0
        self.mat = PETSc.Mat().createAIJ(size=((m, n), (m, n)), comm=self.world,
                                         csr=(*self.pattern, self.flip * data))
        self.mat.assemble()
        prefix = f"{s['role']}_" if s["role"] else "fdmm_"
        opts = _Scoped(PETSc.Options())
        for key, value in s["options"].items():
            opts.default(prefix + key, value)
        ksp = PETSc.KSP().create(self.world)
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(self.mat)
        try:
            if s["iterative"]:
                self._iterative(ksp, opts, prefix, rows, split)
            else:
                self._direct(ksp, opts, prefix)
            ksp.setFromOptions()
            self.ksp = ksp
            self._factor()  # the sub-solvers read their options here
        finally:
            opts.restore()

    def _direct(self, ksp: Any, opts: Any, prefix: str) -> None:
        s = self.settings
        ksp.setType("preonly")
        pc = ksp.getPC()
        if s["ldlt"]:
            self.mat.setOption(self.PETSc.Mat.Option.SYMMETRIC, True)
        pc.setType("cholesky" if s["ldlt"] else "lu")
        pc.setFactorSolverType(s["package"])
        if s["package"] == "mumps":
            opts.default(prefix + "mat_mumps_icntl_7", ORDERINGS[s["ordering"]])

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
            opts.default(prefix + key, value)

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
        self.mat.setValuesCSR(*self.pattern, self.flip * data)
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

    def destroy(self) -> None:
        for obj in (self.ksp, self.mat, self.schur):
            if obj is not None:
                obj.destroy()
        self.ksp = self.mat = self.schur = None


# --------------------------------------------------------------------------
# Commands: the same operation on every rank (handlers for fdmm.parallel.serve)
# --------------------------------------------------------------------------


def setup_part(sid: int, settings: dict[str, Any], n: int, rows: tuple[int, int], csr: tuple[np.ndarray, ...],
               split: dict[str, Any] | None) -> dict[str, Any]:
    """Build (or rebuild) this rank's part ``sid``: rows ``rows`` of an ``n x n`` matrix, CSR ``csr``
    (local row pointers, global columns), ``split`` the iterative method's structure; factorises it."""
    def action() -> dict[str, Any]:
        part = parts.get(sid) or _Part(settings)
        parts[sid] = part
        part.setup(n, rows, csr, split)
        return part.last
    return parallel.agree(action, (SolverError,))


def update_part(sid: int, data: np.ndarray) -> dict[str, Any]:
    """New values in part ``sid``'s pattern, refactorised reusing the analysis."""
    def action() -> dict[str, Any]:
        part = parts[sid]
        part.update(data)
        return part.last
    return parallel.agree(action, (SolverError,))


def solve_part(sid: int, b: np.ndarray, rtol: float | None) -> np.ndarray:
    """This rank's rows of the solution of part ``sid`` for its rows ``b`` of the right-hand side."""
    return parallel.agree(lambda: parts[sid].solve(b, rtol), (SolverError,))


def close_part(sid: int) -> None:
    """Destroy part ``sid``'s PETSc objects on this rank."""
    part = parts.pop(sid, None)
    if part is not None:
        part.destroy()


def receive_arrays(specs: list[tuple[str, tuple[int, ...]]]) -> list[np.ndarray]:
    """Receive from rank 0 the arrays that :func:`post` announced (dtype, shape) and sent."""
    world = parallel.comm()
    out = []
    for dtype, shape in specs:
        arr = np.empty(shape, dtype=np.dtype(dtype))
        world.Recv(arr, source=0, tag=DATA_TAG)
        out.append(arr)
    return out


def post(dest: int, op: str, payload: dict[str, Any], arrays: list[np.ndarray]) -> None:
    """On rank 0: send rank ``dest`` the command ``op`` with ``payload``, then ``arrays`` (buffers, no pickling)."""
    world = parallel.comm()
    arrays = [np.ascontiguousarray(a) for a in arrays]
    world.send((op, dict(payload, specs=[(a.dtype.str, a.shape) for a in arrays])), dest=dest,
               tag=parallel.COMMAND_TAG)
    for a in arrays:
        world.Send(a, dest=dest, tag=DATA_TAG)


def _serve_setup(p: dict[str, Any]) -> None:
    arrays = receive_arrays(p["specs"])
    split = None
    if p["split"] is not None:
        velocity, schur, *rest = arrays[3:]
        near = rest.pop(0) if p["split"]["near_null"] else None
        null = rest.pop(0) if p["split"]["null"] else None
        split = {"flip": p["split"]["flip"], "velocity": velocity.astype(bool), "schur": schur,
                 "near_null": near, "null": null}
    setup_part(p["id"], p["settings"], p["n"], tuple(p["rows"]), tuple(arrays[:3]), split)


def _serve_update(p: dict[str, Any]) -> None:
    update_part(p["id"], receive_arrays(p["specs"])[0])


def _serve_solve(p: dict[str, Any]) -> None:
    x = solve_part(p["id"], receive_arrays(p["specs"])[0], p["rtol"])
    parallel.comm().Send(np.ascontiguousarray(x), dest=0, tag=DATA_TAG)


parallel.register("petsc.setup", _serve_setup)
parallel.register("petsc.update", _serve_update)
parallel.register("petsc.solve", _serve_solve)
parallel.register("petsc.close", lambda p: close_part(p["id"]))
