"""``mic``: marker-in-cell interpolation with bilinear weights (Gerya 2010, ch. 8).

To the grid, each point ``p`` of a location averages the markers of its stencil
with the bilinear ("tent") weight

    w_i = (1 - |x_i - x_p| / dx) (1 - |y_i - y_p| / dy),

normalised by ``sum w_i``. Stencils (``stencil`` parameter):

* ``"4-cell"`` (default): the markers of the four cells of the location's own lattice
  around the point, i.e. ``|x_i - x_p| < dx`` and ``|y_i - y_p| < dy``;
* ``"1-cell"`` (Duretz et al. 2011): only the markers within ``+-dx/2, +-dy/2`` of the
  point, with the same weights; sharper, but each point sees about ``K`` markers only.

Weighting (``weighting`` parameter): ``"marker"`` (default) normalises by the markers'
summed weight, as above. ``"quadrant"`` splits the stencil into its four quadrants about
the point; each quadrant's markers give a bilinear-weighted mean ``m_q``, and the point gets
``sum_q W_q m_q / sum_q W_q`` with ``W_q`` the integral of the tent over the quadrant's part
of the domain (equal for the four quadrants of an interior point). The weight of a region
is then its area, not its marker count: a node on a grid-aligned viscosity jump gets the
harmonic mean of the two sides with equal shares, as the grid-defined control-volume mean
does (random markers give the two sides unequal shares with ``"marker"``). A single empty
quadrant of an interior point gets the bilinear extrapolation ``m_a + m_b - m_d`` of the
others (``a``, ``b`` its edge neighbours, ``d`` the diagonal one; clipped to their range),
which keeps each side of a grid-aligned jump on its own side; otherwise empty quadrants are
left out and the others renormalised.

To the markers: bilinear interpolation from the four points of the location that
surround the marker. In the half cells between the outermost points and the
domain boundary (e.g. below the first ``vx`` row) the nearest four points are used
with weights outside ``[0, 1]`` (linear extrapolation), so bilinear fields are
reproduced exactly everywhere.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, Literal

import numpy as np
from numba import njit, prange

from fdmm.interpolators import register
from fdmm.interpolators._kernels import FASTMATH, block_range
from fdmm.interpolators.base import Interpolator, Support, lattice
from fdmm.interpolators.parameters import InterpolatorParameters
from fdmm.kernels import parallel_njit


@njit(inline="always")
def _half_width(p, lo, hi, inv_d, hw, symmetric):
    """Stencil half-width (in cells) along one axis at coordinate ``p`` of a domain ``[lo, hi]``.

    With ``symmetric``, a point closer to a wall than ``hw`` cells (but not on it) gets the
    half-width of its distance to the wall, so its stencil stays inside the domain and
    symmetric about the point; points on a wall keep ``hw`` (one-sided by necessity).
    """
    d = min(p - lo, hi - p) * inv_d
    if symmetric and d > 1e-9 and d < hw:
        return d
    return hw


@parallel_njit(fastmath=FASTMATH)
def _to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, rbx, rby, inv_dx, inv_dy, hw,
             symmetric, x0, x1, y0, y1, out, wsum):
    """Bilinear-weighted averages at every point over the markers within ``hw`` cells (closed interval).

    The index-cell block ``+-rbx, +-rby`` must cover the stencil; the explicit distance test makes a
    marker exactly on the stencil's edge count for the points on both sides of it (a binning
    decision would give it to one side only, a bias for lattices with markers on half-cell lines).
    With ``symmetric``, the half-width shrinks next to a wall (:func:`_half_width`).
    """
    npx = xp.size
    for j in prange(yp.size):
        py = yp[j]
        hwy = _half_width(py, y0, y1, inv_dy, hw, symmetric)
        by0, by1 = block_range(offy + refine * j, rby, nby)
        for i in range(npx):
            px = xp[i]
            hwx = _half_width(px, x0, x1, inv_dx, hw, symmetric)
            bx0, bx1 = block_range(offx + refine * i, rbx, nbx)
            sw = 0.0
            swv = 0.0
            for by in range(by0, by1 + 1):
                row = by * nbx
                for k in range(cell_start[row + bx0], cell_start[row + bx1 + 1]):
                    ax = abs(xs[k] - px) * inv_dx
                    ay = abs(ys[k] - py) * inv_dy
                    if ax > hwx + 1e-12 or ay > hwy + 1e-12:
                        continue
                    w = max(0.0, 1.0 - ax) * max(0.0, 1.0 - ay)
                    sw += w
                    swv += w * vs[k]
            wsum[j, i] = sw
            out[j, i] = swv / sw if sw > 0.0 else 0.0


@njit(inline="always")
def _tent_share(px, lo, hi, inv_d, hw, sign):
    """Integral of the tent ``1 - t`` over the in-domain part of one side of a stencil (``t`` in cells).

    ``sign`` +1 is the side towards ``hi``, -1 towards ``lo``; the side spans ``0 <= t <= hw``
    from the point ``px``, cut by the wall.
    """
    if sign > 0:
        t0 = max(0.0, (lo - px) * inv_d)
        t1 = min(hw, (hi - px) * inv_d)
    else:
        t0 = max(0.0, (px - hi) * inv_d)
        t1 = min(hw, (px - lo) * inv_d)
    if t1 <= t0:
        return 0.0
    return (t1 - 0.5 * t1 * t1) - (t0 - 0.5 * t0 * t0)


@njit(inline="always")
def _extrapolate(a, b, d):
    """An empty quadrant's mean from its two edge neighbours ``a``, ``b`` and the diagonal one ``d``.

    Bilinear extrapolation ``a + b - d`` (exact for a bilinear field; across a grid-aligned jump
    through the point it returns the value of the empty quadrant's side), clipped to the range of
    the three so that it never leaves the bounds of the markers' values.
    """
    return min(max(a + b - d, min(a, b, d)), max(a, b, d))


@njit(inline="always")
def _combine_quadrants(s00, s01, s10, s11, v00, v01, v10, v11, q00, q01, q10, q11):
    """Quadrant means ``v / s`` combined with the quadrants' weights ``q`` (0 outside the domain).

    One empty quadrant of an interior point is filled by :func:`_extrapolate`; otherwise empty
    quadrants are left out. Returns ``(sum q, sum q m, empty quadrants)``.
    """
    k00, k01, k10, k11 = s00 > 0.0, s01 > 0.0, s10 > 0.0, s11 > 0.0
    m00 = v00 / s00 if k00 else 0.0
    m01 = v01 / s01 if k01 else 0.0
    m10 = v10 / s10 if k10 else 0.0
    m11 = v11 / s11 if k11 else 0.0
    ne = int(q00 > 0.0 and not k00) + int(q01 > 0.0 and not k01) + int(q10 > 0.0 and not k10) \
        + int(q11 > 0.0 and not k11)
    if ne == 1 and q00 > 0.0 and q01 > 0.0 and q10 > 0.0 and q11 > 0.0:
        if not k00:
            m00, k00 = _extrapolate(m01, m10, m11), True
        elif not k01:
            m01, k01 = _extrapolate(m00, m11, m10), True
        elif not k10:
            m10, k10 = _extrapolate(m00, m11, m01), True
        else:
            m11, k11 = _extrapolate(m01, m10, m00), True
    w00, w01, w10, w11 = q00 * k00, q01 * k01, q10 * k10, q11 * k11
    return w00 + w01 + w10 + w11, w00 * m00 + w01 * m01 + w10 * m10 + w11 * m11, ne


@parallel_njit(fastmath=FASTMATH)
def _to_grid_quadrants(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, rbx, rby, inv_dx, inv_dy,
                       hw, symmetric, x0, x1, y0, y1, out, wsum, nempty):
    """As :func:`_to_grid`, but each quadrant of the stencil gets its own share of the tent weight.

    The markers of each quadrant (by the sign of their offsets from the point; a marker on a
    quadrant border is split equally between the quadrants it touches) give a bilinear-weighted
    mean; the quadrant means are combined with the tent's integral over each quadrant's part of
    the domain (:func:`_tent_share`), not with the markers' summed weights
    (:func:`_combine_quadrants`). Empty quadrants are counted per row in ``nempty``.
    """
    npx = xp.size
    for j in prange(yp.size):
        py = yp[j]
        hwy = _half_width(py, y0, y1, inv_dy, hw, symmetric)
        wy0 = _tent_share(py, y0, y1, inv_dy, hwy, -1.0)
        wy1 = _tent_share(py, y0, y1, inv_dy, hwy, 1.0)
        by0, by1 = block_range(offy + refine * j, rby, nby)
        ne = 0
        for i in range(npx):
            px = xp[i]
            hwx = _half_width(px, x0, x1, inv_dx, hw, symmetric)
            wx0 = _tent_share(px, x0, x1, inv_dx, hwx, -1.0)
            wx1 = _tent_share(px, x0, x1, inv_dx, hwx, 1.0)
            bx0, bx1 = block_range(offx + refine * i, rbx, nbx)
            s00 = s01 = s10 = s11 = 0.0  # s<row><column>: row 0 below the point, column 0 left of it
            v00 = v01 = v10 = v11 = 0.0
            for by in range(by0, by1 + 1):
                row = by * nbx
                for k in range(cell_start[row + bx0], cell_start[row + bx1 + 1]):
                    u = (xs[k] - px) * inv_dx
                    v = (ys[k] - py) * inv_dy
                    ax = abs(u)
                    ay = abs(v)
                    if ax > hwx + 1e-12 or ay > hwy + 1e-12:
                        continue
                    w = max(0.0, 1.0 - ax) * max(0.0, 1.0 - ay)
                    fx = 1.0 if u > 0.0 else (0.0 if u < 0.0 else 0.5)
                    fy = 1.0 if v > 0.0 else (0.0 if v < 0.0 else 0.5)
                    w1 = w * fy
                    w0 = w - w1
                    s00 += w0 * (1.0 - fx)
                    s01 += w0 * fx
                    s10 += w1 * (1.0 - fx)
                    s11 += w1 * fx
                    v00 += w0 * (1.0 - fx) * vs[k]
                    v01 += w0 * fx * vs[k]
                    v10 += w1 * (1.0 - fx) * vs[k]
                    v11 += w1 * fx * vs[k]
            sw, swv, n = _combine_quadrants(s00, s01, s10, s11, v00, v01, v10, v11,
                                            wy0 * wx0, wy0 * wx1, wy1 * wx0, wy1 * wx1)
            ne += n
            if sw == 0.0 and s00 + s01 + s10 + s11 > 0.0:  # markers only in zero-area quadrants
                sw = s00 + s01 + s10 + s11
                swv = v00 + v01 + v10 + v11
            wsum[j, i] = sw
            out[j, i] = swv / sw if sw > 0.0 else 0.0
        nempty[j] = ne


@parallel_njit(fastmath=FASTMATH)
def _to_markers(field, x0, y0, inv_dx, inv_dy, xm, ym, out):
    """Bilinear interpolation of ``field`` (points ``x0 + i dx, y0 + j dy``) at the markers."""
    npy, npx = field.shape
    for m in prange(xm.size):
        tx = (xm[m] - x0) * inv_dx
        ty = (ym[m] - y0) * inv_dy
        i = int(math.floor(tx))
        j = int(math.floor(ty))
        i = min(max(i, 0), npx - 2)
        j = min(max(j, 0), npy - 2)
        fx = tx - i
        fy = ty - j
        out[m] = ((1.0 - fy) * ((1.0 - fx) * field[j, i] + fx * field[j, i + 1])
                  + fy * ((1.0 - fx) * field[j + 1, i] + fx * field[j + 1, i + 1]))


@dataclasses.dataclass(frozen=True)
class MICParameters(InterpolatorParameters):
    """Parameters of ``mic``.

    Attributes
    ----------
    stencil : {"4-cell", "1-cell"}
        Markers used for a grid point: the 4 cells around it (default) or only those
        within half a cell (Duretz et al. 2011).
    boundary : {"symmetric", "truncated"}
        Points closer to a wall than the stencil's half-width (the first row of cell
        centres, vx or vy points): ``"symmetric"`` (default) shrinks the stencil along that
        axis to the distance to the wall, so it stays symmetric about the point;
        ``"truncated"`` cuts it at the wall (the textbook 4-cell scheme), which weights
        the markers on the interior side more: for a linear field the mean is then
        off by ``0.098 dy |dT/dy|`` at the first row of centres, a 20 % error in a
        boundary heat flux ``(T_c - T_wall) / (dy / 2)`` (docs/interpolators.md).
    weighting : {"marker", "quadrant"}
        How the markers of a stencil share the weight: ``"marker"`` (default) each its
        bilinear weight, normalised by their sum; ``"quadrant"`` (the markers' volumes
        respected): the four quadrants of the stencil (left/right, below/above the point)
        each get the tent's integral over their part of the domain, shared among their
        markers by bilinear weight. Across a grid-aligned viscosity jump through the point,
        both sides then count equally, as in a control-volume mean, whatever the number of
        random markers on each side (docs/marker-verification.md, SolCx).
    """

    stencil: Literal["4-cell", "1-cell"] = dataclasses.field(
        default="4-cell",
        metadata={"doc": "'4-cell': markers within one cell of the point (Gerya 2010); "
                         "'1-cell': within half a cell (Duretz et al. 2011)"})
    boundary: Literal["symmetric", "truncated"] = dataclasses.field(
        default="symmetric",
        metadata={"doc": "next to a wall: 'symmetric' shrinks the stencil to the distance to the wall "
                         "(unbiased for linear fields); 'truncated' cuts it at the wall (one-sided: "
                         "the mean of a linear field is off by 0.098 dy |grad| at the first centres)"})
    weighting: Literal["marker", "quadrant"] = dataclasses.field(
        default="marker",
        metadata={"doc": "'marker': every marker its bilinear weight (the classical scheme); 'quadrant': "
                         "each quadrant of the stencil its share of the tent's integral, spread over its "
                         "markers (equal shares on both sides of a grid-aligned jump whatever the "
                         "markers' counts)"})


class MIC(Interpolator):
    """Marker-in-cell with bilinear weights (``mic``).

    See the module docstring for the formulas. Diagnostics: the common keys and, with
    ``weighting = "quadrant"``, ``"empty_quadrants"`` (quadrants of the last :meth:`to_grid`
    call inside the domain that held no marker and were left out).
    """

    name: ClassVar[str] = "mic"
    description: ClassVar[str] = "marker-in-cell, bilinear weights over the 4 (or 1) cells around each point"
    Parameters: ClassVar[type[InterpolatorParameters]] = MICParameters
    to_markers_exact: ClassVar[str] = "bilinear"
    order_to_grid: ClassVar[float] = 2.0
    order_to_markers: ClassVar[float] = 2.0

    def _setup(self) -> None:
        # stencil half-width in grid cells, fixed at construction
        self._half_width = 1.0 if self.params.stencil == "4-cell" else 0.5

    def support(self, grid, location) -> Support:
        """The stencil boxes: half-widths ``hw dx``, ``hw dy`` (``hw`` 1 or 1/2), shrunk next to the walls.

        The 4-cell stencil's edge has zero weight (an open box); the 1-cell stencil's edge
        counts, so its open box is a slight under-estimate.
        """
        xp, yp = grid.axes(self._check_location(location))
        symmetric = self.params.boundary == "symmetric"
        hw = self._half_width

        def axis(p, lo, hi, d):
            t = np.minimum(p - lo, hi - p) / d
            return np.where(symmetric & (t > 1e-9) & (t < hw), t, hw) * d

        return Support("box", axis(xp, grid.x0, grid.x1, grid.dx), axis(yp, grid.y0, grid.y1, grid.dy))

    def _gather(self, xs, ys, vs, index, grid, location, averaging, out, wsum) -> None:
        xp, yp, offx, offy = lattice(grid, location, index.refine)
        # Half-width of the index-cell block (the same along x and y). The 4-cell stencil's edge
        # carries zero weight, so its block is exactly the stencil. The 1-cell stencil's edge carries
        # weight 1/2 and is a closed interval: a marker exactly on the edge beyond the point may be
        # binned in the next index cell, so that block is one index cell wider.
        rb = index.refine if self.params.stencil == "4-cell" else 0.5 * index.refine + 1
        args = (xs, ys, vs, index.cell_start, index.nbx, index.nby, index.refine, xp, yp, offx, offy,
                rb, rb, 1.0 / grid.dx, 1.0 / grid.dy, self._half_width, self.params.boundary == "symmetric",
                grid.x0, grid.x1, grid.y0, grid.y1, out, wsum)
        if self.params.weighting == "quadrant":
            nempty = np.zeros(yp.size, dtype=np.int64)
            _to_grid_quadrants(*args, nempty)
            self.diagnostics["empty_quadrants"] = int(nempty.sum())
        else:
            _to_grid(*args)

    def _interpolate(self, field, grid, location, x, y, out) -> None:
        xp, yp = grid.axes(location)
        _to_markers(field, xp[0], yp[0], 1.0 / grid.dx, 1.0 / grid.dy, x, y, out)


register(MIC)
