"""Tests of what is particular to one scheme or family: MIC stencils, MLS fallbacks, SPH kernels, walls.

The generic tests, run on every registered scheme, are in ``tests/test_interpolators.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.grid import LOCATIONS, Grid
from fdmm.markers import Markers
from interpolator_cases import SCHEMES, SPH_SCHEMES, create


# ----------------------------------------------------------------------------
# MIC specifics
# ----------------------------------------------------------------------------
def test_mic_stencils():
    """A marker 0.6 cells from a node: inside the 4-cell stencil, outside the 1-cell one."""
    grid = Grid(5, 5)
    markers = Markers(np.array([0.5 + 0.6 * grid.dx]), np.array([0.5]))
    four = create("mic", empty="nearest")
    one = create("mic", stencil="1-cell", empty="nearest")
    four.to_grid(markers, np.ones(1), grid, "nodes")
    one.to_grid(markers, np.ones(1), grid, "nodes")
    listed4 = {tuple(p) for p in four.diagnostics["empty_points"]}
    listed1 = {tuple(p) for p in one.diagnostics["empty_points"]}
    assert (2, 2) not in listed4 and (3, 2) not in listed4
    assert (2, 2) in listed1 and (3, 2) not in listed1


# ----------------------------------------------------------------------------
# MLS specifics
# ----------------------------------------------------------------------------
def test_mls_falls_back_where_ill_conditioned():
    """Markers on one horizontal line: the moment matrix is singular, the Shepard value is used."""
    grid = Grid(5, 5)
    x = np.linspace(0.02, 0.98, 200)
    markers = Markers(x, np.full_like(x, 0.5 + 1e-3))
    scheme = create("mls", empty="nearest")
    values = 1.0 + x
    res = scheme.to_grid(markers, values, grid, "nodes")
    assert scheme.diagnostics["mls_fallback"] > 0
    assert np.isfinite(res).all()
    assert values.min() - 1e-12 <= res.min() and res.max() <= values.max() + 1e-12  # Shepard is bounded


def test_mls_harmonic_positivity_fallback():
    """A two-material jump: MLS of 1/v may undershoot zero; such points fall back to Shepard."""
    grid = Grid(11, 11)
    markers = Markers.seed(grid, 9, "random", seed=4)
    markers.sort(grid)
    values = np.where(markers.x + 0.3 * markers.y < 0.55, 1.0, 1e-6)
    scheme = create("mls")
    res = scheme.to_grid(markers, values, grid, "nodes", "harmonic")
    assert np.isfinite(res).all() and (res > 0).all()
    assert scheme.diagnostics["mls_positivity_fallback"] >= 0


@pytest.mark.parametrize("grid", [Grid(12, 12), Grid(12, 10)], ids=["square", "stretched"])
def test_mls_fixed_and_general_to_markers_stencils_agree(grid):
    from fdmm.interpolators import mls

    markers = Markers.seed(grid, 9, "random", seed=8)
    field = grid.sample(lambda X, Y: np.sin(4 * X) + Y**2, "vy")
    xp, yp = grid.axes("vy")
    a = np.empty(len(markers))
    b = np.empty(len(markers))
    args = (field, xp, yp, 1 / grid.dx, 1 / grid.dy, markers.x, markers.y, 2 * grid.dx, 2 * grid.dy, 1e4)
    assert mls._to_markers(*args, a) == mls._to_markers_4x4(*args, b)
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("h_factor_markers", [1.0, 1.5], ids=["4x4", "general"])
def test_mls_to_markers_falls_back_to_shepard(h_factor_markers):
    """``max_condition = 1`` rejects every fit (cond >= 1 always): each marker gets the Shepard value."""
    from fdmm.interpolators.mls import _weight

    grid = Grid(8, 8)
    markers = Markers.seed(grid, 4, "jittered", seed=5)
    field = grid.sample(lambda X, Y: X**2 + np.sin(3 * Y), "nodes")
    scheme = create("mls", max_condition=1.0, h_factor_markers=h_factor_markers)
    got = scheme.to_markers(field, grid, "nodes", markers)
    assert scheme.diagnostics["mls_fallback_markers"] == len(markers)
    xp, yp = grid.axes("nodes")
    X, Y = np.meshgrid(xp, yp)
    r = 2 * h_factor_markers * grid.dx
    for m in range(len(markers)):
        sx, sy = np.abs(X - markers.x[m]) / r, np.abs(Y - markers.y[m]) / r
        w = np.where(sx < 1, _weight(np.minimum(sx, 1.0)), 0.0) * np.where(sy < 1, _weight(np.minimum(sy, 1.0)), 0.0)
        assert got[m] == pytest.approx((w * field).sum() / w.sum(), rel=1e-12)
    default = create("mls", h_factor_markers=h_factor_markers)
    default.to_markers(field, grid, "nodes", markers)
    assert default.diagnostics["mls_fallback_markers"] == 0


def test_mls_to_markers_is_the_weighted_least_squares_fit():
    """Against a direct 3 x 3 weighted least-squares solve with the tensor-product Wendland weight."""
    from fdmm.interpolators.mls import _weight

    grid = Grid(9, 7, x1=1.3)
    markers = Markers.seed(grid, 4, "random", seed=3)
    field = grid.sample(lambda X, Y: np.exp(X) * np.cos(3 * Y), "centres")
    scheme = create("mls")
    got = scheme.to_markers(field, grid, "centres", markers)
    xp, yp = grid.axes("centres")
    X, Y = np.meshgrid(xp, yp)
    rx, ry = 2 * grid.dx, 2 * grid.dy
    for m in range(0, len(markers), 7):
        x, y = markers.x[m], markers.y[m]
        sx, sy = np.abs(X - x) / rx, np.abs(Y - y) / ry
        w = np.where(sx < 1, _weight(np.minimum(sx, 1.0)), 0.0) * np.where(sy < 1, _weight(np.minimum(sy, 1.0)), 0.0)
        A = np.stack([np.ones(w.size), (X - x).ravel(), (Y - y).ravel()], axis=1)
        coef = np.linalg.solve(A.T @ (w.ravel()[:, None] * A), A.T @ (w.ravel() * field.ravel()))
        assert got[m] == pytest.approx(coef[0], rel=1e-11, abs=1e-12), m


@pytest.mark.parametrize("grid", [Grid(3, 3), Grid(4, 3), Grid(3, 5, x1=2.0)], ids=["3x3", "4x3", "3x5"])
@pytest.mark.parametrize("name", SCHEMES)
def test_to_markers_on_lattices_smaller_than_the_fixed_stencil(name, grid):
    """Locations with fewer than 4 points along an axis take the general loop: constants to round-off
    and, for the SPH schemes, values within the field's bounds."""
    markers = Markers.seed(grid, 16, "random", seed=3)
    scheme = interpolators.create(name)
    rng = np.random.default_rng(5)
    for location in LOCATIONS:
        shape = grid.shape(location)
        np.testing.assert_allclose(scheme.to_markers(np.full(shape, 2.5), grid, location, markers), 2.5,
                                   rtol=0, atol=1e-14)
        f = rng.random(shape)
        v = scheme.to_markers(f, grid, location, markers)
        assert np.isfinite(v).all()
        if name in SPH_SCHEMES:  # Shepard sums (mic extrapolates linearly beyond the outermost points)
            assert f.min() - 1e-14 <= v.min() and v.max() <= f.max() + 1e-14


