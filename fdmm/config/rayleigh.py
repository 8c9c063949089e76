"""The Rayleigh number of a thermal model, from its background material, temperatures and box.

Nondimensional models may be given by it (``physics.rayleigh``): gravity is then
derived when the file is read (docs/thermal.md).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from fdmm.laws import MaterialError, ThermalExpansion
from fdmm.materials import reference_density


def rayleigh_reference(material, temperature: Mapping,
                       x0: float, x1: float, y0: float, y1: float) -> dict[str, float]:
    """Reference values of the Rayleigh number ``Ra = rho0 alpha |g| dT H^3 / (kappa0 eta0)``.

    ``rho0``, ``alpha``: the material's ``thermal_expansion`` density law; ``dT``: mean
    bottom minus mean top temperature (both sides ``fixed``); ``H = y1 - y0``;
    ``eta0`` and ``kappa0 = k / (rho_ref Cp)``: the material's laws at the top temperature,
    ``rho_ref`` the density of ``rho Cp`` (``rho0``, or the material's ``reference_density`` in a
    Boussinesq model, :func:`fdmm.materials.reference_density`).
    Returns those values and ``scale = Ra / |g|``; raises ``ValueError`` saying what is missing.

    Parameters
    ----------
    material : fdmm.config.sections.MaterialConfig
        The background material.
    temperature : mapping of side to fdmm.config.sides.TemperatureSideConfig
    x0, x1, y0, y1 : float
        The box.

    Returns
    -------
    dict of str to float
    """
    dens = material.density
    if not isinstance(dens, ThermalExpansion) or not dens.alpha > 0:
        raise ValueError(f"a Rayleigh number needs thermal buoyancy: the background material "
                         f"{material.name!r} must have density = {{law = \"thermal_expansion\", rho0, alpha > 0}}")
    sides = {}
    for side, y in (("top", y1), ("bottom", y0)):
        bc = temperature[side]
        if bc.kind != "fixed":
            raise ValueError(f"a Rayleigh number needs fixed temperatures on top and bottom "
                             f"(boundary.temperature.{side} is {bc.kind!r})")
        sides[side] = float(np.mean(bc.values(np.linspace(x0, x1, 101), np.full(101, y))))
    dT = sides["bottom"] - sides["top"]
    if not dT > 0:
        raise ValueError(f"a Rayleigh number needs the bottom hotter than the top (got bottom "
                         f"{sides['bottom']:g}, top {sides['top']:g})")
    T = np.array([sides["top"]])
    try:
        eta0 = float(material.viscosity.evaluate(T)[0])
        k0 = float(material.conductivity.evaluate(T)[0])
        cp0 = float(material.heat_capacity.evaluate(T)[0])
    except (MaterialError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot evaluate the reference properties of {material.name!r} at the top "
                         f"temperature {sides['top']:g}: {exc}") from None
    if not (eta0 > 0 and k0 > 0 and cp0 > 0 and math.isfinite(eta0 * k0 * cp0)):
        raise ValueError(f"reference properties of {material.name!r} at the top temperature must be positive "
                         f"(eta0 = {eta0:g}, k = {k0:g}, Cp = {cp0:g})")
    H = y1 - y0
    rho_ref = reference_density(dens, material.reference_density)
    kappa0 = k0 / (rho_ref * cp0)
    scale = dens.rho0 * dens.alpha * dT * H ** 3 / (kappa0 * eta0)
    return {"rho0": dens.rho0, "alpha": dens.alpha, "dT": dT, "H": H, "eta0": eta0, "kappa0": kappa0,
            "rho_ref": rho_ref, "T_top": sides["top"], "scale": scale}


def rayleigh_number(config) -> float:
    """The model's Rayleigh number ``Ra = rho0 alpha |g| dT H^3 / (kappa0 eta0)``.

    Reference values are those of the background material (its ``thermal_expansion``
    density law for ``rho0`` and ``alpha``; viscosity ``eta0`` and diffusivity
    ``kappa0 = k / (rho_ref Cp)`` at the top temperature, :func:`rayleigh_reference`), ``dT`` the bottom minus the top
    temperature and ``H`` the box height. For a nondimensional model given by
    ``physics.rayleigh`` this returns that number (gravity was derived from it);
    for other models (SI too) it is computed from their gravity.

    Parameters
    ----------
    config : fdmm.config.ModelConfig

    Returns
    -------
    float

    Raises
    ------
    ValueError
        The model has no thermal buoyancy or no fixed top and bottom temperatures.
    """
    d = config.domain
    ref = rayleigh_reference(config.material(config.model.background), config.boundary.temperature,
                             d.x0, d.x1, d.y0, d.y1)
    return float(ref["scale"] * math.hypot(*config.physics.gravity))
