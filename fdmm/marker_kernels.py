"""Numba kernels of the marker storage and its cell index (:mod:`fdmm.markers`).

Pure functions on arrays, writing into arrays the caller provides: binning markers into
index cells, the parallel counting sort, its O(N) check, the parallel permutation, and the
placement of seeded markers in their cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from fdmm.kernels import parallel_njit


@parallel_njit()
def bin_markers(x, y, x0, y0, inv_bdx, inv_bdy, nbx, nby, cell):
    """Index cell ``by * nbx + bx`` of every marker into ``cell``; returns the non-finite count.

    Markers outside the domain are clipped into the boundary index cells (their
    weights are decided by their true positions). Non-finite positions get cell 0.
    """
    bad = 0
    for i in prange(x.size):
        xi = x[i]
        yi = y[i]
        if not (np.isfinite(xi) and np.isfinite(yi)):
            bad += 1
            cell[i] = 0
            continue
        tx = (xi - x0) * inv_bdx
        ty = (yi - y0) * inv_bdy
        if tx < 0.0:
            bx = 0
        elif tx >= nbx:
            bx = nbx - 1
        else:
            bx = int(tx)
        if ty < 0.0:
            by = 0
        elif ty >= nby:
            by = nby - 1
        else:
            by = int(ty)
        cell[i] = by * nbx + bx
    return bad


@parallel_njit()
def counting_sort(cell, nbins, nchunks, order, cell_start):
    """Stable O(N) counting sort of markers by ``cell``.

    Writes ``order`` (sorted position -> marker) and ``cell_start`` (length
    ``nbins + 1``; the markers of index cell ``b`` are ``order[cell_start[b]:cell_start[b+1]]``).
    Each of ``nchunks`` chunks of markers is histogrammed and scattered by one
    thread into its own precomputed slots, so no atomics are needed.
    """
    n = cell.size
    chunk = (n + nchunks - 1) // nchunks
    counts = np.zeros((nchunks, nbins), np.int64)
    for c in prange(nchunks):
        lo = c * chunk
        hi = min(n, lo + chunk)
        for i in range(lo, hi):
            counts[c, cell[i]] += 1
    total = 0
    for b in range(nbins):
        cell_start[b] = total
        for c in range(nchunks):
            t = counts[c, b]
            counts[c, b] = total
            total += t
    cell_start[nbins] = total
    for c in prange(nchunks):
        lo = c * chunk
        hi = min(n, lo + chunk)
        for i in range(lo, hi):
            b = cell[i]
            order[counts[c, b]] = i
            counts[c, b] += 1


@parallel_njit()
def take(src, order, dst):
    """``dst[k] = src[order[k]]`` (a parallel gather)."""
    for k in prange(order.size):
        dst[k] = src[order[k]]


@parallel_njit()
def fill_sorted_cells(cell_start, cell):
    """Write the index cell of every sorted position (markers already in cell order)."""
    for b in prange(cell_start.size - 1):
        for k in range(cell_start[b], cell_start[b + 1]):
            cell[k] = b


@parallel_njit()
def check_index(x, y, order, identity, x0, y0, inv_bdx, inv_bdy, nbx, nby, cell_start, cell):
    """Number of sorted slots whose marker is not (or no longer) in that slot's index cell."""
    bad = 0
    for b in prange(cell_start.size - 1):
        for k in range(cell_start[b], cell_start[b + 1]):
            i = k if identity else order[k]
            tx = (x[i] - x0) * inv_bdx
            ty = (y[i] - y0) * inv_bdy
            if not (np.isfinite(tx) and np.isfinite(ty)):
                bad += 1
                continue
            bx = 0 if tx < 0.0 else (nbx - 1 if tx >= nbx else int(tx))
            by = 0 if ty < 0.0 else (nby - 1 if ty >= nby else int(ty))
            if by * nbx + bx != b or cell[i] != b:
                bad += 1
    return bad


@parallel_njit()
def seed_lattice(x, y, ncx, k, x0, y0, dx, dy):
    """Place ``k x k`` markers per cell; on entry ``x, y`` hold the offsets inside each sub-cell."""
    kk = k * k
    inv_k = 1.0 / k
    for i in prange(x.size):
        c = i // kk
        s = i - c * kk
        cx = c % ncx
        cy = c // ncx
        sx = s % k
        sy = s // k
        x[i] = x0 + (cx + (sx + x[i]) * inv_k) * dx
        y[i] = y0 + (cy + (sy + y[i]) * inv_k) * dy


@parallel_njit()
def seed_uniform(x, y, ncx, per_cell, x0, y0, dx, dy):
    """Place ``per_cell`` markers per cell; on entry ``x, y`` hold uniform offsets in [0, 1)."""
    for i in prange(x.size):
        c = i // per_cell
        cx = c % ncx
        cy = c // ncx
        x[i] = x0 + (cx + x[i]) * dx
        y[i] = y0 + (cy + y[i]) * dy
