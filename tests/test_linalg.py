"""Tests of fdmm.linalg: the direct-solver layer.

The test matrix is built here: a 2-D MAC (staggered) Stokes-like saddle point
``[[K, B^T], [B, 0]]`` on ``nc x nc`` cells of the unit square, with ``K`` a
variable-coefficient (1 to 1e6) vector Laplacian (SPD, Dirichlet walls) and
``B`` the discrete divergence scaled like a continuity equation (eta_min / h),
one pressure unknown removed so that the matrix is non-singular.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from fdmm import linalg
from fdmm.linalg import (
    DirectSolver,
    PardisoSolver,
    SolverAccuracyWarning,
    SolverError,
    SolverFallbackWarning,
    SuperLUSolver,
    UmfpackSolver,
    available_backends,
    make_solver,
    solve,
)

BACKENDS = available_backends()
HAS_PARDISO = "pardiso" in BACKENDS
NC = 24  # cells a side: 1679 unknowns


# --------------------------------------------------------------------------
# Test matrices
# --------------------------------------------------------------------------


def viscosity(kind: str, contrast: float = 1e6, seed: int = 0):
    """Viscosity field eta(x, y) in [1, contrast]."""
    if kind == "sinker":  # a stiff circular inclusion in a weak matrix
        return lambda x, y: np.where((x - 0.5) ** 2 + (y - 0.6) ** 2 < 0.15**2, contrast, 1.0)
    if kind == "solcx":  # a vertical jump, as in the SolCx benchmark
        return lambda x, y: np.where(x < 0.5, 1.0, contrast)
    if kind == "random":  # log-uniform, independent at every point: the harsh case
        rng = np.random.default_rng(seed)
        return lambda x, y: contrast ** rng.random(np.shape(x))
    raise ValueError(kind)


def saddle_point(nc: int = NC, kind: str = "sinker", pin: bool = True, seed: int = 0):
    """MAC Stokes-like saddle point matrix; returns ``(A, n_velocity)``."""
    eta = viscosity(kind, seed=seed)
    h = 1.0 / nc
    xv = np.linspace(0.0, 1.0, nc + 1)
    xc = 0.5 * (xv[:-1] + xv[1:])

    def laplacian(mx, my, ex, ey):
        # -div(eta grad u) on an mx x my grid of unknowns (x fastest), zero
        # Dirichlet ghosts; ex / ey: coefficients on the x / y edges.
        dx = sp.diags([np.ones(mx), -np.ones(mx)], [0, -1], shape=(mx + 1, mx)) / h
        dy = sp.diags([np.ones(my), -np.ones(my)], [0, -1], shape=(my + 1, my)) / h
        G = sp.vstack([sp.kron(sp.identity(my), dx), sp.kron(dy, sp.identity(mx))]).tocsr()
        return (G.T @ sp.diags(np.concatenate([ex.ravel(), ey.ravel()])) @ G).tocsr()

    eta_c = eta(*np.meshgrid(xc, xc))  # cell centres
    kx = laplacian(nc - 1, nc, eta_c, eta(*np.meshgrid(xv[1:-1], xv)))
    ky = laplacian(nc, nc - 1, eta(*np.meshgrid(xv, xv[1:-1])), eta_c)
    K = sp.block_diag([kx, ky]).tocsr()
    d = sp.diags([np.ones(nc - 1), -np.ones(nc - 1)], [0, -1], shape=(nc, nc - 1)) / h
    B = sp.hstack([sp.kron(sp.identity(nc), d), sp.kron(d, sp.identity(nc))]).tocsr() / h
    if pin:
        B = B[1:, :]  # remove one pressure unknown: kills the constant-pressure null space
    A = sp.bmat([[K, B.T], [B, None]], format="csr")
    A.sort_indices()
    return A, K.shape[0]


@pytest.fixture(scope="module")
def system():
    A, nu = saddle_point()
    x = np.random.default_rng(1).standard_normal(A.shape[0])
    return A, nu, x, A @ x


def rel_res(A, x, b):
    return np.linalg.norm(A @ x - b) / np.linalg.norm(b)


def rel_err(x, x_true):
    return np.linalg.norm(x - x_true) / np.linalg.norm(x_true)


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
    assert linalg.PREFERENCE == ("pardiso", "umfpack", "superlu")


def test_make_solver_unknown_name_lists_valid_names():
    with pytest.raises(ValueError) as exc:
        make_solver("mumps")
    msg = str(exc.value)
    assert "mumps" in msg
    for name in ("auto", "pardiso", "umfpack", "superlu"):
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


def sloppy_solver(delta, **kwargs):
    """SuperLU factorising A with every entry perturbed by a relative ``delta``."""

    class Sloppy(SuperLUSolver):
        def _factorize(self, A):
            B = A.copy()
            B.data *= 1 + delta * np.random.default_rng(0).standard_normal(B.nnz)
            super()._factorize(B)

    return Sloppy(**kwargs)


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
# Errors
# --------------------------------------------------------------------------


@pytest.mark.parametrize("symmetric", [True, False], ids=["sym", "nonsym"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_singular_saddle_point_raises(backend, symmetric):
    """Pressure not fixed anywhere and a right-hand side outside the range."""
    A, nu = saddle_point(pin=False)
    b = np.zeros(A.shape[0])
    b[nu:] = 1.0  # net divergence: no solution exists
    s = make_solver(backend, symmetric=symmetric)
    with pytest.raises(SolverError, match="singular"):
        s.factorize(A)
        s.solve(b)


@pytest.mark.parametrize("backend", BACKENDS)
def test_duplicate_row_singular_raises(backend, system):
    A = system[0].tolil()
    A[3, :] = A[4, :]
    A = A.tocsr()
    b = np.random.default_rng(6).standard_normal(A.shape[0])
    s = make_solver(backend)
    with pytest.raises(SolverError, match="singular"):
        s.factorize(A)
        s.solve(b)


def test_superlu_exactly_singular_message():
    A = sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises(SolverError, match="singular matrix"):
        SuperLUSolver().factorize(A)


@pytest.mark.parametrize("value", [np.nan, np.inf], ids=["nan", "inf"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_non_finite_matrix_raises(backend, value, system):
    A = system[0].copy()
    A.data[7] = value
    s = make_solver(backend, symmetric=False)
    with pytest.raises(SolverError, match="NaN" if np.isnan(value) else "Inf"):
        s.factorize(A)
    s.factorize(system[0])  # a valid matrix still works afterwards
    with pytest.raises(SolverError, match="non-finite"):
        s.refactorize(A)


@pytest.mark.parametrize("backend", BACKENDS)
def test_non_finite_rhs_raises(backend, system):
    A, _, _, b = system
    s = make_solver(backend, symmetric=True)
    s.factorize(A)
    bad = b.copy()
    bad[5] = np.nan
    with pytest.raises(SolverError, match="right-hand side.*NaN"):
        s.solve(bad)


@pytest.mark.parametrize("explicit_zeros", [False, True], ids=["structural", "stored-zeros"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_empty_row_raises(backend, explicit_zeros, system):
    A = system[0].copy()
    row = 10
    A.data[A.indptr[row]:A.indptr[row + 1]] = 0.0
    if not explicit_zeros:
        A.eliminate_zeros()
    with pytest.raises(SolverError, match=r"empty row.*\b10\b"):
        make_solver(backend).factorize(A)


def test_empty_column_raises():
    A = sp.csr_matrix(np.array([[1.0, 0.0], [1.0, 0.0]]))
    with pytest.raises(SolverError, match="empty column"):
        SuperLUSolver().factorize(A)


def test_not_square_raises():
    with pytest.raises(SolverError, match="square"):
        SuperLUSolver().factorize(sp.random(4, 5, density=0.5, format="csr"))


@pytest.mark.parametrize("backend", BACKENDS)
def test_symmetric_mode_rejects_nonsymmetric_matrix(backend, system):
    A = system[0].copy()
    A.data[A.indptr[0]] *= 1.0 + 1e-6  # breaks symmetry only if off-diagonal
    i, j = 0, int(A.indices[A.indptr[0]])
    if i == j:
        A.data[A.indptr[0] + 1] *= 1.0 + 1e-6
    with pytest.raises(SolverError, match="not symmetric"):
        make_solver(backend, symmetric=True).factorize(A)
    make_solver(backend, symmetric=True, check_symmetry=False)  # can be switched off


def test_solve_before_factorize_and_bad_rhs_shape(system):
    s = make_solver("superlu")
    with pytest.raises(SolverError, match="before"):
        s.solve(np.ones(3))
    s.factorize(system[0])
    with pytest.raises(SolverError, match="shape"):
        s.solve(np.ones(3))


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
# PARDISO specifics
# --------------------------------------------------------------------------

needs_pardiso = pytest.mark.skipif(not HAS_PARDISO, reason="pypardiso/MKL not installed")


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
