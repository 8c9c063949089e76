"""Picard iterations of a time step whose viscosity depends on the strain rate (issue #13, item 5).

One iteration, from the Stokes solution ``x_k`` (velocities and pressure) and the fields it
was solved with::

    x_k --invariants--> e_II (cell centres), and the total pressure (pressure-dependent laws)
    e_II, P --to_markers--> the markers' viscosity (fdmm.materials, cut-offs applied)
    viscosity --to_grid--> eta_s (nodes), eta_n (centres)            (the viscosity of x_k)
    assemble A(x_k), b(x_k) with them; r_k = ||A(x_k) x_k - b(x_k)|| / ||b(x_k)||
    r_k <= rtol (or ||A(x_k) x_k - b(x_k)|| <= atol): stop, x_k and its viscosity are the step's
    else solve A(x_k) x_{k+1} = b(x_k) (the linear solver refactorises: same pattern)

The norm is the 2-norm over every row of the assembled system (:class:`fdmm.stokes.StokesSystem`):
the x- and y-momentum rows at the interior velocity points and the continuity rows, which the
assembler scales by ``kcont`` so that all rows are forces per unit volume (Pa/m in SI models);
``b`` holds the buoyancy and the boundary terms. The viscosity is evaluated where the time step
evaluates it, at the markers, and re-interpolated each iteration, so that the converged
solution is the one the step's own data path would give for its viscosity.

Only the viscosity is re-evaluated: density and the thermal properties keep the values of the
start of the step. Models without a strain-rate-dependent law take one solve (their system does
not depend on the solution) and skip all of this.

:func:`iterate` dispatches on ``nonlinear.method``: :func:`picard` here, Newton's method in
:mod:`fdmm.newton` (the same residual, stopping rule, failure behaviour and result type).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
import numpy as np

from fdmm.fields import GridFields
from fdmm.stokes import StokesAssembler, StokesSolution


class NonlinearConvergenceError(RuntimeError):
    """A time step's nonlinear iterations (Picard or Newton) missed ``nonlinear.rtol`` / ``atol`` in
    ``max_iterations`` solves."""


class NonlinearConvergenceWarning(RuntimeWarning):
    """As :class:`NonlinearConvergenceError`, with ``nonlinear.on_failure = "continue"``: the run goes on."""


@dataclass
class PicardResult:
    """The outcome of a time step's nonlinear iterations.

    Attributes
    ----------
    solution : StokesSolution
        The last Stokes solution ``x_k``.
    fields : GridFields
        The grid fields with the viscosity of ``x_k`` (what the rest of the step uses).
    viscosity : ndarray or None
        The markers' viscosity of ``x_k`` (``None``: the start-of-step one, a single solve).
    residuals : list of float
        The relative nonlinear residual of every solution ``x_1 .. x_k`` at its own viscosity (a
        model without strain-rate-dependent laws: the linear solve's relative residual, one entry).
    absolute : list of float
        The same residuals unscaled, ``||A(x) x - b(x)||``.
    converged : bool
    evaluation : fdmm.rheology.Evaluation or None
        The markers' elastic and plastic state at ``x_k`` (models with elasticity or plasticity).
    methods : list of str
        Newton (:mod:`fdmm.newton`): the step taken from each iterate, ``"picard"`` or ``"newton"``.
    step_lengths : list of float
        Newton: the accepted length of each step (1 for Picard steps).
    inner : list of int
        Newton: the GMRES iterations of every Newton step tried.
    gmres : list of int
        Newton: the GMRES iterations spent from each iterate (the step taken; 0 for a Picard step,
        a Newton try whose line search failed counted with the Picard step that replaced it).
    """

    solution: StokesSolution
    fields: GridFields
    viscosity: np.ndarray | None
    residuals: list = field(default_factory=list)
    absolute: list = field(default_factory=list)
    converged: bool = True
    evaluation: object = None
    methods: list = field(default_factory=list)
    step_lengths: list = field(default_factory=list)
    inner: list = field(default_factory=list)
    gmres: list = field(default_factory=list)

    @property
    def iterations(self) -> int:
        """The number of Stokes solves of the step."""
        return len(self.residuals)

    @property
    def inner_iterations(self) -> int:
        """The GMRES iterations (Jacobian-vector products) of the step, 0 for Picard."""
        return int(sum(self.inner))

    def history(self) -> list[dict]:
        """One record per iterate ``x_1 .. x_k`` (the rows of a run's ``nonlinear.csv``).

        Returns
        -------
        list of dict
            ``iterate`` (1-based: the number of Stokes solves or Newton steps so far), ``method`` (how
            the iterate was reached: ``"solve"`` for the step's first Stokes solve, then ``"picard"`` or
            ``"newton"``), ``step_length`` (1 except for shortened Newton steps), ``gmres`` (the GMRES
            iterations of that step), ``residual`` (relative) and ``absolute``.
        """
        out = []
        for k, (rel, ab) in enumerate(zip(self.residuals, self.absolute or [None] * len(self.residuals))):
            method = "solve" if k == 0 else (self.methods[k - 1] if k - 1 < len(self.methods) else "picard")
            length = self.step_lengths[k - 1] if 0 < k <= len(self.step_lengths) else 1.0
            gmres = self.gmres[k - 1] if 0 < k <= len(self.gmres) else 0
            out.append({"iterate": k + 1, "method": method, "step_length": float(length), "gmres": int(gmres),
                        "residual": float(rel), "absolute": None if ab is None else float(ab)})
        return out


def solution_vector(assembler: StokesAssembler, system, sol: StokesSolution) -> np.ndarray:
    """The unknown vector of ``system`` that ``sol`` corresponds to (the inverse of ``system.unpack``).

    The pressure unknowns are ``p / kcont`` with ``system``'s own ``kcont``; with the zero-mean
    pressure option the eliminated reference cell's pressure is zero in the system, so ``sol.p``
    (shifted to zero mean by ``unpack``) is shifted back by that cell's value. With an open top
    (``system.pressure == "open"``) no cell is eliminated and nothing is shifted.
    """
    num = system.numbering
    x = np.zeros(system.matrix.shape[0])
    p = sol.p
    if system.pressure == "mean" and num.ref_cell is not None:
        ix, iy = num.ref_cell
        p = p - p[iy, ix]
    for ids, values in ((num.vx, sol.vx), (num.vy, sol.vy), (num.p, p / system.kcont)):
        m = ids >= 0
        x[ids[m]] = values[m]
    return x


def nonlinear_residual(assembler: StokesAssembler, fields: GridFields, gravity,
                       sol: StokesSolution) -> tuple[float, float]:
    """``||A x - b|| / ||b||`` and ``||A x - b||`` (2-norms) of ``sol`` in the system of ``fields``.

    Parameters
    ----------
    assembler : StokesAssembler
        The model's assembler (its boundary conditions; the pattern is cached there).
    fields : GridFields
        The grid fields with the viscosity evaluated at ``sol``.
    gravity : (float, float)
    sol : StokesSolution

    Returns
    -------
    relative, absolute : float
    """
    system = assembler.assemble(fields.eta_s, fields.eta_n, fields.rho_vx, fields.rho_vy, gravity, fields.fx,
                                fields.fy)
    return _residual(assembler, system, sol)


def _residual(assembler: StokesAssembler, system, sol: StokesSolution) -> tuple[float, float]:
    """``||A x - b|| / ||b||`` and ``||A x - b||`` of ``sol`` in an assembled ``system``."""
    r = system.matrix @ solution_vector(assembler, system, sol) - system.rhs
    absolute = float(np.linalg.norm(r))
    bnorm = float(np.linalg.norm(system.rhs))
    return (absolute / bnorm if bnorm > 0 else absolute), absolute


def picard(model, fields: GridFields, sol: StokesSolution) -> PicardResult:
    """Iterate a time step's Stokes solve to its own viscosity (see the module notes).

    Parameters
    ----------
    model : fdmm.stepping.Model
        The model; its state (the last step's strain rate and pressure) is not changed.
    fields : GridFields
        The start-of-step grid fields (viscosity from the last step's ``e_II``, or ``e_ref``).
    sol : StokesSolution
        Their Stokes solution ``x_1``.

    Returns
    -------
    PicardResult

    Raises
    ------
    NonlinearConvergenceError
        ``max_iterations`` solves missed the tolerances and ``on_failure = "stop"``.
    """
    cfg = model.config.nonlinear
    gravity = model.config.physics.gravity
    out = PicardResult(sol, fields, None)
    while True:
        out.viscosity, out.fields, out.evaluation = model.iterate_fields(out.fields, out.solution)
        f = out.fields
        system = model.stokes.assembler.assemble(f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, gravity, f.fx, f.fy)
        rel, absolute = _residual(model.stokes.assembler, system, out.solution)
        out.residuals.append(rel)
        out.absolute.append(absolute)
        if rel <= cfg.rtol or (cfg.atol is not None and absolute <= cfg.atol):
            return out
        if out.iterations >= cfg.max_iterations:
            break
        out.solution = model.solve_stokes(out.fields, system)  # the system of the residual: assembled once
    out.converged = False
    message = failure_message(model.step + 1, out, cfg)
    if cfg.on_failure == "stop":
        raise NonlinearConvergenceError(message)
    warnings.warn(message, NonlinearConvergenceWarning, stacklevel=2)
    return out


def failure_message(step: int, out: PicardResult, cfg, method: str = "Picard") -> str:
    """The one-line account of a step whose iterations missed the tolerances."""
    history = ", ".join(f"{r:.3g}" for r in out.residuals)
    atol = ("" if cfg.atol is None
            else f" nor the absolute residual {out.absolute[-1]:.3g} <= nonlinear.atol = {cfg.atol:g}")
    if cfg.on_failure == "stop":
        action = "the run stops. Raise nonlinear.max_iterations, loosen nonlinear.rtol / nonlinear.atol, or set "
        action += "nonlinear.on_failure = 'continue'"
    else:
        action = "the run continues (nonlinear.on_failure = 'continue')"
    return (f"step {step}: the {method} iterations did not converge in nonlinear.max_iterations = "
            f"{cfg.max_iterations} Stokes solves: relative nonlinear residual history [{history}], last not "
            f"<= nonlinear.rtol = {cfg.rtol:g}{atol}; {action} ({DOCS[method]})")


#: Where each method's iterations are described.
DOCS = {"Picard": "docs/rheology.md, 'Picard iterations'", "Newton": "docs/rheology.md, 'Newton iterations'"}


__all__ = ["PicardResult", "picard", "nonlinear_residual", "solution_vector", "NonlinearConvergenceError",
           "NonlinearConvergenceWarning"]
