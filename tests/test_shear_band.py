"""Shear bands of the built-in ``shear-band`` model (after Kaus 2010; docs/plastic-benchmarks.md).

A 40 km x 10 km visco-plastic brick (Drucker-Prager, phi = 30 degrees, dilation angle 0) with a
weak seed at the middle of its base is shortened horizontally; two conjugate bands grow from the
seed. The angle of a band to the compression axis (horizontal) is compared with

* Coulomb ``45 - phi/2 = 30``, Roscoe ``45 - psi/2 = 45`` (``psi = 0``: incompressible, no
  dilation), Arthur ``45 - (phi + psi)/4 = 37.5`` degrees.

**Measurement** (:func:`band_geometry`): the strain-rate invariant ``e_II`` of the first step's
Stokes solution at the cell centres; on every row of centres between ``y = 2`` and ``8 km``
(clear of the seed and of the surface) the ``x`` of the largest ``e_II`` in the left and in the
right half, refined to a fraction of a cell by the parabola through ``log e_II`` at the peak and
its two neighbours; a least-squares line ``x(y)`` through the peaks of each half gives the angle
``arctan |dy/dx|``. The **band width** is the full width at half maximum of ``e_II`` above the
row's median, on the rows between 3 and 7 km, times ``sin(angle)`` (perpendicular to the band),
averaged over the rows. ``test_measurement_recovers_a_known_band`` checks both on a synthetic
field.

The default tests run the coarse built-in model (101 x 31 nodes, 400 m cells); the slow tests
run 101 x 31, 201 x 61 and 401 x 121 nodes: with ``eta_vp = 2e21 Pa s`` the angle and the width
converge with resolution (the regularisation sets the width); with the shipped ``1e20 Pa s``
(ASPECT's) the band narrows and its angle falls with every refinement (the grid sets it).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from fdmm.config import load_model
from fdmm.nonlinear import NonlinearConvergenceWarning
from fdmm.stepping import Model

PHI, PSI = 30.0, 0.0
COULOMB, ROSCOE, ARTHUR = 45.0 - PHI / 2, 45.0 - PSI / 2, 45.0 - (PHI + PSI) / 4


def _peaks(e: np.ndarray, x: np.ndarray) -> float:
    """The ``x`` of the largest value of the row ``e``, refined by a parabola through ``log e``."""
    i = int(np.argmax(e))
    if not 0 < i < len(e) - 1:
        return float(x[i])
    a, b, c = np.log(e[i - 1 : i + 2])
    return float(x[i] + 0.5 * (a - c) / (a - 2 * b + c) * (x[1] - x[0]))


def _half_width(e: np.ndarray, x: np.ndarray) -> float:
    """The full width at half maximum of ``e`` above its median, around its largest value."""
    i = int(np.argmax(e))
    base = float(np.median(e))
    half = base + 0.5 * (e[i] - base)
    left = i
    while left > 0 and e[left] > half:
        left -= 1
    right = i
    while right < len(e) - 1 and e[right] > half:
        right += 1
    xl = x[left] + (half - e[left]) / (e[left + 1] - e[left]) * (x[left + 1] - x[left])
    xr = x[right - 1] + (half - e[right - 1]) / (e[right] - e[right - 1]) * (x[right] - x[right - 1])
    return float(xr - xl)


def band_geometry(e: np.ndarray, xc: np.ndarray, yc: np.ndarray, x_mid: float = 20e3,
                  rows: tuple[float, float] = (2e3, 8e3), width_rows: tuple[float, float] = (3e3, 7e3)) -> dict:
    """Angle (degrees from the horizontal) and width (m) of the left and right band (module notes)."""
    out = {}
    for side, sel in (("left", xc < x_mid), ("right", xc > x_mid)):
        js = np.flatnonzero((yc > rows[0]) & (yc < rows[1]))
        peaks = [_peaks(e[j, sel], xc[sel]) for j in js]
        slope = np.polyfit(yc[js], peaks, 1)[0]
        angle = math.degrees(math.atan(1.0 / abs(slope)))
        jw = np.flatnonzero((yc > width_rows[0]) & (yc < width_rows[1]))
        width = float(np.mean([_half_width(e[j, sel], xc[sel]) for j in jw])) * math.sin(math.radians(angle))
        out[side] = (angle, width)
    return out


def run_shear_band(nx: int, ny: int, *extra: str):
    """The first step of ``shear-band`` at ``nx x ny`` nodes: (model, step result, band geometry)."""
    model = Model(load_model("shear-band", [f"domain.nx={nx}", f"domain.ny={ny}", "nonlinear.on_failure=continue",
                                            *extra]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonlinearConvergenceWarning)
        step = model.advance()
    g = model.grid
    e = model.invariants(step.solution).e_II_centres
    return model, step, band_geometry(e, g.xc, g.yc)


def test_measurement_recovers_a_known_band():
    """Two Gaussian ridges at 35 degrees, 1.2 km wide (FWHM across the band), on a grid like the model's."""
    xc = (np.arange(200) + 0.5) * 200.0
    yc = (np.arange(60) + 0.5) * 200.0
    X, Y = np.meshgrid(xc, yc)
    angle, fwhm = 35.0, 1200.0
    sigma = fwhm / (2 * math.sqrt(2 * math.log(2)))
    t = math.tan(math.radians(angle))
    e = 1e-15 * np.ones_like(X)
    for sign in (-1, 1):
        d = ((X - 20e3) * sign * t - Y) * math.cos(math.radians(angle))  # distance across the band
        e = e + 1e-14 * np.exp(-0.5 * (d / sigma) ** 2)
    geo = band_geometry(e, xc, yc)
    for side in ("left", "right"):
        assert geo[side][0] == pytest.approx(angle, abs=0.2)
        assert geo[side][1] == pytest.approx(fwhm, rel=0.05)


