"""The pressure of a model (fdmm.pressure) and the pressure the material laws take (issue #12 item 17).

An Arrhenius viscosity with an activation volume needs the pressure: on a model's first step
the lithostatic pressure, then the previous step's total pressure, interpolated to the markers.
The references here are closed forms: the weight of a uniform column ``rho g (y1 - y)`` and of a
linear density profile, and the Arrhenius law written out in the test.
"""

from __future__ import annotations

import json
import math
import re
import shutil

import numpy as np
import pytest

from fdmm.checkpoint import load_checkpoint
from fdmm.grid import Grid
from fdmm.laws import R_GAS
from fdmm.pressure import lithostatic_pressure, total_pressure
from fdmm.runner import Runner
from fdmm.stepping import Model

G = 9.81
#: Arrhenius parameters of the tests: with V = 1e-6 m^3/mol the factor exp(P V / (R T)) grows to ~7 at the
#: bottom of the 500 km box (P ~ 1.6e10 Pa, T = 1000 K): a visible, well-conditioned pressure dependence.
E, V, ETA0, TREF = 1e5, 1e-6, 1e21, 1000.0


def _arrhenius(v: float = V) -> str:
    return f"{{law='arrhenius', E={E!r}, V={v!r}, eta0={ETA0!r}, Tref={TREF!r}}}"


def _model(small_config, v: float = V, extra=()) -> Model:
    """The thermal falling block with an Arrhenius mantle (its markers at 1000 K, the block's at 1300 K)."""
    return Model(small_config("falling-block-thermal", [f"materials.mantle.viscosity={_arrhenius(v)}",
                                                        "solver.backend=superlu", *extra], nodes=17))


def test_lithostatic_pressure_of_a_uniform_and_a_linear_column():
    grid = Grid(nx=6, ny=9, x0=0.0, x1=5.0, y0=-2.0, y1=6.0)
    xv, yv = grid.coords("vy")
    P = lithostatic_pressure(grid, np.full(grid.shape("vy"), 3.0), -2.0)
    _, yc = grid.coords("centres")
    np.testing.assert_allclose(P, 3.0 * 2.0 * (grid.y1 - yc), rtol=1e-13)
    # rho = a + b y: P(y) = g (a (y1 - y) + b (y1^2 - y^2) / 2), which the midpoint and trapezoid rules give exactly
    a, b = 3.0, -0.25
    P = lithostatic_pressure(grid, a + b * yv, -2.0)
    np.testing.assert_allclose(P, 2.0 * (a * (grid.y1 - yc) + b * (grid.y1 ** 2 - yc ** 2) / 2), rtol=1e-12)


def test_total_pressure_is_referenced_to_the_surface_and_lithostatic_at_rest(small_config):
    # the block as dense as the mantle: at rest, so the total pressure is the lithostatic one
    model = Model(small_config("falling-block", ["materials.block.density=3200.0"], nodes=17))
    snap = model.snapshot()
    p_total, p_lith = model.pressures(snap.fields, snap.solution)
    _, yc = model.grid.coords("centres")
    np.testing.assert_allclose(p_lith, 3200.0 * G * (model.grid.y1 - yc), rtol=1e-12)
    scale = 3200.0 * G * model.grid.ly
    assert np.abs(p_total - p_lith).max() < 1e-9 * scale
    # the Stokes solution's own pressure has zero mean: the top is not at zero pressure
    assert abs(np.mean(snap.solution.p)) < 1e-9 * scale and np.mean(snap.solution.p[-1]) < -0.4 * scale


def test_dynamic_pressure_has_zero_mean_along_the_top_row():
    grid = Grid(nx=5, ny=5)
    rng = np.random.default_rng(3)
    p = rng.normal(size=grid.shape("centres"))
    p_total, p_lith = total_pressure(grid, p, rng.uniform(1, 2, grid.shape("vy")), -1.0)
    assert abs(np.mean((p_total - p_lith)[-1])) < 1e-14
    np.testing.assert_allclose(p_total - p, np.mean(p_lith[-1] - p[-1]), rtol=1e-13)


def test_arrhenius_viscosity_takes_the_lithostatic_pressure_on_the_first_step(small_config):
    # uniform density: the lithostatic pressure at a marker is rho g (y1 - y) exactly
    model = _model(small_config, extra=["materials.block.density=3200.0"])
    m = model.markers
    mantle = m.fields["phase"] == 0
    assert model.pressure is None
    eta = model.marker_properties()["viscosity"]
    P = 3200.0 * G * (model.grid.y1 - m.y[mantle])
    T = m.fields["T"][mantle]
    expected = ETA0 * np.exp(E / R_GAS * (1.0 / T - 1.0 / TREF) + P * V / (R_GAS * T))
    np.testing.assert_allclose(eta[mantle], expected, rtol=1e-10)
    assert expected.max() / expected.min() > 5  # the pressure dependence is visible over the depth
    result = model.advance()
    assert np.isfinite(result.row["vrms"])


