"""Conduction on the staggered grid: face conductivities and the heat exchange of the four sides.

Shared by the energy solver (:mod:`fdmm.energy`), which assembles these terms, and its
heat-flow diagnostics (:mod:`fdmm.heat_flow`), which evaluate them on a temperature field;
the errors of the energy equation's inputs live here for the same reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from fdmm.boundary import SIDES, BoundaryConditionError, TemperatureBC, TemperatureBCs
from fdmm.grid import Grid, as_field

#: Allowed means for conductivities on faces, from values at centres.
FACE_MEANS: tuple[str, ...] = ("harmonic", "arithmetic")


class EnergyInputError(ValueError):
    """Invalid field, boundary condition or option for the energy solver; the message names it."""


class EnergySolveError(RuntimeError):
    """The linear solve of the energy equation failed or returned an unusable result."""


class EnergyConvergenceError(EnergySolveError):
    """A nonlinear (Picard) iteration did not converge within ``maxiter`` iterations."""


# --------------------------------------------------------------------- validation
def energy_field(grid: Grid, name: str, arr: Any, location: str, positive: bool = False,
              error: type[Exception] = EnergyInputError) -> np.ndarray:
    """:func:`fdmm.grid.as_field` raising :class:`EnergyInputError` by default."""
    return as_field(grid, name, arr, location, positive, error)


def face_conductivity(grid: Grid, k: Any, mean: str = "harmonic") -> tuple[np.ndarray, np.ndarray]:
    """Conductivity on the x-faces (vx points) and y-faces (vy points).

    Parameters
    ----------
    grid : Grid
    k : float, ndarray or (ndarray, ndarray)
        A scalar, an array at the cell centres (shape ``grid.shape("centres")``), or
        a pair ``(kx, ky)`` already at the vx and vy points (returned validated).
    mean : {"harmonic", "arithmetic"}
        Mean of the two neighbouring centre values forming an interior face value.
        Boundary faces take the value of their only neighbour.

    Returns
    -------
    kx : ndarray, shape ``grid.shape("vx")``
    ky : ndarray, shape ``grid.shape("vy")``

    Raises
    ------
    EnergyInputError
        Wrong shape, non-finite or non-positive values, unknown ``mean``.
    """
    if mean not in FACE_MEANS:
        raise EnergyInputError(f"unknown face mean {mean!r}; allowed: {', '.join(FACE_MEANS)}")
    if isinstance(k, (tuple, list)):
        if len(k) != 2:
            raise EnergyInputError("k as a sequence must be the pair (kx at vx points, ky at vy points), "
                                   f"got {len(k)} items")
        kx = energy_field(grid, "kx (conductivity at vx points / x-faces)", k[0], "vx", positive=True)
        ky = energy_field(grid, "ky (conductivity at vy points / y-faces)", k[1], "vy", positive=True)
        return kx, ky
    kc = energy_field(grid, "k (conductivity at cell centres)", k, "centres", positive=True)
    kx = np.empty(grid.shape("vx"))
    ky = np.empty(grid.shape("vy"))
    a, b = kc[:, :-1], kc[:, 1:]
    kx[:, 1:-1] = 2.0 * a * b / (a + b) if mean == "harmonic" else 0.5 * (a + b)
    kx[:, 0], kx[:, -1] = kc[:, 0], kc[:, -1]
    a, b = kc[:-1, :], kc[1:, :]
    ky[1:-1, :] = 2.0 * a * b / (a + b) if mean == "harmonic" else 0.5 * (a + b)
    ky[0, :], ky[-1, :] = kc[0, :], kc[-1, :]
    return kx, ky


# ------------------------------------------------------------------ boundary terms
@dataclass(frozen=True)
class BoundarySide:
    """Discrete data of one side: its cells, kind, conductance and prescribed values per face."""

    kind: str
    cells: tuple            # index expression into a (ny-1, nx-1) array
    length: float           # face length (dy on left/right, dx on bottom/top)
    conductance: np.ndarray  # 2 k_b length / d (fixed sides), zeros otherwise
    value: np.ndarray        # T_b (fixed), outward q (flux), zeros (insulating)


def boundary_sides(grid: Grid, bcs: "TemperatureBCs", kx: np.ndarray, ky: np.ndarray) -> dict[str, BoundarySide]:
    """The discrete data of each side for conditions ``bcs`` and face conductivities ``kx``, ``ky``."""
    g = grid
    geo = {
        "left": ((slice(None), 0), np.full(g.ny - 1, g.x0), g.yc, kx[:, 0], g.dy, g.dx),
        "right": ((slice(None), -1), np.full(g.ny - 1, g.x1), g.yc, kx[:, -1], g.dy, g.dx),
        "bottom": ((0, slice(None)), g.xc, np.full(g.nx - 1, g.y0), ky[0, :], g.dx, g.dy),
        "top": ((-1, slice(None)), g.xc, np.full(g.nx - 1, g.y1), ky[-1, :], g.dx, g.dy),
    }
    out = {}
    for side in SIDES:
        cells, x, y, kb, length, d = geo[side]
        bc: TemperatureBC = getattr(bcs, side)
        try:
            value = bc.evaluate(x, y, side)
        except BoundaryConditionError as exc:
            raise EnergyInputError(str(exc)) from None
        cond = 2.0 * kb * length / d if bc.kind == "fixed" else np.zeros_like(kb)
        out[side] = BoundarySide(bc.kind, cells, length, cond, value)
    return out


def side_heat(side: BoundarySide, T: np.ndarray) -> np.ndarray:
    """Outward heat flow through each boundary face of ``side`` (W per unit depth)."""
    if side.kind == "fixed":
        return side.conductance * (T[side.cells] - side.value)
    if side.kind == "flux":
        return side.value * side.length
    return np.zeros_like(side.value)


def check_bcs(bcs: Any) -> "TemperatureBCs":
    """``bcs`` as :class:`~fdmm.boundary.TemperatureBCs` (``None``: insulating everywhere; a mapping side -> condition)."""
    if bcs is None:
        return TemperatureBCs()
    if isinstance(bcs, TemperatureBCs):
        return bcs
    if isinstance(bcs, Mapping):
        try:
            return TemperatureBCs.from_mapping(bcs)
        except BoundaryConditionError as exc:  # the solver's inputs fail as EnergyInputError
            raise EnergyInputError(str(exc)) from None
    raise EnergyInputError(f"bcs must be a TemperatureBCs or a mapping side -> condition, got {type(bcs).__name__}")
