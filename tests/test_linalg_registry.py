"""Tests of fdmm.linalg: the test matrix, the backend registry, the factory and the one-call solve.

The test matrices are described in ``tests/linalg_matrices.py``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fdmm import linalg
from fdmm.linalg import SolverError, SolverFallbackWarning, available_backends, make_solver, solve
from fdmm.linalg.pardiso import PardisoSolver
from fdmm.linalg.petsc import PetscSolver
from fdmm.linalg.superlu import SuperLUSolver
from fdmm.linalg.umfpack import UmfpackSolver
from linalg_matrices import BACKENDS, HAS_PARDISO, rel_err, saddle_point


# --------------------------------------------------------------------------
# The test matrix itself
# --------------------------------------------------------------------------


def test_test_matrix_is_a_symmetric_nonsingular_saddle_point(system):
    A, nu, _, _ = system
    assert abs(A - A.T).max() == 0.0
    assert A[nu:, nu:].nnz == 0  # zero pressure block
    eta_ratio = A.diagonal()[:nu].max() / A.diagonal()[:nu].min()
    assert eta_ratio > 1e5
    small, nu8 = saddle_point(8)
    ev = np.linalg.eigvalsh(small.toarray())
    assert (ev > 0).sum() == nu8 and (ev < 0).sum() == small.shape[0] - nu8  # inertia
    ev_free = np.linalg.eigvalsh(saddle_point(8, pin=False)[0].toarray())
    assert np.abs(ev_free).min() < 1e-6 * np.abs(ev).min()  # constant-pressure null space


# --------------------------------------------------------------------------
# Registry and factory
# --------------------------------------------------------------------------


def test_available_backends_ordered_and_superlu_always():
    assert "superlu" in BACKENDS
    assert BACKENDS == [b for b in linalg.PREFERENCE if b in BACKENDS]
    assert linalg.PREFERENCE == ("pardiso", "petsc", "umfpack", "superlu")
    assert set(linalg.NAMES) == {*linalg.PREFERENCE, "petsc-iterative"}


def test_make_solver_unknown_name_lists_valid_names():
    with pytest.raises(ValueError) as exc:
        make_solver("mumps")
    msg = str(exc.value)
    assert "mumps" in msg
    for name in ("auto", "pardiso", "petsc", "petsc-iterative", "umfpack", "superlu"):
        assert repr(name) in msg


def test_make_solver_names_are_case_insensitive():
    assert make_solver("SuperLU").name == "superlu"


def test_auto_picks_first_available(monkeypatch):
    monkeypatch.delenv(linalg.ENV_VAR, raising=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error" if BACKENDS[0] == "pardiso" else "ignore")
        s = make_solver("auto", symmetric=True)
    assert s.name == BACKENDS[0]
    assert s.symmetric


def test_auto_falls_back_to_superlu_with_warning(monkeypatch, system):
    monkeypatch.delenv(linalg.ENV_VAR, raising=False)
    monkeypatch.setattr(PardisoSolver, "probe", staticmethod(lambda: "hidden by the test"))
    monkeypatch.setattr(UmfpackSolver, "probe", staticmethod(lambda: "not installed"))
    monkeypatch.setattr(PetscSolver, "probe", staticmethod(lambda: "not installed"))
    assert available_backends() == ["superlu"]
    with pytest.warns(SolverFallbackWarning, match="superlu") as rec:
        s = make_solver()
    assert "hidden by the test" in str(rec[0].message)
    assert isinstance(s, SuperLUSolver)
    A, _, x_true, b = system
    s.factorize(A)
    assert rel_err(s.solve(b), x_true) < 1e-6


def test_explicitly_requested_unavailable_backend_raises(monkeypatch):
    monkeypatch.setattr(PardisoSolver, "probe", staticmethod(lambda: "hidden by the test"))
    with pytest.raises(SolverError, match="hidden by the test"):
        make_solver("pardiso")


@pytest.mark.filterwarnings("ignore::fdmm.linalg.SolverFallbackWarning")
def test_env_var_selects_backend(monkeypatch):
    monkeypatch.setenv(linalg.ENV_VAR, "superlu")
    assert make_solver().name == "superlu"
    assert make_solver("auto").name == "superlu"
    if HAS_PARDISO:  # an explicit name wins over the environment
        assert make_solver("pardiso").name == "pardiso"
    monkeypatch.setenv(linalg.ENV_VAR, "auto")
    assert make_solver().name == BACKENDS[0]


def test_env_var_unknown_name_raises(monkeypatch):
    monkeypatch.setenv(linalg.ENV_VAR, "bogus")
    with pytest.raises(ValueError, match="FDMM_SOLVER.*superlu"):
        make_solver()


# --------------------------------------------------------------------------


# --------------------------------------------------------------------------
# Convenience function
# --------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore::fdmm.linalg.SolverFallbackWarning")
@pytest.mark.parametrize("backend", ["auto", *BACKENDS])
def test_solve_convenience(backend, system, monkeypatch):
    monkeypatch.delenv(linalg.ENV_VAR, raising=False)
    A, _, x_true, b = system
    x, info = solve(A, b, backend=backend, symmetric=True, refine=2)
    assert info["backend"] == (BACKENDS[0] if backend == "auto" else backend)
    assert info["residual"] < 1e-10
    assert rel_err(x, x_true) < 1e-6
    assert info["refine_steps"] <= 2
    assert set(info["timings"]) >= {"analyse", "factor", "solve"}


# --------------------------------------------------------------------------
