"""Tests of fdmm.linalg: accuracy, iterative refinement and refactorisation on every installed backend.

The test matrices are described in ``tests/linalg_matrices.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdmm.linalg import DirectSolver, SolverAccuracyWarning, SolverError, make_solver
from fdmm.linalg.pardiso import PardisoSolver
from linalg_matrices import BACKENDS, HAS_PARDISO, NC, rel_err, rel_res, saddle_point, sloppy_solver


# --------------------------------------------------------------------------
# Accuracy
# --------------------------------------------------------------------------


@pytest.mark.parametrize("symmetric", [True, False], ids=["sym", "nonsym"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_known_solution(backend, symmetric, system):
    A, _, x_true, b = system
    s = make_solver(backend, symmetric=symmetric)
    assert isinstance(s, DirectSolver) and s.name == backend
    s.factorize(A)
    x = s.solve(b)
    assert x.shape == b.shape
    assert rel_res(A, x, b) < 1e-10
    assert s.info["residual"] == pytest.approx(rel_res(A, x, b), rel=1e-6, abs=1e-16)
    assert rel_err(x, x_true) < 1e-6
    assert set(s.timings) >= {"analyse", "factor", "solve"}
    assert all(t >= 0 for t in s.timings.values())


@pytest.mark.parametrize("kind", ["solcx", "random"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_known_solution_other_viscosity_fields(backend, kind):
    A, _ = saddle_point(kind=kind)
    x_true = np.random.default_rng(2).standard_normal(A.shape[0])
    b = A @ x_true
    s = make_solver(backend, symmetric=True)
    s.factorize(A)
    x = s.solve(b)
    assert rel_res(A, x, b) < 1e-10
    assert rel_err(x, x_true) < 1e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_symmetric_and_nonsymmetric_modes_agree(backend, system):
    A, _, _, b = system
    xs = []
    for symmetric in (True, False):
        s = make_solver(backend, symmetric=symmetric)
        s.factorize(A)
        xs.append(s.solve(b))
    assert rel_err(xs[0], xs[1]) < 1e-8


@pytest.mark.parametrize("symmetric", [True, False], ids=["sym", "nonsym"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_no_silent_garbage_on_the_harsh_field(backend, symmetric):
    """Either an accurate answer or a SolverError, never a wrong x.

    PARDISO's non-symmetric mode (mtype 11, static pivoting) can break down on
    saddle point matrices; the residual check must catch that.
    """
    A, _ = saddle_point(32, kind="random", seed=0)
    b = A @ np.random.default_rng(3).standard_normal(A.shape[0])
    s = make_solver(backend, symmetric=symmetric)
    try:
        s.factorize(A)
        x = s.solve(b)
    except SolverError as err:
        assert not symmetric, f"symmetric mode should be robust: {err}"
        assert "residual" in str(err) or "singular" in str(err)
    else:
        assert rel_res(A, x, b) < 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
def test_multiple_right_hand_sides(backend, system):
    A, _, _, _ = system
    X = np.random.default_rng(4).standard_normal((A.shape[0], 3))
    B = A @ X
    s = make_solver(backend, symmetric=True)
    s.factorize(A)
    Y = s.solve(B)
    assert Y.shape == B.shape
    for k in range(3):
        assert rel_res(A, Y[:, k], B[:, k]) < 1e-10
    assert rel_err(s.solve(B[:, 1]), Y[:, 1]) < 1e-6
    assert rel_err(Y, X) < 1e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_zero_rhs_gives_zero(backend, system):
    A = system[0]
    s = make_solver(backend, symmetric=True)
    s.factorize(A)
    x = s.solve(np.zeros(A.shape[0]))
    assert not x.any()


def test_apply_inverse_is_one_unrefined_solve(system):
    """apply_inverse applies the (perturbed) factorisation once: no refinement, unlike solve."""
    A, _, x_true, b = system
    s = sloppy_solver(1e-8)
    with pytest.raises(SolverError, match="before a successful factorize"):
        s.apply_inverse(b)
    s.factorize(A)
    once = s.apply_inverse(b)
    refined = s.solve(b)
    assert rel_res(A, once, b) > 100 * rel_res(A, refined, b)  # the perturbation shows without refinement
    np.testing.assert_array_equal(once, s._solve(b))
    with pytest.raises(SolverError):
        s.apply_inverse(np.full(A.shape[0], np.nan))




def test_refinement_recovers_a_sloppy_factorisation(system):
    """The solver-level refinement loop, driven by a deliberately perturbed LU."""
    A, _, x_true, b = system
    s = sloppy_solver(1e-8, refine=0, max_residual=1.0)
    s.factorize(A)
    with pytest.warns(SolverAccuracyWarning, match="backward error"):
        s.solve(b)
    assert s.info["residual"] > 1e-10 and s.info["refine_steps"] == 0
    s = sloppy_solver(1e-8, refine=8)
    s.factorize(A)
    x = s.solve(b)
    assert 1 <= s.info["refine_steps"] <= 8
    assert rel_res(A, x, b) < 1e-10
    assert s.info["backward_error"] <= s.refine_tol
    assert s.info["residual"] == pytest.approx(rel_res(A, x, b), rel=1e-6)

def test_refine_tol_per_call_refines_only_what_the_checks_need(system):
    """``solve(b, refine_tol=inf)`` (a caller that refines itself) takes no step on an acceptable
    solve that the default refines, and still refines one that the checks would refuse."""
    A, _, _, b = system
    s = sloppy_solver(1e-11)
    s.factorize(A)
    s.solve(b)
    assert s.info["refine_steps"] >= 1  # the default refines to refine_tol
    assert s.solve(b, refine_tol=np.inf) is not None
    assert s.info["refine_steps"] == 0 and s.info["backward_error"] > s.refine_tol
    s = sloppy_solver(1e-8, max_residual=1e-10)  # unrefined: residual and backward error above the limits
    s.factorize(A)
    x = s.solve(b, refine_tol=np.inf)
    assert s.info["refine_steps"] >= 1 and rel_res(A, x, b) <= s.max_residual



def test_inaccurate_solve_is_rejected(system):
    """A factorisation too far off for refinement: SolverError, not a wrong x."""
    A, _, _, b = system
    s = sloppy_solver(1e-5)
    s.factorize(A)
    with pytest.raises(SolverError, match="residual.*backward error"):
        s.solve(b)
    s = sloppy_solver(1e-5, max_residual=None)  # check switched off: a warning only
    s.factorize(A)
    with pytest.warns(SolverAccuracyWarning):
        s.solve(b)


@pytest.mark.skipif(not HAS_PARDISO, reason="pypardiso/MKL not installed")
def test_pardiso_reaches_1e10_on_harsh_field_at_larger_size():
    """1e6 contrast, point-wise random: PARDISO perturbs pivots; refinement fixes it."""
    A, _ = saddle_point(100, kind="random", seed=0)
    b = A @ np.random.default_rng(1).standard_normal(A.shape[0])
    s = PardisoSolver(symmetric=True)
    s.factorize(A)
    x = s.solve(b)
    assert rel_res(A, x, b) < 1e-10
    assert s.info["perturbed_pivots"] >= 0 and s.info["refinement_steps"] >= 0


# --------------------------------------------------------------------------
# refactorize
# --------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_refactorize_same_pattern_new_values(backend, system):
    A1, _, _, _ = system
    A2, _ = saddle_point(kind="solcx")  # same pattern, other viscosity
    assert np.array_equal(A1.indices, A2.indices) and not np.allclose(A1.data, A2.data)
    x_true = np.random.default_rng(5).standard_normal(A2.shape[0])
    b2 = A2 @ x_true
    s = make_solver(backend, symmetric=True)
    s.factorize(A1)
    s.refactorize(A2)
    x = s.solve(b2)
    assert rel_res(A2, x, b2) < 1e-10
    assert rel_err(x, x_true) < 1e-6
    assert s.counts["factor"] == 2
    if backend == "pardiso":
        assert s.counts["analyse"] == 1  # the symbolic analysis was reused
        assert s.timings["analyse"] == 0.0
        assert s.counts.get("reanalyse", 0) == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_refactorize_in_place_modified_matrix(backend, system):
    """A time loop that overwrites A.data in place; the solver keeps its own copy."""
    A = system[0].copy()
    s = make_solver(backend, symmetric=True)
    s.factorize(A)
    b = system[3]
    A.data *= 3.0  # does not affect the stored factorisation
    assert rel_res(system[0], s.solve(b), b) < 1e-10
    s.refactorize(A)
    assert rel_res(A, s.solve(b), b) < 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
def test_refactorize_with_changed_pattern_falls_back(backend, system):
    A1 = system[0]
    A2, _ = saddle_point(nc=NC - 4)
    b2 = A2 @ np.random.default_rng(7).standard_normal(A2.shape[0])
    s = make_solver(backend, symmetric=True)
    s.factorize(A1)
    s.refactorize(A2)
    assert rel_res(A2, s.solve(b2), b2) < 1e-10
    if backend == "pardiso":
        assert s.counts["analyse"] == 2


def test_refactorize_before_factorize_factorizes(system):
    A, _, x_true, b = system
    s = make_solver(BACKENDS[0], symmetric=True)
    s.refactorize(A)
    assert rel_err(s.solve(b), x_true) < 1e-6


# --------------------------------------------------------------------------
