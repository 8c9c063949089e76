"""The typed grid-field bundle: the heating terms' declared needs decide what is interpolated."""

from __future__ import annotations

import numpy as np
import pytest

from fdmm.advection import MarkerAdvector, velocity_at
from fdmm.fields import GridFields, interpolated_fields
from fdmm.grid import Grid
from fdmm.stepping import Model


def test_interpolated_fields_follow_requirements():
    assert interpolated_fields([]) == ()
    assert interpolated_fields(["Hr", "vx"]) == ("Hr",)
    # the total pressure is computed from the density at the centres
    assert interpolated_fields(["alpha", "T", "P", "vx", "vy"]) == ("rho", "alpha")
    assert interpolated_fields(["alpha", "T", "rho"]) == ("rho", "alpha")


@pytest.mark.parametrize("switches,expected", [
    ([], ()),
    (["physics.radiogenic_heating=true"], ("Hr",)),
    (["physics.shear_heating=true"], ()),
    (["physics.adiabatic_heating=true", "physics.adiabatic_form='hydrostatic'"], ("rho", "alpha")),
    (["physics.adiabatic_heating=true", "physics.adiabatic_form='pressure'"], ("rho", "alpha")),
])
def test_model_interpolates_only_what_its_heating_terms_need(small_config, switches, expected):
    off = ["physics.radiogenic_heating=false", "physics.shear_heating=false", "physics.adiabatic_heating=false"]
    model = Model(small_config("falling-block-thermal", off + switches))
    assert model.heating_fields == expected
    fields = model.grid_fields(model.marker_properties())
    assert isinstance(fields, GridFields)
    for name in ("Hr", "rho", "alpha"):
        assert (getattr(fields, name) is not None) == (name in expected), name
    assert {"eta_s", "eta_n", "rho_vx", "rho_vy", "T", "rhocp", "k"} <= set(fields.present())


def test_snapshot_is_the_state_on_the_grid(small_config):
    model = Model(small_config("falling-block-thermal"))
    snap = model.snapshot()
    assert snap.row == {"step": 0, "time": 0.0}
    np.testing.assert_array_equal(snap.fields.T_new, snap.fields.T)
    again = model.solve_stokes(snap.fields)
    np.testing.assert_array_equal(again.vx, snap.solution.vx)
    isothermal = Model(small_config("falling-block")).snapshot()
    assert isothermal.fields.T is None and isothermal.fields.T_new is None


def test_advector_scheme_fixed_at_construction():
    grid = Grid(9, 7, 0.0, 2.0, 0.0, 1.0)
    vx = grid.sample(lambda x, y: np.sin(3 * y) + x, "vx")
    vy = grid.sample(lambda x, y: np.cos(2 * x) * y, "vy")
    rng = np.random.default_rng(3)
    x0, y0 = rng.uniform(0.2, 1.8, 50), rng.uniform(0.2, 0.8, 50)
    dt = 0.05
    # classical RK4 written out with the velocity interpolation
    u1, v1 = velocity_at(grid, vx, vy, x0, y0)
    u2, v2 = velocity_at(grid, vx, vy, x0 + 0.5 * dt * u1, y0 + 0.5 * dt * v1)
    u3, v3 = velocity_at(grid, vx, vy, x0 + 0.5 * dt * u2, y0 + 0.5 * dt * v2)
    u4, v4 = velocity_at(grid, vx, vy, x0 + dt * u3, y0 + dt * v3)
    x, y = x0.copy(), y0.copy()
    MarkerAdvector(grid, "rk4").advect(vx, vy, x, y, dt)
    np.testing.assert_allclose(x, x0 + dt * (u1 + 2 * u2 + 2 * u3 + u4) / 6, rtol=0, atol=1e-15)
    np.testing.assert_allclose(y, y0 + dt * (v1 + 2 * v2 + 2 * v3 + v4) / 6, rtol=0, atol=1e-15)
    xe, ye = x0.copy(), y0.copy()
    MarkerAdvector(grid, "euler").advect(vx, vy, xe, ye, dt)
    np.testing.assert_allclose(xe, x0 + dt * u1, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="unknown advection scheme 'leapfrog'.*rk4, rk2, euler"):
        MarkerAdvector(grid, "leapfrog")
