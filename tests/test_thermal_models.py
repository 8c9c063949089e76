"""The thermal time step: dT limit and repeats, subgrid diffusion, steady-state stop, Rayleigh-number
models, heat bookkeeping, and the built-in thermal models (fast, coarse grids)."""

import math

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.config import ConfigError, load_model, rayleigh_number
from fdmm.grid import Grid
from fdmm.markers import Markers
from fdmm.output import read_csv
from fdmm.runner import Runner
from fdmm.steady import SteadyStateDetector, window_change
from fdmm.stepping import Model
from fdmm.subgrid import SubgridError, diffusion_time, subgrid_update, temperature_at_markers, wall_temperatures

THERMAL_MODELS = ["falling-block-thermal", "convection-fk", "convection-fk-1e4", "blankenbach-1a", "blankenbach-2a"]
SIDES = ("left", "right", "bottom", "top")




# ------------------------------------------------------------------ dT limit and repeats
def test_temperature_limit_cuts_and_repeats_the_step(small_config, monkeypatch):
    # Without a limit the first (Courant) step changes T by ~14 K at the block's edges on this grid.
    free = Model(small_config("falling-block-thermal", ["time.max_temperature_change=1e9"]))
    r_free = free.advance().row
    assert r_free["repeats"] == 0 and r_free["dt"] == r_free["dt_courant"]
    assert r_free["T_max_change"] > 10.0

    limit = 5.0
    model = Model(small_config("falling-block-thermal", [f"time.max_temperature_change={limit}"]))
    calls = []
    original = model.energy.step
    monkeypatch.setattr(model.energy, "step", lambda *a, **k: calls.append(a[1]) or original(*a, **k))
    row = model.advance().row
    assert row["repeats"] >= 1 and len(calls) == row["repeats"] + 1  # every repeat is one more solve
    assert row["T_max_change"] <= limit * (1 + 1e-12)
    assert row["T_max_change"] > 0.5 * limit  # proportional cut: not far below the limit
    assert row["dt_courant"] == pytest.approx(r_free["dt_courant"], rel=1e-12)
    assert calls[0] == row["dt_courant"] and calls[-1] == row["dt"] < row["dt_courant"]
    # The first cut is 0.95 limit / change of the Courant step.
    assert calls[1] == pytest.approx(calls[0] * 0.95 * limit / r_free["T_max_change"], rel=1e-12)
    assert model.time == row["dt"]


def test_repeats_are_written_to_diagnostics(small_config, tmp_path):
    cfg = small_config("falling-block-thermal", ["time.max_temperature_change=5", "output.png=false",
                                                 "output.paraview=false"])
    Runner(Model(cfg), tmp_path).run(steps=2, quiet=True)
    rows = read_csv(tmp_path / "diagnostics.csv")
    assert int(rows[0]["repeats"]) >= 1
    assert all(float(r["T_max_change"]) <= 5.0 * (1 + 1e-12) for r in rows)


# ------------------------------------------------------------------------ subgrid diffusion
def _markers(grid, T):
    m = Markers.seed(grid, 16, "regular", 0)
    m.add_field("T", values=T(m.x, m.y))
    m.sort(grid)
    return m


@pytest.fixture
def setting():
    grid = Grid(9, 7, 0.0, 2.0, 0.0, 1.5)
    it = interpolators.create("mic", {"stencil": "4-cell"})
    m = _markers(grid, lambda x, y: 1.0 + 0.3 * x - 0.2 * y)
    rng = np.random.default_rng(3)
    m.fields["T"][:] += rng.normal(0.0, 0.05, len(m))  # a marker noise the grid does not see
    rhocp = 2.0 + rng.random(len(m))
    k = 0.5 + rng.random(len(m))
    T_grid = it.to_grid(m, "T", grid, "centres")
    dT = 0.1 * np.sin(grid.coords("centres")[0]) + 0.02
    return grid, it, m, rhocp, k, T_grid, dT


def test_subgrid_grid_change_equals_solved_change(setting):
    grid, it, m, rhocp, k, T_grid, dT = setting
    dt = float(np.median(diffusion_time(rhocp, k, grid)))
    sub = subgrid_update(m, m.fields["T"], T_grid, dT, dt, rhocp, k, grid, it, 1.0)
    assert np.abs(sub.dT_subgrid_markers).max() > 1e-2  # the correction is not trivial here
    # The subgrid part as the grid sees it plus the remaining part is the solved change, exactly.
    np.testing.assert_allclose(sub.dT_subgrid_grid + sub.dT_remaining, dT, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sub.dT_markers, sub.dT_subgrid_markers + it.to_markers(sub.dT_remaining, grid,
                                                                                       "centres", m), atol=1e-14)