def _linear_field_next_to_walls(name: str, location: str):
    """A linear field from 16 regular markers per cell with both wall treatments of ``name``.

    Asserts the default (symmetric) result is exact off the walls; returns the grid, the
    exact values and the truncated result.
    """
    grid = Grid(21, 17, x1=1.3)
    markers = Markers.seed(grid, 16, "regular")
    xp, yp = grid.axes(location)
    X, Y = np.meshgrid(xp, yp)
    exact = 0.3 + 2.0 * X - 1.5 * Y
    v = 0.3 + 2.0 * markers.x - 1.5 * markers.y
    sym = interpolators.create(name).to_grid(markers, v, grid, location)
    off_walls = np.ones(exact.shape, bool)
    off_walls[:, [0, -1]] &= not np.isclose(xp[0], grid.x0)
    off_walls[[0, -1], :] &= not np.isclose(yp[0], grid.y0)
    np.testing.assert_allclose(sym[off_walls], exact[off_walls], atol=1e-12)
    trunc = interpolators.create(name, {"boundary": "truncated"}).to_grid(markers, v, grid, location)
    return grid, exact, trunc


@pytest.mark.parametrize("location", ["centres", "vx", "vy"])
def test_mic_stencil_next_to_walls(location):
    """mic's default stencil is symmetric next to a wall: a linear field is exact at every point off the
    walls; the truncated (textbook) stencil is off by 0.098 dy |grad| at the first row of centres."""
    grid, exact, trunc = _linear_field_next_to_walls("mic", location)
    if location == "centres":
        # first row above the bottom: the markers above the point (interior side) weigh more
        np.testing.assert_allclose(trunc[0, 1:-1] - exact[0, 1:-1], -1.5 * 0.098214 * grid.dy, rtol=1e-4)
    assert np.abs(trunc - exact).max() > 0.05 * grid.dy


