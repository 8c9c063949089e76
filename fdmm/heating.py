"""Heating terms of the energy equation (paper eqs. 6c-6e), evaluated at cell centres.

Each term is a small class that **declares the fields it needs** in ``requires``
(with their grid locations in ``locations``) and raises :class:`HeatingInputError`
naming the term and every missing or malformed field. :func:`total_heating` sums
a list of terms into the ``H`` passed to :meth:`fdmm.energy.EnergySolver.step`.

Field names (a mapping ``name -> array``; scalars broadcast):

========== ========== ===================================================
name       location   meaning
========== ========== ===================================================
``Hr``     centres    radiogenic heat production per volume (W m^-3)
``vx``     vx         x velocity (staggered, as :class:`fdmm.stokes.StokesSolution`)
``vy``     vy         y velocity
``eta_s``  nodes      shear viscosity
``eta_n``  centres    normal viscosity
``T``      centres    temperature (absolute, K, for the adiabatic term)
``alpha``  centres    thermal expansivity
``rho``    centres    density
``P``      centres    total pressure (dynamic + lithostatic)
``stokes`` --         a :class:`~fdmm.stokes.StokesSolution`; supplies ``vx``, ``vy``
                      (and its grid) when those are not given separately
========== ========== ===================================================

The terms
---------
:class:`Radiogenic`
    ``Hr``, given per cell.
:class:`ShearHeating`
    ``Hs = tau_xx e_xx + tau_yy e_yy + 2 tau_xy e_xy`` (eq. 6e), staggered as the
    Stokes solver is: ``tau_xx e_xx + tau_yy e_yy = 2 eta_n (e_xx^2 + e_yy^2)`` at
    the centres with ``e_xx = dvx/dx``, ``e_yy = dvy/dy``; ``2 tau_xy e_xy =
    4 eta_s e_xy^2`` at the basic nodes with ``e_xy = (dvx/dy + dvy/dx) / 2``;
    the **product** is averaged from the four nodes around each centre (not the
    factors), which keeps ``Hs >= 0`` and equal to the viscous dissipation of
    the discrete Stokes equations.
:class:`AdiabaticHeating`
    ``Ha = alpha T v . grad P`` (eq. 6d). ``form="pressure"``: ``grad P`` of the
    given total pressure, each velocity component multiplied by the pressure
    difference across its own face (both at the vx or vy point) and the two face
    products averaged to the centre. ``form="hydrostatic"``: ``grad P = rho g``,
    so ``Ha = alpha T rho (v . g)``; with y up and ``g = (0, -g0)`` this is
    ``Ha = -alpha T rho g0 vy``: a sinking parcel (``vy < 0``) is compressed and
    heats up, a rising one cools.
"""

from __future__ import annotations

from typing import Any, ClassVar, Iterable, Mapping

import numpy as np

from fdmm.boundary import VelocityBCs
from fdmm.conduction import EnergyInputError, energy_field
from fdmm.grid import Grid
from fdmm.invariants import shear_strain_rate_nodes


class HeatingInputError(EnergyInputError):
    """A heating term lacks a field it requires, or a field has the wrong shape or values."""


def _resolve(fields: Mapping[str, Any]) -> dict[str, Any]:
    """Copy ``fields``, filling ``vx``/``vy`` from a ``stokes`` solution when not given."""
    out = dict(fields)
    sol = out.get("stokes")
    if sol is not None:
        for name in ("vx", "vy"):
            if name not in out:
                if not hasattr(sol, name):
                    raise HeatingInputError(f"fields['stokes'] must be a StokesSolution (with vx, vy), "
                                            f"got {type(sol).__name__}")
                out[name] = getattr(sol, name)
    return out


def _grid_of(fields: Mapping[str, Any], grid: Grid | None) -> Grid:
    if grid is not None:
        return grid
    sol = fields.get("stokes")
    if sol is not None and isinstance(getattr(sol, "grid", None), Grid):
        return sol.grid
    raise HeatingInputError("no grid: pass grid=..., or a StokesSolution as fields['stokes']")


