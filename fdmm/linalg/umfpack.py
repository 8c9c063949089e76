"""The ``umfpack`` backend: SuiteSparse UMFPACK through ``scikits.umfpack`` (optional)."""

from __future__ import annotations

import functools
import logging
import time
import warnings
from typing import Any

import numpy as np
import scipy.sparse as sp

from fdmm.linalg.base import DirectSolver, SolverError

logger = logging.getLogger(__name__)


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
