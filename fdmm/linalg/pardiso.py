"""The ``pardiso`` backend: Intel oneMKL PARDISO, parallel LU / LDL^T with a reusable analysis."""

from __future__ import annotations

import ctypes
import logging
import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from fdmm.linalg.base import DirectSolver, SolverError
from fdmm.linalg.mkl_binding import (
    PARDISO_ERRORS,
    PARDISO_SINGULAR,
    load_mkl,
    mkl_max_threads,
    pardiso_functions,
)

logger = logging.getLogger(__name__)


class PardisoSolver(DirectSolver):
    """Intel oneMKL PARDISO (shared-memory parallel LU / LDL^T).

    ``pypardiso`` is used only to locate and load ``mkl_rt`` (its public
    ``PyPardisoSolver().libmkl`` attribute); fdmm calls ``pardiso`` and
    ``pardisoinit`` itself through :mod:`ctypes` (LP64, 32-bit integers,
    zero-based indexing ``iparm[34]=1``) so that it controls the phases:
    analysis (11) in :meth:`factorize`, numerical factorisation (22) in
    :meth:`factorize` and :meth:`refactorize`, solve with iterative
    refinement (33) in :meth:`solve`, memory release (-1) in :meth:`close`.

    Parameters
    ----------
    symmetric : bool, default False
        ``True``: real symmetric indefinite, ``mtype=-2`` (LDL^T with
        Bunch-Kaufman 1x1/2x2 pivoting within supernodes); only the upper
        triangle is passed, with an explicit (possibly zero) diagonal entry in
        every row as PARDISO requires. ``False``: real non-symmetric,
        ``mtype=11`` (LU); fine for the energy equation, **unreliable for the
        Stokes saddle point** (docs/solvers.md), where a failure shows up as a
        :class:`SolverError` from :meth:`solve`.
    matching : bool or None, default None
        Weighted matching and scaling (``iparm[12] = iparm[10] = 1``). ``None``
        means on: MKL recommends them for highly indefinite symmetric matrices
        such as saddle point problems, and they are the MKL default for
        ``mtype=11``. They are computed in the analysis phase from the values
        of the matrix given to :meth:`factorize`, with ties between equal
        entries broken (:func:`_ties_broken`; symmetric only).
    refinement_steps : int, default 0
        PARDISO-internal iterative refinement in the solve phase (``iparm[7]``):
        0 (MKL default) = two steps only when pivots were perturbed; ``k > 0`` =
        up to ``k`` steps on every solve (2 steps cost ~0.2 s at 401^2, with no
        gain when nothing was perturbed); negative = residual in extended
        precision. PARDISO stops when *its* error estimate is small, which on
        badly scaled saddle points can still leave large backward errors;
        :meth:`solve` refines further on the true backward error (``refine``).
    pivot_perturbation : int or None, default 6
        ``iparm[9] = k``: pivots smaller than ``10**-k`` times the norm of the
        scaled matrix are perturbed to that size. ``None`` keeps the MKL
        default (8 symmetric indefinite, 13 non-symmetric). fdmm uses 6: on
        the saddle point matrices with 1e6 point-wise contrasts that produce
        perturbed pivots, the MKL defaults left backward errors up to 1e-1 on
        400^2 cells even after refinement (an unstable factorisation), while
        with 6 the refinement in :meth:`solve` reached 3e-16 in at most three
        steps; without perturbed pivots the value has no effect.
    ordering : int or None, default None
        ``iparm[1]``: 2 = METIS nested dissection, 3 = parallel (OpenMP) METIS,
        0 = minimum degree; ``None``: 2 when ``reproducible`` (MKL documents
        that 3 prevents its reproducibility mode), else the MKL default (3).
    reproducible : bool or int, default True
        PARDISO's conditional numerical reproducibility, ``iparm[33] = k``: the
        numerical factorisation is split as for ``k`` threads whatever the number
        of threads that run it, so the same matrix gives the same bits in every
        call and every process (same MKL build and CPU code path).
        ``True``: ``k`` = the number of MKL threads at construction
        (``MKL_NUM_THREADS``); an int ``k >= 1``: that ``k`` (bits then
        independent of the thread count); ``False``: ``iparm[33] = 0``, MKL's
        dynamic scheduling, whose factors differ from call to call in the last
        bits with more than one thread (docs/solvers.md, "Reproducibility").
    reanalyse : bool, default True
        The weighted matching and scaling are computed in the analysis phase
        from the values given then; :meth:`refactorize` reuses them, and they
        can stop fitting when the coefficients change a lot. With
        ``reanalyse=True`` the analysis is redone (and counted in
        ``counts["reanalyse"]``) when the numerical factorisation after a
        :meth:`refactorize` reports more perturbed pivots than the one right
        after the analysis did, or when a :meth:`solve` after such a reuse
        fails its accuracy check; that solve is then repeated.
    **kwargs
        ``check_symmetry``, ``max_residual``, ``max_backward_error``,
        ``refine``, ``refine_tol``, see :class:`DirectSolver`.

    Notes
    -----
    ``info`` after :meth:`factorize`/:meth:`refactorize`/:meth:`solve`:
    ``"perturbed_pivots"`` (``iparm[13]``), ``"inertia"`` (positive, negative
    eigenvalue counts, ``iparm[21]``, ``iparm[22]``; symmetric only),
    ``"factor_nnz"`` (``iparm[17]``), ``"peak_memory_kb"``, ``"cnr_threads"``
    (``iparm[33]``, 0 when not reproducible), and after
    :meth:`solve` ``"refinement_steps"`` (``iparm[6]``) and ``"residual"``.
    The number of threads follows ``MKL_NUM_THREADS``.
    """

    name = "pardiso"
    description = "Intel oneMKL PARDISO (via pypardiso's mkl_rt), parallel LU / LDL^T"

    def __init__(
        self,
        symmetric: bool = False,
        *,
        matching: bool | None = None,
        refinement_steps: int = 0,
        pivot_perturbation: int | None = 6,
        ordering: int | None = None,
        reproducible: bool | int = True,
        reanalyse: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(symmetric, **kwargs)
        cnr = _cnr_threads(reproducible)
        reason = type(self).probe()
        if reason is not None:
            raise SolverError(f"pardiso backend unavailable: {reason}")
        lib, _ = load_mkl()
        self._lib = lib
        pint = ctypes.POINTER(ctypes.c_int32)
        self._fn, init = pardiso_functions(lib)

        self.mtype = -2 if self.symmetric else 11
        self._pt = np.zeros(64, dtype=np.int64)
        self._iparm = np.zeros(64, dtype=np.int32)
        init(
            self._pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
            ctypes.byref(ctypes.c_int32(self.mtype)),
            self._iparm.ctypes.data_as(pint),
        )
        ip = self._iparm
        ip[0] = 1  # use the values below, not the defaults
        if ordering is not None:
            ip[1] = ordering
        elif cnr:
            ip[1] = 2  # oneMKL: parallel METIS (3) rules out the reproducible mode
        ip[5] = 0  # solution in x, b untouched
        ip[7] = refinement_steps
        if pivot_perturbation is not None:
            ip[9] = pivot_perturbation
        self._perturbation = int(ip[9])  # restored by relax()
        if matching is None or matching:
            ip[10] = 1  # scaling
            ip[12] = 1  # (symmetric) weighted matching
        else:
            ip[10] = 0
            ip[12] = 0
        ip[17] = -1  # report nnz in the factors
        ip[18] = 0  # no Mflop report
        ip[34] = 1  # zero-based ia/ja
        ip[33] = mkl_max_threads(lib) if cnr is True else cnr
        self.cnr_threads = int(ip[33])
        self._perm = np.zeros(1, dtype=np.int32)
        self._n = 0
        self._a: np.ndarray | None = None
        self._ia: np.ndarray | None = None
        self._ja: np.ndarray | None = None
        self._gather: np.ndarray | None = None  # A.data index of each upper entry
        self._analysed = False
        self._threads_analysed = 0
        self._factored = False
        self._pp_analysed = 0
        self._reused_analysis = False
        self.reanalyse = bool(reanalyse)

    @staticmethod
    def probe() -> str | None:
        """Return ``None`` when ``pypardiso`` and ``mkl_rt`` load, else the reason."""
        return load_mkl()[1]

    # -- low level ---------------------------------------------------------

    def _call(self, phase: int, b: np.ndarray | None = None, x: np.ndarray | None = None,
              nrhs: int = 1) -> None:
        pint = ctypes.POINTER(ctypes.c_int32)
        err = ctypes.c_int32(0)
        dummy = np.zeros(1)
        a = self._a if self._a is not None else dummy
        ia = self._ia if self._ia is not None else np.zeros(2, dtype=np.int32)
        ja = self._ja if self._ja is not None else np.zeros(1, dtype=np.int32)
        bb = b if b is not None else dummy
        xx = x if x is not None else dummy
        self._fn(
            self._pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
            ctypes.byref(ctypes.c_int32(1)),  # maxfct
            ctypes.byref(ctypes.c_int32(1)),  # mnum
            ctypes.byref(ctypes.c_int32(self.mtype)),
            ctypes.byref(ctypes.c_int32(phase)),
            ctypes.byref(ctypes.c_int32(self._n)),
            a.ctypes.data_as(ctypes.c_void_p),
            ia.ctypes.data_as(pint),
            ja.ctypes.data_as(pint),
            self._perm.ctypes.data_as(pint),
            ctypes.byref(ctypes.c_int32(nrhs)),
            self._iparm.ctypes.data_as(pint),
            ctypes.byref(ctypes.c_int32(0)),  # msglvl
            bb.ctypes.data_as(ctypes.c_void_p),
            xx.ctypes.data_as(ctypes.c_void_p),
            ctypes.byref(err),
        )
        if err.value != 0:
            code = err.value
            what = PARDISO_ERRORS.get(code, "unknown error")
            if code in PARDISO_SINGULAR:
                msg = f"pardiso: singular matrix (phase {phase}, error {code}: {what})"
            else:
                msg = f"pardiso: phase {phase} failed with error {code}: {what}"
            raise SolverError(msg)

    def _upper(self, A: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Upper-triangle CSR structure with every diagonal entry present.

        Returns ``indptr``, ``indices`` (int32) and ``gather``: for each stored
        entry the position in ``A.data``, or ``A.nnz`` for an inserted zero
        diagonal (so ``np.append(A.data, 0.0)[gather]`` gives the values).
        """
        n = A.shape[0]
        rows = np.repeat(np.arange(n, dtype=np.int32), np.diff(A.indptr))
        keep = A.indices >= rows
        pos = np.flatnonzero(keep)  # kept entries, already row-major and column-sorted
        r, c = rows[pos], A.indices[pos]
        missing = np.ones(n, dtype=bool)
        missing[r[r == c]] = False
        # Sorted columns: a row's diagonal is its first upper entry, so an inserted
        # diagonal goes first and shifts the rest of its row (and later rows) by one.
        shift = np.cumsum(missing, dtype=np.int64)
        counts = np.bincount(r, minlength=n) + missing
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        m = int(indptr[-1])
        indices = np.empty(m, dtype=np.int32)
        gather = np.empty(m, dtype=np.int64)
        dest = np.arange(r.size, dtype=np.int64) + shift[r]
        indices[dest] = c
        gather[dest] = pos
        diag_rows = np.flatnonzero(missing)
        indices[indptr[diag_rows]] = diag_rows
        gather[indptr[diag_rows]] = A.nnz
        return indptr.astype(np.int32), indices, gather

    def _set_values(self, A: sp.csr_matrix) -> None:
        if self.symmetric:
            assert self._gather is not None
            self._a = np.append(A.data, 0.0)[self._gather]
        else:
            self._a = A.data.copy()

    def _read_factor_info(self) -> None:
        ip = self._iparm
        self.info = {
            "mtype": self.mtype,
            "perturbed_pivots": int(ip[13]),
            "factor_nnz": int(ip[17]),
            "peak_memory_kb": int(max(ip[14], ip[15] + ip[16])),
            "cnr_threads": self.cnr_threads,
        }
        if self.symmetric:
            self.info["inertia"] = (int(ip[21]), int(ip[22]))
        if ip[13] > 0:
            logger.info("pardiso: %d perturbed pivots", int(ip[13]))

    # -- hooks -------------------------------------------------------------

    def _factorize(self, A: sp.csr_matrix) -> None:
        if A.nnz >= 2**31 - 1:
            raise SolverError("pardiso: more than 2**31 non-zeros; the LP64 interface cannot index them")
        self._release()
        t0 = time.perf_counter()
        self._n = A.shape[0]
        if self.symmetric:
            self._ia, self._ja, self._gather = self._upper(A)
        else:
            self._ia = A.indptr.astype(np.int32)
            self._ja = A.indices.astype(np.int32)
            self._gather = None
        self._set_values(A)
        self.timings["prepare"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        self._iparm[26] = 1  # let PARDISO check the CSR structure once, in the analysis
        exact = self._a
        if self._iparm[12] and exact is not None and self.symmetric:
            self._a = _ties_broken(exact, self._ja, self._n)  # what the matching sees (_ties_broken)
        try:
            self._call(11)
        finally:
            self._iparm[26] = 0
            self._a = exact  # the numerical factorisation takes the matrix itself
        self._analysed = True
        self._threads_analysed = mkl_max_threads(self._lib)
        self.timings["analyse"] = time.perf_counter() - t0
        self.counts["analyse"] += 1
        self._numeric()
        self._pp_analysed = self.info["perturbed_pivots"]
        self._reused_analysis = False

    def _refactorize(self, A: sp.csr_matrix) -> None:
        if not self._analysed:
            self._factorize(A)
            return
        threads = mkl_max_threads(self._lib)
        if threads < self._threads_analysed:
            # A numerical factorisation on fewer threads than the analysis was made for crashes
            # MKL (a segmentation fault, seen with oneMKL 2025 going from 2 threads to 1).
            logger.info("pardiso: %d MKL thread(s) now, %d at the analysis: redoing the analysis",
                        threads, self._threads_analysed)
            self._factorize(A)
            self.counts["reanalyse"] = self.counts.get("reanalyse", 0) + 1
            return
        t0 = time.perf_counter()
        self._set_values(A)
        self.timings["prepare"] += time.perf_counter() - t0
        self.timings["analyse"] = 0.0
        self._numeric()
        self._reused_analysis = True
        pp = self.info["perturbed_pivots"]
        if self.reanalyse and pp > self._pp_analysed:
            # The matching/scaling of the analysis phase came from the old values;
            # more perturbed pivots than then means they no longer fit.
            logger.info(
                "pardiso: %d perturbed pivots after refactorize (%d after the analysis); "
                "redoing the analysis with the new values", pp, self._pp_analysed,
            )
            t_prep = self.timings["prepare"]
            self._factorize(A)
            self.timings["prepare"] += t_prep
            self.counts["reanalyse"] = self.counts.get("reanalyse", 0) + 1

    def _numeric(self) -> None:
        self._factored = False
        t0 = time.perf_counter()
        self._call(22)
        self._factored = True
        self.timings["factor"] = time.perf_counter() - t0
        self.counts["factor"] += 1
        self._read_factor_info()

    def _solve(self, b: np.ndarray) -> np.ndarray:
        bf = np.asfortranarray(b, dtype=np.float64)  # PARDISO: column-major (n, nrhs)
        x = np.zeros_like(bf, order="F")
        nrhs = 1 if b.ndim == 1 else b.shape[1]
        self._call(33, bf, x, nrhs)
        self.info["refinement_steps"] = int(self._iparm[6])
        self.info["perturbed_pivots"] = int(self._iparm[13])
        return np.ascontiguousarray(x)

    def _recover(self, residual: float) -> bool:
        if not (self.reanalyse and self._reused_analysis and self._A is not None):
            return False
        logger.warning(
            "pardiso: inaccurate solve after refactorize with the reused analysis "
            "(residual %.3g); redoing the analysis with the current values",
            residual,
        )
        t = dict(self.timings)
        self._factorize(self._A)
        self.timings["prepare"] += t["prepare"]
        self.counts["reanalyse"] = self.counts.get("reanalyse", 0) + 1
        return True

    def _stricter(self) -> bool:
        # Perturbed pivots are what a stricter setting can help: a smaller perturbation, 1e-8
        # and then 1e-13 times the norm. Measured on the falling block at 51 x 51 nodes and a
        # 1e9 viscosity contrast: 3 pivots perturbed at 1e-6 and a velocity error of 5e-2;
        # none perturbed at 1e-8 and 3e-7, as SuperLU gives (docs/solvers.md).
        ip = self._iparm
        if not self.info.get("perturbed_pivots") or not 0 < int(ip[9]) < 13:
            return False
        ip[9] = 8 if ip[9] < 8 else 13
        self._numeric()
        return True

    def _relax(self) -> None:
        self._iparm[9] = self._perturbation

    def _residual_hint(self) -> str:
        p = self.info.get("perturbed_pivots", 0)
        hint = f" ({p} perturbed pivots)" if p else ""
        if not self.symmetric:
            hint += (
                "; PARDISO's non-symmetric mode (mtype 11) is unreliable for saddle "
                "point matrices, use symmetric=True for Stokes systems"
            )
        return hint

    def _release(self) -> None:
        if self._pt.any():
            try:
                self._call(-1)
            finally:
                self._analysed = False
                self._factored = False
                self._pt[:] = 0

    def close(self) -> None:
        """Release all PARDISO memory (phase -1) and the stored matrix."""
        self._release()
        self._a = self._ia = self._ja = self._gather = None
        super().close()

    def __del__(self) -> None:
        try:
            self._release()
        except Exception:  # interpreter shutdown, library gone
            pass


#: Relative size of the tie-breaking the weighted matching sees (:func:`_ties_broken`).
TIE_BREAK = 1e-9


def _ties_broken(values: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """The upper-triangle ``values`` as the analysis sees them: ``a_ij (1 + TIE_BREAK j / n)``.

    PARDISO's weighted matching (``iparm[12]``) is slow on matrices with many equal entries, and a
    staggered grid's saddle point in a uniform region is one. Its analysis at 401 x 401 nodes took
    6.7 s (SolCx), 21.7 s (SolVI) and 19.3-19.6 s (the falling block) with 1-7 perturbed pivots;
    with this consistent preference for the larger column among equal entries it took 2.1, 3.9
    and 1.5-1.7 s with none (201 x 201: SolVI 1.8 s -> 0.42 s; docs/performance.md). A random
    perturbation of the same size was as fast but its matchings left 25-36 perturbed pivots and
    failed the falling block at a 1e9 contrast, and ``(i + j) / 2n`` made SolCx's analysis take
    131 s: the preference must be one direction. Only the pivot order depends on it: the
    numerical factorisation is of the exact values. Zeros stay zeros, and the same matrix gives
    the same analysis in every call (the reproducible mode needs that).
    """
    return values * (1.0 + TIE_BREAK * (cols / float(max(n, 1))))


def _cnr_threads(reproducible: Any) -> bool | int:
    """``True`` (the MKL thread count, looked up later), or the ``iparm[33]`` value."""
    if isinstance(reproducible, (bool, np.bool_)):
        return True if reproducible else 0
    if isinstance(reproducible, (int, np.integer)) and reproducible >= 1:
        return int(reproducible)
    raise ValueError(
        f"pardiso: reproducible must be True, False or a thread count >= 1, got {reproducible!r}"
    )
