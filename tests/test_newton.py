"""Newton iterations of a time step (fdmm.newton): quadratic convergence on the power-law channel of
tests/test_nonlinear.py, Picard's solution in far fewer solves, a plastic model with a weak inclusion,
the pieces (GMRES, the Jacobian-vector product, the line search), the keys and the failure modes.

The residual histories quoted here were measured with these models (docs/rheology.md, 'Newton iterations').
"""

from __future__ import annotations

import math
import tomllib
import warnings

import numpy as np
import pytest

from fdmm.config import ConfigError, load_model
from fdmm.newton import StepResidual, evaluate, fgmres, jacobian_vector, line_search, preconditioner
from fdmm.nonlinear import NonlinearConvergenceError, NonlinearConvergenceWarning
from fdmm.stepping import Model

from model_texts import nondimensional_box
from test_nonlinear import channel, count_factorisations

#: The channel's tight tolerance: Newton's round-off floor there is about 5e-15 (measured at 41 nodes).
TIGHT = 1e-10


def channel_run(nodes: int, table: str):
    model = Model(load_model(tomllib.loads(channel(nodes, table))))
    return model, model.advance()


def plastic(method: str, nodes: int = 21, extra: str = "", cohesion: float = 2.2, inclusion: float = 1e-3) -> str:
    """A von Mises layer (eta = 1, cohesion C) with a weak circular inclusion (radius 0.1) under pure-shear
    compression (vx = -x, vy = y on every side). With C = 2.2 and an inclusion of 1e-3 the stress concentrates
    at the inclusion's flanks and about 40 % of the markers yield (measured), the rest stays viscous; with
    C = 0.3 and 1e-6 most of the layer yields around a nearly stress-free hole."""
    return f"""
[model]
background = "layer"
""" + nondimensional_box(nodes, -0.5, 0.5) + f"""[materials.layer]
density = 1.0
viscosity = 1.0
plasticity = {{cohesion = {cohesion}}}
[materials.inclusion]
density = 1.0
viscosity = {inclusion}
[[layout]]
shape = "circle"
material = "inclusion"
x = 0.0
y = 0.0
radius = 0.1
[boundary.velocity]
left = {{kind = "velocity", vx = 0.5, vy = "-1.0 * y"}}
right = {{kind = "velocity", vx = -0.5, vy = "-1.0 * y"}}
bottom = {{kind = "velocity", vx = "-1.0 * x", vy = -0.5}}
top = {{kind = "velocity", vx = "-1.0 * x", vy = 0.5}}
[markers]
per_cell = 16
layout = "regular"
[solver]
backend = "superlu"
[time]
steps = 1
max_dt = 1e-3
[nonlinear]
method = "{method}"
rtol = 1e-8
{"" if "max_iterations" in extra else "max_iterations = 60"}
{extra}
"""


@pytest.fixture(scope="module")
def channels():
    """The 41-node channel to TIGHT by Picard and by Newton (adaptive inner tolerance), and by Newton with a
    tight fixed inner tolerance to 1e-12 (so that GMRES does not limit the order)."""
    return {
        "picard": channel_run(41, f"rtol = {TIGHT}\nmax_iterations = 60"),
        "newton": channel_run(41, f"rtol = {TIGHT}\nmethod = 'newton'"),
        "exact": channel_run(41, "rtol = 1e-12\nmethod = 'newton'\ninner_rtol = 1e-6"),
    }


def test_newton_converges_quadratically_near_the_solution(channels):
    """Measured: 2.34e-3, 4.18e-5, 1.10e-6, 6.8e-10, 5e-15 (the last at round-off): r_{k+1} / r_k^2 is
    about 600 once r_k < 1e-4, and the order log(r_{k+1}/r_k) / log(r_k/r_{k-1}) of the last step above
    round-off 2.03. Picard's rate is linear, about 0.58 per iteration."""
    _, result = channels["exact"]
    r = result.nonlinear.residuals
    assert result.nonlinear.converged and r[-1] <= 1e-12
    assert set(result.nonlinear.methods) == {"newton"}
    above = [x for x in r if x > 1e-13]  # the last residual before round-off
    orders = [math.log(c / b) / math.log(b / a) for a, b, c in zip(above, above[1:], above[2:])]
    assert 1.8 < orders[-1] < 2.3, (r, orders)
    constants = [b / a ** 2 for a, b in zip(r, r[1:]) if a < 1e-4 and b > 1e-13]
    assert constants and max(constants) < 2e3, (r, constants)
    picard = channels["picard"][1].nonlinear.residuals
    rates = [b / a for a, b in zip(picard[5:], picard[6:])]
    assert min(rates) > 0.4  # Picard: linear, far from quadratic