def test_subgrid_off_is_plain_interpolation(setting):
    grid, it, m, rhocp, k, T_grid, dT = setting
    plain = it.to_markers(dT, grid, "centres", m)
    for d, dt in ((0.0, 1.0), (1.0, 0.0)):
        sub = subgrid_update(m, m.fields["T"], T_grid, dT, dt, rhocp, k, grid, it, d)
        np.testing.assert_array_equal(sub.dT_markers, plain)
        assert not sub.dT_subgrid_markers.any()


def test_subgrid_keeps_a_uniform_field_and_a_uniform_change(setting):
    grid, it, m, rhocp, k, _, _ = setting
    T = np.full(len(m), 7.0)
    T_grid = np.full(grid.shape("centres"), 7.0)
    dT = np.full(grid.shape("centres"), 0.25)
    sub = subgrid_update(m, T, T_grid, dT, 1e3, rhocp, k, grid, it, 1.0)
    np.testing.assert_allclose(sub.dT_subgrid_markers, 0.0, atol=1e-13)
    np.testing.assert_allclose(sub.dT_markers, 0.25, rtol=1e-13)


def test_subgrid_relaxes_a_marker_anomaly():
    grid = Grid(11, 11, 0.0, 1.0, 0.0, 1.0)
    it = interpolators.create("mic", {"stencil": "4-cell"})
    m = _markers(grid, lambda x, y: np.zeros_like(x))
    hot = (np.abs(m.x - 0.55) < 0.05) & (np.abs(m.y - 0.55) < 0.05)  # the markers of one cell
    assert hot.sum() == 16
    m.fields["T"][hot] = 1.0
    rhocp, k = np.ones(len(m)), np.ones(len(m))
    T_grid = it.to_grid(m, "T", grid, "centres")
    T_at = it.to_markers(T_grid, grid, "centres", m)
    tdiff = float(diffusion_time(1.0, 1.0, grid))
    zero = np.zeros(grid.shape("centres"))
    sub = subgrid_update(m, m.fields["T"], T_grid, zero, tdiff, rhocp, k, grid, it, 1.0)
    T_new = m.fields["T"] + sub.dT_markers
    # Each anomalous marker moves towards the grid value by the factor 1 - exp(-d dt / tdiff) = 1 - 1/e.
    np.testing.assert_allclose(sub.dT_subgrid_markers[hot], (T_at[hot] - 1.0) * (1 - math.exp(-1)), rtol=1e-12)
    # The markers' spread about the grid field shrinks (0.071 -> 0.040 here) ...
    spread = [np.std(T - it.to_markers(it.to_grid(m, T, grid, "centres"), grid, "centres", m))
              for T in (m.fields["T"], T_new)]
    assert spread[1] < 0.7 * spread[0]
    # ... while heat is only exchanged between markers: with equal rhoCp and a uniform marker layout
    # (16 per cell, MIC weights a partition of unity) the markers' total and the grid's total are kept.
    assert abs(sub.dT_markers.sum()) < 1e-12 * np.abs(sub.dT_markers).sum()
    assert it.to_grid(m, T_new, grid, "centres").sum() == pytest.approx(T_grid.sum(), rel=1e-12)
    # Larger d relaxes more.
    strong = subgrid_update(m, m.fields["T"], T_grid, zero, tdiff, rhocp, k, grid, it, 5.0)
    assert np.abs(strong.dT_subgrid_markers[hot]).min() > np.abs(sub.dT_subgrid_markers[hot]).max()