class HeatingTerm:
    """Base class of the heating terms.

    Subclasses set ``name``, ``description``, ``requires`` (field names) and
    ``locations`` (the grid location of each) and implement :meth:`_compute`.

    Attributes
    ----------
    name : str
    description : str
    requires : tuple of str
        The fields :meth:`evaluate` needs.
    locations : dict
        Grid location of each required field.
    """

    name: ClassVar[str] = "base"
    description: ClassVar[str] = "abstract heating term"
    requires: tuple[str, ...] = ()
    locations: dict[str, str] = {}

    def check(self, fields: Mapping[str, Any], grid: Grid) -> dict[str, np.ndarray]:
        """Validate the required fields and return them as arrays at their locations.

        Raises
        ------
        HeatingInputError
            Names the term and every missing field, or the first malformed one.
        """
        fields = _resolve(fields)
        missing = [f for f in self.requires if f not in fields or fields[f] is None]
        if missing:
            need = ", ".join(f"{f} (at {self.locations[f]})" for f in missing)
            raise HeatingInputError(f"heating term {self.name!r} requires the field(s) {need}, which are missing; "
                                    f"it needs {', '.join(self.requires)}; given: {', '.join(sorted(fields)) or 'none'}")
        out = {}
        for f in self.requires:
            out[f] = energy_field(grid, f"{f} (for heating term {self.name!r})", fields[f], self.locations[f],
                               error=HeatingInputError)
        return out

    def evaluate(self, fields: Mapping[str, Any], grid: Grid | None = None) -> np.ndarray:
        """The volumetric heating at the cell centres.

        Parameters
        ----------
        fields : mapping
            Field name -> array (see the module table); must contain :attr:`requires`.
        grid : Grid, optional
            Default: the grid of ``fields["stokes"]``.

        Returns
        -------
        ndarray, shape ``grid.shape("centres")``
        """
        grid = _grid_of(fields, grid)
        return self._compute(self.check(fields, grid), grid)

    __call__ = evaluate

    def _compute(self, f: dict[str, np.ndarray], grid: Grid) -> np.ndarray:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} requires={self.requires}>"


class Radiogenic(HeatingTerm):
    """Radiogenic heat production ``Hr`` (eq. 6c), given per cell (field ``Hr`` at centres)."""

    name = "radiogenic"
    description = "radiogenic heat production Hr per unit volume, given at cell centres"
    requires = ("Hr",)
    locations = {"Hr": "centres"}

    def _compute(self, f, grid):
        return f["Hr"].copy()


class ShearHeating(HeatingTerm):
    """Viscous (shear) heating ``Hs = tau_xx e_xx + tau_yy e_yy + 2 tau_xy e_xy`` (eq. 6e).

    Normal part ``2 eta_n (e_xx^2 + e_yy^2)`` at the centres (``tau_xx = 2 eta_n
    dvx/dx`` as in the Stokes assembly); shear part ``2 tau_xy e_xy`` with
    ``tau_xy = 2 eta_s e_xy`` at the basic nodes, the product averaged from the
    four corner nodes of each cell.

    Parameters
    ----------
    velocity_bcs : fdmm.boundary.VelocityBCs, optional
        Stokes boundary conditions, for ``e_xy`` on boundary nodes (see
        :func:`fdmm.invariants.shear_strain_rate_nodes`). Default: copy the interior neighbour.

    Notes
    -----
    Requires ``vx``, ``vy`` (or a ``stokes`` solution), ``eta_s`` at nodes and
    ``eta_n`` at centres.
    """

    name = "shear"
    description = "viscous dissipation tau:e, normal part at centres, shear part at nodes averaged"
    requires = ("vx", "vy", "eta_s", "eta_n")
    locations = {"vx": "vx", "vy": "vy", "eta_s": "nodes", "eta_n": "centres"}

    def __init__(self, velocity_bcs: VelocityBCs | None = None):
        if velocity_bcs is not None and not isinstance(velocity_bcs, VelocityBCs):
            raise HeatingInputError(f"velocity_bcs must be a fdmm.boundary.VelocityBCs or None, "
                                    f"got {type(velocity_bcs).__name__}")
        self.velocity_bcs = velocity_bcs

    def _compute(self, f, grid):
        vx, vy = f["vx"], f["vy"]
        exx = (vx[:, 1:] - vx[:, :-1]) / grid.dx
        eyy = (vy[1:, :] - vy[:-1, :]) / grid.dy
        normal = 2.0 * f["eta_n"] * (exx * exx + eyy * eyy)
        exy = shear_strain_rate_nodes(grid, vx, vy, self.velocity_bcs)
        s = 4.0 * f["eta_s"] * exy * exy  # 2 tau_xy e_xy at the nodes
        shear = 0.25 * (s[:-1, :-1] + s[:-1, 1:] + s[1:, :-1] + s[1:, 1:])
        return normal + shear


