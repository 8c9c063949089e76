"""The Boussinesq energy equation (``physics.boussinesq``): rho Cp from a reference density, the density
law in the buoyancy only, density 0 where only contrasts drive the flow (issue #17, item 1)."""

import numpy as np
import pytest

from fdmm.config import ConfigError, load_model, rayleigh_number
from fdmm.laws import MaterialError, ThermalExpansion
from fdmm.materials import Material, MaterialTable, reference_density
from fdmm.stepping import Model

#: A Rayleigh-Taylor-like thermal model: a light layer of density 0 below a dense fluid of density 1
#: (as van Keken et al. 1997's isothermal benchmark, here with the energy equation on).
RT_TEXT = """
[model]
background = "dense"
[domain]
x1 = 0.9142
y1 = 1.0
nx = 11
ny = 11
[units]
system = "nondimensional"
[physics]
gravity = [0.0, -1.0]
energy = true
{physics}
[materials.dense]
density = 1.0
viscosity = 1.0
[materials.light]
density = 0.0
viscosity = 1.0
{light}
[[layout]]
shape = "rectangle"
material = "light"
x0 = 0.0
x1 = 0.5
y0 = 0.0
y1 = 0.2
[initial_temperature]
expression = "1 - y"
[boundary.temperature]
top = {{kind = "fixed", value = 0.0}}
bottom = {{kind = "fixed", value = 1.0}}
[markers]
per_cell = 9
layout = "regular"
subgrid_diffusion = 1.0
[time]
steps = 2
"""


def rt_text(physics: str = "", light: str = "") -> str:
    """The RT model text with extra ``[physics]`` and ``[materials.light]`` lines."""
    return RT_TEXT.format(physics=physics, light=light)


def _fields(cfg):
    model = Model(cfg)
    return model, model.grid_fields(model.marker_properties())


# ------------------------------------------------------------------ (a) rho Cp and the buoyancy density
@pytest.mark.parametrize("name, rho0, cp, alpha", [("blankenbach-1a", 3.0, 2.0, 0.5),
                                                   ("convection-fk", 4000.0, 1250.0, 2.5e-5)])
def test_boussinesq_rho_cp_is_constant_and_buoyancy_varies(small_config, name, rho0, cp, alpha):
    material = load_model(name).model.background
    law = f"materials.{material}.density"
    extra = [f"{law}.rho0={rho0}", f"{law}.alpha={alpha}", f"materials.{material}.heat_capacity={cp}"]
    model, f = _fields(small_config(name, [*extra, "physics.boussinesq=true"]))
    T = model.markers.fields["T"]
    # rho Cp = rho0 Cp wherever the temperature is: the interpolation of a constant, to round-off.
    np.testing.assert_allclose(f.rhocp, rho0 * cp, rtol=1e-13)
    # The buoyancy density still follows rho0 (1 - alpha (T - T0)): it spans alpha dT of rho0.
    span = np.ptp(f.rho_vy) / (rho0 * alpha * np.ptp(T))
    assert 0.5 < span <= 1.0 + 1e-9
    # Off (the default): rho Cp is the density law's, Cp times the interpolated density.
    model, g = _fields(small_config(name, extra))
    assert not model.config.physics.boussinesq
    rho_c = model.interpolator.to_grid(model.markers, model.marker_properties()["density"], model.grid, "centres")
    np.testing.assert_allclose(g.rhocp, cp * rho_c, rtol=1e-13)
    assert np.ptp(g.rhocp) > 0.5 * rho0 * cp * alpha * np.ptp(g.T)
    np.testing.assert_array_equal(g.rho_vy, f.rho_vy)  # the buoyancy is the same in both modes


def test_material_table_rho_cp():
    table = MaterialTable([Material("hot", ThermalExpansion(rho0=3300.0, alpha=3e-5), 1e21, heat_capacity=1200.0),
                           Material("air", 0.0, 1e18, heat_capacity=1000.0, reference_density=1.0),
                           Material("crust", 2800.0, 1e22)], boussinesq=True)
    phase = np.array([0, 0, 1, 2])
    props = table.evaluate(phase, T=np.array([300.0, 1600.0, 300.0, 300.0]))
    np.testing.assert_array_equal(table.rho_cp(phase, props), [3300.0 * 1200.0, 3300.0 * 1200.0, 1000.0, 2.8e6])
    plain = MaterialTable(table.materials)
    np.testing.assert_array_equal(plain.rho_cp(phase, props), props["density"] * props["heat_capacity"])
    assert plain.rho_cp(phase, props)[1] < plain.rho_cp(phase, props)[0]  # the hot marker: less rho Cp
    # No reference density: density 0 and none given.
    bare = MaterialTable([Material("medium", 1.0, 1.0), Material("void", 0.0, 1.0)], boussinesq=True)
    with pytest.raises(MaterialError, match="'void'.*reference_density"):
        bare.rho_cp(np.array([0, 1]), bare.evaluate(np.array([0, 1])))
    assert reference_density(ThermalExpansion(rho0=2.0)) == 2.0 and reference_density(ThermalExpansion(2.0), 5.0) == 5.0
    for bad in (0.0, -1.0, float("nan"), True, "1"):
        with pytest.raises(MaterialError, match="reference_density"):
            Material("x", 1.0, 1.0, reference_density=bad)


