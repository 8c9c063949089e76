"""SolKz: viscosity ``exp(2 B y)`` (contrast 1e6) under free slip.

The analytic solution is :mod:`verification.analytic.solkz` (Revenaugh & Parsons;
Duretz et al. 2011). The viscosity is smooth: no interface, no conforming mesh.
"""

from __future__ import annotations

import numpy as np

from fdmm.verification.analytic import solkz as analytic
from fdmm.verification.cases import Case, FEProblem, register


def ufl_materials(ufl, x, B=analytic.B_DEFAULT):
    """Viscosity and density as UFL expressions (the same formulas as the analytic module).

    Parameters
    ----------
    ufl : module
        The ``ufl`` package of the DOLFINx installation.
    x : ufl.SpatialCoordinate
    B : float
        Viscosity parameter.

    Returns
    -------
    (eta, rho, None)
        UFL viscosity and density; no cell-wise viscosity (smooth field).
    """
    rho = -ufl.sin(2.0 * x[1]) * ufl.cos(3.0 * ufl.pi * x[0])
    eta = ufl.exp(2.0 * B * x[1])
    return eta, rho, None


CASE = register(Case(
    name="solkz", title="SolKz",
    description="viscosity exp(2 B y), contrast 1e6, free slip (Revenaugh & Parsons; Duretz et al. 2011)",
    domain=analytic.DOMAIN, defaults={"B": float(np.log(1e6) / 2)},
    solution=analytic.solkz, eta=analytic.viscosity, rho=analytic.density, boundary="free_slip",
    discontinuous=False, fe=FEProblem(ufl_materials),
    # a vertical line up through the exponential viscosity
    profile_line=("x", 0.25),
))
