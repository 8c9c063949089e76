"""``mic``: marker-in-cell interpolation with bilinear weights (Gerya 2010, ch. 8).

To the grid, each point ``p`` of a location averages the markers of its stencil
with the bilinear ("tent") weight

    w_i = (1 - |x_i - x_p| / dx) (1 - |y_i - y_p| / dy),

normalised by ``sum w_i``. Stencils (``stencil`` parameter):

* ``"4-cell"`` (default): the markers of the four cells of the location's own lattice
  around the point, i.e. ``|x_i - x_p| < dx`` and ``|y_i - y_p| < dy``;
* ``"1-cell"`` (Duretz et al. 2011): only the markers within ``+-dx/2, +-dy/2`` of the
  point, with the same weights; sharper, but each point sees about ``K`` markers only.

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


class MIC(Interpolator):
    """Marker-in-cell with bilinear weights (``mic``).

    See the module docstring for the formulas. Diagnostics: the common keys only.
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
        _to_grid(xs, ys, vs, index.cell_start, index.nbx, index.nby, index.refine, xp, yp, offx, offy,
                 rb, rb, 1.0 / grid.dx, 1.0 / grid.dy, self._half_width, self.params.boundary == "symmetric",
                 grid.x0, grid.x1, grid.y0, grid.y1, out, wsum)

    def _interpolate(self, field, grid, location, x, y, out) -> None:
        xp, yp = grid.axes(location)
        _to_markers(field, xp[0], yp[0], 1.0 / grid.dx, 1.0 / grid.dy, x, y, out)


register(MIC)
