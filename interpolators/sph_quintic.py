"""``sph-quintic``: Shepard-normalised SPH interpolation with the Wendland C2 ("quintic") kernel.

Kernel (Wendland 1995; the paper's eq. 12), ``q = r / h``::

    W(r, h) = a_D (1 - q/2)^4 (2 q + 1),   0 <= q <= 2 (0 beyond)

    a_D = 7 / (4 pi h^2)      (2-D)

Derivation: with ``s = q / 2``, ``int_0^2 f(q) q dq = 4 int_0^1 s (1 - s)^4 (4 s + 1) ds
= 4 (4 B(3, 5) + B(2, 5)) = 4 (4/105 + 1/30) = 2/7``, so ``a_D = 1 / (2 pi h^2 * 2/7)``.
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
    """Un-normalised Wendland C2 profile ``f(q) = (1 - q/2)^4 (2 q + 1)`` for ``0 <= q <= 2``."""
    t = 1.0 - 0.5 * q
    t2 = t * t
    return t2 * t2 * (2.0 * q + 1.0)


class SPHQuintic(SPHInterpolator):
    """SPH interpolation with the Wendland C2 kernel (``sph-quintic``)."""

    name: ClassVar[str] = "sph-quintic"
    description: ClassVar[str] = "SPH, Wendland C2 kernel (1 - q/2)^4 (2q + 1) (support 2h), Shepard-normalised"
    kernels = sph_entry_points(profile, stencil_4x4="rows")

    shape = staticmethod(profile)

    def normalisation(self) -> float:
        """``a_D h^2 = 7 / (4 pi)``."""
        return 7.0 / (4.0 * math.pi)


register(SPHQuintic)
