"""``[markers]``: seeding, population control and the temperature carried on the markers."""

from __future__ import annotations

import math

from pydantic import Field, ValidationInfo, field_validator

from fdmm.config.errors import problem
from fdmm.config.values import Integer, Section, choice

#: What happens to markers that leave the domain.
OUTSIDE_POLICIES: tuple[str, ...] = ("remove", "clamp")


def _layouts() -> tuple[str, ...]:
    from fdmm.markers import LAYOUTS  # the seeding layouts live with the markers

    return tuple(LAYOUTS)


MarkerLayout = choice("marker layout", _layouts)
OutsidePolicy = choice("policy", OUTSIDE_POLICIES)


class MarkersConfig(Section):
    """``[markers]``: seeding and population control.

    ``min_per_cell`` / ``max_per_cell`` of ``None`` mean the defaults
    ``max(1, per_cell // 4)`` and ``4 * per_cell`` (see :attr:`limits`).
    ``subgrid_diffusion`` is the coefficient ``d`` of the markers' subgrid
    temperature diffusion (:mod:`fdmm.subgrid`); 0 (the default) switches it off.
    ``increment_correction``: sweeps that make the grid see the solved temperature change
    again after it is carried to the markers (:func:`fdmm.subgrid.increment_to_markers`).
    """

    per_cell: Integer = Field(16, ge=1, description="Markers per cell at the start.")
    layout: MarkerLayout = Field("regular", validate_default=True, description="Seeding pattern.")
    seed: Integer = Field(0, ge=0, description="Random seed (jittered, random layouts).")
    min_per_cell: Integer | None = Field(None, ge=0, description="Population control: fewest markers per "
                                                                 "cell (default per_cell // 4, at least 1).")
    max_per_cell: Integer | None = Field(None, ge=1, description="Population control: most markers per cell "
                                                                 "(default 4 per_cell).")
    outside: OutsidePolicy = Field("remove", description="Markers that leave the domain.")
    subgrid_diffusion: float = Field(0.0, ge=0.0, description="Subgrid temperature diffusion coefficient d "
                                                              "(0: off).")
    increment_correction: Integer = Field(2, ge=0, le=10, description="Defect-correction sweeps of the "
                                          "temperature change carried to the markers (0: plain interpolation).")

    @field_validator("layout")
    @classmethod
    def _square(cls, v: str, info: ValidationInfo) -> str:
        n = info.data.get("per_cell")
        if isinstance(n, int) and v in ("regular", "jittered") and math.isqrt(n) ** 2 != n:
            k = math.isqrt(n)
            raise problem(f"layout {v!r} needs a perfect square (k x k markers per cell), got {n}; "
                          f"nearest: {k * k} or {(k + 1) ** 2}", "../per_cell")
        return v

    @field_validator("min_per_cell", "max_per_cell")
    @classmethod
    def _around(cls, v: int | None, info: ValidationInfo) -> int | None:
        n = info.data.get("per_cell")
        if v is None or not isinstance(n, int):
            return v
        if info.field_name == "min_per_cell" and v > n:
            raise problem(f"must be <= per_cell = {n}, got {v}")
        if info.field_name == "max_per_cell" and v < n:
            raise problem(f"must be >= per_cell = {n}, got {v}")
        return v

    @property
    def limits(self) -> tuple[int, int]:
        """``(min, max)`` markers per cell for population control, defaults resolved."""
        lo = self.min_per_cell if self.min_per_cell is not None else max(1, self.per_cell // 4)
        hi = self.max_per_cell if self.max_per_cell is not None else 4 * self.per_cell
        return lo, hi
