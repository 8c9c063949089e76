"""Sparse direct solvers for the Stokes and energy systems.

One small interface, :class:`DirectSolver`, with interchangeable backends:

* ``pardiso``: Intel oneMKL PARDISO (``pip install 'fdmm[pardiso]'``), parallel;
  symmetric indefinite LDL^T for the Stokes saddle point (``symmetric=True``);
  :meth:`~DirectSolver.refactorize` reuses the symbolic analysis.
* ``umfpack``: SuiteSparse UMFPACK, only if ``scikits.umfpack`` is importable.
* ``superlu``: SuperLU through :func:`scipy.sparse.linalg.splu`, always there;
  serial, no symbolic reuse.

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

import ctypes
import functools
import logging
import os
import time
import warnings
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = [
    "SolverError",
    "SolverFallbackWarning",
    "SolverAccuracyWarning",
    "DirectSolver",
    "SuperLUSolver",
    "PardisoSolver",
    "UmfpackSolver",
    "PREFERENCE",
    "ENV_VAR",
    "available_backends",
    "make_solver",
    "solve",
]

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())  # a library: the application configures logging

#: Backend names in the order ``"auto"`` tries them (fastest first).
PREFERENCE: tuple[str, ...] = ("pardiso", "umfpack", "superlu")

#: Environment variable that selects the backend used for ``name="auto"``.
ENV_VAR = "FDMM_SOLVER"


class SolverError(RuntimeError):
    """A linear solve failed; the message says why.

    Raised for a singular matrix, non-finite entries in the matrix or the
    right-hand side, a non-finite or inaccurate result, an invalid matrix
    (not square, empty rows or columns, not symmetric although
    ``symmetric=True``), an unavailable backend, and errors reported by the
    backend library.
    """


class SolverFallbackWarning(UserWarning):
    """``make_solver("auto")`` could not use the preferred backend."""


class SolverAccuracyWarning(UserWarning):
    """A solve passed the checks but its backward error is well above rounding level."""


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------


def _first_indices(mask: np.ndarray, k: int = 5) -> list[int]:
    return [int(i) for i in np.flatnonzero(mask)[:k]]


def _as_csr(A: Any) -> sp.csr_matrix:
    """Return a private, canonical (sorted, no duplicates) float64 CSR copy of ``A``."""
    if sp.issparse(A):
        if np.iscomplexobj(A.data):
            raise SolverError("complex matrices are not supported")
        A = sp.csr_matrix(A, dtype=np.float64, copy=True)
    else:
        arr = np.asarray(A)
        if arr.ndim != 2:
            raise SolverError(f"matrix must be 2-D, got an array of shape {arr.shape}")
        if np.iscomplexobj(arr):
            raise SolverError("complex matrices are not supported")
        A = sp.csr_matrix(arr.astype(np.float64))
    if A.shape[0] != A.shape[1]:
        raise SolverError(f"matrix must be square, got shape {A.shape}")
    if A.shape[0] == 0:
        raise SolverError("matrix is empty (shape (0, 0))")
    A.sum_duplicates()  # also sorts the column indices
    return A


def _check_matrix(A: sp.csr_matrix) -> None:
    """Check a canonical CSR matrix for non-finite values and empty rows/columns."""
    n = A.shape[0]
    finite = np.isfinite(A.data)
    if not finite.all():
        bad = ~finite
        rows = np.searchsorted(A.indptr, np.flatnonzero(bad), side="right") - 1
        kinds = []
        if np.isnan(A.data).any():
            kinds.append("NaN")
        if np.isinf(A.data).any():
            kinds.append("Inf")
        raise SolverError(
            f"matrix has {int(bad.sum())} non-finite entries ({'/'.join(kinds)}), "
            f"first in rows {sorted(set(int(r) for r in rows[:5]))}"
        )
    nz = A.data != 0
    if nz.all():  # the usual case: no stored zeros
        row_count = np.diff(A.indptr)
        col_count = np.bincount(A.indices, minlength=n)
    else:
        csum = np.concatenate(([0], np.cumsum(nz)))
        row_count = csum[A.indptr[1:]] - csum[A.indptr[:-1]]
        col_count = np.bincount(A.indices[nz], minlength=n)
    if (row_count == 0).any():
        empty = row_count == 0
        raise SolverError(
            f"matrix is singular: {int(empty.sum())} empty row(s) (no non-zero entry), "
            f"e.g. rows {_first_indices(empty)}"
        )
    if (col_count == 0).any():
        empty = col_count == 0
        raise SolverError(
            f"matrix is singular: {int(empty.sum())} empty column(s) (no non-zero entry), "
            f"e.g. columns {_first_indices(empty)}"
        )


def _check_symmetric(A: sp.csr_matrix, rtol: float = 1e-12) -> None:
    """Raise SolverError unless ``|a_ij - a_ji| <= rtol * (|a_ij| + |a_ji|)``."""
    AT = A.T.tocsr()
    diff = abs(A - AT)
    if diff.nnz == 0:
        return
    bound = (abs(A) + abs(AT)) * rtol
    excess = (diff - bound).tocsr()
    excess.data[excess.data <= 0] = 0.0
    excess.eliminate_zeros()
    if excess.nnz:
        coo = excess.tocoo()
        k = int(np.argmax(coo.data))
        i, j = int(coo.row[k]), int(coo.col[k])
        raise SolverError(
            f"matrix is not symmetric although symmetric=True: {excess.nnz} entries differ "
            f"from their transpose, e.g. A[{i},{j}]={A[i, j]!r} vs A[{j},{i}]={A[j, i]!r} "
            "(pass the full matrix, not a triangle; use symmetric=False for "
            "non-symmetric systems)"
        )


def _check_rhs(b: Any, n: int) -> np.ndarray:
    if sp.issparse(b):
        b = b.toarray()
    b = np.asarray(b)
    if np.iscomplexobj(b):
        raise SolverError("complex right-hand sides are not supported")
    if b.ndim not in (1, 2) or b.shape[0] != n:
        raise SolverError(
            f"right-hand side must have shape ({n},) or ({n}, k), got {b.shape}"
        )
    b = b.astype(np.float64, copy=False)
    finite = np.isfinite(b)
    if not finite.all():
        kind = "NaN" if np.isnan(b).any() else "Inf"
        rows = np.unique(np.nonzero(~finite)[0])
        raise SolverError(
            f"right-hand side has {int((~finite).sum())} non-finite entries ({kind}), "
            f"e.g. rows {[int(r) for r in rows[:5]]}"
        )
    return b


def _residual(
    A: sp.csr_matrix, absA: sp.csr_matrix, x: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, float, float]:
    """Return ``r = b - A x``, the relative residual and the backward error.

    The relative residual is ``max_k ||r_k|| / ||b_k||`` over the columns
    (``||r_k||`` where ``b_k = 0``). The backward error is the componentwise
    (Oettli-Prager) one, ``max_i |r_i| / (|A| |x| + |b|)_i``: the smallest
    ``w`` such that ``x`` solves a system perturbed by ``|dA| <= w |A|``,
    ``|db| <= w |b|``. It is at rounding level (~1e-16) for a stable solve,
    whatever the scaling of the rows.
    """
    r = b - A @ x
    rn = np.linalg.norm(r, axis=0)
    bn = np.linalg.norm(b, axis=0)
    rel = np.where(bn > 0, rn / np.where(bn > 0, bn, 1.0), rn)
    denom = absA @ np.abs(x) + np.abs(b)
    ar = np.abs(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(denom > 0, ar / np.where(denom > 0, denom, 1.0), np.where(ar > 0, np.inf, 0.0))
    return r, float(np.max(rel)), float(np.max(w))


def _abs(A: sp.csr_matrix) -> sp.csr_matrix:
    return sp.csr_matrix((np.abs(A.data), A.indices, A.indptr), shape=A.shape)


# --------------------------------------------------------------------------
# Base class
# --------------------------------------------------------------------------


class DirectSolver:
    """Base class of the sparse direct solvers.

    Parameters
    ----------
    symmetric : bool, default False
        The matrix is symmetric (the Stokes saddle point matrix). Backends that
        can exploit it (PARDISO: symmetric indefinite LDL^T, ``mtype=-2``) do;
        the others factorise the full matrix. Always pass the *full* matrix;
        :meth:`factorize` checks the symmetry (see ``check_symmetry``).
    check_symmetry : bool, default True
        With ``symmetric=True``, :meth:`factorize` verifies
        ``|a_ij - a_ji| <= 1e-12 (|a_ij| + |a_ji|)`` and raises
        :class:`SolverError` otherwise (a non-symmetric matrix would silently
        give wrong answers). Costs a transpose; :meth:`refactorize` skips it.
    max_residual : float or None, default 1e-6
        :meth:`solve` raises :class:`SolverError` when, after refinement, the
        relative residual ``||A x - b|| / ||b||`` exceeds ``max_residual``
        *and* the componentwise backward error
        ``max_i |A x - b|_i / (|A| |x| + |b|)_i`` exceeds
        ``max_backward_error``. A large residual with a rounding-level
        backward error is legitimate: with a 1e6 viscosity contrast and a
        buoyancy right-hand side, ``||A x - b|| / ||b||`` cannot go below about
        ``eps |A||x| / |b|`` (measured 1e-8 to 1.5e-7 on 100^2 to 400^2 cells).
        Both large means a singular matrix with an inconsistent right-hand side
        (e.g. pressure fixed nowhere) or a failed factorisation. ``None``
        disables the check (the two numbers are still computed when
        ``refine > 0``).
    max_backward_error : float, default 1e-13
        See ``max_residual``. Stable solves measure 2e-16 to 1e-13 before
        refinement and 2e-16 to 3e-16 after it.
    refine : int, default 5
        Maximum number of iterative refinement steps ``x += A^-1 (b - A x)``
        that :meth:`solve` adds while the backward error exceeds
        ``refine_tol``, or while the residual exceeds ``max_residual`` and the
        backward error ``max_backward_error / 100`` (each step costs one solve
        with the factors and two sparse products). Stops early when the
        backward error no longer halves. This matters for PARDISO, whose static
        pivoting perturbs small pivots on saddle point matrices with large
        viscosity contrasts (docs/solvers.md), and for SuperLU, which leaves
        backward errors ~1e-8 on buoyancy-driven saddle points; after a stable
        factorisation no step is taken.
    refine_tol : float, default 1e-12
        Backward error below which no refinement is done (when the residual is
        within ``max_residual``).

    Attributes
    ----------
    name : str
        Backend name, as accepted by :func:`make_solver`.
    description : str
        One-line description of the backend.
    symmetric : bool
        The ``symmetric`` argument.
    timings : dict
        Wall-clock seconds of the most recent phases: ``"prepare"`` (validation
        and conversion), ``"analyse"`` (ordering/symbolic factorisation; 0.0 when
        the backend does it inside ``"factor"`` or it was reused), ``"factor"``
        (numerical factorisation) and ``"solve"`` (including the residual check
        and refinement).
    counts : dict
        Number of ``"analyse"``, ``"factor"`` and ``"solve"`` phases run so far.
    info : dict
        Statistics of the last factorisation/solve: ``"residual"`` (relative
        residual of the last :meth:`solve`), ``"backward_error"``,
        ``"refine_steps"`` (refinement steps done by :meth:`solve`), and from
        the backend, e.g. ``"factor_nnz"``; PARDISO also ``"perturbed_pivots"``,
        ``"refinement_steps"`` (its internal ones), ``"inertia"``.
    """

    name: ClassVar[str] = "base"
    description: ClassVar[str] = "abstract base class"

    def __init__(
        self,
        symmetric: bool = False,
        *,
        check_symmetry: bool = True,
        max_residual: float | None = 1e-6,
        max_backward_error: float = 1e-13,
        refine: int = 5,
        refine_tol: float = 1e-12,
    ) -> None:
        self.symmetric = bool(symmetric)
        self.check_symmetry = bool(check_symmetry)
        self.max_residual = max_residual
        self.max_backward_error = float(max_backward_error)
        self.refine = max(0, int(refine))
        self.refine_tol = float(refine_tol)
        self.timings: dict[str, float] = {
            "prepare": 0.0, "analyse": 0.0, "factor": 0.0, "solve": 0.0,
        }
        self.counts: dict[str, int] = {"analyse": 0, "factor": 0, "solve": 0}
        self.info: dict[str, Any] = {}
        self._A: sp.csr_matrix | None = None
        self._absA: sp.csr_matrix | None = None
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None

    # -- availability ------------------------------------------------------

    @staticmethod
    def probe() -> str | None:
        """Return ``None`` when the backend can be used, else the reason it cannot."""
        return None

    # -- public API --------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int] | None:
        """Shape of the factorised matrix, or ``None`` before :meth:`factorize`."""
        return None if self._A is None else self._A.shape

    def factorize(self, A: Any) -> None:
        """Validate ``A``, analyse its sparsity pattern and factorise it.

        Parameters
        ----------
        A : sparse matrix or array_like
            Square real matrix; CSR is cheapest, other formats are converted.
            A private copy is kept, so ``A`` may be modified afterwards.

        Raises
        ------
        SolverError
            ``A`` is not square, has non-finite entries, empty rows or columns,
            is not symmetric although ``symmetric=True``, is singular, or the
            backend failed.
        """
        t0 = time.perf_counter()
        A = _as_csr(A)
        _check_matrix(A)
        if self.symmetric and self.check_symmetry:
            _check_symmetric(A)
        self.timings["prepare"] = time.perf_counter() - t0
        self._A = self._absA = None
        self._pattern = None
        self._factorize(A)
        self._A, self._absA = A, _abs(A)
        self._pattern = (A.indptr, A.indices)

    def refactorize(self, A: Any) -> None:
        """Factorise new values with the sparsity pattern of the last :meth:`factorize`.

        Reuses the symbolic analysis where the backend allows it (PARDISO).
        When nothing was factorised yet or the pattern (after canonicalisation:
        sorted indices, duplicates summed, explicit zeros kept) differs, this
        logs the reason and calls :meth:`factorize`. The symmetry check is
        skipped here.

        Parameters
        ----------
        A : sparse matrix or array_like
            The new matrix.

        Raises
        ------
        SolverError
            As :meth:`factorize`.
        """
        if self._pattern is None:
            logger.debug("%s: refactorize before factorize; doing a full factorize", self.name)
            self.factorize(A)
            return
        t0 = time.perf_counter()
        A = _as_csr(A)
        indptr, indices = self._pattern
        if not (np.array_equal(A.indptr, indptr) and np.array_equal(A.indices, indices)):
            logger.info("%s: sparsity pattern changed; redoing the analysis", self.name)
            self.factorize(A)
            return
        _check_matrix(A)
        self.timings["prepare"] = time.perf_counter() - t0
        self._A = self._absA = None
        self._refactorize(A)
        self._A, self._absA = A, _abs(A)
        self._pattern = (A.indptr, A.indices)

    def solve(self, b: Any) -> np.ndarray:
        """Solve ``A x = b`` with the current factorisation.

        Parameters
        ----------
        b : array_like, shape (n,) or (n, k)
            Right-hand side(s).

        Returns
        -------
        numpy.ndarray
            The solution, same shape as ``b``.

        Raises
        ------
        SolverError
            Nothing factorised yet, ``b`` has the wrong shape or non-finite
            entries, the result is not finite, or after refinement both the
            relative residual and the backward error are too large (singular
            matrix or failed factorisation; see ``max_residual``).
        """
        A, absA = self._A, self._absA
        if A is None or absA is None:
            raise SolverError("solve() called before a successful factorize()")
        b = _check_rhs(b, A.shape[0])
        t0 = time.perf_counter()
        self.counts["solve"] += 1
        self.info.update(refine_steps=0, residual=None, backward_error=None)
        if not b.any():
            self.info.update(residual=0.0, backward_error=0.0)
            self.timings["solve"] = time.perf_counter() - t0
            return np.zeros_like(b)
        checked = self.max_residual is not None or self.refine > 0
        x, res, bwe, steps = self._solve_refined(A, absA, b, checked)
        if not self._acceptable(x, res, bwe) and self._recover(res):
            x, res, bwe, steps = self._solve_refined(A, absA, b, checked)
        self.info["refine_steps"] = steps
        if checked:
            self.info.update(residual=res, backward_error=bwe)
        self.timings["solve"] = time.perf_counter() - t0
        if not np.isfinite(x).all():
            raise SolverError(
                f"{self.name}: solution has non-finite entries "
                f"(singular matrix or factorisation breakdown){self._residual_hint()}"
            )
        if not self._acceptable(x, res, bwe):
            raise SolverError(
                f"{self.name}: relative residual ||Ax-b||/||b|| = {res:.3g} > "
                f"{self.max_residual:.3g} and backward error {bwe:.3g} > "
                f"{self.max_backward_error:.3g} after {steps} refinement step(s): "
                "singular matrix (e.g. pressure fixed nowhere, with an inconsistent "
                f"right-hand side) or unstable factorisation{self._residual_hint()}"
            )
        if checked and bwe > 1e-10:
            warnings.warn(
                f"{self.name}: backward error {bwe:.3g} (relative residual {res:.3g}) after "
                f"{steps} refinement step(s){self._residual_hint()}",
                SolverAccuracyWarning,
                stacklevel=2,
            )
        return x

    def apply_inverse(self, b: Any) -> np.ndarray:
        """One application of the current factorisation to ``b``: no refinement, no checks but shape.

        For callers that run their own refinement loop on a related system (the
        Stokes solver refines the unscaled residual of an equilibrated system) and
        judge each correction themselves; :meth:`solve` is the checked solve.

        Raises
        ------
        SolverError
            Nothing factorised yet, or ``b`` has the wrong shape or non-finite entries.
        """
        if self._A is None:
            raise SolverError("apply_inverse() called before a successful factorize()")
        b = _check_rhs(b, self._A.shape[0])
        self.counts["solve"] += 1
        return self._solve(b)

    def _wants_refinement(self, res: float, bwe: float) -> bool:
        if bwe > self.refine_tol:
            return True
        # A residual above max_residual is acceptable only at rounding level:
        # refine further while the backward error is not there yet.
        return (
            self.max_residual is not None
            and res > self.max_residual
            and bwe > 0.01 * self.max_backward_error
        )

    def _acceptable(self, x: np.ndarray, res: float, bwe: float) -> bool:
        if not np.isfinite(x).all():
            return False
        if self.max_residual is None:
            return True
        return res <= self.max_residual or bwe <= self.max_backward_error

    def _solve_refined(
        self, A: sp.csr_matrix, absA: sp.csr_matrix, b: np.ndarray, checked: bool
    ) -> tuple[np.ndarray, float, float, int]:
        """Backend solve plus refinement: ``x``, relative residual, backward error, steps."""
        x = self._solve(b)
        if not np.isfinite(x).all():
            return x, float("inf"), float("inf"), 0
        if not checked:
            return x, float("nan"), float("nan"), 0
        r, res, bwe = _residual(A, absA, x, b)
        steps = 0
        while steps < self.refine and self._wants_refinement(res, bwe):
            dx = self._solve(r)
            if not np.isfinite(dx).all():
                break
            x_new = x + dx
            r_new, res_new, bwe_new = _residual(A, absA, x_new, b)
            if not bwe_new < bwe:
                break
            steps += 1
            halved = bwe_new <= 0.5 * bwe
            x, r, res, bwe = x_new, r_new, res_new, bwe_new
            if not halved:
                break
        if steps:
            logger.debug(
                "%s: %d refinement step(s), residual %.3g, backward error %.3g",
                self.name, steps, res, bwe,
            )
        return x, res, bwe, steps

    def close(self) -> None:
        """Release the factorisation (and backend memory). The solver can be reused."""
        self._A = self._absA = None
        self._pattern = None

    def __enter__(self) -> DirectSolver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} name={self.name!r} symmetric={self.symmetric}>"

    # -- backend hooks -----------------------------------------------------

    def _factorize(self, A: sp.csr_matrix) -> None:
        raise NotImplementedError

    def _refactorize(self, A: sp.csr_matrix) -> None:
        self._factorize(A)

    def _solve(self, b: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _residual_hint(self) -> str:
        return ""

    def _recover(self, residual: float) -> bool:
        """Try a more careful factorisation after an inaccurate solve; True if done."""
        return False


# --------------------------------------------------------------------------
# SuperLU (scipy)
# --------------------------------------------------------------------------


class SuperLUSolver(DirectSolver):
    """SuperLU through :func:`scipy.sparse.linalg.splu`; always available.

    Parameters
    ----------
    symmetric : bool, default False
        Accepted (and checked) for interface compatibility; SuperLU always
        factorises the full matrix with partial pivoting (``P A Q = L U``).
    permc_spec : str, default "MMD_ATA"
        Column ordering. ``"MMD_ATA"`` measured fastest on the Stokes saddle
        point (``"COLAMD"`` about 1.5x slower; ``"MMD_AT_PLUS_A"`` fails or
        gives garbage for the zero pressure block). See ``docs/solvers.md``.
    equilibrate : bool, default True
        Factorise ``Dr A Dc`` instead of ``A``, with ``Dr`` scaling every row
        and then ``Dc`` every column to a largest entry of about one (powers of
        two, so the scaling itself is exact). :func:`~scipy.sparse.linalg.splu`
        does not equilibrate; on saddle point matrices with a 1e6 viscosity
        contrast this cut the pressure error of a known-solution test from
        ~1e-3 to ~1e-9 and the fill by ~10 %.
    **kwargs
        ``check_symmetry``, ``max_residual``, ``max_backward_error``,
        ``refine``, ``refine_tol``, see :class:`DirectSolver`.

    Notes
    -----
    SuperLU has no reusable symbolic factorisation: :meth:`refactorize` is a
    full :meth:`factorize`, and ordering time is included in
    ``timings["factor"]`` (``timings["analyse"]`` stays 0).
    """

    name = "superlu"
    description = "SuperLU (scipy.sparse.linalg.splu), serial LU with partial pivoting"

    def __init__(
        self,
        symmetric: bool = False,
        *,
        permc_spec: str = "MMD_ATA",
        equilibrate: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(symmetric, **kwargs)
        self.permc_spec = permc_spec
        self.equilibrate = bool(equilibrate)
        self._lu: Any = None
        self._dr: np.ndarray | None = None
        self._dc: np.ndarray | None = None

    def _factorize(self, A: sp.csr_matrix) -> None:
        self._lu = None
        t0 = time.perf_counter()
        C = A.tocsc()
        self._dr = self._dc = None
        if self.equilibrate:
            # No empty rows/columns here (validated), so every max is > 0.
            rmax = np.maximum.reduceat(np.abs(A.data), A.indptr[:-1])
            dr = np.exp2(-np.round(np.log2(rmax)))
            C.data *= dr[C.indices]
            cmax = np.maximum.reduceat(np.abs(C.data), C.indptr[:-1])
            dc = np.exp2(-np.round(np.log2(cmax)))
            C.data *= np.repeat(dc, np.diff(C.indptr))
            self._dr, self._dc = dr, dc
        try:
            self._lu = spla.splu(C, permc_spec=self.permc_spec)
        except RuntimeError as err:
            if "singular" in str(err).lower():
                raise SolverError(f"superlu: singular matrix ({err})") from err
            raise SolverError(f"superlu: factorisation failed: {err}") from err
        self.timings["analyse"] = 0.0
        self.timings["factor"] = time.perf_counter() - t0
        self.counts["factor"] += 1
        self.info = {"factor_nnz": int(self._lu.nnz)}  # .L/.U would copy the factors

    def _solve(self, b: np.ndarray) -> np.ndarray:
        if self._dr is None or self._dc is None:
            return self._lu.solve(b)
        if b.ndim == 1:
            return self._dc * self._lu.solve(self._dr * b)
        return self._dc[:, None] * self._lu.solve(self._dr[:, None] * b)

    def close(self) -> None:
        """Drop the LU factors."""
        self._lu = None
        self._dr = self._dc = None
        super().close()


# --------------------------------------------------------------------------
# PARDISO (oneMKL via pypardiso's loader)
# --------------------------------------------------------------------------

#: PARDISO error codes (oneMKL developer reference, "pardiso" error parameter).
_PARDISO_ERRORS = {
    -1: "input inconsistent",
    -2: "not enough memory",
    -3: "reordering problem",
    -4: "zero pivot, numerical factorisation or iterative refinement problem "
        "(singular matrix)",
    -5: "unclassified (internal) error",
    -6: "reordering failed",
    -7: "diagonal matrix is singular",
    -8: "32-bit integer overflow problem",
    -9: "not enough memory for out-of-core",
    -10: "error opening out-of-core files",
    -11: "read/write error with out-of-core files",
    -12: "pardiso_64 called from 32-bit library",
    -13: "interrupted by the (mkl_progress) callback",
}
_PARDISO_SINGULAR = (-4, -7)


@functools.lru_cache(maxsize=1)
def _load_mkl() -> tuple[Any, str | None]:
    """Load ``mkl_rt`` the way ``pypardiso`` does; ``(library, None)`` or ``(None, reason)``."""
    layer = os.environ.get("MKL_INTERFACE_LAYER", "")
    if "ILP64" in layer.upper():
        return None, (
            f"MKL_INTERFACE_LAYER={layer!r} selects 64-bit integers; fdmm's PARDISO "
            "binding passes 32-bit integers (LP64)"
        )
    try:
        from pypardiso import PyPardisoSolver
    except ImportError as err:
        return None, f"pypardiso is not installed ({err}); pip install 'fdmm[pardiso]'"
    except Exception as err:  # pypardiso loads mkl_rt at import time: OSError if it cannot
        return None, f"pypardiso could not load the MKL runtime (mkl_rt): {err}"
    try:
        lib = PyPardisoSolver().libmkl
        lib["pardiso"], lib["pardisoinit"]  # noqa: B018 - both symbols must exist
    except Exception as err:  # ImportError, OSError, AttributeError
        return None, f"MKL runtime (mkl_rt) could not be loaded: {err}"
    return lib, None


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
        of the matrix given to :meth:`factorize`.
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
        0 = minimum degree; ``None`` keeps the MKL default (3).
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
    ``"factor_nnz"`` (``iparm[17]``), ``"peak_memory_kb"``, and after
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
        reanalyse: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(symmetric, **kwargs)
        reason = type(self).probe()
        if reason is not None:
            raise SolverError(f"pardiso backend unavailable: {reason}")
        lib, _ = _load_mkl()
        pint = ctypes.POINTER(ctypes.c_int32)
        self._fn = lib["pardiso"]  # a fresh function pointer: argtypes stay ours
        self._fn.argtypes = [
            ctypes.POINTER(ctypes.c_int64),  # pt
            pint, pint, pint, pint, pint,  # maxfct, mnum, mtype, phase, n
            ctypes.c_void_p, pint, pint,  # a, ia, ja
            pint, pint, pint, pint,  # perm, nrhs, iparm, msglvl
            ctypes.c_void_p, ctypes.c_void_p,  # b, x
            pint,  # error
        ]
        self._fn.restype = None
        init = lib["pardisoinit"]
        init.argtypes = [ctypes.POINTER(ctypes.c_int64), pint, pint]
        init.restype = None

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
        ip[5] = 0  # solution in x, b untouched
        ip[7] = refinement_steps
        if pivot_perturbation is not None:
            ip[9] = pivot_perturbation
        if matching is None or matching:
            ip[10] = 1  # scaling
            ip[12] = 1  # (symmetric) weighted matching
        else:
            ip[10] = 0
            ip[12] = 0
        ip[17] = -1  # report nnz in the factors
        ip[18] = 0  # no Mflop report
        ip[34] = 1  # zero-based ia/ja
        self._perm = np.zeros(1, dtype=np.int32)
        self._n = 0
        self._a: np.ndarray | None = None
        self._ia: np.ndarray | None = None
        self._ja: np.ndarray | None = None
        self._gather: np.ndarray | None = None  # A.data index of each upper entry
        self._analysed = False
        self._factored = False
        self._pp_analysed = 0
        self._reused_analysis = False
        self.reanalyse = bool(reanalyse)

    @staticmethod
    def probe() -> str | None:
        """Return ``None`` when ``pypardiso`` and ``mkl_rt`` load, else the reason."""
        return _load_mkl()[1]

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
            what = _PARDISO_ERRORS.get(code, "unknown error")
            if code in _PARDISO_SINGULAR:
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
        try:
            self._call(11)
        finally:
            self._iparm[26] = 0
        self._analysed = True
        self.timings["analyse"] = time.perf_counter() - t0
        self.counts["analyse"] += 1
        self._numeric()
        self._pp_analysed = self.info["perturbed_pivots"]
        self._reused_analysis = False

    def _refactorize(self, A: sp.csr_matrix) -> None:
        if not self._analysed:
            self._factorize(A)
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


# --------------------------------------------------------------------------
# UMFPACK (scikits.umfpack, optional)
# --------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _probe_umfpack() -> str | None:
    try:
        import scikits.umfpack  # noqa: F401
    except Exception as err:  # ImportError, or a broken build raising on import
        return f"scikits.umfpack is not importable ({err})"
    return None


class UmfpackSolver(DirectSolver):
    """SuiteSparse UMFPACK through ``scikits.umfpack`` (only when importable).

    Parameters
    ----------
    symmetric : bool, default False
        Accepted (and checked) for interface compatibility; UMFPACK factorises
        the full matrix (its own strategy selection detects symmetry).
    **kwargs
        ``check_symmetry``, ``max_residual``, ``max_backward_error``,
        ``refine``, ``refine_tol``, see :class:`DirectSolver`.

    Notes
    -----
    ``scikits.umfpack.UmfpackContext.numeric`` frees the symbolic object
    before every numeric factorisation, so :meth:`refactorize` is a full
    :meth:`factorize` here; analysis time is included in ``timings["factor"]``.
    UMFPACK reports a singular matrix as a warning (and zeroes NaN/Inf in the
    solution); both are turned into :class:`SolverError`. Its condition-number
    warning is only logged. This backend is not exercised against a real
    UMFPACK in fdmm's test environment (only against a stand-in module).
    """

    name = "umfpack"
    description = "SuiteSparse UMFPACK (scikits.umfpack), multifrontal LU"

    def __init__(self, symmetric: bool = False, **kwargs: Any) -> None:
        super().__init__(symmetric, **kwargs)
        reason = type(self).probe()
        if reason is not None:
            raise SolverError(f"umfpack backend unavailable: {reason}")
        self._lu: Any = None

    @staticmethod
    def probe() -> str | None:
        """Return ``None`` when ``scikits.umfpack`` imports, else the reason."""
        return _probe_umfpack()

    @staticmethod
    def _raise_on_singular(caught: list[warnings.WarningMessage]) -> None:
        for w in caught:
            msg = str(w.message)
            low = msg.lower()
            if ("singular" in low and "almost" not in low) or "zeroing" in low:
                raise SolverError(f"umfpack: singular matrix (UMFPACK: {msg})")
        for w in caught:
            # e.g. "(almost) singular matrix! (estimated cond. number: ...)", which
            # UMFPACK emits above cond 1e12 (common for 1e6 contrasts): the residual
            # check in solve() is the judge, so only log it.
            logger.info("umfpack: %s", w.message)

    def _factorize(self, A: sp.csr_matrix) -> None:
        import scikits.umfpack as um

        self._lu = None
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                lu = um.UmfpackLU(A.tocsc())
        except RuntimeError as err:
            raise SolverError(f"umfpack: factorisation failed: {err}") from err
        self._raise_on_singular(caught)
        self._lu = lu
        self.timings["analyse"] = 0.0
        self.timings["factor"] = time.perf_counter() - t0
        self.counts["factor"] += 1
        self.info = {}

    def _solve(self, b: np.ndarray) -> np.ndarray:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                x = self._lu.solve(b)
        except RuntimeError as err:
            raise SolverError(f"umfpack: solve failed: {err}") from err
        self._raise_on_singular(caught)
        return np.asarray(x).reshape(b.shape)

    def close(self) -> None:
        """Drop the UMFPACK factorisation."""
        self._lu = None
        super().close()


# --------------------------------------------------------------------------
# Registry and factory
# --------------------------------------------------------------------------

_BACKENDS: dict[str, type[DirectSolver]] = {
    "pardiso": PardisoSolver,
    "umfpack": UmfpackSolver,
    "superlu": SuperLUSolver,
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
    return ", ".join(repr(n) for n in ("auto", *PREFERENCE))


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
    for cand in PREFERENCE:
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
