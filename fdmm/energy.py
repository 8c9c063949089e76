"""Implicit, conservative finite-difference energy (heat) equation on the staggered grid.

Solves, in the Lagrangian frame of the markers (advection is done by moving the
markers, paper eq. 6a),

.. math::

    \\rho C_p \\frac{\\partial T}{\\partial t} = \\nabla\\cdot(k \\nabla T) + H,

with ``H`` the sum of the heating terms (:mod:`fdmm.heating`).

Where things live
-----------------
* **Temperature** ``T`` at the **cell centres** (location ``"centres"``, shape
  ``(ny-1, nx-1)``), like the pressure; ``rho Cp`` and ``H`` there too.
* **Conductivity** is needed on the faces between temperature points: x-faces at
  the ``vx`` points (shape ``(ny-1, nx)``), y-faces at the ``vy`` points (shape
  ``(ny, nx-1)``). Pass either ``k`` at the centres, from which the interior face
  values are formed as the **harmonic** mean of the two neighbours (the default;
  exact for a layered conductor whose interface lies on a face, since it adds
  the two half-cell resistances in series) or the arithmetic mean, or a pair
  ``(kx, ky)`` at the vx and vy points directly. A boundary face takes the value
  of the cell next to it (centres input) or its own value (face input).

Discretisation (finite volume on a cell)
----------------------------------------
Every cell equation is written as a heat balance, i.e. multiplied by the cell
volume ``V = dx dy`` (per unit depth)::

    V rhoCp (T - T_old) / dt = theta (g - K T) + (1 - theta) (g - K T_old) + V H

``K`` is the conduction matrix: the flux through the face between cells ``P`` and
``E`` is ``-k_f (T_E - T_P) / dx`` times the face length ``dy``, so each face adds
the conductance ``c = k_f dy / dx`` to both diagonals and ``-c`` to both
off-diagonals: ``K`` and the system matrix ``V rhoCp / dt + theta K`` are
**symmetric** (positive definite once a temperature is fixed somewhere or
``dt`` is finite), and the symmetric direct solvers of :mod:`fdmm.linalg`
apply. ``theta = 1`` is backward Euler (default, as in Gerya 2010, ch. 10),
``theta = 1/2`` Crank-Nicolson.

Boundary conditions (per side, :class:`fdmm.boundary.TemperatureBC`)
------------------------------------------------------
``fixed``
    temperature ``T_b`` on the side, half a cell from the nearest centre; the
    ghost value is ``T_g = 2 T_b - T_inside``, so the outward flux through the
    boundary face is ``q = 2 k_b (T_inside - T_b) / d`` (``d = dx`` or ``dy``).
``insulating``
    zero flux.
``flux``
    prescribed heat flux ``q`` through the side, **positive out of the domain**
    (W m^-2 in SI units): a heat input at the base is a negative ``q`` on
    ``bottom``; surface heat loss is a positive ``q`` on ``top``.

Values are constants or functions ``f(x, y)`` of position along the side,
evaluated at the boundary face midpoints (``(x0, yc)`` on the left, ``(xc, y1)``
on the top, ...).

Boundary conditions are :class:`fdmm.boundary.TemperatureBCs`; the heat-flow
diagnostics (boundary fluxes, Nusselt number, heat content) are in :mod:`fdmm.heat_flow`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np
import scipy.sparse as sp

from fdmm import linalg
from fdmm.boundary import SIDES, TemperatureBCs
from fdmm.conduction import (FACE_MEANS, EnergyConvergenceError, EnergyInputError, EnergySolveError,
                             boundary_sides, check_bcs, energy_field, face_conductivity, side_heat)
from fdmm.grid import Grid
from fdmm.heat_flow import heat_flow

# ---------------------------------------------------------------------- pattern
class _FivePoint:
    """CSR structure of the 5-point cell-centred stencil, built once per grid.

    Values are given as the diagonal (per cell) and the face conductances
    ``cx`` (between horizontal neighbours) and ``cy`` (vertical neighbours).
    """

    def __init__(self, grid: Grid):
        mx, my = grid.nx - 1, grid.ny - 1
        self.n = mx * my
        ids = np.arange(self.n, dtype=np.int64).reshape(my, mx)
        rows = np.concatenate((ids.ravel(), ids[:, :-1].ravel(), ids[:, 1:].ravel(),
                               ids[:-1, :].ravel(), ids[1:, :].ravel()))
        cols = np.concatenate((ids.ravel(), ids[:, 1:].ravel(), ids[:, :-1].ravel(),
                               ids[1:, :].ravel(), ids[:-1, :].ravel()))
        self.order = np.lexsort((cols, rows))
        self.indices = cols[self.order].astype(np.int32)
        indptr = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=self.n), out=indptr[1:])
        self.indptr = indptr.astype(np.int32)
        sorted_rows = rows[self.order]
        self.diag_pos = np.flatnonzero(sorted_rows == self.indices)  # in row order

    def data(self, diag: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        vals = np.concatenate((diag.ravel(), -cx.ravel(), -cx.ravel(), -cy.ravel(), -cy.ravel()))
        return vals[self.order]

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))


@dataclass
class ConductionOperator:
    """The discrete conduction operator ``V div(k grad T) = g - K T`` (heat per unit time per cell).

    Attributes
    ----------
    K : scipy.sparse.csr_matrix
        Symmetric positive semi-definite conduction matrix (definite when a side is fixed).
    g : ndarray, shape ``(ncells,)``
        Boundary contributions: ``c_b T_b`` on fixed sides, ``-q * length`` on flux sides.
    sides : dict
        Per-side discrete boundary data (for the heat-flow diagnostics).
    """

    K: sp.csr_matrix
    g: np.ndarray
    sides: dict


@dataclass
class EnergyResult:
    """Result of one energy step.

    Attributes
    ----------
    T : ndarray, shape ``grid.shape("centres")``
        New temperature.
    dT : ndarray, shape ``grid.shape("centres")``
        ``T - T_old`` (what the markers receive).
    residual : float
        Relative residual ``||A T - b|| / ||b||`` of the solved system.
    heat_flow : dict
        Outward boundary heat flow per side during the step, time-weighted as the
        scheme is (``theta Q(T) + (1 - theta) Q(T_old)``), so that
        ``heat_content(T) - heat_content(T_old) == dt * (sum(H) dx dy - sum(heat_flow))``.
    timings : dict
        ``assemble_s``, ``solve_s`` (factorisation + solve; the factorisation is
        skipped when the matrix is unchanged).
    info : dict
        ``backend``, ``factorised`` ("analysed", "refactorised" or "reused"), ``unknowns``.
    """

    T: np.ndarray
    dT: np.ndarray
    residual: float
    heat_flow: dict
    timings: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


class EnergySolver:
    """Implicit conservative solver for ``rhoCp dT/dt = div(k grad T) + H`` with T at cell centres.

    The sparsity pattern is that of the 5-point stencil and depends only on the
    grid; it is built once. The direct solver's analysis is reused between steps
    (``refactorize``), and the factorisation itself when the matrix did not change
    (constant ``rhoCp``, ``k`` and ``dt``).

    Parameters
    ----------
    grid : Grid
    bcs : TemperatureBCs or mapping, optional
        Default: insulating on every side.
    backend : str
        Linear-solver backend (:func:`fdmm.linalg.make_solver`), ``"auto"`` by default.
    theta : float
        Time weighting in ``[0.5, 1]``: 1 is backward Euler (default), 0.5 Crank-Nicolson.
    face_mean : {"harmonic", "arithmetic"}
        Mean forming face conductivities from values at centres.
    residual_tol : float
        Relative residual above which :class:`EnergySolveError` is raised.

    Attributes
    ----------
    info : dict
        Details of the last call (``picard_iterations``, ``picard_change`` after
        :meth:`steady_nonlinear`).
    """

    def __init__(self, grid: Grid, bcs: TemperatureBCs | Mapping | None = None, backend: str = "auto",
                 theta: float = 1.0, face_mean: str = "harmonic", residual_tol: float = 1e-9):
        if not isinstance(grid, Grid):
            raise EnergyInputError(f"grid must be a fdmm.grid.Grid, got {type(grid).__name__}")
        self.grid = grid
        self.bcs = check_bcs(bcs)
        theta = float(theta)
        if not 0.5 <= theta <= 1.0:
            raise EnergyInputError(f"theta must lie in [0.5, 1] (1 = backward Euler, 0.5 = Crank-Nicolson; "
                                   f"smaller values are not unconditionally stable), got {theta!r}")
        self.theta = theta
        if face_mean not in FACE_MEANS:
            raise EnergyInputError(f"unknown face mean {face_mean!r}; allowed: {', '.join(FACE_MEANS)}")
        self.face_mean = face_mean
        self.residual_tol = float(residual_tol)
        self.linear = linalg.make_solver(backend, symmetric=True, role="energy")
        self._pattern = _FivePoint(grid)
        self._factored: np.ndarray | None = None
        self.info: dict = {}

    # -- assembly -------------------------------------------------------------
    def conduction(self, k: Any) -> ConductionOperator:
        """Assemble the conduction operator for conductivity ``k``.

        Parameters
        ----------
        k : float, ndarray at centres, or (kx, ky) at the vx/vy points

        Returns
        -------
        ConductionOperator
        """
        g = self.grid
        kx, ky = face_conductivity(g, k, self.face_mean)
        cx = kx[:, 1:-1] * (g.dy / g.dx)
        cy = ky[1:-1, :] * (g.dx / g.dy)
        diag = np.zeros(g.shape("centres"))
        diag[:, :-1] += cx
        diag[:, 1:] += cx
        diag[:-1, :] += cy
        diag[1:, :] += cy
        rhs = np.zeros(g.shape("centres"))
        sides = boundary_sides(g, self.bcs, kx, ky)
        for s in sides.values():
            if s.kind == "fixed":
                diag[s.cells] += s.conductance
                rhs[s.cells] += s.conductance * s.value
            elif s.kind == "flux":
                rhs[s.cells] -= s.value * s.length
        K = self._pattern.matrix(self._pattern.data(diag, cx, cy))
        return ConductionOperator(K, rhs.ravel(), sides)

    # -- solving --------------------------------------------------------------
    def _solve(self, A: sp.csr_matrix, b: np.ndarray) -> tuple[np.ndarray, float, str]:
        try:
            if self._factored is not None and self._factored.shape == A.data.shape \
                    and np.array_equal(self._factored, A.data):
                how = "reused"
            elif self._factored is not None:
                self.linear.refactorize(A)
                how = "refactorised"
            else:
                self.linear.factorize(A)
                how = "analysed"
            self._factored = A.data.copy()
            x = self.linear.solve(b)
        except linalg.SolverError as exc:
            self._factored = None
            raise EnergySolveError(f"energy solve failed ({self.linear.name}): {exc}") from exc
        bnorm = np.linalg.norm(b)
        rnorm = np.linalg.norm(A @ x - b)
        residual = float(rnorm / bnorm) if bnorm > 0 else float(rnorm)
        if not np.isfinite(residual) or not np.isfinite(x).all():
            raise EnergySolveError("energy solve produced non-finite values (NaN or inf)")
        if residual > self.residual_tol:
            raise EnergySolveError(f"energy solve inaccurate: relative residual {residual:.3e} exceeds "
                                   f"{self.residual_tol:.1e}")
        return x, residual, how

    def reset_analysis(self) -> None:
        """Make the next solve redo the solver's symbolic analysis (see ``Model.reset_solver_analysis``)."""
        self._factored = None

    def step(self, T_old: np.ndarray, dt: float, rhocp: Any, k: Any, H: Any = 0.0) -> EnergyResult:
        """Advance the temperature by one implicit time step.

        Parameters
        ----------
        T_old : ndarray, shape ``grid.shape("centres")``
            Temperature at the start of the step.
        dt : float
            Time step (> 0).
        rhocp : float or ndarray at centres
            Volumetric heat capacity ``rho Cp`` (> 0).
        k : float, ndarray at centres, or (kx, ky) at the vx/vy points
            Thermal conductivity (> 0); see :func:`face_conductivity`.
        H : float or ndarray at centres
            Volumetric heat production (sum of the heating terms, e.g.
            :func:`fdmm.heating.total_heating`), held constant over the step.

        Returns
        -------
        EnergyResult

        Raises
        ------
        EnergyInputError
            Invalid field or time step (names which).
        EnergySolveError
            The linear solve failed.
        """
        t0 = time.perf_counter()
        g = self.grid
        T_old = energy_field(g, "T_old (temperature at cell centres)", T_old, "centres")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise EnergyInputError(f"dt must be a positive number, got {dt!r}") from None
        if not (np.isfinite(dt) and dt > 0):
            raise EnergyInputError(f"dt must be a positive finite number, got {dt!r}")
        rc = energy_field(g, "rhocp (volumetric heat capacity at cell centres)", rhocp, "centres", positive=True)
        H = energy_field(g, "H (heat production at cell centres)", H, "centres")
        op = self.conduction(k)
        vol = g.dx * g.dy
        m = (rc * vol / dt).ravel()
        th = self.theta
        data = th * op.K.data
        data[self._pattern.diag_pos] += m
        A = self._pattern.matrix(data)
        to = T_old.ravel()
        b = m * to + op.g + vol * H.ravel()
        if th != 1.0:
            b -= (1.0 - th) * (op.K @ to)
        t1 = time.perf_counter()
        x, residual, how = self._solve(A, b)
        t2 = time.perf_counter()
        T = x.reshape(g.shape("centres"))
        flow = {s: float(th * side_heat(d, T).sum() + (1.0 - th) * side_heat(d, T_old).sum())
                for s, d in op.sides.items()}
        self.info = {"backend": self.linear.name, "factorised": how, "unknowns": int(A.shape[0])}
        return EnergyResult(T, T - T_old, residual, flow, {"assemble_s": t1 - t0, "solve_s": t2 - t1},
                            dict(self.info))

    def steady(self, k: Any, H: Any = 0.0) -> np.ndarray:
        """Steady-state temperature: ``div(k grad T) + H = 0`` with the solver's boundary conditions.

        Parameters
        ----------
        k : float, ndarray at centres, or (kx, ky) at the vx/vy points
        H : float or ndarray at centres

        Returns
        -------
        T : ndarray, shape ``grid.shape("centres")``

        Raises
        ------
        EnergyInputError
            No side has a fixed temperature (the steady problem is then singular), or bad fields.
        EnergySolveError
            The linear solve failed.
        """
        if not self.bcs.has_fixed:
            raise EnergyInputError("a steady state needs at least one side with a fixed temperature; "
                                   f"got kinds {dict(zip(SIDES, self.bcs.kinds()))} (with only insulating/flux "
                                   "sides the temperature is defined up to a constant and exists only if the "
                                   "sources balance the boundary fluxes)")
        g = self.grid
        H = energy_field(g, "H (heat production at cell centres)", H, "centres")
        op = self.conduction(k)
        b = op.g + g.dx * g.dy * H.ravel()
        x, residual, how = self._solve(op.K, b)
        self.info = {"backend": self.linear.name, "factorised": how, "unknowns": int(op.K.shape[0]),
                     "residual": residual}
        return x.reshape(g.shape("centres"))

    def steady_nonlinear(self, k_of_T: Callable[[np.ndarray], Any], H: Any = 0.0, T0: Any = None,
                         tol: float = 1e-10, maxiter: int = 100) -> np.ndarray:
        """Steady state with a temperature-dependent conductivity, by Picard iteration.

        Each iteration evaluates ``k = k_of_T(T)`` and solves the linear steady problem
        (:meth:`steady`), until ``max|T_new - T| <= tol * max|T_new|``.

        Parameters
        ----------
        k_of_T : callable
            ``k_of_T(T)`` with ``T`` at the centres returns the conductivity in any form
            :func:`face_conductivity` accepts (array at centres or ``(kx, ky)``).
        H : float or ndarray at centres
        T0 : float or ndarray at centres, optional
            Initial guess. Default: the mean of the fixed boundary temperatures.
        tol : float
            Relative change (max norm) at which the iteration stops.
        maxiter : int

        Returns
        -------
        T : ndarray, shape ``grid.shape("centres")``

        Raises
        ------
        EnergyConvergenceError
            Not converged after ``maxiter`` iterations (the message gives the last change).
        """
        g = self.grid
        if T0 is None:
            if not self.bcs.has_fixed:
                self.steady(1.0)  # raises the explanatory error
            vals = [v for s, v in boundary_sides(g, self.bcs, *face_conductivity(g, 1.0)).items() if v.kind == "fixed"]
            T0 = float(np.mean(np.concatenate([v.value for v in vals])))
        T = energy_field(g, "T0 (initial guess at cell centres)", T0, "centres")
        change = np.inf
        for it in range(1, int(maxiter) + 1):
            T_new = self.steady(k_of_T(T), H)
            scale = max(float(np.abs(T_new).max()), np.finfo(float).tiny)
            change = float(np.abs(T_new - T).max()) / scale
            T = T_new
            if change <= tol:
                self.info.update(picard_iterations=it, picard_change=change)
                return T
        self.info.update(picard_iterations=int(maxiter), picard_change=change)
        raise EnergyConvergenceError(f"Picard iteration for k(T) did not converge: relative change {change:.3e} "
                                     f"after {maxiter} iterations (tol {tol:.1e}); try a better initial guess T0, "
                                     "a larger maxiter, or under-relaxation of k_of_T")

    # -- diagnostics ----------------------------------------------------------
    def heat_flow(self, T: np.ndarray, k: Any) -> dict[str, float]:
        """Outward boundary heat flow per side for this solver's conditions (see :func:`fdmm.heat_flow.heat_flow`)."""
        return heat_flow(T, k, self.bcs, self.grid, self.face_mean)


__all__ = ["FACE_MEANS", "EnergySolver", "EnergyResult", "ConductionOperator", "EnergyInputError",
           "EnergySolveError", "EnergyConvergenceError", "face_conductivity"]
