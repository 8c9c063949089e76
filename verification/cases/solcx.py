"""SolCx: a vertical viscosity step 1 | 1e6 at ``x = 0.5`` under free slip.

The analytic solution is :mod:`verification.analytic.solcx` (Zhong 1996; Duretz et al.
2011). The conforming finite-element mesh is the uniform one with the step on a grid
line (an even number of cells for ``xc = 0.5``), each cell in one material.
"""

from __future__ import annotations

import numpy as np

from fdmm.verification.analytic import solcx as analytic
from fdmm.verification.cases import Case, FEProblem, register


def conforming_mesh(n: int, eta_a=1.0, eta_b=1e6, xc=0.5):
    """Uniform ``n`` x ``n`` mesh with the step ``x = xc`` on a grid line.

    Parameters
    ----------
    n : int
        Cells per side.
    eta_a, eta_b, xc : float
        Case parameters.

    Returns
    -------
    verification.fe.meshes.QuadMesh
        ``region`` 0 left of the step, 1 right of it.

    Raises
    ------
    ValueError
        If ``xc`` does not fall on a grid line.
    """
    from fdmm.verification.fe.meshes import structured_mesh

    x0, x1 = analytic.DOMAIN[:2]
    mesh = structured_mesh(analytic.DOMAIN, n)
    k = n * (xc - x0) / (x1 - x0)
    if abs(k - round(k)) > 1e-9:
        raise ValueError(f"a conforming mesh needs xc = {xc} on a grid line: "
                         f"n * (xc - x0) / (x1 - x0) = {k} is not an integer")
    cen = mesh.nodes[mesh.cells[:, 4]]
    mesh.region = (np.asarray(cen[:, 0], dtype=float) > xc).astype(int)
    return mesh


def region_viscosity(region, eta_a=1.0, eta_b=1e6, xc=0.5):
    """Viscosity of each region index of :func:`conforming_mesh` (0 left, 1 right).

    Parameters
    ----------
    region : array_like of int
    eta_a, eta_b, xc : float
        Case parameters.

    Returns
    -------
    numpy.ndarray
    """
    return np.where(np.asarray(region) == 1, eta_b, eta_a).astype(float)


def ufl_materials(ufl, x, eta_a=1.0, eta_b=1e6, xc=0.5):
    """Viscosity and density as UFL expressions (the same formulas as the analytic module).

    Parameters
    ----------
    ufl : module
        The ``ufl`` package of the DOLFINx installation.
    x : ufl.SpatialCoordinate
    eta_a, eta_b, xc : float
        Case parameters.

    Returns
    -------
    (eta, rho, eta_np)
        UFL viscosity and density, and the numpy viscosity of points ``(3, N)``.
    """
    rho = -ufl.sin(ufl.pi * x[1]) * ufl.cos(ufl.pi * x[0])

    def eta_np(p):
        return np.where(p[0] <= xc, eta_a, eta_b)

    eta = ufl.conditional(ufl.le(x[0], xc), eta_a, eta_b)
    return eta, rho, eta_np


CASE = register(Case(
    name="solcx", title="SolCx",
    description="viscosity step 1 | 1e6 at x = 0.5, free slip (Zhong 1996; Duretz et al. 2011)",
    domain=analytic.DOMAIN, defaults={"eta_a": 1.0, "eta_b": 1e6, "xc": 0.5},
    solution=analytic.solcx, eta=analytic.viscosity, rho=analytic.density, boundary="free_slip",
    fe=FEProblem(ufl_materials, conforming_mesh, region_viscosity, even_cells=True),
    # y = 0.25 crosses the step where all three fields are non-zero (at y = 0.5 vx and p vanish)
    profile_line=("y", 0.25),
))
