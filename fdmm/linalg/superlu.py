"""The ``superlu`` backend: SuperLU through :func:`scipy.sparse.linalg.splu` (always available)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fdmm.linalg.base import DirectSolver, SolverError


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