def test_temperature_at_markers_honours_the_walls():
    grid = Grid(6, 5, 0.0, 1.0, 0.0, 2.0)
    Xc, Yc = grid.coords("centres")
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 1, 500), rng.uniform(0, 2, 500)
    # A field linear in y with the fixed walls' values on its line: reproduced everywhere, walls included.
    lin = lambda y: 3.0 - 1.5 * y  # noqa: E731
    walls = {"bottom": np.full(5, lin(0.0)), "top": np.full(5, lin(2.0))}
    np.testing.assert_allclose(temperature_at_markers(lin(Yc), grid, x, y, walls), lin(y), atol=1e-13)
    # Between the outermost centres it is the bilinear interpolation, as mic's to_markers.
    F = np.sin(3 * Xc) + Yc ** 2
    mk = Markers.seed(grid, 4, "random", 2)
    inner = (mk.x > grid.xc[0]) & (mk.x < grid.xc[-1]) & (mk.y > grid.yc[0]) & (mk.y < grid.yc[-1])
    it = interpolators.create("mic", {"stencil": "4-cell"})
    np.testing.assert_allclose(temperature_at_markers(F, grid, mk.x, mk.y)[inner],
                               it.to_markers(F, grid, "centres", mk)[inner], atol=1e-12)
    # Without a wall value (insulating): zero normal gradient, the first centre's value up to the wall.
    np.testing.assert_allclose(temperature_at_markers(F, grid, np.full(4, 0.02), grid.yc), F[:, 0], atol=1e-13)
    # With one, halfway between the wall and the first centre is the mean of the two.
    half = temperature_at_markers(F, grid, grid.xc, np.full(5, 0.5 * grid.yc[0]), {"bottom": np.zeros(5)})
    np.testing.assert_allclose(half, 0.5 * F[0, :], atol=1e-13)
    with pytest.raises(SubgridError, match="unknown wall"):
        temperature_at_markers(F, grid, x, y, {"front": 0.0})


def test_wall_temperatures_of_the_fixed_sides():
    bcs = load_model("convection-fk").temperature_bcs()
    grid = Grid(5, 5, 0.0, 500e3, 0.0, 500e3)
    w = wall_temperatures(bcs, grid)
    assert set(w) == {"top", "bottom"}
    np.testing.assert_array_equal(w["top"], np.full(4, 273.0))
    np.testing.assert_array_equal(w["bottom"], np.full(4, 2773.0))


def test_subgrid_rejects_bad_input(setting):
    grid, it, m, rhocp, k, T_grid, dT = setting
    with pytest.raises(SubgridError, match=">= 0"):
        subgrid_update(m, m.fields["T"], T_grid, dT, 1.0, rhocp, k, grid, it, -1.0)
    with pytest.raises(SubgridError, match="shape"):
        subgrid_update(m, m.fields["T"], T_grid[:-1], dT, 1.0, rhocp, k, grid, it, 1.0)


def test_subgrid_in_the_time_step(small_config):
    # d = 0 reproduces the plain update; d = 1 changes the markers but not the grid solve of that step.
    off = Model(small_config("falling-block-thermal", ["markers.subgrid_diffusion=0"]))
    on = Model(small_config("falling-block-thermal", ["markers.subgrid_diffusion=1"]))
    r_off, r_on = off.advance().row, on.advance().row
    assert "subgrid_max_change" not in r_off and r_on["subgrid_max_change"] > 0
    assert r_on["heat_content"] == r_off["heat_content"] and r_on["dt"] == r_off["dt"]
    assert not np.array_equal(on.markers.fields["T"], off.markers.fields["T"])


# ------------------------------------------------------------------------------ steady state
def test_steady_detector_on_an_exponential_approach():
    tol, w, lam = 1e-4, 10, 0.05
    det = SteadyStateDetector(tol, w)
    nu = 5 + 2 * np.exp(-lam * np.arange(600))
    hits = [det.update({"nu_top": v, "vrms": 40.0}) for v in nu]
    first = hits.index(True)
    # The means of the windows ending at n and at n - w of 5 + 2 e^{-lam n} differ by
    # (2/w) e^{-lam n} (e^{lam w} - 1)^2 / (e^{lam} - 1); relative to 5 that falls below tol at n_c, and the
    # detector fires once it has held for w steps, at ceil(n_c) + w - 1 (+-1: the last mean is not exactly 5).
    n_c = math.log(2 * (math.exp(lam * w) - 1) ** 2 / (w * (math.exp(lam) - 1) * 5 * tol)) / lam
    assert abs(first - (math.ceil(n_c) + w - 1)) <= 1
    assert all(hits[first:])
    assert det.means["nu_top"] == pytest.approx(nu[-w:].mean(), rel=1e-15)