def test_mls_is_not_bounds_preserving():
    """A jump just inside the boundary: the one-sided linear fit at the boundary nodes undershoots."""
    grid = Grid(11, 11)
    markers = Markers.seed(grid, 9, "regular")
    markers.sort(grid)
    values = np.where(markers.x < 0.03, 0.0, 1.0)
    assert create("mls").to_grid(markers, values, grid, "nodes").min() < -0.1
    assert create("mic").to_grid(markers, values, grid, "nodes").min() >= 0.0


# ----------------------------------------------------------------------------
# SPH kernels
# ----------------------------------------------------------------------------
CLOSED_FORM_NORMALISATION = {
    "sph-quadratic": 2 / math.pi,
    "sph-cubic": 10 / (7 * math.pi),
    "sph-quintic": 7 / (4 * math.pi),
    "sph-gaussian": 1 / (math.pi * (1 - math.exp(-9.0))),
}


@pytest.mark.parametrize("name", SPH_SCHEMES)
def test_kernel_integrates_to_one(name):
    """Zeroth moment by Gauss-Legendre quadrature in r (exact for the piecewise polynomials)."""
    scheme = create(name)
    h = 0.37
    R = scheme.support_q() * h
    breaks = [0.0] + [b * h for b in (1.0, 2.0) if b * h < R] + [R]
    xg, wg = np.polynomial.legendre.leggauss(40)
    total = 0.0
    for a, b in zip(breaks[:-1], breaks[1:]):
        r = 0.5 * (b - a) * xg + 0.5 * (a + b)
        total += 0.5 * (b - a) * np.sum(wg * 2 * np.pi * r * scheme.kernel(r, h))
    assert total == pytest.approx(1.0, rel=1e-12)
    if name in CLOSED_FORM_NORMALISATION:
        assert scheme.normalisation() == pytest.approx(CLOSED_FORM_NORMALISATION[name], rel=1e-14)


@pytest.mark.parametrize("name", SPH_SCHEMES)
def test_kernel_moments_on_a_cartesian_grid(name):
    """Zeroth moment 1 and first moments 0 about an off-grid centre (midpoint rule, 1200^2 points)."""
    scheme = create(name)
    h = 1.0
    R = scheme.support_q() * h
    cx, cy = 0.1234, -0.0711
    n = 1200
    edges = np.linspace(-R - 0.5, R + 0.5, n + 1)
    mid = 0.5 * (edges[1:] + edges[:-1])
    X, Y = np.meshgrid(mid, mid)
    dA = (edges[1] - edges[0]) ** 2
    W = scheme.kernel(np.hypot(X - cx, Y - cy), h)
    assert np.sum(W) * dA == pytest.approx(1.0, abs=2e-4)
    assert abs(np.sum((X - cx) * W) * dA) < 1e-5
    assert abs(np.sum((Y - cy) * W) * dA) < 1e-5


