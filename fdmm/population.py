"""Marker population control: keep every cell populated through long, strongly shearing runs.

Rule (applied after advection, every step):

* Markers outside the domain are removed (``outside = "remove"``) or moved back onto
  the nearest boundary point (``outside = "clamp"``).
* A cell with fewer than ``min_per_cell`` markers receives new ones at uniformly random
  positions inside it; each new marker copies every field (phase, temperature, ...)
  from the nearest existing marker, searched in the same cell first and then in
  rings of neighbouring cells.
* A cell with more than ``max_per_cell`` markers loses randomly chosen markers down
  to ``max_per_cell``.
* Given the run's interpolator, every support it interpolates over is checked last, for
  every location (nodes, centres, vx and vy points): a point whose support holds fewer
  than the scheme's ``min_support_markers`` (1; 3 for ``mls``) receives the missing
  markers at random positions in the inner half of its support (each copying the
  nearest marker's fields), so :meth:`~interpolators.base.Interpolator.to_grid` never
  meets an empty support. Cell counts alone do not ensure it: the support of a point
  next to a wall can cover only part of its cell (:mod:`fdmm.population_support`). A
  scheme that does not describe its support (``support()`` is None) is checked with
  its own weights instead and gets one marker on each empty point (the fallback).
  These markers are counted in ``added`` and, apart, in ``added_support`` and
  ``support_fallback``; they may take a cell a few markers past ``max_per_cell``.

Randomness comes from the ``numpy.random.Generator`` passed in, so a run with a
saved generator state (a checkpoint) repeats exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from fdmm import population_support as supports
from fdmm.grid import Grid
from fdmm.kernels import parallel_njit
from fdmm.markers import Markers

#: Rules for markers that leave the domain.
OUTSIDE_RULES: tuple[str, ...] = ("remove", "clamp")


@dataclass
class PopulationReport:
    """What one population-control pass did.

    Attributes
    ----------
    added : int
        Markers added, for cells and for supports.
    removed_outside, removed_crowded, clamped : int
        Markers removed outside the domain or from over-full cells, clamped to a wall.
    min_count, max_count : int
        Fewest and most markers in a cell after the pass.
    added_support : int
        Of ``added``: markers added where a support of the interpolator held fewer than
        its ``min_support_markers`` after the cells were filled.
    support_fallback : int
        Of ``added_support``: markers put on the empty points of a scheme that does not
        describe its support (found from its weights).
    """

    added: int = 0
    removed_outside: int = 0
    removed_crowded: int = 0
    clamped: int = 0
    min_count: int = 0
    max_count: int = 0
    added_support: int = 0
    support_fallback: int = 0

    @property
    def removed(self) -> int:
        """All markers removed (outside the domain plus over-full cells)."""
        return self.removed_outside + self.removed_crowded


@parallel_njit()
def _nearest_source(xq, yq, cq_ix, cq_iy, x, y, order, cell_start, ncx, ncy, out):
    """For each query point, the index of the nearest marker, searching rings of cells outward.

    Markers of cell ``c`` are ``order[cell_start[c]:cell_start[c + 1]]``. A ring ``r``
    search stops once a marker was found and the ring's inner distance exceeds the best.
    """
    maxring = max(ncx, ncy)
    for q in nb.prange(xq.size):
        best = -1
        bestd = np.inf
        cx, cy = cq_ix[q], cq_iy[q]
        for r in range(maxring + 1):
            for jy in range(cy - r, cy + r + 1):
                if jy < 0 or jy >= ncy:
                    continue
                for jx in range(cx - r, cx + r + 1):
                    if jx < 0 or jx >= ncx:
                        continue
                    if max(abs(jx - cx), abs(jy - cy)) != r:
                        continue  # only the ring's own cells
                    c = jy * ncx + jx
                    for k in range(cell_start[c], cell_start[c + 1]):
                        m = order[k]
                        d = (x[m] - xq[q]) ** 2 + (y[m] - yq[q]) ** 2
                        if d < bestd or (d == bestd and m < best):
                            bestd = d
                            best = m
            if best >= 0:
                break
        out[q] = best


def _cell_ids(grid: Grid, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    ix, iy = grid.cell_of(x, y)
    return iy * (grid.nx - 1) + ix


def _append_copies(markers: Markers, grid: Grid, xq: np.ndarray, yq: np.ndarray,
                   cells: np.ndarray | None = None, counts: np.ndarray | None = None,
                   query_cells: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Append markers at ``xq, yq``, each copying every field of the nearest existing marker.

    ``cells`` and ``counts`` (the markers' grid cells and the markers per cell) and
    ``query_cells`` (the cells ``(ix, iy)`` the search starts from, default those holding
    ``xq, yq``) are computed when not given.
    """
    x, y = markers.x, markers.y
    if x.size == 0:
        raise ValueError("no markers left to copy properties from")
    ncx, ncy = grid.nx - 1, grid.ny - 1
    if cells is None or counts is None:
        cells = _cell_ids(grid, x, y)
        counts = np.bincount(cells, minlength=ncx * ncy)
    order = np.argsort(cells, kind="stable")
    cell_start = np.zeros(ncx * ncy + 1, dtype=np.int64)
    np.cumsum(counts, out=cell_start[1:])
    qix, qiy = grid.cell_of(xq, yq) if query_cells is None else query_cells
    src = np.empty(xq.size, dtype=np.int64)
    _nearest_source(xq, yq, qix, qiy, x, y, order, cell_start, ncx, ncy, src)
    markers.append(xq, yq, {name: arr[src] for name, arr in markers.fields.items()})