def test_steady_detector_is_robust_to_noise():
    rng = np.random.default_rng(0)
    # Marker-like noise of 3e-3 relative on a converged value: a spread test at 1e-3 never fires,
    # the window means (w = 100) agree to ~4e-4.
    det = SteadyStateDetector(1e-3, window=100)
    hits = [det.update({"nu_top": 4.88 * (1 + 3e-3 * rng.standard_normal())}) for _ in range(1000)]
    assert any(hits[200:])
    # A slow drift does not pass: 1e-5 relative per step over 2 windows of 100 steps gives c = 1e-3 > 5e-4.
    det = SteadyStateDetector(5e-4, window=100)
    assert not any(det.update({"nu_top": 4.88 * (1 + 1e-5 * n)}) for n in range(1000))


def test_steady_detector_needs_two_windows_and_every_quantity():
    det = SteadyStateDetector(1e-3, window=2)
    assert [det.update({"vrms": 2.0}) for _ in range(5)] == [False, False, False, False, True]
    det = SteadyStateDetector(1e-3, window=3)
    rows = [{"vrms": 2.0, "nu_top": v} for v in range(1, 20)]
    assert not any(det.update(r) for r in rows)  # vrms is steady, Nu is not
    det = SteadyStateDetector(1e-2, window=4)
    osc = [det.update({"vrms": 1 + 0.1 * math.sin(0.7 * n)}) for n in range(200)]
    assert not any(osc)
    det = SteadyStateDetector(1e-3, window=2)
    assert det.prime([{"vrms": 3.0, "nu_top": ""}] * 5) is True  # empty CSV cells are skipped
    assert window_change([1.0, 1.0], 2) == math.inf and window_change([0.0, 0.0], 1) == 0.0
    for bad in ({"tolerance": 0.0}, {"tolerance": 1e-3, "window": 0}, {"tolerance": 1e-3, "quantities": ()}):
        with pytest.raises(ValueError):
            SteadyStateDetector(**bad)


def test_runner_stops_at_steady_state(tmp_path, monkeypatch):
    cfg = load_model("falling-block", overrides=["domain.nx=11", "domain.ny=11", "markers.per_cell=4",
                                                 "time.steps=50", "time.steady_tolerance=1e-3",
                                                 "time.steady_window=3", "output.png=false",
                                                 "output.paraview=false"])
    model = Model(cfg)
    original = model.advance

    def advance(*a, **k):  # a flow whose vrms settles after the third step
        r = original(*a, **k)
        r.row["vrms"] = 1.0 if model.step >= 3 else float(model.step)
        return r

    monkeypatch.setattr(model, "advance", advance)
    summary = Runner(model, tmp_path).run(quiet=True)
    # vrms 1, 2, 1, 1, ...: the means of steps 3-5 and 6-8 are the first two equal windows, and the
    # equality has held for 3 steps at step 10.
    assert summary.steady and not summary.interrupted and summary.steps == 10
    rows = read_csv(tmp_path / "diagnostics.csv")
    assert rows[-1]["steady_change"] == "0.0" and rows[0]["steady_change"] == "inf"
    # A restart primes the detector with the earlier rows: it is steady at once.
    again = Runner.from_checkpoint(summary.last_checkpoint)
    assert again.steady.steady


# ------------------------------------------------------------------ Rayleigh-number models
def test_rayleigh_sets_gravity_and_round_trips():
    cfg = load_model("blankenbach-1a")
    assert cfg.physics.rayleigh == 1e4 and cfg.physics.gravity == (0.0, -1e8)  # g = Ra / (rho0 alpha), alpha = 1e-4
    assert rayleigh_number(cfg) == pytest.approx(1e4, rel=1e-14)
    assert load_model(cfg.to_dict()) == cfg
    assert load_model(cfg.to_toml()) == cfg
    assert "rayleigh = 10000.0" in cfg.to_toml() and "gravity" not in cfg.to_toml()
    # g = Ra kappa eta0 / (rho0 alpha dT H^3), with the reference values of the background material.
    other = load_model("blankenbach-1a", overrides=[
        "physics.rayleigh=1e5", "materials.fluid.density.alpha=2.0", "materials.fluid.viscosity=3.0",
        "materials.fluid.conductivity=5.0", "materials.fluid.heat_capacity=0.5", "domain.y1=2.0",
        "boundary.temperature.bottom.value=4.0"])
    kappa = 5.0 / (1.0 * 0.5)
    assert other.physics.gravity[1] == pytest.approx(-1e5 * kappa * 3.0 / (1.0 * 2.0 * 4.0 * 2.0 ** 3), rel=1e-14)
    assert rayleigh_number(other) == pytest.approx(1e5, rel=1e-14)


