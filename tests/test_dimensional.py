"""Dimensional models solve as accurately as non-dimensional ones.

SolCx mapped to a 500 km box with eta = 1e21 / 1e27 Pa s, a density anomaly of
100 kg/m^3 and g = 9.81 m/s^2. With length scale L, viscosity scale eta0 and
force scale rho0 g, the exact solution is v' = (rho0 g L^2 / eta0) v(x'/L, y'/L) and
p' = rho0 g L p(x'/L, y'/L); relative errors must match the non-dimensional run.
"""

import numpy as np
import pytest

from fdmm.grid import Grid
from fdmm.stokes import StokesSolver
from fdmm.verification.cases import get as get_case
from fdmm.verification.fd import grid_materials, measure_errors

L, ETA0, RHO0, G = 500e3, 1e21, 100.0, 9.81


@pytest.mark.parametrize("n", [41, 101])
def test_solcx_dimensional_matches_nondimensional(n):
    case = get_case("solcx")
    g1 = case.grid(n)
    m = grid_materials(case, g1)
    s1 = StokesSolver(g1).solve(m["eta_s"], m["eta_n"], m["rho_vx"], m["rho_vy"], (0.0, -1.0))
    e1 = measure_errors(case, s1)

    g2 = Grid(n, n, 0.0, L, 0.0, L)
    s2 = StokesSolver(g2).solve(ETA0 * m["eta_s"], ETA0 * m["eta_n"], RHO0 * m["rho_vx"], RHO0 * m["rho_vy"],
                                (0.0, -G))
    assert s2.residual < 1e-10
    vscale, pscale = RHO0 * G * L**2 / ETA0, RHO0 * G * L
    assert np.abs(s2.vx).max() == pytest.approx(vscale * np.abs(s1.vx).max(), rel=1e-8)
    for name, num, loc, scale in (("vx", s2.vx, "vx", vscale), ("vy", s2.vy, "vy", vscale),
                                  ("p", s2.p, "centres", pscale)):
        X, Y = g1.coords(loc)
        exact = scale * case.exact(X, Y)[name]
        if name == "p":
            exact = exact - exact.mean()
        rel = np.abs(num - exact).mean() / scale
        assert rel == pytest.approx(e1[name]["L1"], rel=1e-6), name

