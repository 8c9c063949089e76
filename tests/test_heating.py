"""Heating terms: shear heating of simple shear, Couette temperature profile, adiabatic sign, declared fields."""

import numpy as np
import pytest

from fdmm.boundary import SideBC, VelocityBCs
from fdmm.boundary import TemperatureBCs
from fdmm.energy import EnergySolver
from fdmm.grid import Grid
from fdmm.invariants import shear_strain_rate_nodes
from fdmm.heating import (AdiabaticHeating, HeatingInputError, Radiogenic, ShearHeating,
                          total_heating)
from fdmm.stokes import StokesSolution, StokesSolver

V, ETA = 2.0, 3.0


def couette_velocity(grid, h):
    """Simple shear vx = V y / h sampled on the staggered grid (vy = 0)."""
    return grid.sample(lambda x, y: V * y / h, "vx"), grid.zeros("vy")


def couette_bcs(h):
    return VelocityBCs(left=SideBC("velocity", vx=lambda x, y: V * y / h),
                       right=SideBC("velocity", vx=lambda x, y: V * y / h),
                       bottom="no_slip", top=SideBC("velocity", vx=V))


@pytest.mark.parametrize("with_bcs", [False, True])
def test_simple_shear_heating_is_exact(with_bcs):
    """Hs = eta (V/h)^2 in every cell: tau_xy = eta V/h, e_xy = V/(2h), 2 tau_xy e_xy = eta (V/h)^2."""
    h = 1.5
    grid = Grid(9, 7, 0.0, 2.0, 0.0, h)
    vx, vy = couette_velocity(grid, h)
    term = ShearHeating(couette_bcs(h) if with_bcs else None)
    Hs = term.evaluate({"vx": vx, "vy": vy, "eta_s": ETA, "eta_n": ETA}, grid)
    np.testing.assert_allclose(Hs, ETA * (V / h) ** 2, rtol=1e-13)


def test_shear_heating_from_stokes_solution():
    """Couette flow solved by the Stokes solver, fed to ShearHeating through fields['stokes']."""
    h = 1.0
    grid = Grid(9, 9, 0.0, 1.0, 0.0, h)
    bcs = couette_bcs(h)
    sol = StokesSolver(grid, bcs).solve(ETA, ETA)
    Hs = total_heating([ShearHeating(bcs)], {"stokes": sol, "eta_s": ETA, "eta_n": ETA})
    np.testing.assert_allclose(Hs, ETA * (V / h) ** 2, rtol=1e-9)


def test_shear_strain_rate_matches_stokes_and_free_slip_walls():
    grid = Grid(8, 6)
    rng = np.random.default_rng(0)
    vx, vy = rng.normal(size=grid.shape("vx")), rng.normal(size=grid.shape("vy"))
    sol = StokesSolution(grid, vx, vy, grid.zeros("centres"), 0.0)
    np.testing.assert_array_equal(shear_strain_rate_nodes(grid, vx, vy), sol.strain_rates()[2])
    # Free-slip walls: zero normal velocity on the wall, and zero e_xy there (zero shear stress).
    vx[:, [0, -1]] = 0.0
    vy[[0, -1], :] = 0.0
    exy = shear_strain_rate_nodes(grid, vx, vy, VelocityBCs())
    assert np.all(exy[[0, -1], :] == 0.0) and np.all(exy[:, [0, -1]] == 0.0)
    np.testing.assert_array_equal(exy[1:-1, 1:-1], sol.strain_rates()[2][1:-1, 1:-1])


def test_shear_heating_averages_the_product():
    """The node products 4 eta_s e_xy^2 are averaged to the centre, not eta_s and e_xy separately.

    vy steps from 0 to 1 between vy columns 1 and 2, so e_xy = 1/(2 dx) on node column 2
    (interior rows) and 0 on column 1. Cell (ix=1, iy=1) has corner nodes (1,1), (2,1) with
    e_xy = 0 and (1,2), (2,2) with e_xy = e and eta_s = 1 and 10: its shear part is
    (4*1*e^2 + 4*10*e^2) / 4 = 11 e^2; averaging the factors would give 4 * 3.25 * (e/2)^2.
    """
    grid = Grid(5, 5)
    eta_s = np.ones(grid.shape("nodes"))
    eta_s[2, 2] = 10.0
    vy = grid.zeros("vy")
    vy[1:-1, 2:] = 1.0
    vx = grid.zeros("vx")
    fields = {"vx": vx, "vy": vy, "eta_s": eta_s, "eta_n": 1.0}
    Hs = ShearHeating(VelocityBCs()).evaluate(fields, grid)
    normal = 2.0 * (np.diff(vy, axis=0) / grid.dy) ** 2
    e = 0.5 / grid.dx
    assert Hs[1, 1] - normal[1, 1] == pytest.approx(11.0 * e * e, rel=1e-14)
    assert (Hs >= 0).all()