def test_blankenbach_model_is_boussinesq():
    # The density enters rho Cp of the energy equation: the model keeps it constant to 1e-4, so that kappa = 1
    # (alpha = 1 with T0 = 0.5 would make rho Cp vary from 0.5 to 1.5 and lower vrms by ~0.6 %).
    cfg = load_model("blankenbach-1a")
    rho = cfg.material("fluid").density.evaluate(np.array([0.0, 1.0]))
    assert abs(rho[1] - rho[0]) / rho.max() <= 1e-4


def test_rayleigh_uses_the_viscosity_at_the_top():
    fk = load_model("blankenbach-1a", overrides=[
        'materials.fluid.viscosity={law = "frank_kamenetskii", eta0 = 1.0, eta1 = 1e-3, T0 = 0.0, T1 = 1.0}'])
    assert fk.physics.gravity == (0.0, -1e8)  # eta = exp(-ln(1e3) T) is 1 at the top (T = 0)


def test_blankenbach_2a_model_is_case_2a():
    # Blankenbach et al. (1989) case 2a: eta = exp(-ln(1000) T), Ra = 1e4 with the top (T = 0) viscosity;
    # otherwise case 1a.
    a, b = load_model("blankenbach-1a"), load_model("blankenbach-2a")
    T = np.linspace(0.0, 1.0, 11)
    eta = b.material("fluid").viscosity.evaluate(T)
    np.testing.assert_allclose(eta, np.exp(-np.log(1000.0) * T), rtol=1e-13)
    assert rayleigh_number(b) == pytest.approx(1e4, rel=1e-14) and b.physics.gravity == a.physics.gravity
    assert b.boundary == a.boundary and b.domain == a.domain


def test_rayleigh_scales_the_flow(small_config):
    # Same temperature field, twice the Rayleigh number: the Stokes velocities double.
    v = []
    for ra in (1e4, 2e4):
        model = Model(small_config("blankenbach-1a", [f"physics.rayleigh={ra}"]))
        v.append(model.advance().row["vrms"])
    assert v[1] / v[0] == pytest.approx(2.0, rel=1e-9)


def test_rayleigh_of_the_si_convection_model():
    cfg = load_model("convection-fk")
    k0 = 0.73 + 1293.0 / (273.0 + 77.0)
    expected = 4000.0 * 2.5e-5 * 9.81 * 2500.0 * 500e3 ** 3 / (k0 / (4000.0 * 1250.0) * 1e21)
    assert rayleigh_number(cfg) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("extra, message", [
    (['units.system="si"'], "nondimensional models only"),
    (["physics.gravity=[0, -1]"], "not both"),
    (["materials.fluid.density=1.0"], "thermal_expansion"),
    (["boundary.temperature.top=insulating"], "fixed temperatures"),
    (["boundary.temperature.bottom.value=-1.0"], "hotter"),
    (["physics.rayleigh=-5"], "> 0"),
])
def test_rayleigh_errors(extra, message):
    with pytest.raises(ConfigError, match=message):
        load_model("blankenbach-1a", overrides=extra)


@pytest.mark.parametrize("extra, message", [
    (["markers.subgrid_diffusion=-1"], "markers.subgrid_diffusion"),
    (["markers.subgrid_diffusion=true"], "markers.subgrid_diffusion"),
    (["time.steady_tolerance=0"], "time.steady_tolerance"),
    (["time.steady_window=1"], "time.steady_window"),
])
def test_new_keys_are_validated(extra, message):
    with pytest.raises(ConfigError, match=message):
        load_model("convection-fk", overrides=extra)


def test_new_keys_round_trip():
    cfg = load_model("convection-fk", overrides=["time.steady_tolerance=1e-4", "time.steady_window=7",
                                                 "markers.subgrid_diffusion=0.5"])
    assert (cfg.time.steady_tolerance, cfg.time.steady_window, cfg.markers.subgrid_diffusion) == (1e-4, 7, 0.5)
    assert load_model(cfg.to_toml()) == cfg
    assert load_model("falling-block").markers.subgrid_diffusion == 0.0  # off unless asked for


