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
from typing import ClassVar

from numba.extending import register_jitable

from fdmm.interpolators import register
from fdmm.interpolators._kernels import sph_entry_points
from fdmm.interpolators.sph import SPHInterpolator


@register_jitable(inline="always")
def profile(q):
    """Un-normalised M4 profile ``f(q)`` for ``0 <= q <= 2`` (NumPy arrays or, compiled, scalars)."""
    a = 2.0 - q
    c = 1.0 - q
    b = 0.5 * (c + abs(c))  # (1 - q)_+, exactly, without a branch (NumPy arrays and compiled scalars alike)
    return 0.25 * a * a * a - b * b * b


class SPHCubic(SPHInterpolator):
    """SPH interpolation with the cubic spline M4 kernel (``sph-cubic``)."""

    name: ClassVar[str] = "sph-cubic"
    description: ClassVar[str] = "SPH, cubic B-spline M4 kernel (support 2h), Shepard-normalised"
    kernels = sph_entry_points(profile, stencil_4x4="rows")

    shape = staticmethod(profile)

    def normalisation(self) -> float:
        """``a_D h^2 = 10 / (7 pi)``."""
        return 10.0 / (7.0 * math.pi)


register(SPHCubic)
