"""Tests of marker storage, seeding and the cell index (fdmm.markers)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from fdmm.grid import Grid
from fdmm.markers import LAYOUTS, CellIndex, MarkerError, Markers, build_cell_index

GRID = Grid(9, 6, x0=-1.0, x1=3.0, y0=0.0, y1=1.25)


# ----------------------------------------------------------------------------
# seeding
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("per_cell", [1, 4, 16])
def test_seed_counts_and_positions(layout, per_cell):
    m = Markers.seed(GRID, per_cell, layout, seed=3)
    assert len(m) == GRID.ncells * per_cell
    assert GRID.contains(m.x, m.y).all()
    idx = m.cell_index(GRID, refine=1)
    assert (idx.grid_cell_counts() == per_cell).all()
    np.testing.assert_array_equal(m.ids, np.arange(len(m)))
    assert m.next_id == len(m)


def test_regular_layout_is_the_subcell_lattice():
    m = Markers.seed(Grid(3, 3), 4, "regular")
    # cell (0, 0) of a 2 x 2 grid on [0, 1]^2: sub-cell centres at 1/8 and 3/8
    np.testing.assert_allclose(np.sort(m.x[:4]), [0.125, 0.125, 0.375, 0.375])
    np.testing.assert_allclose(np.sort(m.y[:4]), [0.125, 0.125, 0.375, 0.375])


def test_jittered_has_one_marker_per_subcell():
    m = Markers.seed(GRID, 9, "jittered", seed=1)
    sub = Grid(3 * (GRID.nx - 1) + 1, 3 * (GRID.ny - 1) + 1, GRID.x0, GRID.x1, GRID.y0, GRID.y1)
    assert (m.cell_index(sub, refine=1).grid_cell_counts() == 1).all()


@pytest.mark.parametrize("layout", ["jittered", "random"])
def test_seeding_reproducible(layout):
    a = Markers.seed(GRID, 16, layout, seed=42)
    b = Markers.seed(GRID, 16, layout, seed=42)
    c = Markers.seed(GRID, 16, layout, seed=43)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.x, c.x)
    assert not np.array_equal(a.y, c.y)


def test_regular_ignores_the_seed():
    a = Markers.seed(GRID, 9, "regular", seed=1)
    b = Markers.seed(GRID, 9, "regular", seed=2)
    np.testing.assert_array_equal(a.x, b.x)


def test_seed_rejects_bad_arguments():
    with pytest.raises(MarkerError, match="perfect square.*nearest: 9 or 16"):
        Markers.seed(GRID, 10, "regular")
    with pytest.raises(MarkerError, match="perfect square"):
        Markers.seed(GRID, 8, "jittered")
    Markers.seed(GRID, 10, "random")  # any count is fine for random
    with pytest.raises(MarkerError, match="allowed: regular, jittered, random"):
        Markers.seed(GRID, 4, "hexagonal")
    for bad in (0, -4, 2.0, True):
        with pytest.raises(MarkerError, match="positive integer"):
            Markers.seed(GRID, bad, "random")


# ----------------------------------------------------------------------------
# the cell index and sorting
# ----------------------------------------------------------------------------
def _shuffled_markers(seed=0):
    m = Markers.seed(GRID, 16, "random", seed=seed)
    perm = np.random.default_rng(seed).permutation(len(m))
    out = Markers(m.x[perm], m.y[perm], ids=m.ids[perm])
    out.add_field("tag", values=3.0 * out.ids)
    out.add_field("phase", values=(out.ids % 5).astype(np.int8))
    return out


def _check_bins(idx: CellIndex, x, y, order):
    bdx, bdy = idx.bin_size
    for b in range(idx.nbx * idx.nby):
        sel = order[idx.cell_start[b]:idx.cell_start[b + 1]]
        bx, by = b % idx.nbx, b // idx.nbx
        assert ((x[sel] >= GRID.x0 + bx * bdx - 1e-12) & (x[sel] <= GRID.x0 + (bx + 1) * bdx + 1e-12)).all()
        assert ((y[sel] >= GRID.y0 + by * bdy - 1e-12) & (y[sel] <= GRID.y0 + (by + 1) * bdy + 1e-12)).all()


@pytest.mark.parametrize("refine", [1, 2, 3])
def test_sort_conserves_markers_ids_and_fields(refine):
    m = _shuffled_markers()
    n = len(m)
    ids_before = m.ids.copy()
    x_before = m.x.copy()
    order = m.sort(GRID, refine=refine)
    assert len(m) == n
    np.testing.assert_array_equal(np.sort(m.ids), np.sort(ids_before))
    np.testing.assert_array_equal(m.ids, ids_before[order])
    np.testing.assert_array_equal(m.x, x_before[order])
    np.testing.assert_array_equal(m["tag"], 3.0 * m.ids)  # fields travel with their marker
    np.testing.assert_array_equal(m["phase"], (m.ids % 5).astype(np.int8))
    assert m["phase"].dtype == np.int8
    idx = m.index
    assert idx.is_sorted and m.is_sorted and idx.refine == refine
    assert idx.cell_start[0] == 0 and idx.cell_start[-1] == n
    assert (np.diff(idx.cell_start) >= 0).all()
    assert (np.diff(idx.cell) >= 0).all()
    assert idx.is_current(m)
    _check_bins(idx, m.x, m.y, np.arange(n))
    # sorting sorted markers changes nothing
    again = m.sort(GRID, refine=refine)
    np.testing.assert_array_equal(again, np.arange(n))


def test_cell_index_without_reordering():
    m = _shuffled_markers(1)
    x_before = m.x.copy()
    idx = m.cell_index(GRID)
    np.testing.assert_array_equal(m.x, x_before)  # nothing moved
    assert not idx.is_sorted
    order = idx.order
    np.testing.assert_array_equal(np.sort(order), np.arange(len(m)))
    _check_bins(idx, m.x, m.y, order)
    # counting sort is stable: within an index cell, storage order is kept
    for b in range(idx.nbx * idx.nby):
        sel = order[idx.cell_start[b]:idx.cell_start[b + 1]]
        assert (np.diff(sel) > 0).all()
    assert idx.counts().sum() == len(m) == idx.grid_cell_counts().sum()
    assert idx.counts().shape == (2 * (GRID.ny - 1), 2 * (GRID.nx - 1))


def test_index_is_dropped_or_detected_when_markers_move():
    m = _shuffled_markers(2)
    m.sort(GRID)
    assert m.index is not None
    m.x = m.x + 0.0  # assignment drops the index
    assert m.index is None
    m.sort(GRID)
    idx = m.index
    m.x[:] = m.x[::-1]  # in-place edit: not seen ...
    assert m.index is idx and not idx.is_current(m)  # ... but detectable
    m.moved()
    assert m.index is None
    assert m.index_for(GRID).is_current(m)


def test_markers_outside_the_domain_are_clipped_into_boundary_cells():
    m = Markers(np.array([-5.0, 10.0, 0.5]), np.array([-1.0, 0.3, 99.0]))
    idx = build_cell_index(m.x, m.y, GRID, refine=2)
    assert idx.cell[0] == 0  # bottom-left
    assert idx.cell[1] == int(0.3 / (GRID.dy / 2)) * idx.nbx + idx.nbx - 1  # right column, its own row
    assert idx.cell[2] // idx.nbx == idx.nby - 1  # top row


def test_non_finite_positions_are_rejected():
    m = Markers(np.array([0.0, np.nan, 1.0]), np.array([0.1, 0.2, 0.3]))
    with pytest.raises(MarkerError, match="first is marker 1"):
        m.sort(GRID)


# ----------------------------------------------------------------------------
# storage
# ----------------------------------------------------------------------------
def test_fields_and_population_changes():
    m = Markers.seed(GRID, 4, "jittered", seed=5)
    n = len(m)
    T = m.add_field("T", fill=273.0)
    assert T.dtype == np.float64 and (m["T"] == 273.0).all() and "T" in m
    src = np.arange(n, dtype=np.int32)
    m.add_field("phase", values=src)
    src[0] = 99
    assert m["phase"][0] == 0  # values are copied
    m.add_field("grain", dtype=np.float32, values=np.arange(n))
    assert m["grain"].dtype == np.float32
    m.remove_field("grain")
    m["eta"] = np.full(n, 1e21)
    assert m.field_names == ["T", "phase", "eta"]
    with pytest.raises(MarkerError, match="reserved"):
        m.add_field("x")
    with pytest.raises(MarkerError, match="one value per marker"):
        m.add_field("rho", values=np.ones(n + 1))
    with pytest.raises(KeyError, match="fields: T, phase, eta"):
        m["rho"]
    keep = m.x < 1.0
    kept_ids = m.ids[keep]
    m.keep(keep)
    np.testing.assert_array_equal(m.ids, kept_ids)
    assert len(m["T"]) == len(m) == keep.sum()
    new = m.append([0.5, 0.6], [0.1, 0.2], {"T": [300.0, 301.0], "phase": [1, 2], "eta": [1e20, 1e20]})
    np.testing.assert_array_equal(new, [n, n + 1])
    assert m.next_id == n + 2
    assert m["phase"].dtype == np.int32 and list(m["phase"][-2:]) == [1, 2]
    with pytest.raises(MarkerError, match="missing"):
        m.append([0.5], [0.5], {"T": [1.0]})
    m.remove_field("eta")
    assert "eta" not in m
    assert m.nbytes > 0 and "Markers(n=" in repr(m)


@pytest.mark.slow
def test_sixteen_million_markers_fit_and_sort():
    """16M markers with four fields (the paper's largest runs): memory and an O(N) sort."""
    grid = Grid(201, 201)
    t0 = time.perf_counter()
    m = Markers.seed(grid, 400, "random", seed=1)
    assert len(m) == 16_000_000
    for name in ("T", "eta", "rho"):
        m.add_field(name, fill=1.0)
    m.add_field("phase", dtype=np.int8)
    m.sort(grid)
    assert m.index.is_current(m)
    # 8 + 8 (x, y) + 8 (id) + 3 * 8 + 1 (fields) + 4 (cell) bytes per marker
    assert m.nbytes < 54 * len(m) + 10_000_000
    from fdmm import interpolators

    for name in ("mic", "sph-cubic"):
        scheme = interpolators.create(name)
        eta = scheme.to_grid(m, "eta", grid, "nodes", "harmonic")
        np.testing.assert_allclose(eta, 1.0, rtol=1e-12)
        back = scheme.to_markers(eta, grid, "nodes", m, out=m["T"])
        np.testing.assert_allclose(back, 1.0, rtol=1e-12)
    assert time.perf_counter() - t0 < 120