# ------------------------------------------------------------------ heat and Nusselt numbers
def test_heat_content_bookkeeping_insulated(small_config):
    model = Model(small_config("falling-block-thermal", ["domain.nx=21", "domain.ny=21"]))
    prev = None
    for _ in range(3):
        r = model.advance().row
        flow = sum(r[f"heat_flow_{s}"] for s in SIDES)
        assert flow == 0.0  # insulating walls
        source = r["dt"] * (r["heating"] - flow)
        assert source > 0
        # The energy solve conserves heat to solver precision: the grid's change is the sources' work.
        assert r["heat_content"] - r["heat_content_start"] == pytest.approx(source, rel=1e-9)
        if prev is not None:
            # Re-interpolating the markers' T after they moved (the next step's start) adds an error;
            # tolerance: 5 % of one step's sources (2.1 % measured on this grid).
            assert abs(r["heat_content_start"] - prev) < 0.05 * source
        prev = r["heat_content"]


def test_nusselt_reference_conductivity(small_config):
    model = Model(small_config("convection-fk"))
    a, b, c, t0, t1 = 0.73, 1293.0, 77.0, 273.0, 2773.0
    k_mean = a + b * math.log((t1 + c) / (t0 + c)) / (t1 - t0)  # (1/dT) int k(T) dT, Hofmeister
    assert model.nusselt_k_ref == pytest.approx(k_mean, rel=1e-10)
    row = model.advance().row
    assert 0.5 < row["nu_top"] < 3 and 0.5 < row["nu_bottom"] < 3
    assert Model(small_config("falling-block-thermal")).nusselt_k_ref is None  # insulating top and bottom


def test_conductive_state_has_nusselt_one(small_config):
    # Ra below critical (657.5) and a conductive start: no flow grows, Nu stays at 1.
    model = Model(small_config("blankenbach-1a", ["physics.rayleigh=10", "initial_temperature.expression=1 - y"]))
    for _ in range(3):
        row = model.advance().row
    assert row["nu_top"] == pytest.approx(1.0, abs=1e-4) and row["nu_bottom"] == pytest.approx(1.0, abs=1e-4)


def test_energy_theta_reaches_the_solver_and_weights_the_nusselt_numbers(small_config):
    """Crank-Nicolson: Nu is the step's own boundary flux, theta Q(T_new) + (1 - theta) Q(T_old)."""
    from fdmm.heat_flow import nusselt

    assert load_model("blankenbach-1a").time.energy_theta == 1.0
    with pytest.raises(ConfigError, match="time.energy_theta"):
        load_model("blankenbach-1a", overrides=["time.energy_theta=0.4"])
    model = Model(small_config("blankenbach-1a", ["domain.nx=17", "domain.ny=17", "time.energy_theta=0.5"]))
    assert model.energy.theta == 0.5
    for _ in range(2):
        res = model.advance()
    r, f, g = res.row, res.fields, model.grid
    for side, sign in (("top", 1.0), ("bottom", -1.0)):
        from_flow = sign * r[f"heat_flow_{side}"] / g.lx / (model.nusselt_k_ref / g.ly)  # delta T = 1
        assert r[f"nu_{side}"] == pytest.approx(from_flow, rel=1e-12)
        end = nusselt(f.T_new, f.k, model.energy.bcs, g, side=side, k_ref=model.nusselt_k_ref)
        assert abs(r[f"nu_{side}"] - end) > 1e-6 * end  # not the end-of-step flux alone


# ------------------------------------------------------------------------ built-in models
@pytest.mark.parametrize("name", THERMAL_MODELS)
def test_builtin_thermal_models_run(small_config, name):
    model = Model(small_config(name))
    assert model.thermal
    for _ in range(2):
        row = model.advance().row
    T = model.markers.fields["T"]
    assert np.isfinite(T).all() and row["dt"] > 0 and row["vrms"] > 0
    limit = model.config.time.max_temperature_change
    if limit is not None:
        assert row["T_max_change"] <= limit * (1 + 1e-12)
    if name != "falling-block-thermal":
        assert math.isfinite(row["nu_top"]) and math.isfinite(row["nu_bottom"])


