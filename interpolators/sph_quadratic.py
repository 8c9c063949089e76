"""``sph-quadratic``: Shepard-normalised SPH interpolation with the quadratic kernel.

Kernel (Johnson et al. 1996; the paper's eq. 10), ``q = r / h``::

    W(r, h) = a_D (3/16 q^2 - 3/4 q + 3/4) = a_D 3/16 (2 - q)^2,   0 <= q <= 2 (0 beyond)

    a_D = 2 / (pi h^2)      (2-D)

Derivation: ``int_0^2 3/16 (2 - q)^2 q dq = 3/16 * 4/3 = 1/4``, so ``a_D = 1 / (2 pi h^2 / 4)``.
The kernel has a cusp at ``q = 0`` (``f'(0) = -3/4``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from numba import njit

from fdmm.interpolators import register
from fdmm.interpolators._kernels import FASTMATH, sph_to_grid, sph_to_markers, sph_to_markers_4x4
from fdmm.interpolators.base import SPHInterpolator


def profile(q):
    """Un-normalised quadratic profile ``f(q) = 3/16 (2 - q)^2`` for ``0 <= q <= 2``."""
    a = 2.0 - q
    return 0.1875 * a * a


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
    sph_to_markers_4x4(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2, _f2, out)


class SPHQuadratic(SPHInterpolator):
    """SPH interpolation with the quadratic kernel (``sph-quadratic``)."""

    name: ClassVar[str] = "sph-quadratic"
    description: ClassVar[str] = "SPH, quadratic kernel 3/16 (2 - q)^2 (support 2h), Shepard-normalised"
    _to_grid_kernel: ClassVar[Any] = staticmethod(_to_grid)
    _to_markers_kernel: ClassVar[Any] = staticmethod(_to_markers)
    _to_markers_4x4_kernel: ClassVar[Any] = staticmethod(_to_markers_4x4)

    shape = staticmethod(profile)

    def normalisation(self) -> float:
        """``a_D h^2 = 2 / pi``."""
        return 2.0 / math.pi


register(SPHQuadratic)
