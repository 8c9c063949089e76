"""SolVI: a circular inclusion (viscosity 1e3) in pure shear, analytic velocity on all sides.

The analytic solution is :mod:`verification.analytic.solvi` (Schmid & Podladchikov
2003). The conforming finite-element mesh is the block-structured
:func:`verification.fe.meshes.solvi_fitted_mesh`; the report runs two radii.
"""

from __future__ import annotations

import numpy as np

from fdmm.verification.analytic import solvi as analytic
from fdmm.verification.cases import Case, FEProblem, register


def conforming_mesh(n: int, radius=0.2, eta_matrix=1.0, eta_inclusion=1e3, strain_rate=-1.0):
    """The interface-fitted mesh :func:`verification.fe.meshes.solvi_fitted_mesh`.

    Parameters
    ----------
    n : int
        Resolution.
    radius, eta_matrix, eta_inclusion, strain_rate : float
        Case parameters.

    Returns
    -------
    verification.fe.meshes.QuadMesh
        ``region`` 1 inside the circle, 0 outside.
    """
    from fdmm.verification.fe.meshes import solvi_fitted_mesh

    return solvi_fitted_mesh(n, radius, half_width=analytic.DOMAIN[1])


def region_viscosity(region, radius=0.2, eta_matrix=1.0, eta_inclusion=1e3, strain_rate=-1.0):
    """Viscosity of each region index of :func:`conforming_mesh` (0 matrix, 1 inclusion).

    Parameters
    ----------
    region : array_like of int
    radius, eta_matrix, eta_inclusion, strain_rate : float
        Case parameters.

    Returns
    -------
    numpy.ndarray
    """
    return np.where(np.asarray(region) == 1, eta_inclusion, eta_matrix).astype(float)


def ufl_materials(ufl, x, radius=0.2, eta_matrix=1.0, eta_inclusion=1e3, strain_rate=-1.0):
    """Viscosity as a UFL expression (the analytic module's ``<=`` rule); no body force.

    Parameters
    ----------
    ufl : module
        The ``ufl`` package of the DOLFINx installation.
    x : ufl.SpatialCoordinate
    radius, eta_matrix, eta_inclusion, strain_rate : float
        Case parameters.

    Returns
    -------
    (eta, None, eta_np)
        UFL viscosity, no density, and the numpy viscosity of points ``(3, N)``.
    """
    r2 = radius ** 2

    def eta_np(p):
        return np.where(p[0] ** 2 + p[1] ** 2 <= r2, eta_inclusion, eta_matrix)

    eta = ufl.conditional(ufl.le(x[0] ** 2 + x[1] ** 2, r2), eta_inclusion, eta_matrix)
    return eta, None, eta_np


CASE = register(Case(
    name="solvi", title="SolVI",
    description="circular inclusion 1e3 in pure shear, analytic velocity on all sides (Schmid & Podladchikov 2003)",
    domain=analytic.DOMAIN, defaults={"radius": 0.2, "eta_matrix": 1.0, "eta_inclusion": 1e3, "strain_rate": -1.0},
    solution=analytic.solvi, eta=analytic.viscosity, rho=analytic.density, boundary="exact_velocity",
    fe=FEProblem(ufl_materials, conforming_mesh, region_viscosity),
    variants=({"radius": 0.2}, {"radius": 0.5}),
    # the x axis through the inclusion
    profile_line=("y", 0.0),
    param_symbols={"radius": "R"},
))
