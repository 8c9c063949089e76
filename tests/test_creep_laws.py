"""Creep laws (fdmm.creep): prefactor conventions against laboratory flow laws, e_ref, the composite sum,
model-file selection, and the previous step's e_II feeding a run's viscosity (fdmm.stepping)."""

import math

import numpy as np
import pytest

from fdmm.cli import main
from fdmm.creep import CompositeCreep, DiffusionCreep, DislocationCreep, invariant_prefactor
from fdmm.laws import R_GAS, MaterialError, make_law
from fdmm.materials import Material, MaterialTable
from fdmm.stepping import Model

MPA = 1e6


# --------------------------------------------------------------- laboratory flow laws
# Hirth & Kohlstedt (2003), Table 1, wet olivine dislocation creep at constant C_OH:
# e_axial = A sigma^n C_OH^r exp(-(E + P V)/(R T)), sigma = sigma1 - sigma3 in MPa, triaxial tests,
# A = 90 MPa^-(n+r) s^-1 (C_OH in H/10^6 Si), n = 3.5, r = 1.2, E = 480 kJ/mol, V = 11 cm^3/mol.
HK_WET = dict(A=90.0, n=3.5, r=1.2, E=480e3, V=11e-6)
C_OH = 1000.0  # H/10^6 Si, a wet upper mantle


def _hk_wet_viscosity(T, P, e_II):
    """The viscosity of the wet-olivine law at a strain-rate invariant e_II, by inverting the lab law.

    In a triaxial test the axial rate is e_axial = (2/sqrt(3)) e_II and tau_II = (sigma1 - sigma3)/sqrt(3)
    (incompressible axisymmetric flow); eta = tau_II / (2 e_II).
    """
    p = HK_WET
    e_axial = 2.0 / math.sqrt(3.0) * e_II
    sigma_mpa = (e_axial / (p["A"] * C_OH ** p["r"] * math.exp(-(p["E"] + P * p["V"]) / (R_GAS * T)))) ** (1 / p["n"])
    return sigma_mpa * MPA / math.sqrt(3.0) / (2.0 * e_II)


@pytest.mark.parametrize("T, P, e_II", [(1573.0, 2e9, 1e-15), (1400.0, 1e9, 1e-13), (1700.0, 4e9, 3e-16)])
def test_uniaxial_prefactor_reproduces_hirth_kohlstedt_wet_olivine(T, P, e_II):
    p = HK_WET
    a_si = p["A"] * C_OH ** p["r"] * MPA ** -p["n"]  # MPa^-n -> Pa^-n, fugacity term folded in
    law = DislocationCreep(n=p["n"], E=p["E"], V=p["V"], A_uniaxial=a_si)
    eta = float(law.evaluate(np.array([T]), np.array([P]), e_II=np.array([e_II]))[0])
    assert eta == pytest.approx(_hk_wet_viscosity(T, P, e_II), rel=1e-12)


def test_wet_olivine_at_asthenosphere_conditions_has_an_asthenosphere_viscosity():
    # 1573 K, 2 GPa, 1e-15 1/s: 2.3e19 Pa s, within the 1e18 - 1e21 Pa s of upper-mantle estimates
    # (Hirth & Kohlstedt 2003, their Fig. 8)
    assert 1e18 < _hk_wet_viscosity(1573.0, 2e9, 1e-15) < 1e21


def test_simple_shear_prefactor_inverts_a_torsion_law():
    # gamma = A_s (2 tau)^n with gamma = 2 e_xy, e_II = e_xy, tau_II = tau_xy
    n, a_s, e_II, T = 3.0, 2e-25, 1e-14, 1500.0
    law = DislocationCreep(n=n, E=300e3, A_simple_shear=a_s)
    gamma = 2 * e_II
    tau = 0.5 * (gamma / (a_s * math.exp(-300e3 / (R_GAS * T)))) ** (1 / n)
    assert float(law.evaluate(np.array([T]), e_II=np.array([e_II]))[0]) == pytest.approx(tau / (2 * e_II), rel=1e-12)
    assert law.A_invariant == pytest.approx(a_s * 2 ** (n - 1), rel=1e-15)


