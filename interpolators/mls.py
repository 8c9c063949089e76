"""``mls``: moving least squares with a linear basis and a Wendland C2 weight.

At each grid point ``p`` (to grid) the markers ``i`` within the support radius
``R = 2 h`` (``h = h_factor * max(dx, dy)``) give a weighted least-squares fit
``v ~ a + b . (x - x_p)`` with weights ``w_i = phi(|x_i - x_p| / R)``,
``phi(s) = (1 - s)_+^4 (4 s + 1)`` (Wendland C2, the same profile as ``sph-quintic``),
and the value at the point is ``a``. Solved in centred form: with weighted means
``m = sum w (x_i - x_p) / sum w`` and ``v_bar = sum w v / sum w`` (the Shepard value),
the 2x2 weighted covariance ``C`` of the offsets and their covariance ``g`` with ``v``
give ``b = C^{-1} g`` and ``a = v_bar - b . m``. This is the 3x3 moment-matrix solve
with the constant eliminated (``C`` is its Schur complement), and values are shifted
by a reference marker value, so constants are reproduced bit-for-bit and linear
fields to round-off.

Fallback: where ``C`` is ill-conditioned (fewer than three markers, markers nearly
collinear: ``cond_2(C) = lambda_max / lambda_min > max_condition``) the Shepard value
``v_bar`` is used (zeroth order). For harmonic averaging MLS is applied to ``1/v``
and a non-positive result falls back to ``v_bar`` too; geometric averaging applies
MLS to ``log v``. Counts per call: ``diagnostics["mls_fallback"]``,
``diagnostics["mls_positivity_fallback"]`` (to grid) and
``diagnostics["mls_fallback_markers"]`` (to markers).

To the markers: the same fit over the grid points within ``2 h_m``,
``h_m = h_factor_markers * max(dx, dy)`` (default support ``2 max(dx, dy)``: even a
marker in a domain corner then sees three non-collinear points of every location).

MLS is **not bounds-preserving**: its weights can be negative, so results may over-
or undershoot the marker values near jumps.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np
from numba import njit, prange

from interpolators import register
from interpolators._kernels import FASTMATH, block4_start, block_range, point_range
from interpolators.base import Interpolator, InterpolatorParameters, ParameterError, fixed_stencil_fits, lattice


@njit(inline="always")
def _weight(s):
    """Wendland C2 weight ``(1 - s)^4 (4 s + 1)`` of the scaled distance ``s = r / R``, ``0 <= s <= 1``."""
    t = 1.0 - s
    t2 = t * t
    return t2 * t2 * (4.0 * s + 1.0)


@njit(inline="always")
def _solve(sw, sx, sy, sxx, sxy, syy, sv, sxv, syv, v_ref, max_condition, positive_only):
    """Value of the linear fit at the origin and a status (0 MLS, 1 ill-conditioned, 2 not positive)."""
    inv = 1.0 / sw
    mx = sx * inv
    my = sy * inv
    mv = sv * inv
    shepard = v_ref + mv
    cxx = sxx * inv - mx * mx
    cxy = sxy * inv - mx * my
    cyy = syy * inv - my * my
    det = cxx * cyy - cxy * cxy
    half = 0.5 * (cxx - cyy)
    lmax = 0.5 * (cxx + cyy) + math.sqrt(half * half + cxy * cxy)
    # cond_2(C) = lmax / lmin = lmax^2 / det
    if not (det > 0.0 and lmax * lmax <= max_condition * det):
        return shepard, 1
    gx = sxv * inv - mx * mv
    gy = syv * inv - my * mv
    bx = (cyy * gx - cxy * gy) / det
    by = (cxx * gy - cxy * gx) / det
    value = shepard - (bx * mx + by * my)
    if positive_only and not value > 0.0:
        return shepard, 2
    return value, 0


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, radius, rbx, rby,
             max_condition, positive_only, out, wsum, status):
    """MLS value at every point of a location; ``status`` 0 MLS, 1/2 Shepard fallback, 3 empty."""
    inv_r = 1.0 / radius
    npx = xp.size
    for j in prange(yp.size):
        py = yp[j]
        by0, by1 = block_range(offy + refine * j, rby, nby)
        for i in range(npx):
            px = xp[i]
            bx0, bx1 = block_range(offx + refine * i, rbx, nbx)
            v_ref = 0.0
            for by in range(by0, by1 + 1):
                k0 = cell_start[by * nbx + bx0]
                if cell_start[by * nbx + bx1 + 1] > k0:
                    v_ref = vs[k0]
                    break
            sw = 0.0
            sx = 0.0
            sy = 0.0
            sxx = 0.0
            sxy = 0.0
            syy = 0.0
            sv = 0.0
            sxv = 0.0
            syv = 0.0
            for by in range(by0, by1 + 1):
                row = by * nbx
                for k in range(cell_start[row + bx0], cell_start[row + bx1 + 1]):
                    ddx = (xs[k] - px) * inv_r
                    ddy = (ys[k] - py) * inv_r
                    s2 = ddx * ddx + ddy * ddy
                    w = _weight(math.sqrt(min(s2, 1.0)))
                    w = w if s2 < 1.0 else 0.0
                    dv = vs[k] - v_ref
                    wx = w * ddx
                    wy = w * ddy
                    sw += w
                    sx += wx
                    sy += wy
                    sxx += wx * ddx
                    sxy += wx * ddy
                    syy += wy * ddy
                    sv += w * dv
                    sxv += wx * dv
                    syv += wy * dv
            wsum[j, i] = sw
            if sw > 0.0:
                value, st = _solve(sw, sx, sy, sxx, sxy, syy, sv, sxv, syv, v_ref, max_condition, positive_only)
                out[j, i] = value
                status[j, i] = st
            else:
                out[j, i] = 0.0
                status[j, i] = 3


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, max_condition, out):
    """MLS fit over the grid points within ``radius`` of each marker; returns the fallback count."""
    inv_r = 1.0 / radius
    npx = xp.size
    npy = yp.size
    x0 = xp[0]
    y0 = yp[0]
    nfallback = 0
    for m in prange(xm.size):
        x = xm[m]
        y = ym[m]
        i0, i1 = point_range(x, radius, x0, inv_dx, npx)
        j0, j1 = point_range(y, radius, y0, inv_dy, npy)
        ir = min(max(int(math.floor((x - x0) * inv_dx + 0.5)), 0), npx - 1)
        jr = min(max(int(math.floor((y - y0) * inv_dy + 0.5)), 0), npy - 1)
        v_ref = field[jr, ir]
        sw = 0.0
        sx = 0.0
        sy = 0.0
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        sv = 0.0
        sxv = 0.0
        syv = 0.0
        for j in range(j0, j1 + 1):
            ddy = (yp[j] - y) * inv_r
            for i in range(i0, i1 + 1):
                ddx = (xp[i] - x) * inv_r
                s2 = ddx * ddx + ddy * ddy
                if s2 < 1.0:
                    w = _weight(math.sqrt(s2))
                    dv = field[j, i] - v_ref
                    wx = w * ddx
                    wy = w * ddy
                    sw += w
                    sx += wx
                    sy += wy
                    sxx += wx * ddx
                    sxy += wx * ddy
                    syy += wy * ddy
                    sv += w * dv
                    sxv += wx * dv
                    syv += wy * dv
        if sw > 0.0:
            value, st = _solve(sw, sx, sy, sxx, sxy, syy, sv, sxv, syv, v_ref, max_condition, False)
            out[m] = value
            if st != 0:
                nfallback += 1
        else:
            out[m] = np.nan
    return nfallback


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, max_condition, out):
    """As :func:`_to_markers` for ``radius <= 2 min(dx, dy)`` and 4 x 4 points or more: a fixed 4 x 4 stencil.

    The block is shifted inward at the lattice's ends (:func:`interpolators._kernels.block4_start`),
    so the loop needs no per-point bounds tests; the field is read through its flat index.
    """
    inv_r = 1.0 / radius
    npy, npx = field.shape
    ff = field.reshape(field.size)
    x0 = xp[0]
    y0 = yp[0]
    sx = inv_r / inv_dx  # dx / R
    sy = inv_r / inv_dy
    nfallback = 0
    for m in prange(xm.size):
        tx = (xm[m] - x0) * inv_dx
        ty = (ym[m] - y0) * inv_dy
        i0 = block4_start(tx, npx)
        j0 = block4_start(ty, npy)
        ir = min(max(int(math.floor(tx + 0.5)), 0), npx - 1)
        jr = min(max(int(math.floor(ty + 0.5)), 0), npy - 1)
        v_ref = ff[jr * npx + ir]
        # offsets (x_p - x) / R of the block's columns and rows
        u = (i0 - tx) * sx
        v = (j0 - ty) * sy
        sw = 0.0
        sx1 = 0.0
        sy1 = 0.0
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        sv = 0.0
        sxv = 0.0
        syv = 0.0
        for b in range(4):
            ddy = v + b * sy
            r = j0 * npx + b * npx + i0
            for a in range(4):
                ddx = u + a * sx
                s2 = ddx * ddx + ddy * ddy
                w = _weight(math.sqrt(min(s2, 1.0)))
                w = w if s2 < 1.0 else 0.0
                dv = ff[r + a] - v_ref
                wx = w * ddx
                wy = w * ddy
                sw += w
                sx1 += wx
                sy1 += wy
                sxx += wx * ddx
                sxy += wx * ddy
                syy += wy * ddy
                sv += w * dv
                sxv += wx * dv
                syv += wy * dv
        if sw > 0.0:
            value, st = _solve(sw, sx1, sy1, sxx, sxy, syy, sv, sxv, syv, v_ref, max_condition, False)
            out[m] = value
            if st != 0:
                nfallback += 1
        else:
            out[m] = np.nan
    return nfallback


@dataclasses.dataclass(frozen=True)
class MLSParameters(InterpolatorParameters):
    """Parameters of ``mls``.

    Attributes
    ----------
    h_factor : float
        To grid: support radius ``2 h``, ``h = h_factor * max(dx, dy)`` (default 0.5:
        radius ``max(dx, dy)``, as the SPH schemes).
    h_factor_markers : float
        To markers: support radius ``2 h_m``, ``h_m = h_factor_markers * max(dx, dy)``
        (default 1: radius ``2 max(dx, dy)``, so even a marker in a domain corner sees three
        non-collinear points of every location).
    max_condition : float
        Largest accepted ``cond_2`` of the centred moment matrix before falling back to
        the Shepard value (default 1e4).
    """

    h_factor: float = dataclasses.field(
        default=0.5, metadata={"doc": "to grid: support radius 2h, h = h_factor * max(dx, dy)"})
    h_factor_markers: float = dataclasses.field(
        default=1.0, metadata={"doc": "to markers: support radius 2h, h = h_factor_markers * max(dx, dy)"})
    max_condition: float = dataclasses.field(
        default=1e4, metadata={"doc": "condition number of the centred moment matrix above which "
                                      "the Shepard value is used (counted in diagnostics)"})

    def validate(self) -> None:
        super().validate()
        for name in ("h_factor", "h_factor_markers"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"parameter {name!r} must be positive, got {getattr(self, name)!r}")
        if not self.max_condition >= 1.0:
            raise ParameterError(f"parameter 'max_condition' must be >= 1, got {self.max_condition!r}")


class MLS(Interpolator):
    """Moving least squares, linear basis, Wendland C2 weight (``mls``).

    Diagnostics (per call): ``"mls_fallback"``, ``"mls_positivity_fallback"`` (to grid),
    ``"mls_fallback_markers"`` (to markers), besides the common keys.
    """

    name: ClassVar[str] = "mls"
    description: ClassVar[str] = ("moving least squares, linear basis, Wendland C2 weight; exact for linear "
                                  "fields, not bounds-preserving")
    Parameters: ClassVar[type[InterpolatorParameters]] = MLSParameters
    bounds_preserving: ClassVar[bool] = False
    to_grid_exact: ClassVar[str] = "linear"
    to_markers_exact: ClassVar[str] = "linear"
    order_to_grid: ClassVar[float] = 2.0
    order_to_markers: ClassVar[float] = 2.0
    convergence_layout: ClassVar[str] = "jittered"

    def support_radius(self, grid) -> float:
        """To-grid support radius ``2 h_factor max(dx, dy)``."""
        return 2.0 * self.params.h_factor * max(grid.dx, grid.dy)

    def _gather(self, xs, ys, vs, index, grid, location, averaging, out, wsum) -> None:
        xp, yp, offx, offy = lattice(grid, location, index.refine)
        radius = self.support_radius(grid)
        bdx, bdy = index.bin_size
        status = np.empty(out.shape, dtype=np.int8)
        _to_grid(xs, ys, vs, index.cell_start, index.nbx, index.nby, index.refine, xp, yp, offx, offy,
                 radius, radius / bdx, radius / bdy, self.params.max_condition, averaging == "harmonic",
                 out, wsum, status)
        self.diagnostics["mls_fallback"] = int(np.count_nonzero(status == 1))
        self.diagnostics["mls_positivity_fallback"] = int(np.count_nonzero(status == 2))

    def _interpolate(self, field, grid, location, x, y, out) -> None:
        xp, yp = grid.axes(location)
        radius = 2.0 * self.params.h_factor_markers * max(grid.dx, grid.dy)
        fn = _to_markers_4x4 if fixed_stencil_fits(radius, grid, field.shape) else _to_markers
        n = fn(field, xp, yp, 1.0 / grid.dx, 1.0 / grid.dy, x, y, radius, self.params.max_condition, out)
        self.diagnostics["mls_fallback_markers"] = int(n)


register(MLS)