def _fill_supports(markers: Markers, grid: Grid, interpolator, rng: np.random.Generator,
                   rep: PopulationReport, counts: np.ndarray) -> np.ndarray:
    """Add markers where a support of ``interpolator`` holds fewer than it needs (module docstring).

    Locations are done one after the other, each seeing the markers added for the ones
    before; adding markers never empties a support, so all hold enough at the end.
    Returns ``counts`` (markers per cell) with the added markers.
    """
    cap = int(getattr(interpolator, "min_support_markers", 1))
    if cap < 1:
        raise ValueError(f"interpolator {interpolator.name!r}: min_support_markers must be >= 1, got {cap}")
    bins = None
    for loc in supports.SUPPORT_LOCATIONS:
        shape = interpolator.support(grid, loc)
        if shape is None:
            empty = supports.empty_by_weights(interpolator, markers.x, markers.y, grid, loc)
            if empty.any():
                xp, yp = grid.axes(loc)
                jj, ii = np.nonzero(empty)
                _append_copies(markers, grid, xp[ii].astype(np.float64), yp[jj].astype(np.float64))
                rep.support_fallback += int(ii.size)
                rep.added_support += int(ii.size)
                bins = None
            continue
        shape = supports.check_support(shape, grid, loc, interpolator.name)
        if counts.size and counts.min() >= cap and supports.holds_a_cell(shape, grid, loc):
            continue  # every support spans a cell, every cell holds cap markers
        if bins is None:  # rebuilt after markers were added
            bins = supports.marker_bins(markers.x, markers.y, grid)
        need = cap - supports.support_counts(markers.x, markers.y, bins, loc, shape, cap)
        total = int(need.sum())
        if total:
            xq, yq = supports.sample_in_supports(grid, loc, shape, need, rng)
            _append_copies(markers, grid, xq, yq)
            rep.added_support += total
            bins = None
    rep.added += rep.added_support
    if not rep.added_support:
        return counts
    n = len(markers)  # the new markers are the last ones
    new = _cell_ids(grid, markers.x[n - rep.added_support:], markers.y[n - rep.added_support:])
    return counts + np.bincount(new, minlength=counts.size)


def control_population(markers: Markers, grid: Grid, min_per_cell: int, max_per_cell: int,
                       rng: np.random.Generator, outside: str = "remove",
                       interpolator=None) -> PopulationReport:
    """Apply the population rules (module docstring) to ``markers`` in place.

    Parameters
    ----------
    markers : Markers
    grid : Grid
    min_per_cell, max_per_cell : int
        Bounds on the number of markers per grid cell (``1 <= min <= max``).
    rng : numpy.random.Generator
        Source of the new markers' positions and of the choice of removed markers.
    outside : {"remove", "clamp"}
        Rule for markers outside the domain.
    interpolator : interpolators.base.Interpolator, optional
        The run's marker -> grid scheme: given, every point's support is filled to the
        scheme's ``min_support_markers`` after the cells are (module docstring); without
        it only cell counts are controlled.

    Returns
    -------
    PopulationReport
    """
    if outside not in OUTSIDE_RULES:
        raise ValueError(f"unknown rule for markers outside the domain {outside!r}; "
                         f"allowed: {', '.join(OUTSIDE_RULES)}")
    if not (1 <= int(min_per_cell) <= int(max_per_cell)):
        raise ValueError(f"need 1 <= min_per_cell <= max_per_cell, got {min_per_cell} and {max_per_cell}")
    rep = PopulationReport()
    x, y = markers.x, markers.y
    inside = grid.contains(x, y)
    if not inside.all():
        if outside == "remove":
            rep.removed_outside = int((~inside).sum())
            markers.keep(inside)
        else:
            rep.clamped = int((~inside).sum())
            markers.x = np.clip(x, grid.x0, grid.x1)
            markers.y = np.clip(y, grid.y0, grid.y1)
        x, y = markers.x, markers.y

    ncx, ncy = grid.nx - 1, grid.ny - 1
    cells = _cell_ids(grid, x, y)
    counts = np.bincount(cells, minlength=ncx * ncy)

    # Over-full cells: drop random markers down to max_per_cell.
    crowded = counts > max_per_cell
    if crowded.any():
        cand = np.flatnonzero(crowded[cells])
        key = rng.random(cand.size)
        o = np.lexsort((key, cells[cand]))
        cand, cc = cand[o], cells[cand][o]
        start = np.searchsorted(cc, cc, side="left")
        rank = np.arange(cc.size) - start
        drop = cand[rank >= max_per_cell]
        keep = np.ones(x.size, dtype=bool)
        keep[drop] = False
        rep.removed_crowded = int(drop.size)
        markers.keep(keep)
        x, y = markers.x, markers.y
        cells = cells[keep]
        counts = np.bincount(cells, minlength=ncx * ncy)

    # Under-populated cells: new markers copy the nearest existing marker's fields.
    need = np.maximum(min_per_cell - counts, 0)
    total = int(need.sum())
    if total:
        target = np.repeat(np.arange(ncx * ncy), need)
        tix, tiy = target % ncx, target // ncx
        xq = grid.x0 + (tix + rng.random(total)) * grid.dx
        yq = grid.y0 + (tiy + rng.random(total)) * grid.dy
        _append_copies(markers, grid, xq, yq, cells, counts, (tix.astype(np.int64), tiy.astype(np.int64)))
        rep.added = total
        counts = counts + need
    if interpolator is not None:
        counts = _fill_supports(markers, grid, interpolator, rng, rep, counts)
    rep.min_count = int(counts.min()) if counts.size else 0
    rep.max_count = int(counts.max()) if counts.size else 0
    return rep