def test_newton_reaches_picards_solution_in_far_fewer_solves(channels):
    """Measured at 41 nodes to 1e-10: Picard 29 solves, Newton 5 (adaptive inner tolerance, 15 GMRES
    iterations in all); the velocities agree to 7.5e-10 of the largest velocity."""
    (_, picard), (model, newton) = channels["picard"], channels["newton"]
    assert picard.nonlinear.converged and newton.nonlinear.converged
    assert newton.nonlinear.residuals[-1] <= TIGHT
    assert newton.nonlinear.iterations <= 7 < 20 <= picard.nonlinear.iterations
    assert picard.row["nonlinear_inner"] == 0
    assert newton.row["nonlinear_inner"] == sum(newton.nonlinear.inner) > 0
    assert newton.row["nonlinear_iterations"] == newton.nonlinear.iterations
    # A Newton iterate is no linear solve's: its stokes_residual is its residual in its own system.
    assert newton.row["stokes_residual"] == newton.nonlinear.residuals[-1]
    assert newton.solution.info["backend"] == "superlu"
    scale = np.abs(picard.solution.vx).max()
    assert np.abs(newton.solution.vx - picard.solution.vx).max() < 1e-8 * scale
    assert np.abs(newton.solution.vy - picard.solution.vy).max() < 1e-8 * scale
    assert newton.nonlinear.step_lengths == [1.0] * len(newton.nonlinear.step_lengths)  # no backtracking here


def test_picard_newton_switches_at_switch_rtol():
    _, result = channel_run(21, f"rtol = {TIGHT}\nmethod = 'picard-newton'\nswitch_rtol = 1e-4")
    nl = result.nonlinear
    first = nl.methods.index("newton")
    assert first > 0 and set(nl.methods[:first]) == {"picard"} and set(nl.methods[first:]) == {"newton"}
    assert nl.residuals[first - 1] > 1e-4 >= nl.residuals[first]  # the first Newton step is from below it
    assert nl.converged and nl.residuals[-1] <= TIGHT


def test_plastic_inclusion_converges_with_line_search():
    """Measured (21 nodes, rtol 1e-8): Picard 24 solves, Newton 6 (GMRES 1, 4, 3, 5, 2)."""
    runs = {}
    for method in ("picard", "newton"):
        model = Model(load_model(tomllib.loads(plastic(method))))
        runs[method] = model.advance()
    p, n = runs["picard"].nonlinear, runs["newton"].nonlinear
    assert p.converged and n.converged
    assert 0.2 < float(np.mean(n.evaluation.yielding)) < 0.6  # a heterogeneous, partly yielding layer
    assert n.iterations * 3 <= p.iterations, (n.residuals, p.residuals)
    scale = np.abs(runs["picard"].solution.vx).max()
    assert np.abs(runs["newton"].solution.vx - runs["picard"].solution.vx).max() < 1e-5 * scale


