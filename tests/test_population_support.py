"""Population control keeps every interpolation support populated, not only every cell (issue #17, item 5)."""

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.config import load_model
from fdmm.grid import LOCATIONS, Grid
from fdmm.interpolators.errors import EmptySupportError
from fdmm.interpolators.sph_cubic import SPHCubic
from fdmm.markers import Markers
from fdmm.population import control_population
from fdmm.population_support import check_support, empty_by_weights, holds_a_cell, marker_bins, support_counts
from fdmm.stepping import Model

SCHEMES = ("mic", "sph-cubic", "mls")


def _markers(grid, per_cell=4, seed=0):
    m = Markers.seed(grid, per_cell=per_cell, layout="jittered", seed=seed)
    m.add_field("phase", dtype=np.int32, values=(m.y > 0.5).astype(np.int32))
    m.add_field("T", values=m.x + 2.0 * m.y)
    return m


def _corner_cluster(grid):
    """Every cell holds 4 markers, but those of the corner cell (0, 0) sit near its far corner.

    The corner node's support (a quarter disc of radius max(dx, dy) for sph-cubic and mls), the
    first centre's (for sph-cubic the ellipse inscribed in the cell) and the first vx point's miss
    them all: cell counts are fine, supports are empty.
    """
    m = _markers(grid)
    ix, iy = grid.cell_of(m.x, m.y)
    m.keep(~((ix == 0) & (iy == 0)))
    off = np.array([0.88, 0.9, 0.92, 0.94])
    m.append(grid.x0 + off * grid.dx, grid.y0 + off[::-1] * grid.dy,
             {"phase": np.zeros(4, np.int32), "T": np.zeros(4)})
    return m


def _min_support(scheme, markers, grid):
    """Fewest markers in any support of any location (the geometric count, capped)."""
    bins = marker_bins(markers.x, markers.y, grid)
    return min(int(support_counts(markers.x, markers.y, bins, loc, scheme.support(grid, loc),
                                  scheme.min_support_markers).min()) for loc in LOCATIONS)


VARIANTS = ({}, {"boundary": "truncated"}, {"stencil": "1-cell"}, {"h_factor": 0.8})
GEOMETRY_CASES = [(name, params) for name in interpolators.available() for params in VARIANTS
                  if set(params) <= set(interpolators.get(name).Parameters.defaults())]


@pytest.mark.parametrize("name, params", GEOMETRY_CASES)
def test_support_geometry_agrees_with_the_scheme_weights(name, params):
    # A point the geometry counts markers for must have weight (the count never over-states); a
    # point with weight lacks a counted marker only for markers on the support's edge.
    scheme = interpolators.create(name, params)
    grid = Grid(9, 7, x1=0.9142)
    m = Markers.seed(grid, per_cell=1, layout="random", seed=5)
    bins = marker_bins(m.x, m.y, grid)
    for loc in LOCATIONS:
        counted = support_counts(m.x, m.y, bins, loc, scheme.support(grid, loc), 1) > 0
        weighted = ~empty_by_weights(scheme, m.x, m.y, grid, loc)
        assert (weighted[counted]).all(), (name, loc)
        assert counted.sum() >= weighted.sum() - 1, (name, loc)  # equal up to edge-of-support markers


@pytest.mark.parametrize("name", SCHEMES)
def test_cell_counts_alone_leave_supports_empty_and_support_control_fills_them(name):
    grid = Grid(9, 9)
    scheme = interpolators.create(name)
    before = _corner_cluster(grid)
    plain = _corner_cluster(grid)
    rep0 = control_population(plain, grid, 4, 64, np.random.default_rng(1))
    assert rep0.added == 0 and rep0.min_count == 4  # every cell is populated: cell control does nothing
    if name != "mic":  # the 4-cell MIC stencil covers the whole corner cell
        with pytest.raises(EmptySupportError):
            scheme.to_grid(plain, "T", grid, "nodes")
    n0 = len(before)
    rep = control_population(before, grid, 4, 64, np.random.default_rng(1), interpolator=scheme)
    assert len(before) - n0 == rep.added == rep.added_support
    assert rep.support_fallback == 0 and rep.min_count >= 4
    assert (rep.added_support > 0) == (name != "mic")
    assert _min_support(scheme, before, grid) == scheme.min_support_markers
    assert grid.contains(before.x, before.y).all()
    assert (before["T"][n0:] == 0.0).all() and (before["phase"][n0:] == 0).all()  # copied from the cluster
    for loc in LOCATIONS:
        assert np.isfinite(scheme.to_grid(before, "T", grid, loc)).all()