@pytest.fixture(scope="module")
def coarse():
    return run_shear_band(101, 31)


def test_coarse_bands_lie_between_coulomb_and_roscoe(coarse):
    """101 x 31 nodes, Picard to the model's rtol = 1e-4: measured 41.83 degrees both sides, width 2.14 km."""
    model, step, geo = coarse
    (left, w_left), (right, w_right) = geo["left"], geo["right"]
    assert left == pytest.approx(right, abs=0.1)  # the model is symmetric about the seed
    assert w_left == pytest.approx(w_right, rel=1e-3)
    assert ARTHUR + 2.0 < left < ROSCOE - 2.0
    assert 4 * model.grid.dx < w_left < 8 * model.grid.dx
    # The rock yields (all of it is loaded above its strength) and the seed does not.
    phase, yielding = model.markers.fields["phase"], model.markers.fields["yielding"]
    ids = model.config.material_ids
    assert yielding[phase == ids["rock"]].mean() > 0.9 and not yielding[phase == ids["seed"]].any()


def test_coarse_picard_iterations(coarse):
    """The first step's Picard history (measured: 2.8e-2 at the first solve, a plateau near 7.3e-4 from
    about the 30th to the 60th solve while the bands form, then linear convergence: 1e-4 after 95)."""
    _, step, _ = coarse
    res = step.nonlinear.residuals
    assert step.nonlinear.converged and res[-1] <= 1e-4
    assert 85 <= step.nonlinear.iterations <= 110
    assert 1e-2 < res[0] < 1e-1
    plateau = res[29:60]
    assert max(plateau) < 1.5 * min(plateau) and 5e-4 < min(plateau) < 1e-3


