"""``sph-cubic``: Shepard-normalised SPH interpolation with the cubic B-spline M4 kernel.

Kernel (Monaghan & Lattanzio 1985; the paper's eq. 11), ``q = r / h``::

    W(r, h) = a_D * { 1 - 3/2 q^2 + 3/4 q^3    0 <= q <= 1
                    { 1/4 (2 - q)^3            1 <= q <= 2
                    { 0                        q >= 2

    a_D = 10 / (7 pi h^2)      (2-D)

Derivation: ``int_0^2 f(q) q dq = 0.275 + 0.075 = 7/20``, so ``a_D = 1 / (2 pi h^2 * 7/20)``.
The profile is written branch-free as ``(2 - q)^3 / 4 - (1 - q)_+^3`` (``0 <= q <= 2``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from numba import njit

from fdmm.interpolators import register
from fdmm.interpolators._kernels import FASTMATH, sph_to_grid, sph_to_markers, sph_to_markers_4x4_rows
from fdmm.interpolators.base import SPHInterpolator


def profile(q):
    """Un-normalised M4 profile ``f(q)`` for ``0 <= q <= 2`` (NumPy arrays or, compiled, scalars)."""
    a = 2.0 - q
    c = 1.0 - q
    b = 0.5 * (c + abs(c))  # (1 - q)_+, exactly, without a branch (NumPy arrays and compiled scalars alike)
    return 0.25 * a * a * a - b * b * b


_f = njit(inline="always")(profile)


@njit(inline="always")
def _f2(q2):
    """The profile as a function of ``q^2`` (what the loop templates call)."""
    return _f(math.sqrt(q2))


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, radius, rbx, rby, inv_h2, fx, fy,
             out, wsum):
    sph_to_grid(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy, radius, rbx, rby, inv_h2, _f2,
                fx, fy, out, wsum)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out):
    sph_to_markers(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, _f2, out)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, out):
    sph_to_markers_4x4_rows(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, _f2, out)


class SPHCubic(SPHInterpolator):
    """SPH interpolation with the cubic spline M4 kernel (``sph-cubic``)."""

    name: ClassVar[str] = "sph-cubic"
    description: ClassVar[str] = "SPH, cubic B-spline M4 kernel (support 2h), Shepard-normalised"
    _to_grid_kernel: ClassVar[Any] = staticmethod(_to_grid)
    _to_markers_kernel: ClassVar[Any] = staticmethod(_to_markers)
    _to_markers_4x4_kernel: ClassVar[Any] = staticmethod(_to_markers_4x4)

    shape = staticmethod(profile)

    def normalisation(self) -> float:
        """``a_D h^2 = 10 / (7 pi)``."""
        return 10.0 / (7.0 * math.pi)


register(SPHCubic)
