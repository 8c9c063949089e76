"""``[free_surface]``: sticky air, its stabilisation, the tracked surface and surface processes.

A free surface is modelled as in staggered-grid marker codes: the space above the rock is
filled with a weak, light material ("sticky air", an ordinary material with its own
markers), the Stokes assembly carries the free-surface stabilisation (FSSA, Kaus, Muhlhaus
& May 2010) and a chain of points tracks the air/rock interface (:mod:`fdmm.topography`).
docs/free-surface.md states the equations, the criterion and the verification.

The sticky-air approximation holds while the air's viscous resistance is small against
the rock's: Crameri et al. (2012) measure it with

``C = (eta_air / eta_ch) (h / h_air)^3``

(``h``: thickness of the rock below the surface, ``h_air``: of the air above it,
``eta_ch``: a characteristic viscosity of the rock), and with the isostatic form
``C_isost = 3 / (16 pi^3) (L / h_air)^3 eta_air / eta_ch`` (``L``: the box's width).
:func:`sticky_air_criterion` computes both; loading a model with a closed top warns
(:class:`StickyAirWarning`) when ``C`` exceeds :data:`CRITERION_LIMIT`. The criterion measures
the air's resistance to flowing sideways, from under the crests to over the troughs; with an
open top (``boundary.velocity.top = "open"``) the air leaves and enters vertically instead and
the measured relaxation rate does not depend on it (docs/free-surface.md).
"""

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field

from fdmm.config.errors import problem
from fdmm.config.values import Integer, MaterialName, Section, number_or_expression
from fdmm.laws import Constant
from fdmm.materials import reference_density

#: ``C`` above which loading a model with a closed top warns. In the relaxation benchmark the
#: rate is slow by about 2 C (2.1 % at C = 0.010, 18 % at 0.10; docs/free-surface.md): the
#: limit is the benchmark's 2 %.
CRITERION_LIMIT = 0.01


class StickyAirWarning(UserWarning):
    """The sticky air of a model is too stiff or too thin for the free-surface approximation."""


class FreeSurfaceConfig(Section):
    """``[free_surface]``: the sticky-air material, the stabilisation and the surface.

    Attributes
    ----------
    air : str
        The sticky-air material.
    surface : float or Expression
        The initial height of the air/rock interface, a number or an expression in ``x``;
        every marker above it starts as ``air``.
    stabilisation : float
        FSSA's ``theta`` (0: none, 0.5: the density at mid-step, 1: at the step's end).
    reference_viscosity : float or None
        ``eta_ch`` of the sticky-air criterion; default the least constant viscosity of the
        other materials.
    sharp_density : bool
        Density near the surface from its geometry (:meth:`fdmm.free_surface.FreeSurface.sharpen`).
    points_per_cell : int
        Points of the surface chain per grid cell width.
    diffusivity : float
        Surface-process diffusivity ``kappa`` of ``dh/dt = kappa d2h/dx2`` (m^2/s in SI; 0:
        none). With it, rock markers above the surface become air (erosion) and air markers
        below it become ``sediment`` (sedimentation).
    sediment : str or None
        The material that sedimentation deposits (needed with a ``diffusivity``).
    """

    air: MaterialName = Field(description="The sticky-air material (low density, low viscosity).")
    surface: number_or_expression(("x",), "m") = Field(description=(
        "Initial height of the air/rock interface: a number or an expression in x. Markers above it start "
        "as the air material."))
    stabilisation: float = Field(0.5, ge=0.0, le=1.0, description=(
        "Free-surface stabilisation theta (FSSA, Kaus et al. 2010): the buoyancy takes the density advected "
        "over theta dt; 0: none."))
    reference_viscosity: float | None = Field(None, gt=0.0, description=(
        "Characteristic rock viscosity eta_ch of the sticky-air criterion (Pa s in SI); default: the least "
        "constant viscosity of the other materials."))
    sharp_density: bool = Field(True, description=(
        "Density at the velocity points within two cells of the surface from the surface's geometry (the "
        "fraction of each point's cell below it) instead of the markers alone, whose interface is noisy or "
        "quantised (docs/free-surface.md)."))
    points_per_cell: Integer = Field(2, ge=1, le=16, description="Points of the surface chain per cell width.")
    diffusivity: float = Field(0.0, ge=0.0, description=(
        "Surface-process diffusivity kappa of dh/dt = kappa d2h/dx2 (m^2/s in SI); 0: no erosion or "
        "sedimentation."))
    sediment: MaterialName | None = Field(None, description=(
        "Material deposited where air falls below the surface (needed with a diffusivity)."))

    def surface_height(self, x: np.ndarray) -> np.ndarray:
        """The initial surface height at ``x``."""
        x = np.asarray(x, dtype=float)
        if isinstance(self.surface, float):
            return np.full(x.shape, self.surface)
        return np.broadcast_to(np.asarray(self.surface(x=x), dtype=float), x.shape).copy()


@dataclass(frozen=True)
class StickyAirCriterion:
    """The numbers of the sticky-air criterion (Crameri et al. 2012).

    Attributes
    ----------
    C : float
        ``(eta_air / eta_ch) (h / h_air)^3``.
    C_isost : float
        ``3 / (16 pi^3) (L / h_air)^3 eta_air / eta_ch``.
    eta_air, eta_ch, h, h_air, width : float
    """

    C: float
    C_isost: float
    eta_air: float
    eta_ch: float
    h: float
    h_air: float
    width: float

    def describe(self) -> str:
        """One line with the numbers."""
        return (f"C = (eta_air / eta_ch) (h / h_air)^3 = ({self.eta_air:.3g} / {self.eta_ch:.3g}) "
                f"({self.h:.4g} / {self.h_air:.4g})^3 = {self.C:.3g}; C_isost = {self.C_isost:.3g}")


