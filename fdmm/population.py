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

Randomness comes from the ``numpy.random.Generator`` passed in, so a run with a
saved generator state (a checkpoint) repeats exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from fdmm.grid import Grid
from fdmm.kernels import parallel_njit
from fdmm.markers import Markers

#: Rules for markers that leave the domain.
OUTSIDE_RULES: tuple[str, ...] = ("remove", "clamp")


@dataclass
class PopulationReport:
    """What one population-control pass did."""

    added: int = 0
    removed_outside: int = 0
    removed_crowded: int = 0
    clamped: int = 0
    min_count: int = 0
    max_count: int = 0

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


def control_population(markers: Markers, grid: Grid, min_per_cell: int, max_per_cell: int,
                       rng: np.random.Generator, outside: str = "remove") -> PopulationReport:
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
        if x.size == 0:
            raise ValueError("no markers left to copy properties from")
        target = np.repeat(np.arange(ncx * ncy), need)
        tix, tiy = target % ncx, target // ncx
        xq = grid.x0 + (tix + rng.random(total)) * grid.dx
        yq = grid.y0 + (tiy + rng.random(total)) * grid.dy
        order = np.argsort(cells, kind="stable")
        cell_start = np.zeros(ncx * ncy + 1, dtype=np.int64)
        np.cumsum(counts, out=cell_start[1:])
        src = np.empty(total, dtype=np.int64)
        _nearest_source(xq, yq, tix.astype(np.int64), tiy.astype(np.int64), x, y, order, cell_start, ncx, ncy, src)
        markers.append(xq, yq, {name: arr[src] for name, arr in markers.fields.items()})
        rep.added = total
        counts = counts + need
    rep.min_count = int(counts.min()) if counts.size else 0
    rep.max_count = int(counts.max()) if counts.size else 0
    return rep
