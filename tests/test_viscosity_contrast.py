"""Viscosity contrasts beyond double precision: cut-offs, the velocity-error estimate, stopping on a missed tolerance."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fdmm import linalg
from fdmm.checkpoint import load_checkpoint
from fdmm.config import ConfigError, load_model
from fdmm.materials import limit_viscosity
from fdmm.runner import Runner
from fdmm.stepping import Model
from fdmm.stokes import StokesSolveError, StokesSolver

BACKENDS = [b for b in ("superlu", "pardiso") if b in linalg.available_backends()]


def _block(small_config, viscosity, *extra, nodes=21, backend="superlu"):
    return small_config("falling-block", [f"materials.block.viscosity={viscosity}", f"solver.backend='{backend}'",
                                          *extra], nodes=nodes)


def test_limit_viscosity_clips_and_counts():
    eta = np.array([1e15, 1e18, 1e21, 1e24, 1e30])
    out, below, above = limit_viscosity(eta, 1e18, 1e24)
    assert out.tolist() == [1e18, 1e18, 1e21, 1e24, 1e24] and (below, above) == (1, 1)
    assert eta[0] == 1e15  # the input is left alone
    same, b, a = limit_viscosity(eta, None, None)
    assert same is eta and (b, a) == (0, 0)
    assert limit_viscosity(eta, None, 1e21)[1:] == (0, 2)


@pytest.mark.parametrize("sets,words", [
    (["physics.eta_min=1e24", "physics.eta_max=1e20"], "physics.eta_max: must be greater than physics.eta_min"),
    (["physics.eta_min=0"], "physics.eta_min"),
    (["physics.eta_max=nan"], "physics.eta_max"),
    (["solver.tolerance=0"], "solver.tolerance"),
    (["solver.tolerance=2"], "solver.tolerance"),
])
def test_bad_cutoffs_and_tolerance_are_refused(sets, words):
    with pytest.raises(ConfigError) as info:
        load_model("falling-block", overrides=sets)
    assert words in str(info.value)


def test_cutoff_gives_the_model_with_the_cut_off_viscosity(small_config):
    """A 1e36 block cut at 1e27 is exactly the 1e27 block, and the diagnostics count the markers cut."""
    cut = Model(_block(small_config, 1e36, "physics.eta_max=1e27"))
    plain = Model(_block(small_config, 1e27))
    r_cut, r_plain = cut.advance(), plain.advance()
    assert r_cut.fields.eta_s.max() <= 1e27 * (1 + 1e-12)  # averaging rounds
    assert r_cut.row["vrms"] == r_plain.row["vrms"]
    in_block = int(np.count_nonzero(cut.markers.fields["phase"] == cut.materials.index("block")))
    assert r_cut.row["eta_cut_max"] == in_block > 0 and r_cut.row["eta_cut_min"] == 0
    assert "eta_cut_max" not in r_plain.row  # no cut-offs, no columns


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_contrast_beyond_double_precision_stops_with_the_contrast_and_the_remedy(small_config, backend):
    model = Model(_block(small_config, 1e36, backend=backend))
    with pytest.raises(StokesSolveError) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.advance()
    msg = str(info.value)
    assert "missed its tolerance" in msg and "contrast 1e+15" in msg and "physics.eta_max" in msg
    assert info.value.estimate > 1e-6


def _reference_velocities(system):
    """Velocities of the system refined with extended-precision residuals (accurate to ~1e-10 here)."""
    A, b = system.matrix, system.rhs
    As, sc = system.equilibrated()
    lin = linalg.make_solver("superlu", symmetric=True, max_residual=None)
    lin.factorize(As)
    x = (sc * lin.solve(sc * b)).astype(np.longdouble)
    for _ in range(8):
        x += sc * lin.apply_inverse(sc * (b - A.astype(np.longdouble) @ x).astype(np.float64))
    vx, vy, _ = system.unpack(x.astype(np.float64))
    return np.concatenate([vx.ravel(), vy.ravel()])


@pytest.mark.parametrize("contrast", [1e8, 1e10])
def test_the_error_estimate_tracks_the_error(small_config, contrast):
    model = Model(_block(small_config, 1e21 * contrast, nodes=31))
    f = model.grid_fields(model.marker_properties())
    args = (f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, model.config.physics.gravity)
    system = model.stokes.assembler.assemble(*args)
    solver = StokesSolver(model.grid, model.config.velocity_bcs(0.0), backend="superlu", tolerance=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solver.solve(*args)
    v = np.concatenate([sol.vx.ravel(), sol.vy.ravel()])
    ref = _reference_velocities(system)
    error = float(np.abs(v - ref).max() / np.abs(ref).max())
    estimate = sol.info["error_estimate"]
    assert estimate is not None and estimate / 10 <= error <= 10 * estimate, (estimate, error)


@pytest.mark.parametrize("backend", BACKENDS)
def test_refinement_stops_once_the_backward_error_is_at_rounding_level(small_config, backend, monkeypatch):
    """Refinement beyond rounding level only moves the answer by noise and costs a solve a step."""
    import fdmm.stokes
    from fdmm import stokes_accuracy
    from fdmm.linalg.base import backward_error

    model = Model(_block(small_config, 1e27, nodes=31))
    f = model.grid_fields(model.marker_properties())
    args = (f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, model.config.physics.gravity)
    # residual_tol 0: the residual can never reach it, so only the backward-error stop ends refinement
    solver = StokesSolver(model.grid, model.config.velocity_bcs(0.0), backend=backend, residual_tol=0.0)
    calls, seen = [], []
    apply_inverse = solver.linear.apply_inverse
    monkeypatch.setattr(solver.linear, "apply_inverse", lambda r: calls.append(1) or apply_inverse(r))

    def refine(linear, system, sc, x, residual_tol):
        seen.append((system, stokes_accuracy.refine(linear, system, sc, x, residual_tol)))
        return seen[-1][1]

    monkeypatch.setattr(fdmm.stokes, "refine", refine)
    sol = solver.solve(*args)
    system, done = seen[-1]
    A, b = system.matrix, system.rhs
    omega = backward_error(abs(A), done.x, b, A @ done.x - b)
    assert omega <= stokes_accuracy.ROUNDING_BACKWARD_ERROR
    # one correction is always computed (the estimate); after that, none that is thrown away
    assert len(calls) == max(1, sol.info["refinements"]) < stokes_accuracy.MAX_STEPS, (sol.info, len(calls))
    assert sol.info["error_estimate"] is not None


@pytest.mark.skipif("pardiso" not in BACKENDS, reason="PARDISO is not installed")
def test_pardiso_retries_with_stricter_pivoting_and_gives_it_up_at_a_checkpoint():
    """At 31 x 31 and a 1e9 contrast PARDISO perturbs 1 pivot at 1e-6 (velocity error 1e-2); 1e-8 solves it.

    (At 51 x 51 it perturbed 3 until the analysis broke the ties between equal entries; it perturbs none now.)
    """
    cfg = load_model("falling-block", overrides=["domain.nx=31", "domain.ny=31", "materials.block.viscosity=1e30",
                                                 "solver.backend='pardiso'"])
    model = Model(cfg)
    f = model.grid_fields(model.marker_properties())
    args = (f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, cfg.physics.gravity)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loose = StokesSolver(model.grid, cfg.velocity_bcs(0.0), backend="pardiso", tolerance=0.5).solve(*args)
        assert loose.info["error_estimate"] > 1e-3  # the default pivoting alone misses 1e-6 by far
        sol = model.solve_stokes(f)
    assert sol.info["error_estimate"] <= 1e-6
    assert model.stokes.linear._iparm[9] == 8  # the stricter setting is kept for the next steps
    model.reset_solver_analysis()
    assert model.stokes.linear._iparm[9] == 6


def test_a_failed_step_checkpoints_the_state_before_it(small_config, tmp_path, monkeypatch):
    cfg = _block(small_config, 1e21, "time.steps=4")
    runner = Runner(Model(cfg), tmp_path / "run")
    real = Model.solve_stokes

    def failing(self, fields):
        if self.step == 2:
            raise StokesSolveError("Stokes solve missed its tolerance (test)")
        return real(self, fields)

    monkeypatch.setattr(Model, "solve_stokes", failing)
    with pytest.raises(StokesSolveError) as info:
        runner.run(quiet=True)
    path = tmp_path / "run" / "checkpoint_000002.npz"
    assert "(step 3; the state before it is in" in str(info.value) and str(path) in str(info.value)
    monkeypatch.setattr(Model, "solve_stokes", real)
    state = load_checkpoint(path)
    assert state.step == 2 and len(state.rows) == 2


@pytest.mark.skipif("pardiso" not in BACKENDS, reason="PARDISO is not installed")
def test_pardiso_analysis_breaks_ties_and_factorises_the_exact_matrix():
    """Equal entries made the weighted matching slow and poor: 3 perturbed pivots here before, none now."""
    from fdmm.linalg.base import backward_error
    from fdmm.linalg.pardiso import PardisoSolver, _ties_broken

    cfg = load_model("falling-block", overrides=["domain.nx=51", "domain.ny=51", "materials.block.viscosity=1e30"])
    model = Model(cfg)
    f = model.grid_fields(model.marker_properties())
    system = model.stokes.assembler.assemble(f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, cfg.physics.gravity)
    A, sc = system.equilibrated()
    solver = PardisoSolver(symmetric=True, refine=0, max_residual=None)
    solver.factorize(A)
    assert solver.info["perturbed_pivots"] == 0
    b = sc * system.rhs
    x = solver.solve(b)
    backward = backward_error(abs(A), x, b, A @ x - b)
    assert backward < 1e-10  # the factors are of A itself: of the copy (1e-9 off) it would be about 1e-9
    v = np.array([0.0, 2.0, -3.0, 2.0])
    tied = _ties_broken(v, np.array([0, 1, 2, 3]), 4)
    assert tied[0] == 0.0 and np.array_equal(tied, _ties_broken(v, np.array([0, 1, 2, 3]), 4))
    assert 0 < abs(tied[3]) - abs(tied[1]) < 1e-8  # the larger column wins among equal entries