def test_diffusion_creep_with_grain_size_inverts_dry_olivine():
    # Hirth & Kohlstedt (2003), dry diffusion creep: e_axial = A sigma d^-p exp(-(E + P V)/(R T)),
    # A = 1.5e9 MPa^-1 um^p s^-1, p = 3, E = 375 kJ/mol; here V = 6 cm^3/mol (their range 2-10), d = 1 mm.
    a, pexp, E, V, d = 1.5e9, 3.0, 375e3, 6e-6, 1e-3
    a_si = a * MPA ** -1 * (1e-6) ** pexp  # MPa^-1 um^3 -> Pa^-1 m^3
    law = DiffusionCreep(E=E, V=V, A_uniaxial=a_si, d=d, m=pexp)
    T, P, e_II = 1600.0, 3e9, 1e-15
    e_axial = 2 / math.sqrt(3) * e_II
    sigma = e_axial * (d / 1e-6) ** pexp / (a * math.exp(-(E + P * V) / (R_GAS * T))) * MPA
    expected = sigma / math.sqrt(3) / (2 * e_II)
    got = float(law.evaluate(np.array([T]), np.array([P]), e_II=np.array([e_II]))[0])
    assert got == pytest.approx(expected, rel=1e-12)


def test_conversion_factors():
    assert invariant_prefactor(1.0, 3.0, "uniaxial") == pytest.approx(3 ** 2 / 2)
    assert invariant_prefactor(1.0, 3.5, "simple_shear") == pytest.approx(2 ** 2.5)
    assert invariant_prefactor(2.0, 1.0, "uniaxial") == pytest.approx(3.0)  # n = 1: factor 3/2
    with pytest.raises(MaterialError, match="experiment"):
        invariant_prefactor(1.0, 3.0, "torsion")


# ------------------------------------------------------------------ e_ref and the composite law
def test_reference_strain_rate_where_no_flow_exists():
    law = DislocationCreep(n=3.0, E=0.0, A=1.25e-34, e_ref=1e-15)
    T = np.full(3, 1000.0)
    # 0.5 (1.25e-34)^(-1/3) (1e-15)^(-2/3) = 0.5 * 2e11 * 1e10 = 1e21
    np.testing.assert_allclose(law.evaluate(T), 1e21, rtol=1e-12)
    np.testing.assert_allclose(law.evaluate(T, e_II=np.array([0.0, 1e-15, 8e-15])), [1e21, 1e21, 0.25e21],
                               rtol=1e-12)


def test_composite_is_the_harmonic_sum_of_its_parts():
    disl = DislocationCreep(n=3.5, E=480e3, A=1e-20, V=1e-5)
    diff = DiffusionCreep(E=300e3, A=1e-9, d=2e-3, m=2.5, V=4e-6)
    comp = CompositeCreep(n=3.5, E_disl=480e3, A_disl=1e-20, V_disl=1e-5, E_diff=300e3, A_diff=1e-9, d=2e-3,
                          m=2.5, V_diff=4e-6, max=1e24)
    T = np.linspace(1300, 1800, 7)
    P = np.linspace(0, 5e9, 7)
    e = np.logspace(-17, -12, 7)
    a, b = disl.evaluate(T, P, e_II=e), diff.evaluate(T, P, e_II=e)
    np.testing.assert_allclose(comp.evaluate(T, P, e_II=e), np.minimum(1 / (1 / a + 1 / b), 1e24), rtol=1e-12)
    assert comp.uses_pressure and comp.uses_strain_rate and not diff.uses_strain_rate


