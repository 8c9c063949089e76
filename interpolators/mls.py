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

To the markers: the same linear fit over the grid points of the location around the
marker, with the tensor-product weight ``w_p = phi(|x_p - x| / r_x) phi(|y_p - y| / r_y)``,
``r_x = 2 h_factor_markers dx``, ``r_y = 2 h_factor_markers dy`` (default 1: two spacings
along each axis, the 4 x 4 points around the marker). The grid points form a tensor
lattice, so with a product weight the moment sums factorise into one-dimensional sums,
the centred moment matrix is diagonal (``C = diag(var_x, var_y)``) and each marker needs
8 weight evaluations and no square root (a radial weight needs 16 of each). Even a marker
in a domain corner has two points with positive weight along each axis.

MLS is **not bounds-preserving**: its weights can be negative, so results may over-
or undershoot the marker values near jumps.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np
from numba import njit, prange

from fdmm.interpolators import register
from fdmm.interpolators._kernels import FASTMATH, block4_start, block_range, point_range
from fdmm.interpolators.base import Interpolator, Support, lattice
from fdmm.interpolators.errors import ParameterError
from fdmm.interpolators.parameters import InterpolatorParameters
from fdmm.kernels import parallel_njit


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


@parallel_njit(fastmath=FASTMATH)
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


@njit(inline="always")
def _axis_weight(d):
    """Wendland C2 factor ``phi(|d|)`` of a scaled offset along one axis (0 for ``|d| >= 1``, exactly)."""
    return _weight(min(abs(d), 1.0))


@njit(inline="always")
def _axis4(u, c):
    """One axis of the 4 x 4 stencil: Shepard weights ``p_a``, centred offsets ``e_a``, mean and variance.

    ``u`` is the scaled offset of the block's first point, ``c`` the spacing in the same units.
    """
    d0 = u
    d1 = u + c
    d2 = u + 2.0 * c
    d3 = u + 3.0 * c
    w0 = _axis_weight(d0)
    w1 = _axis_weight(d1)
    w2 = _axis_weight(d2)
    w3 = _axis_weight(d3)
    s = 1.0 / ((w0 + w1) + (w2 + w3))
    p0 = w0 * s
    p1 = w1 * s
    p2 = w2 * s
    p3 = w3 * s
    mean = (p0 * d0 + p1 * d1) + (p2 * d2 + p3 * d3)
    e0 = d0 - mean
    e1 = d1 - mean
    e2 = d2 - mean
    e3 = d3 - mean
    var = (p0 * e0 * e0 + p1 * e1 * e1) + (p2 * e2 * e2 + p3 * e3 * e3)
    return p0, p1, p2, p3, e0, e1, e2, e3, mean, var


@njit(inline="always")
def _slopes(mx, vx, my, vy, max_condition):
    """``(k_x, k_y, fallback)``: ``k = mean / variance`` per axis, or both 0 (Shepard) and ``fallback = 1``.

    The fit falls back where ``cond_2(C) = max(v) / min(v) >= max_condition``; the one
    strict comparison covers a zero or negative (round-off) variance too. Branch-free
    and returning an integer flag, not a bool: a short-circuit ``and`` or a boolean in
    the returned tuple stops LLVM vectorising the marker loop.
    """
    ok = max(vx, vy) < max_condition * min(vx, vy)
    return (mx / vx if ok else 0.0), (my / vy if ok else 0.0), (0 if ok else 1)


@njit(inline="always")
def _axis_moments(points, lo, hi, c, inv_r):
    """Total weight, weighted mean and variance of the scaled offsets ``(points[lo..hi] - c) inv_r`` (two passes)."""
    s0 = 0.0
    s1 = 0.0
    for i in range(lo, hi + 1):
        d = (points[i] - c) * inv_r
        w = _axis_weight(d)
        s0 += w
        s1 += w * d
    mean = s1 / s0
    var = 0.0
    for i in range(lo, hi + 1):
        d = (points[i] - c) * inv_r
        var += _axis_weight(d) * (d - mean) * (d - mean)
    return s0, mean, var / s0