def _constant_viscosity(material: Any) -> float | None:
    law = material.viscosity
    return float(law.value) if isinstance(law, Constant) else None


def sticky_air_criterion(config: Any) -> StickyAirCriterion | None:
    """The sticky-air criterion of a model with ``[free_surface]``; ``None`` when it cannot be computed.

    ``h`` and ``h_air`` are taken at the mean initial surface height; ``eta_air`` needs a
    constant air viscosity, ``eta_ch`` is ``free_surface.reference_viscosity`` or the least
    constant viscosity of the other materials.
    """
    fs = config.free_surface
    if fs is None:
        return None
    d = config.domain
    x = np.linspace(d.x0, d.x1, 4 * d.nx)
    level = float(np.mean(fs.surface_height(x)))
    eta_air = _constant_viscosity(config.material(fs.air))
    others = [v for m in config.materials if m.name != fs.air and (v := _constant_viscosity(m)) is not None]
    eta_ch = fs.reference_viscosity if fs.reference_viscosity is not None else (min(others) if others else None)
    h, h_air, width = level - d.y0, d.y1 - level, d.x1 - d.x0
    if eta_air is None or eta_ch is None or not (h > 0 and h_air > 0):
        return None
    ratio = eta_air / eta_ch
    return StickyAirCriterion(ratio * (h / h_air) ** 3, 3.0 / (16.0 * math.pi ** 3) * (width / h_air) ** 3 * ratio,
                              eta_air, eta_ch, h, h_air, width)


def check_zero_density(config: Any) -> None:
    """The density of the energy equation's ``rho Cp`` (raise a located problem).

    Without ``physics.boussinesq`` a thermal model refuses a material of density 0: its
    ``rho Cp`` would vanish. With it ``rho Cp = rho_ref Cp`` and every material of a thermal
    model needs a reference density (:func:`fdmm.materials.reference_density`); a
    ``reference_density`` is refused without it, where it would change nothing.
    """
    ph = config.physics
    for m in config.materials:
        if m.reference_density is not None and not ph.boussinesq:
            raise problem("a reference density is used by the Boussinesq energy equation only: set "
                          "physics.boussinesq = true, or remove it (rho Cp then takes the density law)",
                          f"materials.{m.name}.reference_density")
    if not ph.energy:
        return
    for m in config.materials:
        if ph.boussinesq and reference_density(m.density, m.reference_density) is None:
            raise problem("physics.boussinesq = true takes rho Cp of the energy equation from a reference "
                          "density, and density 0 gives none: give this material a reference_density > 0 (e.g. "
                          "that of the material it stands in for)", f"materials.{m.name}.reference_density")
        if not ph.boussinesq and isinstance(m.density, Constant) and m.density.value == 0.0:
            raise problem("density 0 makes rho Cp zero in the energy equation of a thermal model (physics.energy "
                          "= true); give it a small density (sticky air: e.g. 1 kg/m^3), or set physics.boussinesq "
                          "= true with a materials.NAME.reference_density (the density then enters the buoyancy "
                          "only)", f"materials.{m.name}.density")


def check_free_surface(config: Any) -> None:
    """Cross-section checks of ``[free_surface]`` (raise located problems); warn on a large criterion."""
    check_zero_density(config)
    fs = config.free_surface
    if fs is None:
        return
    if fs.diffusivity > 0 and fs.sediment is None:
        raise problem("free_surface.diffusivity > 0 erodes and deposits: name the deposited material in "
                      "free_surface.sediment", "free_surface.sediment")
    if fs.sediment is not None and fs.sediment == fs.air:
        raise problem("the sediment must be a rock material, not the air", "free_surface.sediment")
    d = config.domain
    x = np.linspace(d.x0, d.x1, 4 * d.nx)
    h = fs.surface_height(x)
    if not np.all(np.isfinite(h)) or h.min() <= d.y0 or h.max() >= d.y1:
        raise problem(f"the surface must lie inside the box (y0 = {d.y0:g} < surface < y1 = {d.y1:g}), got "
                      f"heights from {np.nanmin(h):g} to {np.nanmax(h):g}", "free_surface.surface")
    crit = sticky_air_criterion(config)
    # Under an open top the air need not flow sideways from crests to troughs, which is what C
    # measures: the relaxation rate stays within 1.6 % of the free surface's up to C = 27.
    if crit is not None and crit.C > CRITERION_LIMIT and not config.velocity_bcs(0.0).open_top:
        warnings.warn(f"free_surface: the sticky air is too viscous or too thin for a free surface: {crit.describe()} "
                      f"(wanted << 1; above {CRITERION_LIMIT:g} the topography's relaxation is measurably slow, "
                      "Crameri et al. 2012): lower the air's viscosity or thicken its layer", StickyAirWarning,
                      stacklevel=2)


__all__ = ["FreeSurfaceConfig", "StickyAirCriterion", "StickyAirWarning", "sticky_air_criterion",
           "check_free_surface", "CRITERION_LIMIT"]
