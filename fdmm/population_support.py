"""Interpolation supports for population control: which grid points a scheme's markers leave short.

A cell that holds markers does not make every support around it hold one: the
support of a point is a region of the scheme's own shape (:class:`interpolators.base.Support`:
a disc, an ellipse ending at a nearby wall, a box), and the markers of a cell can
all lie outside it. The ``sph-*`` schemes' default ``boundary = "symmetric"`` ends
the support of a first-row cell centre at the wall, half a cell away: in a corner
cell it is the ellipse inscribed in the cell, which misses 21 % of the cell's area
(the four corners), so a refilled cell with one marker leaves it empty one time in
five. Population control (:func:`fdmm.population.control_population`) asks this
module, for every location, how many markers each point's support holds and where
to put new ones:

* :func:`support_counts` counts, for every point of a location, the markers strictly
  inside its support (up to the scheme's ``min_support_markers``);
* :func:`sample_in_supports` draws new markers in the inner half of the support
  (semi-axes halved), mirrored into the domain at a wall, so each lands inside the
  support with a weight well above zero;
* :func:`empty_by_weights` is the fallback for a scheme that does not describe its
  support (``Interpolator.support`` returns None): the points whose total weight,
  from the scheme's own kernel with unit values, is zero.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from fdmm.grid import LOCATIONS, Grid
from fdmm.interpolators.base import INDEX_REFINE, SUPPORT_KINDS, Interpolator, Support
from fdmm.kernels import parallel_njit
from fdmm.markers import CellIndex, build_cell_index

#: A marker counts for a support when its scaled offset is below this (not on the edge, where weights vanish).
INSIDE = 1.0 - 1e-9
#: New markers are drawn within this fraction of the support's semi-axes.
INNER = 0.5


@parallel_njit()
def _count_in_supports(xp, yp, rx, ry, box, x, y, order, cell_start, x0, y0, bdx, bdy, nbx, nby, cap, out):
    """Markers strictly inside the support of every point ``(xp[i], yp[j])``, counted up to ``cap``.

    Markers of index cell ``b`` (``bdx x bdy``, row-major) are ``order[cell_start[b]:cell_start[b + 1]]``;
    the index cells searched are those meeting the support's bounding box.
    """
    for j in nb.prange(yp.size):
        py = yp[j]
        sy = ry[j]
        by0 = max(int(math.floor((py - sy - y0) / bdy)), 0)
        by1 = min(int(math.floor((py + sy - y0) / bdy)), nby - 1)
        for i in range(xp.size):
            px = xp[i]
            sx = rx[i]
            bx0 = max(int(math.floor((px - sx - x0) / bdx)), 0)
            bx1 = min(int(math.floor((px + sx - x0) / bdx)), nbx - 1)
            n = 0
            for by in range(by0, by1 + 1):
                row = by * nbx
                for k in range(cell_start[row + bx0], cell_start[row + bx1 + 1]):
                    m = order[k]
                    u = abs(x[m] - px) / sx
                    v = abs(y[m] - py) / sy
                    if box:
                        inside = max(u, v) < INSIDE
                    else:
                        inside = u * u + v * v < INSIDE
                    if inside:
                        n += 1
                if n >= cap:
                    break
            out[j, i] = min(n, cap)


def holds_a_cell(support: Support, grid: Grid, location: str) -> bool:
    """Whether the support of every point of ``location`` contains a whole grid cell.

    Then a population with at least ``min_support_markers`` markers in every cell fills
    every support, and :func:`support_counts` is not needed: a box (``mic``) whose
    interval along each axis, cut by the walls, spans a cell, or an ellipse whose
    inscribed box does. ``mic``'s supports all do (a node's four cells, a centre's own
    cell, a velocity point's two); the ``sph-*`` and ``mls`` ellipses do not.

    Parameters
    ----------
    support : interpolators.base.Support
        Validated (:func:`check_support`).
    grid : Grid
    location : {"nodes", "centres", "vx", "vy"}

    Returns
    -------
    bool
    """
    shrink = 1.0 if support.kind == "box" else 1.0 / math.sqrt(2.0)
    for p, r, lo_wall, hi_wall, h in ((grid.axes(location)[0], support.rx, grid.x0, grid.x1, grid.dx),
                                      (grid.axes(location)[1], support.ry, grid.y0, grid.y1, grid.dy)):
        lo = np.maximum(p - shrink * r, lo_wall)
        hi = np.minimum(p + shrink * r, hi_wall)
        first = np.ceil((lo - lo_wall) / h - 1e-9)  # the first cell edge at or above lo
        if not (lo_wall + (first + 1.0) * h <= hi + 1e-9 * h).all():
            return False
    return True


def check_support(support: Support, grid: Grid, location: str, scheme: str) -> Support:
    """Validate a scheme's :class:`~interpolators.base.Support` for ``location``.

    Raises
    ------
    ValueError
        An unknown ``kind`` (naming the allowed ones), semi-axes of the wrong length or
        not positive and finite.
    """
    if support.kind not in SUPPORT_KINDS:
        raise ValueError(f"interpolator {scheme!r}: support kind {support.kind!r} for location {location!r} is "
                         f"not one of {', '.join(SUPPORT_KINDS)}")
    xp, yp = grid.axes(location)
    rx = np.ascontiguousarray(support.rx, dtype=np.float64)
    ry = np.ascontiguousarray(support.ry, dtype=np.float64)
    for name, r, n in (("rx", rx, xp.size), ("ry", ry, yp.size)):
        if r.shape != (n,) or not (np.isfinite(r).all() and (r > 0.0).all()):
            raise ValueError(f"interpolator {scheme!r}: support {name} for location {location!r} must hold {n} "
                             f"positive finite semi-axes, got shape {r.shape}")
    return Support(support.kind, rx, ry)


def marker_bins(x: np.ndarray, y: np.ndarray, grid: Grid) -> CellIndex:
    """The index (quarter cells, :func:`fdmm.markers.build_cell_index`) :func:`support_counts` searches."""
    return build_cell_index(x, y, grid, INDEX_REFINE)


def support_counts(x: np.ndarray, y: np.ndarray, bins: CellIndex, location: str, support: Support,
                   cap: int) -> np.ndarray:
    """Markers inside the support of every point of ``location``, counted up to ``cap``.

    Parameters
    ----------
    x, y : ndarray
        Marker positions (inside the domain).
    bins : CellIndex
        Their index, :func:`marker_bins`.
    location : {"nodes", "centres", "vx", "vy"}
    support : interpolators.base.Support
        The scheme's support at ``location`` (validated, :func:`check_support`).
    cap : int
        Counting stops here (the scheme's ``min_support_markers``).

    Returns
    -------
    ndarray of int64
        Shape ``grid.shape(location)``, indexed ``[iy, ix]``.
    """
    grid = bins.grid
    bdx, bdy = bins.bin_size
    xp, yp = grid.axes(location)
    out = np.empty(grid.shape(location), dtype=np.int64)
    _count_in_supports(np.ascontiguousarray(xp, dtype=np.float64), np.ascontiguousarray(yp, dtype=np.float64),
                       support.rx, support.ry, support.kind == "box", np.ascontiguousarray(x, dtype=np.float64),
                       np.ascontiguousarray(y, dtype=np.float64), bins.order, bins.cell_start, grid.x0, grid.y0,
                       bdx, bdy, bins.nbx, bins.nby, int(cap), out)
    return out


def _mirror(p: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Positions mirrored back into ``[lo, hi]`` at the wall they crossed (then clipped)."""
    p = np.where(p < lo, 2.0 * lo - p, p)
    p = np.where(p > hi, 2.0 * hi - p, p)
    return np.clip(p, lo, hi)


def sample_in_supports(grid: Grid, location: str, support: Support, need: np.ndarray,
                       rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random positions for ``need[j, i]`` new markers in the support of each point ``(i, j)``.

    Offsets are uniform in ``[-INNER rx, INNER rx] x [-INNER ry, INNER ry]`` (inside the box
    and, as ``2 INNER**2 < 1``, the ellipse); an offset through a wall is mirrored back
    into the domain, which brings it nearer the point along that axis, so every position
    lies inside the domain and inside the support.

    Parameters
    ----------
    grid : Grid
    location : {"nodes", "centres", "vx", "vy"}
    support : interpolators.base.Support
    need : ndarray of int
        Shape ``grid.shape(location)``: new markers per point.
    rng : numpy.random.Generator

    Returns
    -------
    xq, yq : ndarray
        ``need.sum()`` positions, point by point in row-major order.
    """
    xp, yp = grid.axes(location)
    flat = np.flatnonzero(need)
    reps = need.reshape(-1)[flat]
    jj, ii = np.divmod(np.repeat(flat, reps), xp.size)
    total = int(reps.sum())
    u = rng.uniform(-INNER, INNER, size=(2, total))
    xq = _mirror(xp[ii] + u[0] * support.rx[ii], grid.x0, grid.x1)
    yq = _mirror(yp[jj] + u[1] * support.ry[jj], grid.y0, grid.y1)
    return xq, yq


def empty_by_weights(interpolator: Interpolator, x: np.ndarray, y: np.ndarray, grid: Grid,
                     location: str) -> np.ndarray:
    """Points of ``location`` that no marker reaches, by the scheme's own weights (the fallback).

    For a scheme whose :meth:`~interpolators.base.Interpolator.support` is None: its
    ``_gather`` hook is run with unit values and a point with total weight ``<= 0`` is empty.

    Returns
    -------
    ndarray of bool
        Shape ``grid.shape(location)``.
    """
    index = marker_bins(x, y, grid)
    order = index.order
    xs = np.ascontiguousarray(x[order], dtype=np.float64)
    ys = np.ascontiguousarray(y[order], dtype=np.float64)
    shape = grid.shape(location)
    out = np.empty(shape, dtype=np.float64)
    wsum = np.empty(shape, dtype=np.float64)
    interpolator._gather(xs, ys, np.ones(xs.size), index, grid, location, "arithmetic", out, wsum)
    return ~(wsum > 0.0)


#: Locations whose supports population control checks (every one a scheme interpolates to).
SUPPORT_LOCATIONS: tuple[str, ...] = LOCATIONS