@parallel_njit(fastmath=FASTMATH)
def _to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, rx, ry, max_condition, out):
    """MLS fit over the grid points within ``rx`` (along x) and ``ry`` (along y) of each marker.

    Tensor-product weight ``phi(|x_p - x| / rx) phi(|y_p - y| / ry)``; the value is
    ``sum_ab (P_a q_b + p_a Q_b - p_a q_b) f_ab`` (see :func:`_eval4x4`). Returns the fallback count.
    """
    irx = 1.0 / rx
    iry = 1.0 / ry
    npx = xp.size
    npy = yp.size
    x0 = xp[0]
    y0 = yp[0]
    nfallback = 0
    for m in prange(xm.size):
        x = xm[m]
        y = ym[m]
        i0, i1 = point_range(x, rx, x0, inv_dx, npx)
        j0, j1 = point_range(y, ry, y0, inv_dy, npy)
        if i1 < i0 or j1 < j0:
            out[m] = np.nan
            continue
        v_ref = field[j0, i0]
        sx0, mx, vx = _axis_moments(xp, i0, i1, x, irx)
        sy0, my, vy = _axis_moments(yp, j0, j1, y, iry)
        kx, ky, fallback = _slopes(mx, vx, my, vy, max_condition)
        acc = 0.0
        for j in range(j0, j1 + 1):
            e = (yp[j] - y) * iry
            q = _axis_weight(e) / sy0
            qq = -ky * q * (e - my)
            ra = 0.0
            rb = 0.0
            for i in range(i0, i1 + 1):
                d = (xp[i] - x) * irx
                pw = _axis_weight(d) / sx0
                f = field[j, i] - v_ref
                ra += pw * (1.0 - kx * (d - mx)) * f
                rb += pw * f
            acc += q * ra + qq * rb
        out[m] = v_ref + acc
        nfallback += fallback
    return nfallback


@njit(inline="always")
def _eval4x4(F, ox, oy, params):
    """MLS value from a 4 x 4 block of values ``F`` (row by row) and the fallback flag.

    ``ox, oy``: the marker's lattice offsets from the block's first point; ``params =
    (cx, cy, max_condition)`` with ``cx = dx / r_x``, ``cy = dy / r_y``.

    With the product weight, the fit's value is a sum of two separable terms: with the
    one-dimensional Shepard weights ``p_a`` (x) and ``q_b`` (y), centred offsets ``e_a``,
    ``h_b``, means ``m_x, m_y`` and variances ``v_x, v_y``, the linear MLS shape
    functions along each axis are ``P_a = p_a (1 - m_x e_a / v_x)`` and
    ``Q_b = q_b (1 - m_y h_b / v_y)``, and the value is
    ``sum_ab (P_a q_b + p_a Q_b - p_a q_b) f_ab``. Values are taken relative to the
    block's first point, so constants come out bit-for-bit. 8 one-dimensional weights,
    no square roots, no branches.
    """
    cx, cy, max_condition = params
    p0, p1, p2, p3, e0, e1, e2, e3, mx, vx = _axis4(-ox * cx, cx)
    q0, q1, q2, q3, h0, h1, h2, h3, my, vy = _axis4(-oy * cy, cy)
    kx, ky, fallback = _slopes(mx, vx, my, vy, max_condition)
    P0 = p0 * (1.0 - kx * e0)
    P1 = p1 * (1.0 - kx * e1)
    P2 = p2 * (1.0 - kx * e2)
    P3 = p3 * (1.0 - kx * e3)
    # Q_b - q_b
    D0 = -ky * q0 * h0
    D1 = -ky * q1 * h1
    D2 = -ky * q2 * h2
    D3 = -ky * q3 * h3
    v_ref = F[0]
    acc = _mls_row(F[0], F[1], F[2], F[3], v_ref, P0, P1, P2, P3, p0, p1, p2, p3, q0, D0)
    acc += _mls_row(F[4], F[5], F[6], F[7], v_ref, P0, P1, P2, P3, p0, p1, p2, p3, q1, D1)
    acc += _mls_row(F[8], F[9], F[10], F[11], v_ref, P0, P1, P2, P3, p0, p1, p2, p3, q2, D2)
    acc += _mls_row(F[12], F[13], F[14], F[15], v_ref, P0, P1, P2, P3, p0, p1, p2, p3, q3, D3)
    return v_ref + acc, fallback


@njit(inline="always")
def _mls_row(f0, f1, f2, f3, v_ref, P0, P1, P2, P3, p0, p1, p2, p3, q, D):
    """One stencil row's share ``q sum_a P_a f_a + D sum_a p_a f_a`` (values relative to ``v_ref``)."""
    f0 = f0 - v_ref
    f1 = f1 - v_ref
    f2 = f2 - v_ref
    f3 = f3 - v_ref
    return q * ((P0 * f0 + P1 * f1) + (P2 * f2 + P3 * f3)) + D * ((p0 * f0 + p1 * f1) + (p2 * f2 + p3 * f3))