class AdiabaticHeating(HeatingTerm):
    """Adiabatic heating ``Ha = alpha T v . grad P`` (eq. 6d) at the cell centres.

    Parameters
    ----------
    form : {"hydrostatic", "pressure"}
        ``"hydrostatic"``: ``grad P = rho g``, ``Ha = alpha T rho (v . g)`` with the
        velocity averaged to the centres (requires ``alpha, T, rho, vx, vy``).
        ``"pressure"``: ``grad P`` from the total pressure field ``P`` at the centres
        (requires ``alpha, T, P, vx, vy``): ``vx (P_E - P_W) / dx`` on each vertical
        face, ``vy (P_N - P_S) / dy`` on each horizontal face, the two faces of a
        cell averaged; on a boundary face the gradient of the neighbouring
        interior face is used.
    gravity : (float, float)
        Gravity vector ``(gx, gy)`` for the hydrostatic form (y up: ``(0, -g0)``);
        required there, since its magnitude depends on the units.

    Notes
    -----
    ``T`` is the temperature of the previous step (explicit in the heating) and
    must be absolute (K). With y up and ``g = (0, -g0)``,
    ``Ha = -alpha T rho g0 vy``: positive (heating) for sinking material.
    """

    name = "adiabatic"
    description = "adiabatic heating alpha T v.grad(P), hydrostatic (rho g) or from the total pressure"
    requires = ("alpha", "T", "rho", "vx", "vy")  # hydrostatic form; an instance sets its own
    locations = {"alpha": "centres", "T": "centres", "rho": "centres", "P": "centres", "vx": "vx", "vy": "vy"}
    FORMS: ClassVar[tuple[str, ...]] = ("hydrostatic", "pressure")

    def __init__(self, form: str = "hydrostatic", gravity: tuple[float, float] | None = None):
        if form not in self.FORMS:
            raise HeatingInputError(f"unknown adiabatic heating form {form!r}; allowed: {', '.join(self.FORMS)}")
        self.form = form
        if form == "hydrostatic":
            if gravity is None:
                raise HeatingInputError("AdiabaticHeating(form='hydrostatic') needs gravity=(gx, gy), "
                                        "e.g. (0.0, -9.81) in SI units with y up")
            try:
                gx, gy = (float(v) for v in gravity)
            except (TypeError, ValueError):
                raise HeatingInputError(f"gravity must be a pair of numbers (gx, gy), got {gravity!r}") from None
            if not (np.isfinite(gx) and np.isfinite(gy)):
                raise HeatingInputError(f"gravity must be finite, got {gravity!r}")
            self.gravity = (gx, gy)
            self.requires = ("alpha", "T", "rho", "vx", "vy")
        else:
            self.gravity = None
            self.requires = ("alpha", "T", "P", "vx", "vy")

    def _compute(self, f, grid):
        vx, vy = f["vx"], f["vy"]
        if self.form == "hydrostatic":
            gx, gy = self.gravity
            u = 0.5 * (vx[:, 1:] + vx[:, :-1])
            v = 0.5 * (vy[1:, :] + vy[:-1, :])
            vdotgradp = f["rho"] * (u * gx + v * gy)
        else:
            P = f["P"]
            dpx = np.empty(grid.shape("vx"))
            dpx[:, 1:-1] = (P[:, 1:] - P[:, :-1]) / grid.dx
            dpx[:, 0], dpx[:, -1] = dpx[:, 1], dpx[:, -2]
            dpy = np.empty(grid.shape("vy"))
            dpy[1:-1, :] = (P[1:, :] - P[:-1, :]) / grid.dy
            dpy[0, :], dpy[-1, :] = dpy[1, :], dpy[-2, :]
            fx = vx * dpx
            fy = vy * dpy
            vdotgradp = 0.5 * (fx[:, 1:] + fx[:, :-1]) + 0.5 * (fy[1:, :] + fy[:-1, :])
        return f["alpha"] * f["T"] * vdotgradp


def total_heating(terms: Iterable[HeatingTerm], fields: Mapping[str, Any], grid: Grid | None = None) -> np.ndarray:
    """Sum of the heating terms at the cell centres: the ``H`` of the energy step.

    Parameters
    ----------
    terms : iterable of HeatingTerm
    fields : mapping
        Every field some term requires (see the module table).
    grid : Grid, optional
        Default: the grid of ``fields["stokes"]``.

    Returns
    -------
    ndarray, shape ``grid.shape("centres")``

    Raises
    ------
    HeatingInputError
        A term lacks a field (names the term and the field), or a field is malformed.
    """
    grid = _grid_of(fields, grid)
    H = grid.zeros("centres")
    for term in terms:
        if not isinstance(term, HeatingTerm):
            raise HeatingInputError(f"heating terms must be HeatingTerm instances, got {term!r}")
        H += term.evaluate(fields, grid)
    return H


__all__ = ["HeatingTerm", "HeatingInputError", "Radiogenic", "ShearHeating", "AdiabaticHeating",
           "total_heating"]
