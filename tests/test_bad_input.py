"""Bad input gets a clear error naming the field and what is allowed."""

import numpy as np
import pytest

from fdmm.boundary import BoundaryConditionError, SideBC, TemperatureBCs, VelocityBCs
from fdmm.cli import main
from fdmm.grid import Grid, GridError
from fdmm.stokes import StokesInputError, StokesSolver


@pytest.mark.parametrize("nx,ny", [(2, 5), (5, 1), (0, 0)])
def test_too_few_nodes(nx, ny):
    with pytest.raises(GridError, match="at least 3"):
        Grid(nx, ny)


def test_bad_extent_and_types():
    with pytest.raises(GridError, match="x1 must be greater"):
        Grid(5, 5, 1.0, 0.0)
    with pytest.raises(GridError, match="integer"):
        Grid(5.5, 5)
    with pytest.raises(GridError, match="finite"):
        Grid(5, 5, 0.0, np.inf)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_non_positive_or_non_finite_viscosity(bad):
    grid = Grid(6, 5)
    eta_s = np.ones(grid.shape("nodes"))
    eta_s[2, 3] = bad
    with pytest.raises(StokesInputError, match=r"eta_s .*(positive|finite).*ix=3, iy=2"):
        StokesSolver(grid).solve(eta_s, 1.0)


def test_nan_density_names_field():
    grid = Grid(6, 5)
    rho = np.zeros(grid.shape("vy"))
    rho[1, 1] = np.nan
    with pytest.raises(StokesInputError, match="rho_vy .*not finite"):
        StokesSolver(grid).solve(1.0, 1.0, 0.0, rho)


def test_wrong_shape_names_expected_shape():
    grid = Grid(6, 5)
    with pytest.raises(StokesInputError, match=r"eta_n .*shape \(4, 5\)"):
        StokesSolver(grid).solve(1.0, np.ones((5, 6)))


def test_unknown_boundary_condition_lists_allowed():
    with pytest.raises(BoundaryConditionError, match="free_slip, no_slip, velocity"):
        VelocityBCs(left="slippery")
    with pytest.raises(BoundaryConditionError, match="unknown side 'front'"):
        VelocityBCs.from_mapping({"front": "free_slip"})
    with pytest.raises(BoundaryConditionError, match="vx must be a number"):
        SideBC("velocity", "fast", 0.0)
    # temperature conditions live in the same module and fail the same way
    with pytest.raises(BoundaryConditionError, match="fixed, insulating, flux"):
        TemperatureBCs(left="hot")


def test_bad_pressure_option():
    with pytest.raises(StokesInputError, match="pressure must be 'mean'"):
        StokesSolver(Grid(5, 5), pressure="zero")
    with pytest.raises(StokesInputError, match="outside the grid"):
        StokesSolver(Grid(5, 5), pressure=("cell", 9, 0, 0.0))


def test_cli_reports_errors_without_traceback(capsys):
    assert main(["verify", "solcz"]) == 2
    err = capsys.readouterr().err
    assert "unknown verification case 'solcz'" in err and "solcx, solkz, solvi" in err
    assert "Traceback" not in err
    with pytest.raises(SystemExit):
        main(["verify", "solcx", "--nx", "2"])
    assert "at least 3" in capsys.readouterr().err


def test_a_lost_symmetry_is_told_as_round_off_not_as_api_misuse(monkeypatch):
    # The Stokes matrix is symmetric by construction; the backend's advice (pass the full matrix,
    # use symmetric=False) is for callers of fdmm.linalg and would mislead a model's user.
    from fdmm import linalg
    from fdmm.stokes import StokesSolveError

    solver = StokesSolver(Grid(6, 5), backend="superlu")

    def refuse(A):
        raise linalg.SolverError("matrix is not symmetric although symmetric=True: 2 entries differ")

    monkeypatch.setattr(solver.linear, "factorize", refuse)
    with pytest.raises(StokesSolveError, match="lost its symmetry to round-off") as info:
        solver.solve(1.0, 1.0, 0.0, 1.0)
    assert "symmetric=False" not in str(info.value)
