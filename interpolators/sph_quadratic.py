"""``sph-quadratic``: Shepard-normalised SPH interpolation with the quadratic kernel.

Kernel (Johnson et al. 1996; the paper's eq. 10), ``q = r / h``::

    W(r, h) = a_D (3/16 q^2 - 3/4 q + 3/4) = a_D 3/16 (2 - q)^2,   0 <= q <= 2 (0 beyond)

    a_D = 2 / (pi h^2)      (2-D)

Derivation: ``int_0^2 3/16 (2 - q)^2 q dq = 3/16 * 4/3 = 1/4``, so ``a_D = 1 / (2 pi h^2 / 4)``.
The kernel has a cusp at ``q = 0`` (``f'(0) = -3/4``).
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
    """Un-normalised quadratic profile ``f(q) = 3/16 (2 - q)^2`` for ``0 <= q <= 2``."""
    a = 2.0 - q
    return 0.1875 * a * a


class SPHQuadratic(SPHInterpolator):
    """SPH interpolation with the quadratic kernel (``sph-quadratic``)."""

    name: ClassVar[str] = "sph-quadratic"
    description: ClassVar[str] = "SPH, quadratic kernel 3/16 (2 - q)^2 (support 2h), Shepard-normalised"
    kernels = sph_entry_points(profile, stencil_4x4="block")

    shape = staticmethod(profile)

    def normalisation(self) -> float:
        """``a_D h^2 = 2 / pi``."""
        return 2.0 / math.pi


register(SPHQuadratic)