def test_material_table_passes_e_II_to_creep_laws_only():
    table = MaterialTable([Material("a", 3300.0, {"law": "dislocation_creep", "n": 3.0, "E": 0.0, "A": 1.25e-34}),
                           Material("b", 3300.0, 1e20)])
    eta = table.evaluate_property("viscosity", np.array([0, 1, 0]), T=1000.0, e_II=np.array([8e-15, 5.0, 0.0]))
    np.testing.assert_allclose(eta, [0.25e21, 1e20, 1e21], rtol=1e-12)
    assert table.needs_strain_rate()
    with pytest.raises(MaterialError, match="strain-rate invariant"):
        table.evaluate_property("viscosity", np.array([0]), T=1000.0, e_II=np.array([-1.0]))


@pytest.mark.parametrize("spec, words", [
    ({"law": "dislocation_creep", "n": 3.0, "E": 1e5}, "give exactly one of A, A_uniaxial, A_simple_shear"),
    ({"law": "dislocation_creep", "n": 3.0, "E": 1e5, "A": 1e-20, "A_uniaxial": 1e-20}, "given: A, A_uniaxial"),
    ({"law": "dislocation_creep", "n": -3.0, "E": 1e5, "A": 1e-20}, "n: must be > 0"),
    ({"law": "dislocation_creep", "n": 3.0, "E": 1e5, "A": 1e-20, "e_ref": 0.0}, "e_ref: must be > 0"),
    ({"law": "diffusion_creep", "E": 1e5, "A": 1e-9, "m": 3.0}, "grain size is required"),
    ({"law": "composite_creep", "n": 3.0, "E_disl": 1e5, "E_diff": 1e5, "A_disl": 1e-20},
     "give exactly one of A_diff, A_diff_uniaxial"),
    ({"law": "dislocation_creep", "n": 3.0, "E": 1e5, "A": 1e-20, "Aa": 1.0}, "unknown parameter 'Aa'"),
])
def test_bad_creep_law_tables_name_the_key(spec, words):
    with pytest.raises(MaterialError) as exc:
        make_law("viscosity", spec)
    assert words in str(exc.value)


# ------------------------------------------------------------------ in a run
LAW = '{law="dislocation_creep", n=3.0, E=0.0, A=1.25e-34}'  # 1e21 Pa s at e_ref = 1e-15 1/s


def test_a_power_law_model_runs_and_writes_the_invariants(tmp_path, capsys):
    sets = [f"materials.mantle.viscosity={LAW}", "domain.nx=13", "domain.ny=13", "markers.per_cell=9",
            "time.steps=2", "output.every=1", "output.png=false", 'output.fields=["e_II", "tau_II", "eta_s"]',
            "physics.eta_min=1e18", "physics.eta_max=1e24"]
    assert main(["run", "falling-block", *[f"--set={s}" for s in sets], "--out", str(tmp_path), "--quiet"]) == 0
    text = (tmp_path / "fields_000002.vti").read_text(errors="replace")
    assert 'Name="e_II"' in text and 'Name="tau_II"' in text


def _e_II_centres_free_slip(grid, vx, vy):
    """e_II at the centres by hand: exy = 0 on free-slip boundary nodes, squares averaged to the centres."""
    exx = np.diff(vx, axis=1) / grid.dx
    eyy = np.diff(vy, axis=0) / grid.dy
    exy = np.zeros(grid.shape("nodes"))
    exy[1:-1, 1:-1] = 0.5 * (np.diff(vx, axis=0)[:, 1:-1] / grid.dy + np.diff(vy, axis=1)[1:-1, :] / grid.dx)
    sq = exy ** 2
    return np.sqrt(0.5 * (exx ** 2 + eyy ** 2) + 0.25 * (sq[:-1, :-1] + sq[1:, :-1] + sq[:-1, 1:] + sq[1:, 1:]))