# ------------------------------------------------------------------------ the benchmark script
def _benchmark():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "convection.py"
    spec = importlib.util.spec_from_file_location("convection_benchmark", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_convection_benchmark_plumbing(tmp_path, capsys):
    bench = _benchmark()
    args = ["--model", "blankenbach-1a", "--nodes", "9", "11", "--chunk", "3", "--out", str(tmp_path)]
    assert bench.main(args + ["--max-steps", "6"]) in (0, 1)
    out = capsys.readouterr().out
    assert "<Nu_top>" in out and "NOT CHECKED" in out  # nothing converged in 6 steps
    rows = read_csv(tmp_path / "blankenbach-1a.csv")
    assert [int(r["nodes"]) for r in rows] == [9, 11] and all(r["stopped_by"] == "max steps" for r in rows)
    # Running again continues from the checkpoints; --report only reads the folders.
    assert bench.main(args + ["--max-steps", "9"]) in (0, 1)
    assert int(read_csv(tmp_path / "blankenbach-1a-9" / "diagnostics.csv")[-1]["step"]) == 9
    assert bench.main(["--model", "blankenbach-1a", "--nodes", "9", "--report", "--out", str(tmp_path)]) in (0, 1)
    # --from-coarser: a new resolution starts from the finest coarser run folder's latest checkpoint
    # (11 nodes, step 9), re-seeded to markers.per_cell; its table row counts its own steps only.
    assert bench.main(args[:3] + ["15", *args[5:], "--max-steps", "12", "--from-coarser"]) in (0, 1)
    rows15 = read_csv(tmp_path / "blankenbach-1a-15" / "diagnostics.csv")
    assert [int(r["step"]) for r in rows15] == [10, 11, 12]
    per_cell = load_model("blankenbach-1a").markers.per_cell
    assert int(rows15[0]["markers"]) >= 14 * 14 * per_cell


@pytest.mark.parametrize("name, steady", [("blankenbach-1a", "steady_1a"), ("blankenbach-2a", "steady_2a")])
def test_convection_benchmark_from_the_grids_steady_state(tmp_path, name, steady, small_config):
    """--from-grid: the markers carry the grid-alone steady state at the run's nodes (the grid's view of them
    is that field), so the first step's flow is near that state's, far from the model's own start's."""
    from fdmm.subgrid import temperature_at_markers, wall_temperatures
    from fdmm.verification import steady_convection

    bench = _benchmark()
    ref = getattr(steady_convection, steady)(11)
    model = Model(load_model(name, overrides=["domain.nx=11", "domain.ny=11"]))
    mk, grid = model.markers, model.grid
    interpolated = temperature_at_markers(ref.T, grid, mk.x, mk.y, wall_temperatures(model.energy.bcs, grid))
    plain = np.abs(model.interpolator.to_grid(mk, interpolated, grid, "centres") - ref.T).max()
    bench.seed_from_grid(model, name)
    seen = np.abs(model.interpolator.to_grid(mk, "T", grid, "centres") - ref.T).max()
    assert seen < plain / 10  # 6.5e-2 -> 3.4e-3 (1a), 1.3e-1 -> 8.4e-3 (2a): the boundary layers' smoothing
    args = ["--model", name, "--nodes", "11", "--max-steps", "2", "--chunk", "2", "--out", str(tmp_path)]
    assert bench.main(args + ["--from-grid"]) in (0, 1)
    first = read_csv(tmp_path / f"{name}-11" / "diagnostics.csv")[0]
    assert float(first["heat_content_start"]) == pytest.approx(ref.T.mean(), rel=1e-3)
    assert float(first["vrms"]) == pytest.approx(ref.vrms, rel=0.05)  # the markers' viscosity and density sampling
    assert bench.main(args + ["--fresh"]) in (0, 1)  # the model's own start, for contrast
    plain = read_csv(tmp_path / f"{name}-11" / "diagnostics.csv")[0]
    assert abs(float(plain["vrms"]) / ref.vrms - 1) > 0.5
    model = Model(load_model("blankenbach-1a", overrides=["domain.nx=11", "domain.ny=9"]))
    with pytest.raises(ValueError, match="unit box with as many nodes a side"):
        bench.seed_from_grid(model, "blankenbach-1a")
    with pytest.raises(ValueError, match="needs a Blankenbach model"):
        bench.seed_from_grid(Model(small_config("convection-fk")), "convection-fk")


@pytest.mark.slow
def test_blankenbach_1a_at_41_nodes(tmp_path):
    # ~10 min on one core: 5500 steps to t = 1 (steady from t ~ 0.3); docs/thermal.md has the table.
    bench = _benchmark()
    bench.main(["--model", "blankenbach-1a", "--nodes", "41", "--end-time", "1.0", "--out", str(tmp_path)])
    r = read_csv(tmp_path / "blankenbach-1a.csv")[0]
    assert float(r["nu_top_tail_mean"]) == pytest.approx(4.884409, rel=0.01)
    assert float(r["vrms_tail_mean"]) == pytest.approx(42.864947, rel=0.01)
