"""Tests of fdmm.linalg: what is particular to the PARDISO and UMFPACK backends.

The test matrices are described in ``tests/linalg_matrices.py``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from fdmm import linalg
from fdmm.linalg import SolverError, SolverFallbackWarning, available_backends, make_solver
from fdmm.linalg.pardiso import PardisoSolver
from fdmm.linalg.umfpack import UmfpackSolver
from linalg_matrices import BACKENDS, HAS_PARDISO, needs_pardiso, rel_err, rel_res, saddle_point


# --------------------------------------------------------------------------
# PARDISO specifics
# --------------------------------------------------------------------------

@needs_pardiso
def test_pardiso_info_inertia_and_close(system):
    A, nu, _, b = system
    s = PardisoSolver(symmetric=True)
    assert s.mtype == -2
    s.factorize(A)
    assert s.info["inertia"] == (nu, A.shape[0] - nu)  # SPD K, full-rank B
    assert s.info["perturbed_pivots"] == 0
    s.solve(b)
    assert "refinement_steps" in s.info
    s.close()
    with pytest.raises(SolverError, match="before"):
        s.solve(b)
    s.close()  # idempotent
    s.factorize(A)  # reusable after close
    assert rel_res(A, s.solve(b), b) < 1e-10
    with PardisoSolver(symmetric=False) as s2:
        assert s2.mtype == 11
        s2.factorize(A)
        assert rel_res(A, s2.solve(b), b) < 1e-10


@needs_pardiso
def test_pardiso_upper_triangle_structure():
    """Upper triangle, sorted, with an explicit diagonal in every row."""
    A, nu = saddle_point(6)
    n = A.shape[0]
    s = PardisoSolver(symmetric=True)
    indptr, indices, gather = s._upper(A)
    assert indptr[-1] == indices.size == gather.size
    rows = np.repeat(np.arange(n), np.diff(indptr))
    assert (indices >= rows).all()
    assert (indices[indptr[:-1]] == np.arange(n)).all()  # diagonal first in each row
    assert all((np.diff(indices[indptr[i]:indptr[i + 1]]) > 0).all() for i in range(n))
    U = sp.csr_matrix((np.append(A.data, 0.0)[gather], indices, indptr), shape=A.shape)
    assert abs(U - sp.triu(A)).max() == 0.0
    assert (gather[indptr[nu:-1]] == A.nnz).all()  # zero pressure diagonal inserted


@pytest.mark.skipif("umfpack" not in BACKENDS, reason="scikits.umfpack not installed")
def test_umfpack_has_no_symbolic_reuse(system):
    A, _, _, b = system
    s = UmfpackSolver()
    s.factorize(A)
    s.refactorize(A)
    assert s.counts["factor"] == 2
    assert rel_res(A, s.solve(b), b) < 1e-10


def test_umfpack_wrapper_against_a_stand_in_module(monkeypatch, system):
    """The UMFPACK code path, with a fake ``scikits.umfpack`` (UmfpackLU(A).solve(b)).

    The stand-in mimics what scikits.umfpack does on a singular matrix: warn
    "Singular matrix" in the factorisation and "Zeroing nan and inf entries..."
    in the solve, instead of raising.
    """
    import sys
    import types

    import scipy.sparse.linalg as spla

    class FakeLU:
        def __init__(self, A):
            assert sp.isspmatrix_csc(A) or isinstance(A, sp.csc_array)
            try:
                self._lu = spla.splu(A)
            except RuntimeError:
                warnings.warn("Singular matrix", UserWarning)
                self._lu = None

        def solve(self, b):
            if self._lu is None:
                warnings.warn("Zeroing nan and inf entries...", UserWarning)
                return np.zeros_like(b)
            return self._lu.solve(b)

    fake = types.ModuleType("scikits.umfpack")
    fake.UmfpackLU = FakeLU
    pkg = types.ModuleType("scikits")
    pkg.umfpack = fake
    monkeypatch.setitem(sys.modules, "scikits", pkg)
    monkeypatch.setitem(sys.modules, "scikits.umfpack", fake)
    monkeypatch.setattr(UmfpackSolver, "probe", staticmethod(lambda: None))
    monkeypatch.delenv(linalg.ENV_VAR, raising=False)

    assert "umfpack" in available_backends()
    A, _, x_true, b = system
    s = make_solver("umfpack", symmetric=True)
    s.factorize(A)
    assert rel_err(s.solve(b), x_true) < 1e-6
    s.refactorize(A)
    assert s.counts["factor"] == 2  # no symbolic reuse
    with pytest.raises(SolverError, match="singular"):
        s.factorize(sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 4.0]])))
    if not HAS_PARDISO:
        with pytest.warns(SolverFallbackWarning, match="umfpack"):
            assert make_solver().name == "umfpack"