# ------------------------------------------------------------------ (b) density 0
def test_density_zero_with_boussinesq_validates_and_runs():
    cfg = load_model(rt_text("boussinesq = true", "reference_density = 1.0"))
    assert cfg.physics.boussinesq and cfg.material("light").reference_density == 1.0
    assert load_model(cfg.to_toml()) == cfg and load_model(cfg.to_dict()) == cfg
    model = Model(cfg)
    for _ in range(2):  # the energy step and the subgrid diffusion take rho_ref Cp = 1 in both layers
        row = model.advance().row
    f = model.grid_fields(model.marker_properties())
    np.testing.assert_allclose(f.rhocp, 1.0, rtol=1e-13)
    assert f.rho_vy.min() < 0.5 < f.rho_vy.max() and row["vrms"] > 0
    assert np.isfinite(model.markers.fields["T"]).all()


def test_density_zero_without_boussinesq_is_refused():
    with pytest.raises(ConfigError) as info:
        load_model(rt_text())
    msg = str(info.value)
    assert "materials.light.density: density 0 makes rho Cp zero" in msg and "physics.boussinesq = true" in msg
    assert "reference_density" in msg
    load_model(rt_text().replace("energy = true", "energy = false"))  # no energy equation: no rho Cp


@pytest.mark.parametrize("physics, light, where, words", [
    ("boussinesq = true", "", "materials.light.reference_density", ["density 0 gives none", "> 0"]),
    ("", "reference_density = 1.0", "materials.light.reference_density", ["physics.boussinesq = true"]),
    ("boussinesq = true", "reference_density = 0.0", "materials.light.reference_density", ["> 0"]),
    ("boussinesq = true", "reference_density = -2", "materials.light.reference_density", ["> 0"]),
    ("boussinesq = true", 'reference_density = "one"', "materials.light.reference_density", []),
    ("boussinesq = 1", "reference_density = 1.0", "physics.boussinesq", []),
    ('boussinesq = "yes"', "reference_density = 1.0", "physics.boussinesq", []),
])
def test_bad_boussinesq_input(physics, light, where, words):
    with pytest.raises(ConfigError) as info:
        load_model(rt_text(physics, light))
    msg = str(info.value)
    assert where + ":" in msg, msg
    for word in words:
        assert word in msg, msg


def test_boussinesq_without_energy_needs_no_reference_density():
    cfg = load_model(rt_text("boussinesq = true").replace("energy = true", "energy = false"))
    assert cfg.physics.boussinesq and not cfg.physics.energy


# ------------------------------------------------------------------ the Rayleigh number
def test_rayleigh_number_takes_the_reference_density():
    # kappa0 = k / (rho_ref Cp): rho_ref = 2 halves kappa, so the same Ra needs half the gravity.
    plain = load_model("blankenbach-1a", overrides=["physics.boussinesq=true"])
    assert plain.physics.gravity == (0.0, -1e8) and rayleigh_number(plain) == pytest.approx(1e4, rel=1e-14)
    cfg = load_model("blankenbach-1a", overrides=["physics.boussinesq=true", "materials.fluid.reference_density=2.0"])
    assert cfg.physics.gravity[1] == pytest.approx(-0.5e8, rel=1e-14)
    assert rayleigh_number(cfg) == pytest.approx(1e4, rel=1e-14)


# ------------------------------------------------------------------ (c) a short convection run
def _temperatures(extra, steps=10):
    base = ["domain.nx=17", "domain.ny=17", "markers.per_cell=9", "markers.layout=regular"]
    model = Model(load_model("blankenbach-1a", overrides=base + extra))
    rows = [model.advance().row for _ in range(steps)]
    # by marker id: the markers are sorted by cell every step, and two runs whose markers sit a
    # round-off apart on either side of a cell edge hold them in different orders
    return model.markers.fields["T"][np.argsort(model.markers.ids)], rows


def test_boussinesq_run_is_the_small_expansivity_limit():
    """Blankenbach 1a (Ra = 1e4) at 17 x 17, 10 steps (t = 0.023).

    In Boussinesq mode the run depends on rho0 alpha g only (fixed by Ra), not on alpha: alpha = 1
    (g = 1e4) and alpha = 1e-4 (g = 1e8) agree to 2e-11 (measured). The old mode, where rho Cp follows
    rho0 (1 - alpha T), tends to it as alpha -> 0 at first order: max |T - T_B| = 1.3e-4 at
    alpha = 1e-2, 1.3e-5 at 1e-3 (measured; 1.3e-6 at the built-in 1e-4), and with alpha = 1
    (rho Cp from 1 to 0 across the layer) the temperature is off by 0.034 and vrms by 9 %. (Markers
    compared by id: compared by position in the array, as this test once did, two runs' markers
    near a cell edge sorted differently and read as 0.5 apart.)
    """
    T_b, rows_b = _temperatures(["physics.boussinesq=true", "materials.fluid.density.alpha=1.0"])
    T_b4, rows_b4 = _temperatures(["physics.boussinesq=true"])
    assert np.abs(T_b4 - T_b).max() < 1e-9
    assert rows_b4[-1]["vrms"] == pytest.approx(rows_b[-1]["vrms"], rel=1e-9)
    errors = {}
    for alpha in (1e-2, 1e-3):
        T_old, rows_old = _temperatures([f"materials.fluid.density.alpha={alpha}"])
        errors[alpha] = np.abs(T_old - T_b).max()
        assert rows_old[-1]["vrms"] == pytest.approx(rows_b[-1]["vrms"], rel=0.1 * alpha)  # 0.037 alpha measured
    assert 8.0 < errors[1e-2] / errors[1e-3] < 12.0  # first order in alpha
    assert 1e-6 < errors[1e-3] < 3e-5
    T_one, rows_one = _temperatures(["materials.fluid.density.alpha=1.0"])
    assert np.abs(T_one - T_b).max() > 100 * errors[1e-2] and rows_one[-1]["vrms"] < 0.95 * rows_b[-1]["vrms"]
