"""The built-in ``spiegelman-2016`` model (Spiegelman, May & Wilson 2016; docs/plastic-benchmarks.md).

The notched visco-plastic layer over a viscous layer, under sticky air, pushed from both sides.
The tests check the layout (each material's share of the markers against the areas of the
paper's geometry) and the first step's Picard iterations at the coarse default (121 x 37 nodes):
the numbers asserted are the ones measured when the model was added and tabulated in
docs/plastic-benchmarks.md, so that a change of the rheology, the interpolation or the
iterations that changes them shows here.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fdmm.config import layout_phase, load_model
from fdmm.nonlinear import NonlinearConvergenceWarning
from fdmm.stepping import Model

H = 30e3


def first_step(*overrides: str):
    model = Model(load_model("spiegelman-2016", list(overrides)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonlinearConvergenceWarning)
        step = model.advance()
    return model, step


def first_below(residuals, tol):
    """The number of solves after which the relative residual is first ``<= tol`` (None: never)."""
    return next((i + 1 for i, r in enumerate(residuals) if r <= tol), None)


def test_layout_has_the_papers_areas():
    """Marker shares against the areas of the geometry: box 4H x (H + 6 km air), lower layer H/4,
    notch H/6 x H/12 (its rounded corners and its fillets, radius 0.02 H, take off and add the same
    area); and points inside and outside the corner arcs."""
    cfg = load_model("spiegelman-2016")
    model = Model(cfg)
    ids = cfg.material_ids
    phase = model.markers.fields["phase"]
    notch = (H / 6) * (H / 12)
    total = 4 * H * (H + 6e3)
    areas = {"viscous": 4 * H * H / 4 + notch, "air": 4 * H * 6e3, "plastic": 4 * H * 0.75 * H - notch}
    for name, area in areas.items():
        assert (phase == ids[name]).mean() == pytest.approx(area / total, rel=2e-3), name
    # A top corner of the notch at (62.5, 10) km is cut by the arc about (61.9, 9.4) km; the foot
    # at (62.5, 7.5) km is widened by the fillet about (63.1, 8.1) km (0.6 km radii).
    x = np.array([60e3, 62.45e3, 62.3e3, 62.55e3, 62.9e3, 57e3, 60e3])
    y = np.array([9e3, 9.95e3, 9.6e3, 7.55e3, 7.95e3, 9e3, 10.1e3])
    expected = ["viscous", "plastic", "viscous", "viscous", "plastic", "plastic", "plastic"]
    assert layout_phase(cfg, x, y).tolist() == [ids[n] for n in expected]
    assert cfg.materials[ids["plastic"]].plasticity.friction == 30.0
    assert cfg.materials[ids["plastic"]].plasticity.regularisation == 1e21  # the paper's eta_min


def test_coarse_picard_iterations_at_5_mm_per_year():
    """Measured at 121 x 37: the residual falls below 1e-3 after 26 solves, at every solve."""
    model, step = first_step("nonlinear.method=picard", "nonlinear.rtol=1e-3")
    res = step.nonlinear.residuals
    assert step.nonlinear.converged and 24 <= step.nonlinear.iterations <= 28
    assert res[0] == pytest.approx(3.43e-2, rel=0.05)
    assert all(b < a for a, b in zip(res, res[1:]))
    phase, yielding = model.markers.fields["phase"], model.markers.fields["yielding"]
    assert yielding[phase == model.config.material_ids["plastic"]].mean() > 0.9


# U0 (mm/yr) -> solves to 1e-3, to 1e-4, relative residual after 100 solves (measured at 121 x 37).
MEASURED = {2.5: (31, 74, 2.84e-5), 5.0: (26, 97, 8.92e-5), 12.5: (14, 58, 1.99e-5)}


@pytest.mark.slow
@pytest.mark.parametrize("u0", sorted(MEASURED))
def test_picard_at_the_three_velocities(u0):
    """The table of docs/plastic-benchmarks.md: 100 Picard solves at each of the paper's velocities."""
    _, step = first_step(f"constants.U0={u0}", "nonlinear.method=picard", "nonlinear.rtol=1e-5",
                         "nonlinear.max_iterations=100", "nonlinear.on_failure=continue")
    res = step.nonlinear.residuals
    to_3, to_4, last = MEASURED[u0]
    assert not step.nonlinear.converged and len(res) == 100  # rtol = 1e-5 is not reached in 100
    assert abs(first_below(res, 1e-3) - to_3) <= 2 and abs(first_below(res, 1e-4) - to_4) <= 4
    assert res[-1] == pytest.approx(last, rel=0.2)


# U0 (mm/yr) -> Newton steps to a relative residual of 1e-8 (the iterates counted as in the Picard table:
# the first, viscous solve is one), measured at 121 x 37 with the default line search and forcing.
NEWTON = {2.5: 35, 5.0: 55, 12.5: 22}


def newton_to_1e8(u0: float):
    """The first step as the model file sets it (Newton to 1e-8, at most 80 steps) at ``U0 = u0``."""
    cfg = load_model("spiegelman-2016").nonlinear
    assert (cfg.method, cfg.rtol, cfg.max_iterations, cfg.on_failure) == ("newton", 1e-8, 80, "stop")
    return first_step(f"constants.U0={u0}")[1].nonlinear


def _check_newton(nl, u0: float) -> None:
    res = nl.residuals
    assert nl.converged and res[-1] <= 1e-8
    assert abs(len(res) - NEWTON[u0]) <= 4, len(res)
    assert set(nl.methods) == {"newton"}  # no Picard fallback was needed
    # Damped while the yielding region settles, full steps at the end: the last two are full Newton steps,
    # and the last five reduce the residual more than eightfold (measured 12, 72 and 2900 times).
    assert nl.step_lengths[-2:] == [1.0, 1.0]
    assert res[-1] < res[-6] / 8


def test_newton_reaches_1e_8_at_12_5_mm_per_year():
    """Where 100 Picard solves end at 2e-5 (MEASURED), Newton reaches 1e-8 in 22 steps (measured)."""
    _check_newton(newton_to_1e8(12.5), 12.5)


@pytest.mark.slow
@pytest.mark.parametrize("u0", [2.5, 5.0])
def test_newton_reaches_1e_8_at_the_other_velocities(u0):
    """The Newton column of docs/plastic-benchmarks.md: 35 and 55 steps to 1e-8 (measured)."""
    _check_newton(newton_to_1e8(u0), u0)
