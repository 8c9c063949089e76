"""Second-order convergence of the staggered Stokes solver on manufactured solutions.

Each field is an exact solution of the Stokes equations with a smooth, strongly
varying viscosity (contrast ~e^3 to e^5) and the body force computed from it
(verification.manufactured); the observed order is the fitted slope of log(error)
against log(h) over three resolutions.
"""

import numpy as np
import pytest

from fdmm.boundary import SideBC, VelocityBCs
from fdmm.grid import Grid
from fdmm.stokes import StokesAssembler, StokesSolver
from fdmm.verification.fd import error_norms
from fdmm.verification.manufactured import stream_function_solution

PI = np.pi


def _free_slip_solution():
    # psi = sin(pi x) sin(2 pi y): zero normal velocity and zero shear stress on every wall.
    return stream_function_solution(
        lambda x, y: 2 * PI * np.sin(PI * x) * np.cos(2 * PI * y),
        lambda x, y: PI * np.cos(PI * x) * np.sin(2 * PI * y),
        lambda x, y: np.cos(PI * x) * np.cos(PI * y) + 0.5 * np.sin(PI * (x - 0.5)) * np.cos(2 * PI * y),
        lambda x, y: np.exp(2.0 * x + np.sin(3.0 * y)),
    )


def _no_slip_solution():
    # psi = sin^2(pi x) sin^2(pi y): velocity zero on every wall.
    return stream_function_solution(
        lambda x, y: PI * np.sin(PI * x) ** 2 * np.sin(2 * PI * y),
        lambda x, y: PI * np.sin(2 * PI * x) * np.sin(PI * y) ** 2,
        lambda x, y: np.cos(PI * x) * np.cos(PI * y) + 0.3 * (x * y - 0.25),
        lambda x, y: 1.0 + 20.0 * np.exp(-((x - 0.4) ** 2 + (y - 0.6) ** 2) / 0.05),
    )


def _general_solution():
    # A generic stream function with non-zero velocity on every wall (prescribed velocity).
    return stream_function_solution(
        lambda x, y: -0.9 * np.sin(1.3 * x + 0.7) * np.sin(0.9 * y + 0.3),
        lambda x, y: 1.3 * np.cos(1.3 * x + 0.7) * np.cos(0.9 * y + 0.3),
        lambda x, y: np.sin(x) * np.cos(2 * y),
        lambda x, y: np.exp(2.5 * np.cos(x) * np.sin(y + 1.0)),
    )


def _solve(ms, grid, bcs):
    fx = ms.force(*grid.coords("vx"))[0]
    fy = ms.force(*grid.coords("vy"))[1]
    solver = StokesSolver(grid, bcs)
    sol = solver.solve(grid.sample(ms.eta, "nodes"), grid.sample(ms.eta, "centres"), 0.0, 0.0, (0.0, -1.0), fx, fy)
    errs = {
        "vx": error_norms(sol.vx, grid.sample(ms.vx, "vx"))["L1"],
        "vy": error_norms(sol.vy, grid.sample(ms.vy, "vy"))["L1"],
    }
    pe = grid.sample(ms.p, "centres")
    errs["p"] = error_norms(sol.p - sol.p.mean(), pe - pe.mean())["L1"]
    return errs, sol


def _order(hs, es):
    return np.polyfit(np.log(hs), np.log(es), 1)[0]


