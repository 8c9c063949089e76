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

The default tests run the coarse built-in model (101 x 31 nodes, 400 m cells); the slow test
runs 101 x 31, 201 x 61 and 401 x 121 nodes and checks that the angle and the width converge
with resolution (the regularisation ``eta_vp = 1e20 Pa s`` sets a width of its own).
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


# The slow study, as measured (docs/plastic-benchmarks.md): 101 x 31 to the model's rtol = 1e-4 (95
# solves); 201 x 61 150 solves (7.2e-5); 401 x 121 100 solves, still on Picard's plateau (3.3e-4:
# the solve that converges there needs more than this machine gave it, about 25 minutes).
STUDY = (((101, 31), ()), ((201, 61), ("nonlinear.rtol=1e-5", "nonlinear.max_iterations=150")),
         ((401, 121), ("nonlinear.rtol=1e-5", "nonlinear.max_iterations=100")))


@pytest.mark.slow
def test_angle_and_width_converge_with_resolution():
    """Measured: 41.83, 40.42, 40.06 degrees; widths 2.14, 1.54, 1.49 km (5.4, 7.7, 14.9 cells); 40 minutes."""
    geo = [run_shear_band(nx, ny, *extra)[2]["left"] for (nx, ny), extra in STUDY]
    (a1, w1), (a2, w2), (a3, w3) = geo
    assert all(ARTHUR < a < ROSCOE for a, _ in geo)
    assert abs(a3 - a2) < 0.5 and abs(a3 - a2) < abs(a2 - a1)  # the angle settles
    assert w1 > w2 > w3 and (w2 - w3) < 0.7 * (w1 - w2)     # the width converges (not halving with the cells)
    assert w3 > 10 * 40e3 / (STUDY[-1][0][0] - 1)           # resolved: set by the regularisation, not the grid


@pytest.mark.slow
def test_von_mises_bands_lie_at_45_degrees():
    """phi = 0: Coulomb, Arthur and Roscoe all give 45 degrees (measured 46.1 at 101 x 31 after 53 solves;
    C = 100 MPa is the frictional strength at mid-depth, 40 MPa cos(30) + 135 MPa sin(30))."""
    geo = run_shear_band(101, 31, "materials.rock.plasticity.friction=0",
                         "materials.rock.plasticity.cohesion=100e6")[2]
    assert geo["left"][0] == pytest.approx(45.0, abs=1.5)