def test_the_line_search_carries_newton_on_a_weak_plastic_layer():
    """Measured (21 nodes, C = 0.3, inclusion 1e-6, rtol 1e-8): Picard 53 solves; Newton 8, its second and
    third steps cut to 0.19 and 0.42 by the line search (the relative residual 2.67, 4.0e-2, 3.2e-2, 1.8e-2,
    6.5e-3, 6.7e-4, 1.0e-5, 4.0e-9)."""
    runs = {}
    for method in ("picard", "newton"):
        runs[method] = Model(load_model(tomllib.loads(plastic(method, cohesion=0.3, inclusion=1e-6)))).advance()
    p, n = runs["picard"].nonlinear, runs["newton"].nonlinear
    assert p.converged and n.converged
    assert min(n.step_lengths) < 0.5 and n.step_lengths[-1] == 1.0  # backtracked far out, full steps at the end
    assert float(np.mean(n.evaluation.yielding)) > 0.8
    assert n.iterations * 4 <= p.iterations, (n.residuals, p.residuals)
    # The per-iterate history (the rows of a run's nonlinear.csv) is the result's.
    h = n.history()
    assert [r["iterate"] for r in h] == list(range(1, n.iterations + 1))
    assert [r["method"] for r in h] == ["solve", *n.methods]
    assert [r["step_length"] for r in h[1:]] == n.step_lengths and h[0]["step_length"] == 1.0
    assert sum(r["gmres"] for r in h) == n.inner_iterations and all(r["gmres"] > 0 for r in h[1:])
    assert [r["residual"] for r in h] == n.residuals and [r["absolute"] for r in h] == n.absolute


def test_a_visco_elasto_plastic_model_takes_newton_to_picards_stresses():
    """The inclusion model with a Maxwell layer (G = 1, dt_e = dt = 0.2, C = 1) at 11 nodes, two steps: the
    history force depends on the iterate (chi = eta_vep / Z), so it is part of F. Measured: Picard 10 and 8
    solves, Newton 4 and 4; the markers' stresses agree to 1.3e-8 of the largest."""
    runs = {}
    for method in ("picard", "newton"):
        text = plastic(method, 11, "", 1.0, 1e-3).replace("plasticity = {cohesion = 1.0}",
                                                         "plasticity = {cohesion = 1.0}\nshear_modulus = 1.0")
        text = text.replace("max_dt = 1e-3", "max_dt = 0.2") + "\n[elasticity]\ntime_step = 0.2\n"
        model = Model(load_model(tomllib.loads(text)))
        runs[method] = (model, [model.advance().nonlinear.iterations for _ in range(2)])
    (picard, p_counts), (newton, n_counts) = runs["picard"], runs["newton"]
    assert all(n < p for n, p in zip(n_counts, p_counts)), (n_counts, p_counts)
    assert newton.markers["yielding"].any()
    scale = np.abs(picard.markers["tau_xx"]).max()
    for name in ("tau_xx", "tau_xy"):
        assert np.abs(newton.markers[name] - picard.markers[name]).max() < 1e-6 * scale


@pytest.mark.slow
def test_without_line_search_newton_diverges_on_the_weak_plastic_layer():
    """Measured at 31 nodes: full steps diverge (relative residual 1e7 after 15 solves); with the line search
    13 solves to 3e-9 (Picard: 91 at 41 nodes)."""
    full = Model(load_model(tomllib.loads(plastic("newton", 31, "line_search = false\nmax_iterations = 15\n"
                                                             "on_failure = 'continue'", 0.3, 1e-6))))
    with pytest.warns(NonlinearConvergenceWarning):
        assert not full.advance().nonlinear.converged
    searched = Model(load_model(tomllib.loads(plastic("newton", 31, "", 0.3, 1e-6)))).advance()
    assert searched.nonlinear.converged and min(searched.nonlinear.step_lengths) < 0.5


def test_the_linear_solver_keeps_its_analysis_across_newton_steps():
    model = Model(load_model(tomllib.loads(channel(11, "rtol = 1e-10\nmethod = 'newton'"))))
    calls = count_factorisations(model)
    result = model.advance()
    assert result.nonlinear.iterations > 2
    assert calls == {"factorize": 1, "refactorize": result.nonlinear.iterations - 1}


def test_the_jacobian_vector_product_forward_and_central_agree():
    """Near the solution (after two Newton steps) along the first GMRES direction (the Picard step): measured
    relative difference about 2e-6, the forward difference's own error (docs/rheology.md, 'Newton iterations')."""
    with pytest.warns(NonlinearConvergenceWarning):  # stopped after two Newton steps, on purpose
        model, result = channel_run(21, "rtol = 1e-14\nmax_iterations = 3\nmethod = 'newton'\non_failure = 'continue'")
    it = evaluate(model, result.nonlinear.fields, result.solution)
    F = StepResidual(model, result.nonlinear.fields, it)
    assert np.linalg.norm(F.F) == pytest.approx(it.absolute)  # at x_k: Picard's residual
    model.solve_stokes(it.fields, it.system)
    v = preconditioner(model, it.system)(-F.F)
    forward, central = jacobian_vector(F, v), jacobian_vector(F, v, central=True)
    assert np.linalg.norm(forward - central) < 1e-4 * np.linalg.norm(central)
    # The Picard step solves A dx = -F: with J = A + (the viscosity's derivative), J dx differs from -F.
    assert np.linalg.norm(central + F.F) > 1e-3 * np.linalg.norm(F.F)