def test_couette_temperature_profile():
    """Steady T between plates held at T0 (bottom) and T1 (top), Hs = eta (V/h)^2 uniform:

    T = T0 + (T1 - T0) y/h + Hs y (h - y) / (2k). The cell-centred scheme gives the exact
    profile plus the uniform shift Hs dy^2 / (8k) (see tests/test_energy.py::test_radiogenic_parabola),
    so the error is second order and known exactly.
    """
    k, T0, T1, h = 0.5, 1.0, 2.0, 1.0
    errs, hs = [], []
    for n in (8, 16, 32):
        grid = Grid(5, n + 1, 0.0, 4 * h / n, 0.0, h)
        vx, vy = couette_velocity(grid, h)
        H = total_heating([ShearHeating(), Radiogenic()],
                          {"vx": vx, "vy": vy, "eta_s": ETA, "eta_n": ETA, "Hr": 0.0}, grid)
        T = EnergySolver(grid, TemperatureBCs(bottom=("fixed", T0), top=("fixed", T1))).steady(k, H)
        y = grid.coords("centres")[1]
        Hs = ETA * (V / h) ** 2
        exact = T0 + (T1 - T0) * y / h + Hs * y * (h - y) / (2 * k)
        np.testing.assert_allclose(T - exact, Hs * grid.dy ** 2 / (8 * k), rtol=1e-9)
        errs.append(np.abs(T - exact).max())
        hs.append(grid.dy)
    assert np.polyfit(np.log(hs), np.log(errs), 1)[0] == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("w", [0.3, -0.3])
def test_adiabatic_heating_sign_and_magnitude(w):
    """Uniform vy = -w (sinking for w > 0): Ha = alpha T rho g0 w, from both forms.

    Pressure form with the lithostatic P = P0 + rho g0 (y1 - y): dP/dy = -rho g0 exactly.
    """
    alpha, T, rho, g0 = 3e-5, 1500.0, 3300.0, 9.81
    grid = Grid(6, 7, 0.0, 2.0, 0.0, 1.0)
    fields = {"alpha": alpha, "T": T, "rho": rho, "vx": 0.0, "vy": np.full(grid.shape("vy"), -w),
              "P": grid.sample(lambda x, y: 1e5 + rho * g0 * (grid.y1 - y), "centres")}
    Hh = AdiabaticHeating("hydrostatic", gravity=(0.0, -g0)).evaluate(fields, grid)
    Hp = AdiabaticHeating("pressure").evaluate(fields, grid)
    expected = alpha * T * rho * g0 * w
    np.testing.assert_allclose(Hh, expected, rtol=1e-13)
    np.testing.assert_allclose(Hp, expected, rtol=1e-9)
    assert np.all(np.sign(Hh) == np.sign(w))  # sinking heats, rising cools


def test_adiabatic_pressure_form_horizontal():
    """vx uniform against a horizontal pressure gradient: Ha = alpha T vx dP/dx."""
    grid = Grid(6, 4)
    fields = {"alpha": 2.0, "T": 3.0, "vx": 0.5, "vy": 0.0,
              "P": grid.sample(lambda x, y: 7.0 * x, "centres")}
    np.testing.assert_allclose(AdiabaticHeating("pressure").evaluate(fields, grid), 2.0 * 3.0 * 0.5 * 7.0,
                               rtol=1e-12)


def test_declared_fields_and_errors():
    grid = Grid(5, 4)
    assert Radiogenic.requires == ("Hr",)
    assert set(ShearHeating.requires) == {"vx", "vy", "eta_s", "eta_n"}
    assert "P" in AdiabaticHeating("pressure").requires
    assert "rho" in AdiabaticHeating("hydrostatic", gravity=(0, -1)).requires
    with pytest.raises(HeatingInputError, match=r"'adiabatic' requires the field\(s\) rho \(at centres\)"):
        AdiabaticHeating("hydrostatic", gravity=(0, -1)).evaluate({"alpha": 1, "T": 1, "vx": 0, "vy": 0}, grid)
    with pytest.raises(HeatingInputError, match=r"'shear' requires .*eta_s \(at nodes\), eta_n"):
        ShearHeating().evaluate({"vx": 0.0, "vy": 0.0}, grid)
    with pytest.raises(HeatingInputError, match="needs gravity"):
        AdiabaticHeating("hydrostatic")
    with pytest.raises(HeatingInputError, match="unknown adiabatic heating form 'isentropic'.*hydrostatic, pressure"):
        AdiabaticHeating("isentropic")
    with pytest.raises(HeatingInputError, match=r"Hr \(for heating term 'radiogenic'\) must have shape \(3, 4\)"):
        Radiogenic().evaluate({"Hr": np.ones((4, 5))}, grid)
    with pytest.raises(HeatingInputError, match="no grid"):
        total_heating([Radiogenic()], {"Hr": 1.0})
    Hr = np.arange(12.0).reshape(3, 4)
    np.testing.assert_array_equal(total_heating([Radiogenic()], {"Hr": Hr}, grid), Hr)
