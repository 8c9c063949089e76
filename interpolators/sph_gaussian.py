"""``sph-gaussian``: Shepard-normalised SPH interpolation with a truncated Gaussian kernel.

Kernel (the paper's eq. 9), ``q = r / h``, truncated at ``q_c`` (parameter ``cutoff``,
default 3) and renormalised over the disc it keeps::

    W(r, h) = a_D exp(-q^2),   0 <= q < q_c (0 beyond)

    a_D = 1 / (pi h^2 (1 - exp(-q_c^2)))      (2-D)

Derivation: ``int_0^{q_c} exp(-q^2) q dq = (1 - exp(-q_c^2)) / 2``. For ``q_c = 3`` the
truncation drops ``exp(-9) = 1.2e-4`` of the mass. The defaults ``h_factor = 1/3`` and
``h_factor_markers = 2/3`` put the support radius ``q_c h`` at ``max(dx, dy)`` (to grid) and
``2 max(dx, dy)`` (to markers), the same reach as the compact kernels.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import ClassVar

from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import register_jitable

from fdmm.interpolators import register
from fdmm.interpolators._kernels import sph_entry_points
from fdmm.interpolators.errors import ParameterError
from fdmm.interpolators.parameters import InterpolatorParameters
from fdmm.interpolators.sph import SPHInterpolator, SPHParameters

#: Scaling and squaring: exp(-s) = (exp(-s / 2^7))^(2^7), the inner exp by its degree-10 Taylor polynomial.
_SQUARINGS = 7
_TAYLOR = tuple(1.0 / math.factorial(n) for n in range(11))

# Inlining the squaring loop of profile_q2 into the kernels trips a pedantic SSA check of numba's
# inliner ("variable 'profile_q2_..._p_...' is not in scope", a warning that asks for a bug report).
# The compiled kernels are unaffected (their results are the same, bit for bit, as with the loop
# inlined by an @njit(inline="always") profile, which does not warn); written out by hand, the
# squarings compile to code that rounds differently (measured), so the loop stays.
warnings.filterwarnings("ignore", message=r"variable '[^']*profile_q2[^']*' is not in scope",
                        category=NumbaIRAssumptionWarning)


@register_jitable(inline="always")
def profile_q2(q2):
    """``exp(-q^2)`` as a function of ``q^2`` by scaling and squaring (NumPy arrays or, compiled, scalars).

    ``exp(-s) = (exp(-s / 2^7))^(2^7)`` with the inner exponential from its degree-10 Taylor
    polynomial: numba vectorises this, whereas a libm ``exp`` call does not vectorise without
    Intel SVML. Relative error below 2e-14 for ``q <= 3`` and below 5e-12 for ``q <= 6``
    (tested against ``numpy.exp``).
    """
    t = q2 * (-1.0 / 128.0)
    p = _TAYLOR[10]
    p = p * t + _TAYLOR[9]
    p = p * t + _TAYLOR[8]
    p = p * t + _TAYLOR[7]
    p = p * t + _TAYLOR[6]
    p = p * t + _TAYLOR[5]
    p = p * t + _TAYLOR[4]
    p = p * t + _TAYLOR[3]
    p = p * t + _TAYLOR[2]
    p = p * t + _TAYLOR[1]
    p = p * t + _TAYLOR[0]
    for _ in range(_SQUARINGS):
        p = p * p
    return p


def profile(q):
    """Un-normalised Gaussian profile ``f(q) = exp(-q^2)`` for ``0 <= q <= q_c`` (truncation by the caller)."""
    return profile_q2(q * q)


@dataclasses.dataclass(frozen=True)
class SPHGaussianParameters(SPHParameters):
    """Parameters of ``sph-gaussian``.

    Attributes
    ----------
    h_factor : float
        To grid: ``h = h_factor * max(dx, dy)``; default 1/3, so the support ``cutoff * h = max(dx, dy)``.
    h_factor_markers : float
        To markers: default 2/3, support ``2 max(dx, dy)``.
    cutoff : float
        Truncation radius ``q_c`` in units of ``h`` (default 3).
    """

    h_factor: float = dataclasses.field(
        default=1.0 / 3.0,
        metadata={"doc": "to grid: smoothing length h = h_factor * max(dx, dy); support radius cutoff * h"})
    h_factor_markers: float = dataclasses.field(
        default=2.0 / 3.0,
        metadata={"doc": "to markers: smoothing length h = h_factor_markers * max(dx, dy)"})
    cutoff: float = dataclasses.field(
        default=3.0, metadata={"doc": "truncation radius q_c = R / h, in (0, 6]; the kernel is renormalised "
                                      "inside it"})

    def validate(self) -> None:
        super().validate()
        if not 0.0 < self.cutoff <= 6.0:
            raise ParameterError(f"parameter 'cutoff' must be in (0, 6] (exp(-36) = 2e-16), got {self.cutoff!r}",
                                 key="cutoff")


class SPHGaussian(SPHInterpolator):
    """SPH interpolation with the truncated Gaussian kernel (``sph-gaussian``)."""

    name: ClassVar[str] = "sph-gaussian"
    description: ClassVar[str] = "SPH, Gaussian kernel exp(-q^2) truncated at q = cutoff and renormalised"
    Parameters: ClassVar[type[InterpolatorParameters]] = SPHGaussianParameters
    #: Measured 1.6 over 16-64 cells with the default h_factor_markers = 2/3: the lattice sum of
    #: the Gaussian's first moment leaves a small O(dx) term; h_factor_markers = 1 gives 2.0.
    order_to_markers: ClassVar[float] = 1.5
    kernels = sph_entry_points(profile_q2, stencil_4x4="separable", argument="q2")

    shape = staticmethod(profile)

    def support_q(self) -> float:
        """``q_c`` (the ``cutoff`` parameter)."""
        return self.params.cutoff

    def normalisation(self) -> float:
        """``a_D h^2 = 1 / (pi (1 - exp(-q_c^2)))``."""
        return 1.0 / (math.pi * -math.expm1(-self.params.cutoff**2))


register(SPHGaussian)