def test_newton_finds_the_bands_of_a_resolving_regularisation():
    """``eta_vp = 2e21 Pa s`` at 101 x 31: Newton to 1e-6 in 10 steps (measured; 8.6e-7), at the bands that 200
    Picard solves find (measured 42.15 degrees and 2.48 km at a residual of 3.5e-6)."""
    _, step, geo = run_shear_band(101, 31, RESOLVED[0], "nonlinear.method=newton", "nonlinear.rtol=1e-6",
                                  "nonlinear.max_iterations=30")
    nl = step.nonlinear
    assert nl.converged and nl.iterations <= 14, nl.residuals
    angle, width = geo["left"]
    assert angle == pytest.approx(42.15, abs=0.05) and width == pytest.approx(2480, rel=0.01)


# The slow studies, as measured (docs/plastic-benchmarks.md). With a regularisation the grids resolve
# (2e21 Pa s), iterated far (at most 200 Picard solves to rtol = 1e-6: residuals 3.5e-6, 1.0e-5, 5.2e-5):
# 42.15, 41.34, 42.73 degrees, 2.48, 2.28, 2.40 km. With the shipped 1e20 Pa s the band follows the grid:
# 41.83, 40.42, 38.91 degrees, 2.14, 1.54, 1.32 km (95 solves to 1e-4; 150 to 7.2e-5; 220, stalled at 1.3e-4).
RESOLUTIONS = ((101, 31), (201, 61), (401, 121))
RESOLVED = ("materials.rock.plasticity.regularisation=2e21", "nonlinear.rtol=1e-6", "nonlinear.max_iterations=200")
SHIPPED = (("nonlinear.rtol=1e-4", "nonlinear.max_iterations=150"), ("nonlinear.rtol=1e-5", "nonlinear.max_iterations=150"),
           ("nonlinear.rtol=1e-5", "nonlinear.max_iterations=220"))


@pytest.mark.slow
def test_angle_and_width_converge_with_resolution():
    """With ``eta_vp = 2e21 Pa s`` the band spans 6 to 24 cells: the angle stays within 1.4 degrees of 42 and
    the width within 8 % of 2.4 km from 400 m to 100 m cells, without a trend (measured; about 2.5 minutes)."""
    geo = [run_shear_band(nx, ny, *RESOLVED)[2]["left"] for nx, ny in RESOLUTIONS]
    angles, widths = [a for a, _ in geo], [w for _, w in geo]
    assert all(ARTHUR + 2.0 < a < ROSCOE - 1.0 for a in angles), angles
    assert max(angles) - min(angles) < 2.0, angles
    assert max(widths) < 1.12 * min(widths), widths
    assert widths[-1] > 15 * 40e3 / (RESOLUTIONS[-1][0] - 1)  # resolved: many cells across the band


@pytest.mark.slow
def test_a_weak_regularisation_leaves_the_band_to_the_grid():
    """The shipped ``eta_vp = 1e20 Pa s``: each halving of the cells narrows the band and lowers the angle
    (measured 2.14, 1.54, 1.32 km; 41.83, 40.42, 38.91 degrees; about 6 minutes)."""
    geo = [run_shear_band(nx, ny, *extra)[2]["left"] for (nx, ny), extra in zip(RESOLUTIONS, SHIPPED)]
    (a1, w1), (a2, w2), (a3, w3) = geo
    assert w1 > 1.2 * w2 and w2 > 1.1 * w3, geo
    assert a1 > a2 + 1.0 and a2 > a3 + 1.0, geo


@pytest.mark.slow
def test_von_mises_bands_lie_at_45_degrees():
    """phi = 0: Coulomb, Arthur and Roscoe all give 45 degrees (measured 46.1 at 101 x 31 after 53 solves;
    C = 100 MPa is the frictional strength at mid-depth, 40 MPa cos(30) + 135 MPa sin(30))."""
    geo = run_shear_band(101, 31, "materials.rock.plasticity.friction=0",
                         "materials.rock.plasticity.cohesion=100e6")[2]
    assert geo["left"][0] == pytest.approx(45.0, abs=1.5)