@pytest.mark.parametrize("name", SCHEMES)
def test_emptied_band_after_control_every_support_holds_the_scheme_minimum(name):
    # A band of cells emptied (as strong shear does): with one marker per cell after the cell
    # fill, MLS often has fewer than the three markers of its fit and the SPH ellipses at the
    # walls can miss the lone marker; support control closes both gaps.
    grid = Grid(17, 17, x1=0.9142)
    scheme = interpolators.create(name)
    m = _markers(grid, per_cell=16, seed=2)
    m.keep(~((m.y > 0.25) & (m.y < 0.5)))
    n0 = len(m)
    cells_only = _markers(grid, per_cell=16, seed=2)
    cells_only.keep(~((cells_only.y > 0.25) & (cells_only.y < 0.5)))
    ref = control_population(cells_only, grid, 1, 64, np.random.default_rng(4))
    rep = control_population(m, grid, 1, 64, np.random.default_rng(4), interpolator=scheme)
    assert rep.added - rep.added_support == ref.added > 0  # the same cell fill, then the supports
    assert len(m) - n0 == rep.added
    assert rep.min_count >= 1
    if name == "mls":
        assert _min_support(scheme, cells_only, grid) < 3 <= _min_support(scheme, m, grid)
        assert rep.added_support > 0
    assert _min_support(scheme, m, grid) == scheme.min_support_markers
    for loc in LOCATIONS:
        scheme.to_grid(m, "T", grid, loc)
        assert scheme.diagnostics["empty_filled"] == 0


def test_scheme_without_a_described_support_falls_back_to_its_weights():
    class NoShape(SPHCubic):  # a plugin that does not describe its support
        name = "no-shape"

        def support(self, grid, location):
            return None

    grid = Grid(9, 9)
    scheme = NoShape()
    m = _corner_cluster(grid)
    with pytest.raises(EmptySupportError):
        scheme.to_grid(m, "T", grid, "centres")
    n0 = len(m)
    rep = control_population(m, grid, 4, 64, np.random.default_rng(0), interpolator=scheme)
    assert rep.support_fallback == rep.added_support == rep.added == len(m) - n0 > 0
    for loc in LOCATIONS:
        scheme.to_grid(m, "T", grid, loc)


def test_bad_support_description_is_refused():
    class Bad(SPHCubic):
        name = "bad-shape"

        def support(self, grid, location):
            s = super().support(grid, location)
            return s._replace(kind="disc")

    grid = Grid(5, 5)
    with pytest.raises(ValueError, match="support kind 'disc'.*ellipse, box"):
        control_population(_markers(grid), grid, 1, 64, np.random.default_rng(0), interpolator=Bad())


@pytest.mark.parametrize("name, nodes, per_cell, courant, steps", [
    *((name, 33, 4, 0.5, 70) for name in SCHEMES),
    ("sph-cubic", 65, 16, 1.0, 70),
])
def test_rayleigh_taylor_run_never_meets_an_empty_support(name, nodes, per_cell, courant, steps):
    # van Keken et al. (1997) isoviscous Rayleigh-Taylor. Before support control, at 33 x 33 nodes with
    # 4 markers per cell (population minimum 1) sph-cubic stopped at step 40 (a vy point next to the
    # left wall) and mls at step 44 (a wall node); at 65 x 65 with the default 16 per cell (minimum 4)
    # and courant = 1, sph-cubic stopped at step 55 (a centre next to the left wall). No cell was empty.
    model = Model(load_model("van-keken-1997", overrides=[
        f"interpolator.name={name}", f"domain.nx={nodes}", f"domain.ny={nodes}", f"markers.per_cell={per_cell}",
        f"time.courant={courant}", f"time.steps={steps}", "time.max_dt=1e30"]))  # the Courant step alone
    grid = model.grid
    added = 0
    for _ in range(steps):
        row = model.advance().row
        added += row["markers_added"]
        ix, iy = grid.cell_of(model.markers.x, model.markers.y)
        assert np.bincount(iy * (grid.nx - 1) + ix, minlength=grid.ncells).min() >= 1
        assert model.interpolator.diagnostics["empty_filled"] == 0
    assert model.step == steps and added > 0
    assert _min_support(model.interpolator, model.markers, grid) == model.interpolator.min_support_markers


@pytest.mark.parametrize("name, params, expected", [
    ("mic", {"stencil": "4-cell"}, (True, True, True, True)),
    ("mic", {"stencil": "1-cell"}, (False, True, False, False)),
    ("sph-cubic", {}, (False, False, False, False)),
    ("mls", {}, (False, True, False, False)),
])
def test_supports_that_span_a_cell_are_filled_by_one_marker_a_cell(name, params, expected):
    # holds_a_cell lets population control skip the support count; the promise it rests on: with one
    # marker in every cell (anywhere in it, here at random), every support of such a location holds one.
    grid = Grid(nx=13, ny=9, x1=1.3, y1=0.8)
    it = interpolators.create(name, params)
    rng = np.random.default_rng(3)
    ncx, ncy = grid.nx - 1, grid.ny - 1
    ix, iy = np.meshgrid(np.arange(ncx), np.arange(ncy))
    x = grid.x0 + (ix.ravel() + rng.random(ix.size)) * grid.dx
    y = grid.y0 + (iy.ravel() + rng.random(iy.size)) * grid.dy
    bins = marker_bins(x, y, grid)
    got = []
    for loc in LOCATIONS:
        shape = check_support(it.support(grid, loc), grid, loc, name)
        got.append(holds_a_cell(shape, grid, loc))
        if got[-1]:
            assert support_counts(x, y, bins, loc, shape, 1).min() >= 1, loc
    assert tuple(got) == expected

