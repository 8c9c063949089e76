"""Tests of the marker <-> grid interpolators, parametrised over the registry.

Every scheme returned by :func:`interpolators.available` (built-ins and installed
plugins) runs the generic tests; class attributes declare what a scheme promises
(``bounds_preserving``, ``to_grid_exact``, ``to_markers_exact``, ``order_to_grid``,
``order_to_markers``, ``convergence_layout``) and the tests check exactly that.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.grid import LOCATIONS, Grid
from fdmm.markers import Markers
from fdmm.interpolators.base import AVERAGINGS, Interpolator
from fdmm.interpolators.errors import EmptySupportError, InterpolatorError, ParameterError
from fdmm.interpolators.sph import SPHInterpolator

SCHEMES = interpolators.available()
SPH_SCHEMES = [n for n in SCHEMES if issubclass(interpolators.get(n), SPHInterpolator)]

#: Tolerance for "exact" reproduction, relative to the field's magnitude.
EXACT = 1e-12


def create(name: str, **params) -> Interpolator:
    return interpolators.create(name, params)


# ----------------------------------------------------------------------------
# fixtures: two grids (square cells; stretched, offset cells) with jittered markers
# ----------------------------------------------------------------------------
GRIDS = {
    "square": Grid(11, 11),
    "stretched": Grid(13, 9, x0=-1.0, x1=2.0, y0=0.5, y1=2.0),  # dx = 0.25, dy = 0.1875
}


@pytest.fixture(scope="module", params=list(GRIDS))
def case(request):
    grid = GRIDS[request.param]
    markers = Markers.seed(grid, 16, "jittered", seed=7)
    markers.sort(grid)
    return grid, markers


def _inside_hull(grid: Grid, location: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    xp, yp = grid.axes(location)
    return (x >= xp[0]) & (x <= xp[-1]) & (y >= yp[0]) & (y <= yp[-1])


# ----------------------------------------------------------------------------
# partition of unity, bounds, exactness
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("averaging", AVERAGINGS)
@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", SCHEMES)
def test_constant_reproduced(name, location, averaging, case):
    grid, markers = case
    scheme = create(name)
    for c in (3.7, 2.5e21):
        out = grid.zeros(location) - 1.0
        res = scheme.to_grid(markers, np.full(len(markers), c), grid, location, averaging, out=out)
        assert res is out
        np.testing.assert_allclose(res, c, rtol=EXACT, atol=0)
        assert scheme.diagnostics["empty_filled"] == 0
        back = scheme.to_markers(np.full(grid.shape(location), c), grid, location, markers)
        np.testing.assert_allclose(back, c, rtol=EXACT, atol=0)


@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", SCHEMES)
def test_unsorted_markers_give_the_same_result(name, location, case):
    grid, markers = case
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(markers))
    shuffled = Markers(markers.x[perm], markers.y[perm], ids=markers.ids[perm])
    values = 1.0 + np.sin(3 * markers.x) * np.cos(2 * markers.y)
    scheme = create(name)
    a = scheme.to_grid(markers, values, grid, location)
    b = scheme.to_grid(shuffled, values[perm], grid, location)  # builds a cell index, no reorder
    assert shuffled.index is not None and not shuffled.index.is_sorted
    np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("averaging", AVERAGINGS)
@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", [n for n in SCHEMES if interpolators.get(n).bounds_preserving])
def test_bounds_preserved(name, location, averaging, case):
    grid, markers = case
    rng = np.random.default_rng(11)
    values = rng.uniform(1.0, 5.0, len(markers))
    values[rng.random(len(markers)) < 0.3] = 1e3  # a sharp two-material mix
    scheme = create(name)
    res = scheme.to_grid(markers, values, grid, location, averaging)
    tol = 1e-12 * values.max()
    assert res.min() >= values.min() - tol
    assert res.max() <= values.max() + tol
    field = rng.uniform(-2.0, 3.0, grid.shape(location))
    back = scheme.to_markers(field, grid, location, markers)
    inside = _inside_hull(grid, location, markers.x, markers.y)
    assert back[inside].min() >= field.min() - 1e-12
    assert back[inside].max() <= field.max() + 1e-12


def _linear(X, Y):
    return 2.5 - 1.3 * X + 0.7 * Y


def _bilinear(X, Y):
    return 2.5 - 1.3 * X + 0.7 * Y + 0.9 * X * Y


@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", [n for n in SCHEMES if interpolators.get(n).to_grid_exact in ("linear", "bilinear")])
def test_linear_fields_reproduced_to_grid(name, location, case):
    grid, _ = case
    markers = Markers.seed(grid, 16, "random", seed=5)  # irregular on purpose
    markers.sort(grid)
    scheme = create(name)
    res = scheme.to_grid(markers, _linear(markers.x, markers.y), grid, location)
    exact = grid.sample(_linear, location)
    np.testing.assert_allclose(res, exact, rtol=0, atol=EXACT * np.abs(exact).max())


EXACT_TO_MARKERS = [n for n in SCHEMES if interpolators.get(n).to_markers_exact in ("linear", "bilinear")]


@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", EXACT_TO_MARKERS)
def test_polynomial_fields_reproduced_to_markers(name, location, case):
    grid, markers = case
    cls = interpolators.get(name)
    func = _bilinear if cls.to_markers_exact == "bilinear" else _linear
    scheme = create(name)
    res = scheme.to_markers(grid.sample(func, location), grid, location, markers)
    exact = func(markers.x, markers.y)
    np.testing.assert_allclose(res, exact, rtol=0, atol=EXACT * np.abs(exact).max())


# ----------------------------------------------------------------------------
# averaging against a hand computation
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", SCHEMES)
def test_two_value_averages(name, location):
    """Four markers at equal distance around one point, two with a = 1 and two with b = 100.

    Every scheme gives them equal weights (MLS: the linear fit to the checkerboard
    pattern has zero slope), so the point gets (a + b)/2, 2ab/(a + b) and sqrt(ab).
    """
    grid = Grid(9, 7, x1=2.0, y1=1.0)
    xp, yp = grid.axes(location)
    ix, iy = xp.size // 2, yp.size // 2
    d = 0.3 * min(grid.dx, grid.dy)
    px, py = xp[ix], yp[iy]
    x = np.array([px + d, px - d, px + d, px - d])
    y = np.array([py + d, py - d, py - d, py + d])
    a, b = 1.0, 100.0
    values = np.array([a, a, b, b])
    markers = Markers(x, y)
    scheme = create(name, empty="nearest")
    expected = {"arithmetic": (a + b) / 2, "harmonic": 2 * a * b / (a + b), "geometric": math.sqrt(a * b)}
    for averaging, value in expected.items():
        res = scheme.to_grid(markers, values, grid, location, averaging)
        assert res[iy, ix] == pytest.approx(value, rel=1e-12)


# ----------------------------------------------------------------------------
# convergence for a smooth field
# ----------------------------------------------------------------------------
def _smooth(X, Y):
    # zero normal derivative on the boundary of [0, 1]^2: a one-sided (Shepard) support at the
    # boundary then costs no accuracy, and the test measures the interior order
    return np.cos(2 * np.pi * X) * np.cos(2 * np.pi * Y)


NCONV = (17, 33, 65)


def _slope(errors) -> float:
    h = [1.0 / (n - 1) for n in NCONV]
    return float(np.polyfit(np.log(h), np.log(errors), 1)[0])


@pytest.mark.parametrize("name", SCHEMES)
def test_convergence_to_grid(name):
    """RMS error over every location, grid and markers refined together (16 markers per cell).

    Expected order: ``order_to_grid`` of the scheme (2 for all built-ins) with the
    scheme's ``convergence_layout`` (regular for MIC/SPH: with random markers a
    Shepard average has an O(h / sqrt(K)) noise term and is first order; random for
    MLS, which is second order on any layout since it reproduces linear fields).
    """
    cls = interpolators.get(name)
    scheme = create(name)
    errors = []
    for n in NCONV:
        grid = Grid(n, n)
        markers = Markers.seed(grid, 16, cls.convergence_layout, seed=1)
        markers.sort(grid)
        values = _smooth(markers.x, markers.y)
        err = 0.0
        for location in LOCATIONS:
            res = scheme.to_grid(markers, values, grid, location)
            err = max(err, float(np.sqrt(np.mean((res - grid.sample(_smooth, location)) ** 2))))
        errors.append(err)
    assert _slope(errors) >= cls.order_to_grid - 0.2, (name, errors)


@pytest.mark.parametrize("name", SCHEMES)
def test_convergence_to_markers(name):
    """RMS error at jittered markers of a field sampled on each location.

    Expected order ``order_to_markers``: 2 for MIC (bilinear), MLS and the compact
    SPH kernels with the default support of 2 cells (measured 1.9 to 2.0); the
    Gaussian's lattice sums leave a small first-order term (measured 1.6).
    """
    cls = interpolators.get(name)
    scheme = create(name)
    errors = []
    for n in NCONV:
        grid = Grid(n, n)
        markers = Markers.seed(grid, 16, "jittered", seed=2)
        exact = _smooth(markers.x, markers.y)
        err = 0.0
        for location in LOCATIONS:
            res = scheme.to_markers(grid.sample(_smooth, location), grid, location, markers)
            err = max(err, float(np.sqrt(np.mean((res - exact) ** 2))))
        errors.append(err)
    assert _slope(errors) >= cls.order_to_markers - 0.2, (name, errors)


# ----------------------------------------------------------------------------
# empty support
# ----------------------------------------------------------------------------
def _left_quarter_markers(grid: Grid) -> Markers:
    markers = Markers.seed(grid, 16, "regular")
    markers.keep(markers.x < 0.25)
    return markers


@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", SCHEMES)
def test_empty_support_raises_naming_the_point(name, location):
    grid = Grid(17, 17)
    markers = _left_quarter_markers(grid)
    scheme = create(name)
    with pytest.raises(EmptySupportError) as info:
        scheme.to_grid(markers, markers.x, grid, location)
    err = info.value
    xp, yp = grid.axes(location)
    assert err.location == location
    msg = str(err)
    assert repr(location) in msg
    assert f"(ix, iy) = ({err.ix}, {err.iy})" in msg
    assert f"({xp[err.ix]:.6g}, {yp[err.iy]:.6g})" in msg
    assert xp[err.ix] > 0.25  # the named point is in the empty part
    assert err.count > 0


@pytest.mark.parametrize("location", LOCATIONS)
@pytest.mark.parametrize("name", SCHEMES)
def test_empty_support_nearest_fill_is_counted(name, location):
    grid = Grid(17, 17)
    markers = _left_quarter_markers(grid)
    values = markers.x.copy()  # depends on x only: ties between nearest markers do not matter
    scheme = create(name, empty="nearest")
    res = scheme.to_grid(markers, values, grid, location)
    points = scheme.diagnostics["empty_points"]
    assert scheme.diagnostics["empty_filled"] == len(points) > 0
    xp, yp = grid.axes(location)
    listed = np.zeros(grid.shape(location), dtype=bool)
    listed[points[:, 1], points[:, 0]] = True
    X, Y = grid.coords(location)
    assert listed[X >= 0.75].all()  # 8 cells from the nearest marker: empty for any local scheme
    assert not listed[X <= 0.25 - grid.dx].any()  # well inside the seeded part
    for ix, iy in points:
        d2 = (markers.x - xp[ix]) ** 2 + (markers.y - yp[iy]) ** 2
        assert res[iy, ix] == values[np.argmin(d2)]


@pytest.mark.parametrize("name", SCHEMES)
def test_empty_support_to_markers(name):
    grid = Grid(9, 9)
    markers = Markers(np.array([0.3, 5.0, 0.6]), np.array([0.4, 5.0, 0.2]))  # marker 1 far outside
    field = grid.sample(lambda X, Y: 1.0 + X + 2 * Y, "centres")
    try:
        res = create(name).to_markers(field, grid, "centres", markers)
    except EmptySupportError as err:
        assert err.marker == 1 and err.location == "centres"
        assert "marker 1" in str(err)
    else:  # schemes that extrapolate (mic) always reach a grid point
        assert np.isfinite(res).all()
    scheme = create(name, empty="nearest")
    res = scheme.to_markers(field, grid, "centres", markers)
    assert np.isfinite(res).all()
    if scheme.diagnostics["empty_markers_filled"]:
        assert list(scheme.diagnostics["empty_markers"]) == [1]
        assert res[1] == field[-1, -1]  # nearest centre to (5, 5)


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


# ----------------------------------------------------------------------------
# input validation
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", SCHEMES)
def test_input_validation(name):
    grid = Grid(6, 6)
    markers = Markers.seed(grid, 4, "jittered", seed=1)
    v = np.ones(len(markers))
    scheme = create(name)
    with pytest.raises(InterpolatorError, match="one per marker"):
        scheme.to_grid(markers, v[:-1], grid, "nodes")
    bad = v.copy()
    bad[3] = np.nan
    with pytest.raises(InterpolatorError, match="not finite; first is marker 3"):
        scheme.to_grid(markers, bad, grid, "nodes")
    for averaging in ("harmonic", "geometric"):
        neg = v.copy()
        neg[5] = 0.0
        with pytest.raises(InterpolatorError, match="positive values; marker 5"):
            scheme.to_grid(markers, neg, grid, "nodes", averaging)
    with pytest.raises(InterpolatorError, match="allowed: nodes, centres, vx, vy"):
        scheme.to_grid(markers, v, grid, "corners")
    with pytest.raises(InterpolatorError, match="allowed: arithmetic, harmonic, geometric"):
        scheme.to_grid(markers, v, grid, "nodes", "median")
    with pytest.raises(InterpolatorError, match="out must be"):
        scheme.to_grid(markers, v, grid, "nodes", out=grid.zeros("centres"))
    with pytest.raises(InterpolatorError, match="expected"):
        scheme.to_markers(grid.zeros("nodes"), grid, "centres", markers)
    nan_field = grid.zeros("centres")
    nan_field[1, 2] = np.inf
    with pytest.raises(InterpolatorError, match=r"\(ix, iy\) = \(2, 1\)"):
        scheme.to_markers(nan_field, grid, "centres", markers)
    with pytest.raises(InterpolatorError, match="no markers"):
        scheme.to_grid(Markers(np.empty(0), np.empty(0)), np.empty(0), grid, "nodes")
    markers.add_field("rho", fill=3300.0)
    np.testing.assert_allclose(scheme.to_grid(markers, "rho", grid, "centres"), 3300.0, rtol=EXACT)


# ----------------------------------------------------------------------------
# registry
# ----------------------------------------------------------------------------
def test_builtins_registered():
    assert SCHEMES[:6] == ["mic", "sph-gaussian", "sph-quadratic", "sph-cubic", "sph-quintic", "mls"]
    for name in SCHEMES:
        cls = interpolators.get(name)
        assert cls.name == name and cls.description


def test_unknown_name_lists_valid_ones():
    with pytest.raises(interpolators.UnknownInterpolatorError) as info:
        interpolators.get("sph-septic")
    assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)
    msg = str(info.value)
    assert "'sph-septic'" in msg
    for name in SCHEMES:
        assert name in msg


def test_create_rejects_unknown_and_bad_parameters():
    with pytest.raises(ParameterError) as info:
        interpolators.create("sph-cubic", {"h_factr": 0.7})
    msg = str(info.value)
    assert "'h_factr'" in msg and "allowed: empty, h_factor, h_factor_markers" in msg
    with pytest.raises(ParameterError, match="'h_factor' must be a number"):
        interpolators.create("sph-cubic", {"h_factor": "big"})
    with pytest.raises(ParameterError, match="must be positive"):
        interpolators.create("sph-cubic", {"h_factor": 0})
    with pytest.raises(ParameterError, match="'4-cell', '1-cell'"):
        interpolators.create("mic", {"stencil": "9-cell"})
    with pytest.raises(ParameterError, match="'error', 'nearest'"):
        interpolators.create("mls", {"empty": "zero"})
    s = interpolators.create("sph-cubic", {"h_factor": 1})  # TOML integers are accepted for floats
    assert s.params.h_factor == 1.0 and isinstance(s.params.h_factor, float)
    assert interpolators.create("mic", None).params.stencil == "4-cell"


def test_describe_is_json_ready():
    entries = interpolators.describe()
    assert [e["name"] for e in entries] == SCHEMES
    for e in entries:
        cls = interpolators.get(e["name"])
        assert e["description"] == cls.description
        assert e["parameters"] == cls.Parameters.defaults()
        assert set(e["parameter_info"]) == set(e["parameters"])
        assert e["parameters"]["empty"] == "error"
    json.dumps(entries)
    mic = next(e for e in entries if e["name"] == "mic")
    assert mic["parameter_info"]["stencil"]["choices"] == ["4-cell", "1-cell"]


def test_duplicate_name_warns_and_keeps_the_first():
    original = interpolators.get("mic")

    class Impostor(original):
        name = "mic"

    with pytest.warns(interpolators.InterpolatorPluginWarning, match="registered twice"):
        interpolators.register(Impostor)
    assert interpolators.get("mic") is original
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        interpolators.register(original)  # the same class again: silent


def test_from_config_and_overrides():
    cls = interpolators.get("mls")
    a = cls.from_config({"max_condition": 1e6, "h_factor": 0.75})
    assert a.params.max_condition == 1e6 and a.params.h_factor == 0.75
    b = cls(a.params, empty="nearest")
    assert b.params.empty == "nearest" and b.params.h_factor == 0.75
    with pytest.raises(ParameterError, match="unknown parameter 'bogus'"):
        cls(a.params, bogus=1)
    assert "MLS(" in repr(a)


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
