"""The direct-solver interface, :class:`DirectSolver`, and the checks every backend shares.

A backend subclasses :class:`DirectSolver` and implements the hooks ``_factorize``,
``_solve`` and, where it can reuse a symbolic analysis, ``_refactorize``; the validation
of matrices and right-hand sides, the residual check and the iterative refinement are
done here once for all of them. The errors and warnings of the solver layer live here too
(:mod:`fdmm.linalg` is where callers import them from).
"""

from __future__ import annotations

import logging
import time
import warnings
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

logger = logging.getLogger(__name__)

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
            f"from their transpose, e.g. A[{i},{j}]={float(A[i, j])!r} vs A[{j},{i}]={float(A[j, i])!r} "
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
    return r, float(np.max(rel)), backward_error(absA, x, b, r)


def backward_error(absA: sp.csr_matrix, x: np.ndarray, b: np.ndarray, r: np.ndarray) -> float:
    """The componentwise (Oettli-Prager) backward error ``max_i |r_i| / (|A| |x| + |b|)_i`` of ``x``.

    ``absA`` is ``|A|`` and ``r`` the residual (either sign); a row with a zero denominator counts
    0 if its residual is 0, else infinity.
    """
    denom = absA @ np.abs(x) + np.abs(b)
    ar = np.abs(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(denom > 0, ar / np.where(denom > 0, denom, 1.0), np.where(ar > 0, np.inf, 0.0))
    return float(np.max(w)) if w.size else 0.0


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
    role : str, default ""
        What the system is (``"stokes"``, ``"energy"``), for messages and, in the
        ``petsc`` backends, the prefix of the PETSc options that apply to it.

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
    #: Backward error above which a passing solve still warns (SolverAccuracyWarning).
    accuracy_warning: ClassVar[float] = 1e-10
    #: Whether the backend uses the saddle point's structure (:meth:`set_structure`).
    uses_structure: ClassVar[bool] = False

    def __init__(
        self,
        symmetric: bool = False,
        *,
        check_symmetry: bool = True,
        max_residual: float | None = 1e-6,
        max_backward_error: float = 1e-13,
        refine: int = 5,
        refine_tol: float = 1e-12,
        role: str = "",
    ) -> None:
        self.symmetric = bool(symmetric)
        self.check_symmetry = bool(check_symmetry)
        self.max_residual = max_residual
        self.max_backward_error = float(max_backward_error)
        self.refine = max(0, int(refine))
        self.refine_tol = float(refine_tol)
        self.role = str(role)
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

    def solve(self, b: Any, refine_tol: float | None = None) -> np.ndarray:
        """Solve ``A x = b`` with the current factorisation.

        Parameters
        ----------
        b : array_like, shape (n,) or (n, k)
            Right-hand side(s).
        refine_tol : float, optional
            Backward error below which this solve takes no refinement step (default: the
            solver's ``refine_tol``). A caller that refines the result itself passes ``inf``:
            steps are then taken only while the solve would otherwise be refused (residual
            above ``max_residual`` and backward error above ``max_backward_error / 100``).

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
        tol = self.refine_tol if refine_tol is None else float(refine_tol)
        x, res, bwe, steps = self._solve_refined(A, absA, b, checked, tol)
        if not self._acceptable(x, res, bwe) and self._recover(res):
            x, res, bwe, steps = self._solve_refined(A, absA, b, checked, tol)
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
        if checked and bwe > self.accuracy_warning:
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
        return self._correct(b)

    def set_structure(self, velocity: np.ndarray, near_null: np.ndarray | None = None,
                      null: np.ndarray | None = None) -> None:
        """Describe a saddle point system before :meth:`factorize`; only backends with
        :attr:`uses_structure` use it (the iterative ``petsc-iterative``), the others ignore it.

        Parameters
        ----------
        velocity : ndarray of bool, shape (n,)
            Which unknowns are velocities; the rest are pressures.
        near_null : ndarray, shape (k, n), optional
            Vectors the velocity block nearly annihilates (rigid-body modes), for
            algebraic multigrid.
        null : ndarray, shape (n,), optional
            The matrix's null vector when it is singular (a constant pressure that no cell
            fixes); the solution is then the one orthogonal to it.
        """

    def stricter(self) -> bool:
        """Refactorise the current matrix with stricter pivoting, for a retry; False when there is none.

        For callers that judge a solve's accuracy themselves (the Stokes solver's estimate of its
        velocities' error). The stricter settings stay for later factorisations until
        :meth:`relax`. Backends without such a setting return False.
        """
        if self._A is None:
            return False
        return self._stricter()

    def relax(self) -> None:
        """Return to the constructor's pivoting settings from the next factorisation on (see :meth:`stricter`)."""
        self._relax()

    def _wants_refinement(self, res: float, bwe: float, refine_tol: float) -> bool:
        if bwe > refine_tol:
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
        self, A: sp.csr_matrix, absA: sp.csr_matrix, b: np.ndarray, checked: bool, refine_tol: float
    ) -> tuple[np.ndarray, float, float, int]:
        """Backend solve plus refinement: ``x``, relative residual, backward error, steps."""
        x = self._solve(b)
        if not np.isfinite(x).all():
            return x, float("inf"), float("inf"), 0
        if not checked:
            return x, float("nan"), float("nan"), 0
        r, res, bwe = _residual(A, absA, x, b)
        steps = 0
        while steps < self.refine and self._wants_refinement(res, bwe, refine_tol):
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

    def _correct(self, b: np.ndarray) -> np.ndarray:
        """One application for :meth:`apply_inverse` (an iterative backend may solve it more loosely)."""
        return self._solve(b)

    def _residual_hint(self) -> str:
        return ""

    def _recover(self, residual: float) -> bool:
        """Try a more careful factorisation after an inaccurate solve; True if done."""
        return False

    def _stricter(self) -> bool:
        return False

    def _relax(self) -> None:
        pass


# --------------------------------------------------------------------------
# SuperLU (scipy)