def test_fgmres_solves_a_preconditioned_nonsymmetric_system():
    rng = np.random.default_rng(4)
    n = 30
    A = np.eye(n) * 4 + rng.normal(size=(n, n))
    b = rng.normal(size=n)
    d = np.diag(A)
    x, its, rel = fgmres(lambda v: A @ v, lambda v: v / d, b, 1e-10, n)
    assert np.linalg.norm(A @ x - b) <= 1.01e-10 * np.linalg.norm(b) and rel <= 1e-10 and its <= n
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-7, atol=1e-9)
    x3, its3, rel3 = fgmres(lambda v: A @ v, lambda v: v / d, b, 1e-14, 3)
    assert its3 == 3 and rel3 == pytest.approx(np.linalg.norm(A @ x3 - b) / np.linalg.norm(b), rel=1e-8)


class Arctan:
    """``F(x) = arctan(x)``, where Newton's full step from ``|x| > 1.39`` overshoots (Kelley 1995)."""

    def __init__(self, x0: float):
        self.x, self.F = np.array([x0]), np.arctan([x0])

    def __call__(self, x):
        return np.arctan(x), float(x[0])


def test_the_line_search_backtracks_an_overshooting_newton_step():
    F = Arctan(2.0)
    dx = -F.F * (1 + F.x ** 2)  # the Newton step: J = 1 / (1 + x^2)
    full = abs(math.atan(2.0 + dx[0]))
    assert full > abs(F.F[0])  # the full step makes ||F|| grow
    a, x, _ = line_search(F, dx, True)
    assert 0 < a < 1 and abs(math.atan(x)) <= (1 - 1e-4 * a) * abs(F.F[0])
    a1, x1, n1 = line_search(F, dx, False)
    assert (a1, n1) == (1.0, 1) and x1 == pytest.approx(2.0 + dx[0])


def test_newton_failure_stops_or_warns_naming_the_method():
    with pytest.raises(NonlinearConvergenceError, match="Newton iterations did not converge"):
        channel_run(11, "max_iterations = 2\nrtol = 1e-14\nmethod = 'newton'")
    with pytest.warns(NonlinearConvergenceWarning, match="Newton iterations.*the run continues"):
        _, result = channel_run(11, "max_iterations = 2\nrtol = 1e-14\nmethod = 'newton'\non_failure = 'continue'")
    assert result.row["nonlinear_unconverged"] == 1 and result.row["nonlinear_iterations"] == 2


@pytest.mark.parametrize("table, words", [
    ("method = 'newtn'", "nonlinear.method"),
    ("switch_rtol = 0.0", "nonlinear.switch_rtol"),
    ("inner_rtol = 1.5", "nonlinear.inner_rtol"),
    ("max_inner_iterations = 0", "nonlinear.max_inner_iterations"),
    ("line_search = 'yes'", "nonlinear.line_search"),
])
def test_bad_newton_keys_are_refused(table, words):
    with pytest.raises(ConfigError) as exc:
        load_model(tomllib.loads(channel(11, table)))
    assert words in str(exc.value)
    if "method" in table:
        assert "picard-newton" in str(exc.value)  # the allowed values


def test_newton_defaults():
    nl = load_model(tomllib.loads(channel(11, ""))).nonlinear
    assert (nl.method, nl.switch_rtol, nl.line_search, nl.inner_rtol, nl.max_inner_iterations) == (
        "picard", 1e-1, True, None, 40)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NonlinearConvergenceWarning)
        _, result = channel_run(11, "method = 'picard-newton'")
    assert result.nonlinear.converged and result.nonlinear.residuals[-1] <= 1e-6