CASES = {
    "free_slip": (_free_slip_solution, lambda ms: VelocityBCs(), (0.0, 1.0, 0.0, 1.0), 1.0),
    "no_slip": (_no_slip_solution, lambda ms: VelocityBCs.uniform("no_slip"), (0.0, 1.0, 0.0, 1.0), 1.0),
    "velocity": (_general_solution,
                 lambda ms: VelocityBCs(*(SideBC("velocity", ms.vx, ms.vy) for _ in range(4))),
                 (-0.5, 1.5, 0.2, 1.2), 2.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_second_order_velocity_and_pressure(name):
    make, bcs_of, (x0, x1, y0, y1), aspect = CASES[name]
    ms = make()
    hs, errors = [], {"vx": [], "vy": [], "p": []}
    for n in (17, 33, 65):
        # Non-square cells on the rectangular domain: nx != ny.
        grid = Grid(int(aspect * (n - 1)) + 1, n, x0, x1, y0, y1)
        e, sol = _solve(ms, grid, bcs_of(ms))
        assert sol.residual < 1e-10
        hs.append(grid.dy)
        for k in errors:
            errors[k].append(e[k])
    for k, es in errors.items():
        order = _order(hs, es)
        # Measured (docs/stokes.md): 1.97-2.01 for every field and boundary type.
        assert order > 1.9, f"{name}: {k} order {order:.2f}, errors {es}"


def test_matrix_is_symmetric_with_every_boundary_kind():
    ms = _general_solution()
    grid = Grid(9, 7, 0.0, 2.0, 0.0, 1.0)
    # Tangential prescribed velocity on the left and top (no net flux), free slip right, no slip bottom.
    bcs = VelocityBCs(SideBC("velocity", 0.0, ms.vy), "free_slip", "no_slip", SideBC("velocity", 1.0, 0.0))
    asm = StokesAssembler(grid, bcs)
    A = asm.assemble(grid.sample(ms.eta, "nodes"), grid.sample(ms.eta, "centres")).matrix
    assert abs(A - A.T).max() <= 1e-14 * abs(A).max()
    # Unknowns: interior vx, interior vy, all pressures but the eliminated one.
    nx, ny = grid.nx, grid.ny
    assert A.shape[0] == (nx - 2) * (ny - 1) + (nx - 1) * (ny - 2) + (nx - 1) * (ny - 1) - 1


def test_reference_cell_pressure_mode_keeps_value():
    ms = _free_slip_solution()
    grid = Grid(17, 17)
    fx = ms.force(*grid.coords("vx"))[0]
    fy = ms.force(*grid.coords("vy"))[1]
    eta_s, eta_n = grid.sample(ms.eta, "nodes"), grid.sample(ms.eta, "centres")
    mean = StokesSolver(grid).solve(eta_s, eta_n, fx=fx, fy=fy)
    ref = StokesSolver(grid, pressure=("cell", 3, 5, 7.0)).solve(eta_s, eta_n, fx=fx, fy=fy)
    assert abs(mean.p.mean()) < 1e-12
    assert ref.p[5, 3] == pytest.approx(7.0, abs=1e-12)
    # Same pressure up to a constant, same velocity.
    np.testing.assert_allclose(ref.p - ref.p[5, 3], mean.p - mean.p[5, 3], atol=1e-9)
    np.testing.assert_allclose(ref.vx, mean.vx, atol=1e-12)


def test_pattern_reused_between_solves_gives_same_answer():
    ms = _free_slip_solution()
    grid = Grid(21, 21)
    fx = ms.force(*grid.coords("vx"))[0]
    fy = ms.force(*grid.coords("vy"))[1]
    solver = StokesSolver(grid)
    s1 = solver.solve(grid.sample(ms.eta, "nodes"), grid.sample(ms.eta, "centres"), fx=fx, fy=fy)
    # Second solve with different viscosity, same pattern: must equal a fresh solver's answer.
    eta2 = lambda x, y: 3.0 * ms.eta(x, y) + 1.0  # noqa: E731
    s2 = solver.solve(grid.sample(eta2, "nodes"), grid.sample(eta2, "centres"), fx=fx, fy=fy)
    s3 = StokesSolver(grid).solve(grid.sample(eta2, "nodes"), grid.sample(eta2, "centres"), fx=fx, fy=fy)
    np.testing.assert_allclose(s2.vx, s3.vx, rtol=0, atol=1e-12 * np.abs(s3.vx).max())
    assert not np.allclose(s1.vx, s2.vx)


def test_unbalanced_prescribed_inflow_is_refused():
    from fdmm.stokes import StokesInputError

    grid = Grid(9, 9)
    bcs = VelocityBCs(SideBC("velocity", 1.0, 0.0), "free_slip", "free_slip", "free_slip")
    with pytest.raises(StokesInputError, match="net outflow"):
        StokesSolver(grid, bcs).solve(1.0, 1.0)


def test_balanced_inflow_outflow_solves():
    # Uniform flow through the box: the exact solution vx = 1 everywhere, p constant.
    grid = Grid(9, 7)
    side = SideBC("velocity", 1.0, 0.0)
    sol = StokesSolver(grid, VelocityBCs(side, side, side, side)).solve(1.0, 1.0)
    np.testing.assert_allclose(sol.vx, 1.0, atol=1e-12)
    np.testing.assert_allclose(sol.vy, 0.0, atol=1e-12)
    np.testing.assert_allclose(sol.p, 0.0, atol=1e-10)
