"""Heat-flow diagnostics of the energy equation: boundary fluxes, Nusselt number, heat content.

The boundary fluxes are computed exactly as the discrete equations of
:mod:`fdmm.energy` see them (outward positive), so that for every step
``heat_content(T) - heat_content(T_old) = dt * (sum(V H) - sum(heat_flow))`` to
solver tolerance. :func:`nusselt` is the convective Nusselt number, the mean
surface heat flux over the conductive flux ``k_ref dT / Ly`` of the box.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fdmm.boundary import TemperatureBCs
from fdmm.conduction import EnergyInputError, boundary_sides, check_bcs, energy_field, face_conductivity, side_heat
from fdmm.grid import Grid


def boundary_flux(T: np.ndarray, k: Any, bcs: "TemperatureBCs", grid: Grid,
                  face_mean: str = "harmonic") -> dict[str, np.ndarray]:
    """Outward heat flux density on every boundary face, as the discrete equations see it.

    Parameters
    ----------
    T : ndarray, shape ``grid.shape("centres")``
    k : float, ndarray at centres, or (kx, ky) at the vx/vy points
        As for :func:`face_conductivity`.
    bcs : TemperatureBCs
    grid : Grid
    face_mean : {"harmonic", "arithmetic"}

    Returns
    -------
    dict
        ``{"left", "right"}``: arrays of length ``ny - 1`` (at ``yc``);
        ``{"bottom", "top"}``: arrays of length ``nx - 1`` (at ``xc``). Units of
        ``k T / length`` (W m^-2), positive **out of** the domain.
    """
    bcs = check_bcs(bcs)
    T = energy_field(grid, "T (temperature at cell centres)", T, "centres")
    kx, ky = face_conductivity(grid, k, face_mean)
    return {s: side_heat(d, T) / d.length for s, d in boundary_sides(grid, bcs, kx, ky).items()}


def heat_flow(T: np.ndarray, k: Any, bcs: "TemperatureBCs", grid: Grid,
              face_mean: str = "harmonic") -> dict[str, float]:
    """Total outward heat flow through each side (W per unit depth in SI units).

    The sum over the faces of :func:`boundary_flux` times the face lengths, i.e.
    exactly the boundary terms of the discrete heat balance: in a steady state
    ``sum(heat_flow(...).values()) == sum(H) dx dy`` to solver tolerance.

    Parameters
    ----------
    T, k, bcs, grid, face_mean
        As for :func:`boundary_flux`.

    Returns
    -------
    dict
        ``{"left": Q, "right": Q, "bottom": Q, "top": Q}``, positive out of the domain.
    """
    bcs = check_bcs(bcs)
    T = energy_field(grid, "T (temperature at cell centres)", T, "centres")
    kx, ky = face_conductivity(grid, k, face_mean)
    return {s: float(side_heat(d, T).sum()) for s, d in boundary_sides(grid, bcs, kx, ky).items()}


def nusselt(T: np.ndarray, k: Any, bcs: "TemperatureBCs", grid: Grid, side: str = "top",
            delta_T: float | None = None, k_ref: float | None = None, face_mean: str = "harmonic") -> float:
    """Nusselt number: mean heat flux through ``side`` over the conductive flux of the box.

    ``Nu_top = (Q_top / Lx) / (k_ref delta_T / Ly)`` and
    ``Nu_bottom = (-Q_bottom / Lx) / (k_ref delta_T / Ly)``, with ``Q`` the outward
    :func:`heat_flow` (heat leaves through the top and enters through the
    bottom of a box heated from below, so both are positive there, and a purely
    conductive linear profile gives ``Nu = 1`` exactly). For a unit box with
    ``T_bottom = 1, T_top = 0, k = 1`` this is the Blankenbach et al. (1989)
    ``Nu = -int dT/dy(top) dx``.

    Parameters
    ----------
    T : ndarray, shape ``grid.shape("centres")``
    k : float, ndarray or (kx, ky)
        Conductivity, as for :func:`face_conductivity`.
    bcs : TemperatureBCs
    grid : Grid
    side : {"top", "bottom"}
    delta_T : float, optional
        Temperature difference across the box. Default: the mean bottom minus the
        mean top temperature (both sides must then be ``fixed``).
    k_ref : float, optional
        Reference conductivity. Default: ``k`` itself when it is uniform; required
        when ``k`` varies.
    face_mean : {"harmonic", "arithmetic"}

    Returns
    -------
    float
    """
    if side not in ("top", "bottom"):
        raise EnergyInputError(f"nusselt side must be 'top' or 'bottom', got {side!r}")
    bcs = check_bcs(bcs)
    if delta_T is None:
        if bcs.bottom.kind != "fixed" or bcs.top.kind != "fixed":
            raise EnergyInputError("nusselt needs delta_T unless the bottom and top temperatures are both fixed "
                                   f"(got bottom={bcs.bottom.kind!r}, top={bcs.top.kind!r})")
        tb = bcs.bottom.evaluate(grid.xc, np.full(grid.nx - 1, grid.y0), "bottom").mean()
        tt = bcs.top.evaluate(grid.xc, np.full(grid.nx - 1, grid.y1), "top").mean()
        delta_T = float(tb - tt)
    if delta_T == 0 or not np.isfinite(delta_T):
        raise EnergyInputError(f"nusselt needs a finite non-zero delta_T, got {delta_T!r}")
    if k_ref is None:
        kx, ky = face_conductivity(grid, k, face_mean)
        kmin = min(kx.min(), ky.min())
        kmax = max(kx.max(), ky.max())
        if kmax - kmin > 1e-12 * kmax:
            raise EnergyInputError("nusselt: k varies over the grid; pass the reference conductivity k_ref")
        k_ref = float(kmax)
    q = heat_flow(T, k, bcs, grid, face_mean)[side] / grid.lx
    sign = 1.0 if side == "top" else -1.0
    return float(sign * q / (k_ref * delta_T / grid.ly))


def heat_content(T: np.ndarray, rhocp: Any, grid: Grid) -> float:
    """Heat content ``sum(rhoCp T) dx dy`` (J per unit depth, relative to T = 0).

    Parameters
    ----------
    T : ndarray, shape ``grid.shape("centres")``
    rhocp : float or ndarray at centres
        Volumetric heat capacity ``rho Cp``.
    grid : Grid

    Returns
    -------
    float
    """
    T = energy_field(grid, "T (temperature at cell centres)", T, "centres")
    rc = energy_field(grid, "rhocp (volumetric heat capacity at cell centres)", rhocp, "centres", positive=True)
    return float(np.sum(rc * T) * grid.dx * grid.dy)


__all__ = ["boundary_flux", "heat_flow", "nusselt", "heat_content"]
