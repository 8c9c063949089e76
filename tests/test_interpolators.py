"""Tests of the marker <-> grid interpolators, parametrised over the registry.

Every scheme returned by :func:`interpolators.available` (built-ins and installed
plugins) runs the generic tests; class attributes declare what a scheme promises
(``bounds_preserving``, ``to_grid_exact``, ``to_markers_exact``, ``order_to_grid``,
``order_to_markers``, ``convergence_layout``) and the tests check exactly that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.grid import LOCATIONS, Grid
from fdmm.interpolators.base import AVERAGINGS
from fdmm.interpolators.errors import EmptySupportError, InterpolatorError
from fdmm.markers import Markers
from interpolator_cases import EXACT, SCHEMES, create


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
