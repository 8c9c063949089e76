"""The ``petsc`` and ``petsc-iterative`` backends in one process (the MPI runs: tests/test_mpi.py).

The direct ``petsc`` backend also runs the shared linear-algebra suite (tests/test_linalg_*.py), which
parametrises over every installed backend. Skipped where petsc4py is not installed (``fdmm[mpi]``,
Python >= 3.12; ``.ci/run`` installs it in a second environment).
"""

from __future__ import annotations

import numpy as np
import pytest

from fdmm import linalg
from fdmm.linalg.petsc_ranks import probe

pytestmark = pytest.mark.skipif(probe() is not None, reason=f"petsc4py not available: {probe()}")


def solcx(n):
    from fdmm.verification.cases import get as get_case
    from fdmm.verification.fd import grid_materials

    case = get_case("solcx")
    grid = case.grid(n)
    m = grid_materials(case, grid, "harmonic")
    return grid, (m["eta_s"], m["eta_n"], m["rho_vx"], m["rho_vy"])


def test_iterative_solcx_equals_the_direct_solution_with_a_flat_iteration_count():
    from fdmm.stokes import StokesSolver

    its = []
    for n in (51, 101):
        grid, fields = solcx(n)
        direct = StokesSolver(grid, backend="petsc").solve(*fields)
        iterative = StokesSolver(grid, backend="petsc-iterative").solve(*fields)
        scale = np.abs(direct.vx).max()
        assert np.abs(iterative.vx - direct.vx).max() < 1e-7 * scale
        assert np.abs(iterative.vy - direct.vy).max() < 1e-7 * scale
        assert np.abs(iterative.p - direct.p).max() < 1e-6 * np.abs(direct.p).max()
        assert iterative.info["backend"] == "petsc-iterative" and direct.info["iterations"] is None
        its.append(iterative.info["iterations"])
    # measured 20 and 20 (SolCx, contrast 1e6; docs/scaling.md)
    assert max(its) <= 40 and its[1] <= 1.5 * its[0], its


def test_iteration_limit_is_an_error_with_petscs_reason():
    from fdmm.stokes import StokesSolveError, StokesSolver

    grid, fields = solcx(33)
    solver = StokesSolver(grid, backend="petsc-iterative", solver_options={"ksp_max_it": 3})
    with pytest.raises(StokesSolveError, match=r"DIVERGED_MAX_IT after 3 iteration\(s\)"):
        solver.solve(*fields)
    # one solver's options stay its own: the next solver converges with the defaults
    assert StokesSolver(grid, backend="petsc-iterative").solve(*fields).info["iterations"] > 3


def test_direct_refactorisation_reuses_the_analysis_and_changes_the_answer():
    grid, (eta_s, eta_n, rho_vx, rho_vy) = solcx(41)
    from fdmm.stokes import StokesSolver

    solver = StokesSolver(grid, backend="petsc")
    first = solver.solve(eta_s, eta_n, rho_vx, rho_vy)
    second = solver.solve(2 * eta_s, 2 * eta_n, rho_vx, rho_vy)  # twice the viscosity: half the velocity
    assert solver.linear.counts["analyse"] == 1 and solver.linear.counts["factor"] == 2
    assert solver.linear.info["analysis_reused"] is True
    assert np.allclose(second.vx, 0.5 * first.vx, rtol=1e-8, atol=1e-12 * np.abs(first.vx).max())


@pytest.mark.parametrize("options, error", [
    ({"package": "mumps2"}, "package must be one of mumps, superlu_dist"),
    ({"ordering": "best"}, "ordering must be one of amd, amf, scotch, pord, metis, qamd, auto"),
    ({"ldlt": True}, "ldlt=True needs symmetric=True"),
])
def test_bad_settings_name_the_allowed_values(options, error):
    with pytest.raises(ValueError, match=error):
        linalg.make_solver("petsc", symmetric=False, **options)


@pytest.mark.parametrize("package, ldlt", [("superlu_dist", False), ("mumps", True)])
def test_other_factorisations_agree(package, ldlt):
    from linalg_matrices import rel_err, saddle_point

    A, nv = saddle_point(16)
    x_true = np.random.default_rng(1).standard_normal(A.shape[0])
    s = linalg.make_solver("petsc", symmetric=True, package=package, ldlt=ldlt)
    s.factorize(A)
    assert rel_err(s.solve(A @ x_true), x_true) < 1e-8


def test_model_file_options_reach_petsc_and_the_thermal_model_runs(tmp_path):
    from fdmm.config import load_model
    from fdmm.stepping import Model

    rows = {}
    for backend in ("superlu", "petsc", "petsc-iterative"):
        over = ["domain.nx=21", "domain.ny=21", f"solver.backend={backend}"]
        if backend == "petsc":
            over.append("solver.petsc.mat_mumps_icntl_7=6")
        model = Model(load_model("convection-fk", overrides=over))
        rows[backend] = [model.advance().row for _ in range(2)]
        if backend == "petsc":
            factor = model.stokes.linear
            assert factor.settings["options"] == {"mat_mumps_icntl_7": "6"}
    for backend in ("petsc", "petsc-iterative"):  # the iterative one also solves the energy equation (GMRES)
        for a, b in zip(rows["superlu"], rows[backend]):
            assert abs(a["vrms"] - b["vrms"]) <= 1e-9 * a["vrms"]
            assert abs(a["T_mean"] - b["T_mean"]) <= 1e-9 * abs(a["T_mean"])
            assert (b["stokes_iterations"] is None) == (backend == "petsc")
    assert 0 < rows["petsc-iterative"][0]["stokes_iterations"] <= 40


def test_petsc_options_need_a_petsc_backend():
    from fdmm.config import ConfigError, load_model

    with pytest.raises(ConfigError, match="solver.petsc options apply only to the 'petsc' and 'petsc-iterative'"):
        load_model("falling-block", overrides=["solver.petsc.ksp_rtol=1e-3"])


def test_petsc_errors_are_named(monkeypatch):
    from fdmm.linalg import petsc, petsc_ranks

    PETSc = petsc_ranks.import_petsc()
    A, _ = __import__("linalg_matrices").saddle_point(8)
    solver = linalg.make_solver("petsc", symmetric=True)
    solver.factorize(A)

    def fails(code):
        def solve(self, b, rtol):
            raise PETSc.Error(code)
        return solve

    monkeypatch.setattr(petsc_ranks._Part, "solve", fails(55))
    with pytest.raises(MemoryError, match="PETSc ran out of memory in the solve"):
        solver.solve(np.ones(A.shape[0]))
    monkeypatch.setattr(petsc_ranks._Part, "solve", fails(76))
    with pytest.raises(linalg.SolverError, match=r"PETSc error 76 \(error in a library PETSc calls"):
        solver.solve(np.ones(A.shape[0]))
    assert petsc.PETSC_ERR_MEM == 55