@pytest.mark.parametrize("name", SPH_SCHEMES)
def test_kernel_positive_and_decreasing(name):
    scheme = create(name)
    q = np.linspace(0.0, scheme.support_q(), 2001)[:-1]
    f = scheme.shape(q)
    assert (f > 0).all()
    assert (np.diff(f) <= 1e-15).all()


def test_gaussian_profile_matches_numpy_exp():
    from fdmm.interpolators.sph_gaussian import profile

    q = np.linspace(0.0, 3.0, 30001)
    assert np.max(np.abs(profile(q) / np.exp(-q * q) - 1)) < 2e-14
    q = np.linspace(0.0, 6.0, 30001)
    assert np.max(np.abs(profile(q) / np.exp(-q * q) - 1)) < 5e-12


@pytest.mark.parametrize("grid", [Grid(12, 12), Grid(12, 10)], ids=["square", "stretched"])
@pytest.mark.parametrize("name", SPH_SCHEMES)
def test_fixed_and_general_to_markers_stencils_agree(name, grid):
    """The specialised 4 x 4 stencil (R <= 2 min(dx, dy)) and the general loop give the same values."""
    markers = Markers.seed(grid, 9, "random", seed=8)
    scheme = create(name)
    if scheme.support_q() * scheme.smoothing_length_markers(grid) > 2 * min(grid.dx, grid.dy):
        hf = 0.97 * 2 * min(grid.dx, grid.dy) / (scheme.support_q() * max(grid.dx, grid.dy))
        scheme = create(name, h_factor_markers=hf)
    field = grid.sample(lambda X, Y: np.sin(4 * X) + Y**2, "vx")
    xp, yp = grid.axes("vx")
    h = scheme.smoothing_length_markers(grid)
    radius = scheme.support_q() * h
    assert radius <= 2 * min(grid.dx, grid.dy) * (1 + 1e-12)
    a = np.empty(len(markers))
    b = np.empty(len(markers))
    args = (field, xp, yp, 1 / grid.dx, 1 / grid.dy, markers.x, markers.y, radius, 1 / h**2)
    scheme._marker_fn(*args, a)
    scheme._marker_fn_4x4(*args, b)
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-14)


def test_mic_one_cell_counts_markers_on_the_stencil_edge_for_both_points():
    # A 3 x 3 regular lattice puts markers exactly half a cell from the nodes; the 1-cell stencil is
    # then symmetric about every interior node and reproduces a linear field there.
    grid = Grid(11, 11)
    m = Markers.seed(grid, per_cell=9, layout="regular")
    m.sort(grid)
    scheme = interpolators.create("mic", {"stencil": "1-cell"})
    out = scheme.to_grid(m, 2.0 * m.x - m.y, grid, "nodes")
    X, Y = grid.coords("nodes")
    np.testing.assert_allclose(out[1:-1, 1:-1], (2.0 * X - Y)[1:-1, 1:-1], atol=1e-12)


@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", [n for n in SCHEMES if n.startswith("sph-")])
def test_sph_support_next_to_walls(name, location):
    """The SPH default support is symmetric next to a wall: a linear field is exact at every point off the
    walls (regular markers); the truncated disc is biased toward the interior at the first rows."""
    grid, exact, trunc = _linear_field_next_to_walls(name, location)
    if location in ("centres", "vx"):
        # first row above the bottom wall: the markers above the point (interior side) weigh more,
        # so the mean of the decreasing field comes out too low
        assert (trunc[0, 1:-1] - exact[0, 1:-1] < -1e-3 * grid.dy).all()
    assert np.abs(trunc - exact).max() > 1e-3 * grid.dy


def test_wall_scales():
    from fdmm.interpolators.base import wall_scales

    p = np.array([-0.05, 0.0, 0.05, 0.1, 0.5, 0.95, 1.0])
    np.testing.assert_allclose(wall_scales(p, 0.0, 1.0, 0.1, True), [1, 1, 2, 1, 1, 2, 1])
    np.testing.assert_array_equal(wall_scales(p, 0.0, 1.0, 0.1, False), np.ones(p.size))