def test_later_steps_take_the_previous_steps_total_pressure(small_config):
    model = _model(small_config)
    result = model.advance()
    p_total, p_lith = model.pressures(result.fields, result.solution)
    np.testing.assert_array_equal(model.pressure, p_total)
    assert np.abs(p_total - p_lith).max() > 1e-4 * np.abs(p_lith).max()  # a dynamic part: the block sinks
    P = model.interpolator.to_markers(p_total, model.grid, "centres", model.markers)
    np.testing.assert_array_equal(model.marker_pressure(), P)


def test_activation_volume_stiffens_the_deep_mantle_and_slows_the_block(small_config):
    rows = {}
    for v in (0.0, V):
        model = _model(small_config, v)
        eta = model.marker_properties()["viscosity"]
        mantle = model.markers.fields["phase"] == 0
        rows[v] = model.advance().row
        if v:
            # eta(V) / eta(0) = exp(P V / (R T)) >= 1, growing with depth
            deep = mantle & (model.markers.y < 0.2 * model.grid.ly)
            assert eta[deep].min() > 4 * ETA0 * math.exp(E / R_GAS * (1 / 1000.0 - 1 / TREF))
    assert rows[V]["vrms"] < 0.8 * rows[0.0]["vrms"]


def test_restart_repeats_the_pressure_bit_for_bit_and_an_old_checkpoint_starts_lithostatic(small_config,
                                                                                            tmp_path):
    cfg = ["output.checkpoint_every=2", "output.every=100", "output.png=false", "output.paraview=false"]
    full = Runner(_model(small_config, extra=cfg), tmp_path / "a").run(steps=4, quiet=True)
    ck = tmp_path / "a" / "checkpoint_000002.npz"
    assert load_checkpoint(ck).pressure is not None
    again = Runner.from_checkpoint(ck, tmp_path / "b")
    rows = again.run(steps=2, quiet=True).rows
    timing = {k for k in rows[-1] if k.startswith("t_")}
    strip = [{k: v for k, v in r.items() if k not in timing} for r in (*full.rows[2:], *rows[2:])]
    assert strip[:2] == strip[2:]
    # a checkpoint without the pressure (written before it was kept) continues, lithostatic on its first step
    old = tmp_path / "old.npz"
    with np.load(ck, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "pressure"}
    meta = json.loads(str(arrays["meta"]))
    del meta["collection_time_scale"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(old, **arrays)
    shutil.rmtree(tmp_path / "b")
    runner = Runner.from_checkpoint(old, tmp_path / "b")
    assert runner.model.pressure is None
    row = runner.run(steps=1, quiet=True).rows[-1]
    assert row["step"] == 3 and row["vrms"] != full.rows[2]["vrms"]


@pytest.mark.parametrize("pressure,words", [
    (np.full((16, 16), np.nan), "its pressure is not a finite 2-D array"),
    (np.zeros(16), "its pressure is not a finite 2-D array"),
    (np.zeros((15, 16)), "its pressure has shape (15, 16), its grid has (16, 16) cells"),
])
def test_a_damaged_pressure_in_a_checkpoint_is_refused(small_config, tmp_path, pressure, words):
    from fdmm.checkpoint import CheckpointError

    cfg = ["output.checkpoint_every=1", "output.png=false", "output.paraview=false"]
    Runner(_model(small_config, extra=cfg), tmp_path / "a").run(steps=1, quiet=True)
    with np.load(tmp_path / "a" / "checkpoint_000001.npz", allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["pressure"] = pressure
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(CheckpointError, match=re.escape(words)):
        Runner.from_checkpoint(tmp_path / "bad.npz", tmp_path / "b")


def test_adiabatic_heating_takes_the_stokes_pressure_once(small_config, monkeypatch):
    """The Stokes pressure already holds the lithostatic part: the adiabatic term's pressure may differ from it by
    a constant only (adding a lithostatic pressure again doubled the heating: 3118 instead of 1539 W/m)."""
    import fdmm.heating
    from fdmm.stepping import Model

    seen = {}
    real = fdmm.heating.total_heating

    def spy(terms, inputs, grid):
        seen["P"] = inputs["P"]
        return real(terms, inputs, grid)

    monkeypatch.setattr(fdmm.heating, "total_heating", spy)
    model = Model(small_config("falling-block-thermal"))
    assert model.config.physics.adiabatic_heating and model.config.physics.adiabatic_form == "pressure"
    result = model.advance()
    shift = seen["P"] - result.solution.p
    assert np.ptp(shift) <= 1e-9 * np.abs(seen["P"]).max()
