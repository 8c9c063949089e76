"""Heat-flow diagnostics of the energy equation: boundary fluxes, Nusselt number, heat content.

Two estimates of the heat flux through a fixed-temperature wall (on fixed-flux and
insulating walls both are the prescribed flux, exact):

* **The discrete flux** (:func:`boundary_flux`, :func:`heat_flow`, and
  :func:`nusselt` by default, ``order=1``): the boundary term exactly as the
  discrete equations of :mod:`fdmm.energy` see it (outward positive),
  ``k_b (T_1 - T_w) / (h/2)`` through the wall value and the first cell centre.
  It makes the bookkeeping exact: for every step
  ``heat_content(T) - heat_content(T_old) = dt * (sum(V H) - sum(heat_flow))`` to
  solver tolerance (the energy step's ``heat_flow``, the diagnostics'
  ``heat_flow_<side>``). On point values of a smooth field it is the gradient a
  quarter cell inside, first order: error ``T''(0) h / 4 + T'''(0) h^2 / 24``. But
  ``T''`` vanishes at a fixed-temperature wall of convection without heat sources
  and with constant ``k`` (no flow through the wall, no change along it), and in
  the solver's own steady conductive solution the first centre is off by about
  ``-T''(0) h^2 / 8``, which cancels the first-order term: there it is second order.
* **The quadratic wall gradient** (:func:`wall_heat_flux`, :func:`wall_heat_flow`,
  ``nusselt(..., order=2)``): the slope at the wall of the quadratic through
  ``T_w`` (distance 0), ``T_1`` (``h/2``) and ``T_2`` (``3h/2``),
  ``dT/ds = (-8 T_w + 9 T_1 - T_2) / (3 h)`` (``s`` the distance into the
  domain, ``h`` the cell size normal to the wall; the grid is uniform), times the
  conductivity the discrete equations use on that boundary face (the boundary
  cell's). Second order on point values of any smooth field, error
  ``-T'''(0) h^2 / 8``; on the solver's solution the shift of ``T_1`` makes it
  first order wherever ``T''(wall) != 0`` (sources, ``k(T)``). It does not sum to
  the sources of the discrete balance.

Both are exact for a linear profile (a conductive layer has ``Nu = 1`` with either).
Why :func:`nusselt` keeps the discrete flux by default: on Blankenbach et al.'s
case 1a (Nu = 4.884409) it is the closer one, -0.4 % at 33 and +0.1 % at 65 nodes
against +2.1 % and +0.8 % from the quadratic (docs/thermal.md, "Nusselt numbers").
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


#: Per side: index expressions of the first and second row (or column) of cells from the wall.
_WALL_CELLS = {
    "left": ((slice(None), 0), (slice(None), 1)),
    "right": ((slice(None), -1), (slice(None), -2)),
    "bottom": ((0, slice(None)), (1, slice(None))),
    "top": ((-1, slice(None)), (-2, slice(None))),
}


def _check_order(order: Any) -> int:
    if isinstance(order, bool) or order not in (1, 2):
        raise EnergyInputError(f"wall heat-flux order must be 1 (the discrete flux) or 2, got {order!r}")
    return int(order)


def wall_heat_flux(T: np.ndarray, k: Any, bcs: "TemperatureBCs", grid: Grid, face_mean: str = "harmonic",
                   order: int = 2) -> dict[str, np.ndarray]:
    """Outward heat flux density on every boundary face, from a second-order wall gradient.

    On a fixed-temperature side the flux is ``k_b (-8 T_w + 9 T_1 - T_2) / (3 h)``: the
    slope at the wall of the quadratic through the wall value and the first two cell
    centres along the normal (at ``h/2`` and ``3h/2``), times the boundary-face
    conductivity ``k_b`` of the discrete equations; its error on point values of a
    smooth field is ``-k T'''(0) h^2 / 8`` (on the solver's own solution: module docstring).
    Fixed-flux and insulating sides give their prescribed flux, as :func:`boundary_flux`.
    This is not the boundary term of the discrete equations; for the exact heat
    balance use :func:`boundary_flux` / :func:`heat_flow` (see the module docstring).

    Parameters
    ----------
    T, k, bcs, grid, face_mean
        As for :func:`boundary_flux`.
    order : {2, 1}
        2: the quadratic gradient above; 1: :func:`boundary_flux` itself, the
        one-sided difference ``k_b (T_1 - T_w) / (h/2)`` (first order on point
        values; see the module docstring for where it is second order).

    Returns
    -------
    dict
        As :func:`boundary_flux`: ``{"left", "right"}`` arrays at ``yc``, ``{"bottom",
        "top"}`` arrays at ``xc``, positive **out of** the domain.

    Raises
    ------
    EnergyInputError
        Invalid field, conditions or ``order``.
    """
    order = _check_order(order)
    out = boundary_flux(T, k, bcs, grid, face_mean)
    if order == 1:
        return out
    bcs = check_bcs(bcs)
    T = energy_field(grid, "T (temperature at cell centres)", T, "centres")
    kx, ky = face_conductivity(grid, k, face_mean)
    k_wall = {"left": kx[:, 0], "right": kx[:, -1], "bottom": ky[0, :], "top": ky[-1, :]}
    for side, data in boundary_sides(grid, bcs, kx, ky).items():
        if data.kind == "fixed":
            first, second = _WALL_CELLS[side]
            h = grid.dx if side in ("left", "right") else grid.dy
            out[side] = k_wall[side] * (9.0 * T[first] - T[second] - 8.0 * data.value) / (3.0 * h)
    return out


def wall_heat_flow(T: np.ndarray, k: Any, bcs: "TemperatureBCs", grid: Grid, face_mean: str = "harmonic",
                   order: int = 2) -> dict[str, float]:
    """Total outward heat flow through each side from the second-order wall gradient.

    The sum of :func:`wall_heat_flux` times the face lengths. With ``order=1`` it
    is :func:`heat_flow`, the discrete (conservative) boundary flow.

    Parameters
    ----------
    T, k, bcs, grid, face_mean, order
        As for :func:`wall_heat_flux`.

    Returns
    -------
    dict
        ``{"left": Q, "right": Q, "bottom": Q, "top": Q}``, positive out of the domain.
    """
    if _check_order(order) == 1:
        return heat_flow(T, k, bcs, grid, face_mean)
    q = wall_heat_flux(T, k, bcs, grid, face_mean, order)
    return {s: float(v.sum() * (grid.dy if s in ("left", "right") else grid.dx)) for s, v in q.items()}


def nusselt(T: np.ndarray, k: Any, bcs: "TemperatureBCs", grid: Grid, side: str = "top",
            delta_T: float | None = None, k_ref: float | None = None, face_mean: str = "harmonic",
            order: int = 1) -> float:
    """Nusselt number: mean heat flux through ``side`` over the conductive flux of the box.

    ``Nu_top = (Q_top / Lx) / (k_ref delta_T / Ly)`` and
    ``Nu_bottom = (-Q_bottom / Lx) / (k_ref delta_T / Ly)``, with ``Q`` the outward
    :func:`wall_heat_flow` (heat leaves through the top and enters through the
    bottom of a box heated from below, so both are positive there, and a purely
    conductive linear profile gives ``Nu = 1`` exactly with either ``order``).
    ``order=1`` (default, the diagnostics' ``nu_top``, ``nu_bottom``): the discrete
    flux :func:`heat_flow`, whose ``Nu_top - Nu_bottom`` is exactly the discrete
    sources; ``order=2``: the quadratic wall gradient of :func:`wall_heat_flux`.
    Which is the more accurate depends on the field (module docstring). For a unit box with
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
    order : {1, 2}
        Wall heat-flux estimate, as for :func:`wall_heat_flux` (default 1 here).

    Returns
    -------
    float
    """
    order = _check_order(order)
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
    q = wall_heat_flow(T, k, bcs, grid, face_mean, order)[side] / grid.lx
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


__all__ = ["boundary_flux", "heat_flow", "wall_heat_flux", "wall_heat_flow", "nusselt", "heat_content"]