def test_step_two_viscosity_is_the_law_at_the_step_one_strain_rate(small_config):
    eta_min, eta_max = 1e19, 1e23
    cfg = small_config("falling-block", [f"materials.mantle.viscosity={LAW}", f"physics.eta_min={eta_min}",
                                         f"physics.eta_max={eta_max}"], nodes=13)
    model = Model(cfg)
    phase = model.markers.fields["phase"]
    first = model.marker_properties()["viscosity"]
    np.testing.assert_allclose(first[phase == 0], 1e21, rtol=1e-12)  # no flow yet: e_ref
    result = model.advance()
    e_grid = _e_II_centres_free_slip(model.grid, result.solution.vx, result.solution.vy)
    e_markers = np.maximum(model.interpolator.to_markers(e_grid, model.grid, "centres", model.markers), 0.0)
    phase = model.markers.fields["phase"]
    e = np.where(e_markers > 0, e_markers, 1e-15)
    expected = np.clip(0.5 * 1.25e-34 ** (-1 / 3) * e ** (1 / 3 - 1), eta_min, eta_max)
    second = model.marker_properties()["viscosity"]
    np.testing.assert_allclose(second[phase == 0], expected[phase == 0], rtol=1e-10)
    np.testing.assert_array_equal(second[phase == 1], 1e21)  # the block keeps its constant viscosity
    assert not np.allclose(second[phase == 0], 1e21)  # the flow changed the viscosity


def test_a_power_law_run_restarts_bit_for_bit(small_config, tmp_path):
    """The checkpoint keeps the last step's e_II, so the restarted run's laws take what the uninterrupted run's did."""
    from fdmm.checkpoint import load_checkpoint
    from fdmm.runner import Runner

    cfg = small_config("falling-block", [f"materials.mantle.viscosity={LAW}", "physics.eta_min=1e19",
                                         "physics.eta_max=1e23", "solver.backend='superlu'", "output.png=false",
                                         "output.paraview=false", "output.checkpoint_every=2"], nodes=13)
    one = Runner(Model(cfg), tmp_path / "one").run(steps=4, quiet=True)
    first = Runner(Model(cfg), tmp_path / "two").run(steps=2, quiet=True)
    assert load_checkpoint(first.last_checkpoint).strain_rate is not None
    second = Runner.from_checkpoint(first.last_checkpoint).run(steps=2, quiet=True)
    keep = [k for k in one.rows[-1] if not k.startswith("t_")]
    assert [[r[k] for k in keep] for r in one.rows] == [[r[k] for k in keep] for r in second.rows]
    # nonlinear.csv: one row per iterate of every step, its history the step's; a restart continues it
    # from its checkpoint's step, so the two runs' files are the same text.
    from fdmm.output import read_csv

    text = (tmp_path / "one" / "nonlinear.csv").read_text()
    assert text == (tmp_path / "two" / "nonlinear.csv").read_text()
    assert text.startswith("# units: step [1], iterate [1], method [name], step_length [1], gmres [1], residual [1], "
                           "absolute [Pa/m]\n")
    rows = read_csv(tmp_path / "one" / "nonlinear.csv")
    for r in one.rows:
        mine = [x for x in rows if int(x["step"]) == r["step"]]
        assert [int(x["iterate"]) for x in mine] == list(range(1, r["nonlinear_iterations"] + 1))
        assert [x["method"] for x in mine] == ["solve"] + ["picard"] * (r["nonlinear_iterations"] - 1)
        assert float(mine[-1]["residual"]) == r["nonlinear_residual"]
        assert all(float(a["residual"]) > float(b["residual"]) for a, b in zip(mine, mine[1:]))


def test_a_linear_run_writes_no_nonlinear_csv(small_config, tmp_path):
    """Models whose step is one solve have no iterations to list."""
    from fdmm.runner import Runner

    cfg = small_config("falling-block", ["output.png=false", "output.paraview=false"], nodes=13)
    Runner(Model(cfg), tmp_path / "out").run(steps=1, quiet=True)
    assert (tmp_path / "out" / "diagnostics.csv").is_file() and not (tmp_path / "out" / "nonlinear.csv").exists()
