"""Helpers shared by the interpolator tests (``tests/test_interpolator*.py``)."""

from __future__ import annotations

from fdmm import interpolators
from fdmm.interpolators.base import Interpolator
from fdmm.interpolators.sph import SPHInterpolator

SCHEMES = interpolators.available()
SPH_SCHEMES = [n for n in SCHEMES if issubclass(interpolators.get(n), SPHInterpolator)]

#: Tolerance for "exact" reproduction, relative to the field's magnitude.
EXACT = 1e-12


def create(name: str, **params) -> Interpolator:
    return interpolators.create(name, params)