@parallel_njit(fastmath=FASTMATH)
def _to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, rx, ry, max_condition, out):
    """As :func:`_to_markers` for ``rx <= 2 dx``, ``ry <= 2 dy`` and 4 x 4 points or more: a fixed 4 x 4 stencil.

    The block is shifted inward at the lattice's ends (:func:`interpolators._kernels.block4_start`),
    so there are no per-point bounds tests (the extra points get weight 0); the value is
    :func:`_eval4x4` of the block's 16 values, read through the field's flat index.
    """
    npy, npx = field.shape
    ff = field.reshape(field.size)
    x0 = xp[0]
    y0 = yp[0]
    params = (1.0 / (rx * inv_dx), 1.0 / (ry * inv_dy), max_condition)
    nfallback = 0
    for m in prange(xm.size):
        tx = (xm[m] - x0) * inv_dx
        ty = (ym[m] - y0) * inv_dy
        i0 = block4_start(tx, npx)
        j0 = block4_start(ty, npy)
        r = j0 * npx + i0
        s = r + npx
        t = s + npx
        u = t + npx
        F = (ff[r], ff[r + 1], ff[r + 2], ff[r + 3], ff[s], ff[s + 1], ff[s + 2], ff[s + 3],
             ff[t], ff[t + 1], ff[t + 2], ff[t + 3], ff[u], ff[u + 1], ff[u + 2], ff[u + 3])
        value, fallback = _eval4x4(F, tx - i0, ty - j0, params)
        out[m] = value
        nfallback += fallback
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
        To markers: support half-widths ``2 h_factor_markers dx`` along x and
        ``2 h_factor_markers dy`` along y of the tensor-product weight (default 1: the
        4 x 4 points around the marker; even a marker in a domain corner then has two
        points with positive weight along each axis).
    max_condition : float
        Largest accepted ``cond_2`` of the centred moment matrix before falling back to
        the Shepard value (default 1e4).
    """

    h_factor: float = dataclasses.field(
        default=0.5, metadata={"doc": "to grid: support radius 2h, h = h_factor * max(dx, dy)"})
    h_factor_markers: float = dataclasses.field(
        default=1.0, metadata={"doc": "to markers: support half-widths 2 h_factor_markers dx and "
                                      "2 h_factor_markers dy (tensor-product weight)"})
    max_condition: float = dataclasses.field(
        default=1e4, metadata={"doc": "condition number of the centred moment matrix above which "
                                      "the Shepard value is used (counted in diagnostics)"})

    def validate(self) -> None:
        super().validate()
        for name in ("h_factor", "h_factor_markers"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"parameter {name!r} must be positive, got {getattr(self, name)!r}", key=name)
        if not self.max_condition >= 1.0:
            raise ParameterError(f"parameter 'max_condition' must be >= 1, got {self.max_condition!r}",
                                 key="max_condition")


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
    #: Three markers (not on one line) for the linear fit; fewer give the Shepard value.
    min_support_markers: ClassVar[int] = 3

    def support(self, grid, location) -> Support:
        """The discs of radius :meth:`support_radius` around the points (cut by the walls)."""
        xp, yp = grid.axes(self._check_location(location))
        radius = self.support_radius(grid)
        return Support("ellipse", np.full(xp.size, radius), np.full(yp.size, radius))

    def support_radius(self, grid) -> float:
        """To-grid support radius ``2 h_factor max(dx, dy)``."""
        return 2.0 * self.params.h_factor * max(grid.dx, grid.dy)

    def marker_support(self, grid) -> tuple[float, float]:
        """To-markers support half-widths ``(2 h_factor_markers dx, 2 h_factor_markers dy)``."""
        return 2.0 * self.params.h_factor_markers * grid.dx, 2.0 * self.params.h_factor_markers * grid.dy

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
        rx, ry = self.marker_support(grid)
        fn = _to_markers_4x4 if self.params.h_factor_markers <= 1.0 and min(field.shape) >= 4 else _to_markers
        n = fn(field, xp, yp, 1.0 / grid.dx, 1.0 / grid.dy, x, y, rx, ry, self.params.max_condition, out)
        self.diagnostics["mls_fallback_markers"] = int(n)


register(MLS)
