"""Newton iterations of a time step: Jacobian-free Newton-Krylov with line search (issue #13, item 5).

The nonlinear system is Picard's (:mod:`fdmm.nonlinear`): ``F(x) = A(x) x - b(x)``, with ``A`` and
``b`` assembled from the grid fields of the iterate ``x`` as :meth:`fdmm.stepping.Model.iterate_fields`
gives them (the markers' viscosity at the strain rate and pressure of ``x``, interpolated to the
grid; in elastic models the history force too). One Newton step, from ``x_k``::

    F_k = F(x_k) with A(x_k) assembled                         (the convergence test is Picard's)
    solve A(x_k) x_P = b(x_k)        the direct solver factorises the Picard matrix; x_P: the Picard iterate
    GMRES on J dx = -F_k, right-preconditioned by A(x_k)^-1 (the factors just computed),
        J v = (F(x_k + h v) - F_k) / h        (or the central difference; see jacobian_vector)
    x_{k+1} = x_k + a dx,  a = 1, backtracked until ||F(x_{k+1})|| <= (1 - 1e-4 a) ||F_k||  (Armijo)

The viscosity is evaluated at the markers and interpolated to the grid (linear maps both ways),
so the derivative of ``F`` is not the one of a grid-assembled Jacobian: the products ``J v`` are
directional differences of ``F`` itself, so that Newton converges to exactly Picard's solution.

Scaling. The assembler scales the continuity rows and the pressure unknowns by
``kcont = 2 min(eta) / (dx + dy)``, which depends on the viscosity and so on ``x``. Within one
Newton step ``F`` is taken with the step's own ``kcont_k``: the unknowns are ``(v, p / kcont_k)``
and every continuity row of ``A(x) x - b(x)`` is multiplied by ``kcont_k / kcont(x)`` (the
momentum rows do not depend on the scale). At ``x_k`` this is exactly Picard's residual.

``method = "picard-newton"`` takes the Picard iterate ``x_P`` while the relative residual is
above ``switch_rtol`` and Newton steps after; a Newton step whose line search fails takes
``x_P`` too. Either way every iteration costs one factorisation, as a Picard iteration does,
plus the GMRES products (one evaluation of ``F`` each: the markers' viscosity, its
interpolation and an assembly) and the preconditioner's triangular solves.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from fdmm.fields import GridFields
from fdmm.nonlinear import (NonlinearConvergenceError, NonlinearConvergenceWarning, PicardResult, failure_message,
                            picard, solution_vector)
from fdmm.stokes import StokesSolution

#: Armijo's sufficient-decrease constant of the line search.
ARMIJO = 1e-4
#: Most step-length reductions of one line search.
MAX_BACKTRACKS = 8
#: Eisenstat-Walker (choice 2): the inner tolerance ``GAMMA (r_k / r_{k-1})^ALPHA``, at most ``MAX_FORCING``.
GAMMA, ALPHA, MAX_FORCING = 0.9, 2.0, 0.1
#: The least inner tolerance: below it the difference quotients' own error (1e-6 to 1e-5 relative for
#: the forward difference, measured in docs/rheology.md, 'Newton iterations') decides, not GMRES.
MIN_FORCING = 1e-6


@dataclass
class Iterate:
    """``F`` at one point: the solution, its viscosity and fields, and its residual vector.

    Attributes
    ----------
    solution : StokesSolution
    viscosity : ndarray
        The markers' viscosity at ``solution``.
    fields : GridFields
    evaluation : fdmm.rheology.Evaluation or None
    system : fdmm.stokes.StokesSystem
        ``A``, ``b`` assembled with ``fields``.
    residual : ndarray
        ``A x - b`` with ``system``'s own ``kcont``.
    relative, absolute : float
        ``||A x - b|| / ||b||`` and ``||A x - b||`` (the test of :func:`fdmm.nonlinear.picard`).
    """

    solution: StokesSolution
    viscosity: np.ndarray
    fields: GridFields
    evaluation: object
    system: object
    residual: np.ndarray
    relative: float
    absolute: float


def evaluate(model, base: GridFields, sol: StokesSolution) -> Iterate:
    """The iterate ``sol``: its viscosity (:meth:`fdmm.stepping.Model.iterate_fields`), system and residual."""
    viscosity, fields, ev = model.iterate_fields(base, sol)
    f = fields
    assembler = model.stokes.assembler
    system = assembler.assemble(f.eta_s, f.eta_n, f.rho_vx, f.rho_vy, model.config.physics.gravity, f.fx, f.fy)
    r = system.matrix @ solution_vector(assembler, system, sol) - system.rhs
    absolute = float(np.linalg.norm(r))
    bnorm = float(np.linalg.norm(system.rhs))
    return Iterate(sol, viscosity, fields, ev, system, r, absolute / bnorm if bnorm > 0 else absolute, absolute)


class StepResidual:
    """``F`` of one Newton step, with the step's ``kcont`` held fixed (see the module notes).

    Parameters
    ----------
    model : fdmm.stepping.Model
    base : GridFields
        The start-of-step fields (density; the viscosity is replaced at every point).
    at : Iterate
        ``x_k``: its system fixes the unknowns' scaling.
    """

    def __init__(self, model, base: GridFields, at: Iterate):
        self.model, self.base, self.at = model, base, at
        self.reference = at.system
        num = at.system.numbering
        self.continuity = num.p[num.p >= 0]
        self.x = solution_vector(model.stokes.assembler, at.system, at.solution)
        self.F = at.residual
        self.evaluations = 0

    def scaled(self, it: Iterate) -> np.ndarray:
        """``it``'s residual with its continuity rows at the step's ``kcont``."""
        r = it.residual.copy()
        r[self.continuity] *= self.reference.kcont / it.system.kcont
        return r

    def solution(self, x: np.ndarray) -> StokesSolution:
        """The Stokes solution of the unknown vector ``x`` (in the step's scaling)."""
        vx, vy, p = self.reference.unpack(x)
        return StokesSolution(self.model.grid, vx, vy, p, float("nan"))

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, Iterate]:
        """``F(x)`` in the step's scaling, and the iterate of ``x``."""
        self.evaluations += 1
        it = evaluate(self.model, self.base, self.solution(x))
        return self.scaled(it), it


def jacobian_vector(F: StepResidual, v: np.ndarray, central: bool = False) -> np.ndarray:
    """The directional difference ``J(x_k) v`` of ``F`` at the step's point.

    Forward: ``(F(x + h v) - F(x)) / h`` with ``h = sqrt(eps) (1 + ||x||) / ||v||`` (``O(h)``
    truncation plus ``O(eps / h)`` round-off; measured 2e-6 to 2e-5 relative on the power-law
    channel); central: ``(F(x + h v) - F(x - h v)) / (2 h)`` with ``h = eps^(1/3) (1 + ||x||) / ||v||``,
    two evaluations (measured below 1e-6). docs/rheology.md, 'Newton iterations': the forward difference does
    not limit the quadratic phase there, so Newton uses it.
    """
    vnorm = float(np.linalg.norm(v))
    if vnorm == 0.0:
        return np.zeros_like(v)
    eps = np.finfo(float).eps
    scale = (1.0 + float(np.linalg.norm(F.x))) / vnorm
    if not central:
        h = np.sqrt(eps) * scale
        return (F(F.x + h * v)[0] - F.F) / h
    h = eps ** (1.0 / 3.0) * scale
    return (F(F.x + h * v)[0] - F(F.x - h * v)[0]) / (2.0 * h)


def fgmres(matvec, precond, rhs: np.ndarray, rtol: float, maxiter: int) -> tuple[np.ndarray, int, float]:
    """Right-preconditioned (flexible) GMRES from a zero start, without restarts.

    Minimises ``||rhs - A x||`` over ``x = Z y``, ``z_j = precond(v_j)`` (Arnoldi with modified
    Gram-Schmidt and Givens rotations; Saad 1993).

    Parameters
    ----------
    matvec, precond : callable
        ``v -> A v`` and ``v -> M^-1 v``.
    rhs : ndarray
    rtol : float
        Stop at ``||rhs - A x|| <= rtol ||rhs||``.
    maxiter : int

    Returns
    -------
    x : ndarray
    iterations : int
    relative : float
        The last ``||rhs - A x|| / ||rhs||`` (the recursion's value).
    """
    beta = float(np.linalg.norm(rhs))
    if beta == 0.0:
        return np.zeros_like(rhs), 0, 0.0
    V = np.zeros((maxiter + 1, rhs.size))
    Z = np.zeros((maxiter, rhs.size))
    H = np.zeros((maxiter + 1, maxiter))
    cs, sn, g = np.zeros(maxiter), np.zeros(maxiter), np.zeros(maxiter + 1)
    V[0], g[0] = rhs / beta, beta
    k = 0
    while k < maxiter:
        Z[k] = precond(V[k])
        w = matvec(Z[k])
        for i in range(k + 1):
            H[i, k] = w @ V[i]
            w -= H[i, k] * V[i]
        H[k + 1, k] = float(np.linalg.norm(w))
        if H[k + 1, k] > 0.0:
            V[k + 1] = w / H[k + 1, k]
        for i in range(k):
            H[i, k], H[i + 1, k] = cs[i] * H[i, k] + sn[i] * H[i + 1, k], -sn[i] * H[i, k] + cs[i] * H[i + 1, k]
        d = float(np.hypot(H[k, k], H[k + 1, k]))
        cs[k], sn[k] = (1.0, 0.0) if d == 0.0 else (H[k, k] / d, H[k + 1, k] / d)
        H[k, k], H[k + 1, k] = d, 0.0
        g[k + 1], g[k] = -sn[k] * g[k], cs[k] * g[k]
        k += 1
        if abs(g[k]) <= rtol * beta or d == 0.0:
            break
    y = np.zeros(k)
    for i in range(k - 1, -1, -1):  # back substitution in the triangular H
        y[i] = (g[i] - H[i, i + 1:k] @ y[i + 1:]) / H[i, i] if H[i, i] != 0.0 else 0.0
    return Z[:k].T @ y, k, abs(g[k]) / beta


def preconditioner(model, system):
    """``v -> A(x_k)^-1 v`` with the factorisation the linear solver holds after solving ``system``.

    The solver factorised the equilibrated matrix ``S A S`` (:meth:`fdmm.stokes.StokesSystem.equilibrated`),
    so ``A^-1 v = S (S A S)^-1 S v``: triangular solves only.
    """
    scale = system.equilibrated()[1]
    linear = model.stokes.linear
    return lambda v: scale * linear.apply_inverse(scale * v)


def line_search(F: StepResidual, dx: np.ndarray, search: bool) -> tuple[float, Iterate | None, int]:
    """The step length along ``dx`` (Armijo backtracking on ``||F||``), the accepted iterate and the
    number of evaluations; ``(0, None, n)`` where no length is accepted.

    The reduction is the minimiser of the quadratic through ``||F(x)||^2``, its slope
    ``-2 ||F(x)||^2`` along a Newton direction and ``||F(x + a dx)||^2``, kept within
    ``[a/10, a/2]``. ``search = False`` takes the full step whatever it gives.
    """
    f0 = float(np.linalg.norm(F.F))
    a = 1.0
    for n in range(1, MAX_BACKTRACKS + 2):
        r, it = F(F.x + a * dx)
        f = float(np.linalg.norm(r))
        if not search or (np.isfinite(f) and f <= (1.0 - ARMIJO * a) * f0):
            return a, it, n
        if n > MAX_BACKTRACKS:
            break
        q = a * a * f0 * f0 / (f * f - f0 * f0 + 2.0 * a * f0 * f0) if np.isfinite(f) else 0.0
        a = float(np.clip(q, 0.1 * a, 0.5 * a))
    return 0.0, None, MAX_BACKTRACKS + 1


def forcing(cfg, history: list[float], last: float | None) -> float:
    """The inner tolerance of the next Newton step: ``nonlinear.inner_rtol``, or Eisenstat-Walker (choice 2)
    with its safeguard, within ``[MIN_FORCING, MAX_FORCING]`` and no tighter than the outer ``rtol`` needs."""
    if cfg.inner_rtol is not None:
        return float(cfg.inner_rtol)
    if last is None or len(history) < 2:
        return MAX_FORCING
    eta = GAMMA * (history[-1] / history[-2]) ** ALPHA
    safeguard = GAMMA * last ** ALPHA
    if safeguard > 0.1:
        eta = max(eta, safeguard)
    eta = max(eta, 0.5 * cfg.rtol / history[-1])  # no more than the last step needs
    return float(np.clip(eta, MIN_FORCING, MAX_FORCING))


def iterate(model, fields: GridFields, sol: StokesSolution) -> PicardResult:
    """A time step's nonlinear iterations by ``nonlinear.method``: :func:`fdmm.nonlinear.picard`, or
    :func:`newton` (``"newton"``, ``"picard-newton"``); arguments and result as for ``picard``."""
    if model.config.nonlinear.method == "picard":
        return picard(model, fields, sol)
    return newton(model, fields, sol)


def newton(model, fields: GridFields, sol: StokesSolution) -> PicardResult:
    """Iterate a time step to its own viscosity by Newton's method (``nonlinear.method = "newton"`` or
    ``"picard-newton"``; see the module notes).

    Parameters and the result as for :func:`fdmm.nonlinear.picard`; the result also holds, per iteration,
    the method of the step taken (``methods``), its length (``step_lengths``; 1 for Picard steps) and its
    GMRES iterations (``inner``).

    Raises
    ------
    NonlinearConvergenceError
        ``max_iterations`` solves missed the tolerances and ``on_failure = "stop"``.
    """
    cfg = model.config.nonlinear
    out = PicardResult(sol, fields, None)
    it = evaluate(model, fields, sol)
    newton_phase, tol = cfg.method == "newton", None
    while True:
        out.solution, out.viscosity, out.fields, out.evaluation = it.solution, it.viscosity, it.fields, it.evaluation
        out.residuals.append(it.relative)
        out.absolute.append(it.absolute)
        if it.relative <= cfg.rtol or (cfg.atol is not None and it.absolute <= cfg.atol):
            return out
        if out.iterations >= cfg.max_iterations:
            break
        picard_sol = model.solve_stokes(it.fields, it.system)  # factorises A(x_k): the preconditioner
        newton_phase = newton_phase or it.relative <= cfg.switch_rtol
        step, tried = None, len(out.inner)
        if newton_phase:
            tol = forcing(cfg, out.residuals if out.methods and out.methods[-1] == "newton" else [], tol)
            step = _newton_step(model, fields, it, cfg, tol, out, picard_sol)
        if step is None:  # Picard's step (before the switch, or where the line search failed)
            out.methods.append("picard")
            out.step_lengths.append(1.0)
            step = evaluate(model, fields, picard_sol)
        out.gmres.append(int(sum(out.inner[tried:])))
        it = step
    out.converged = False
    message = failure_message(model.step + 1, out, cfg, "Newton")
    if cfg.on_failure == "stop":
        raise NonlinearConvergenceError(message)
    warnings.warn(message, NonlinearConvergenceWarning, stacklevel=3)
    return out


def _newton_step(model, fields: GridFields, it: Iterate, cfg, tol: float, out: PicardResult,
                 solved: StokesSolution) -> Iterate | None:
    """One Newton step from ``it`` (GMRES to ``tol``, then the line search); ``None`` where it fails.

    The new iterate is no linear solve's: its ``residual`` (``stokes_residual`` in the diagnostics) is
    its residual in its own system, ``info`` and ``timings`` those of the step's solve ``solved``.
    """
    F = StepResidual(model, fields, it)
    dx, inner, _ = fgmres(lambda v: jacobian_vector(F, v), preconditioner(model, it.system), -F.F, tol,
                          cfg.max_inner_iterations)
    out.inner.append(inner)
    a, step, _ = line_search(F, dx, cfg.line_search)
    if step is None:
        return None
    out.methods.append("newton")
    out.step_lengths.append(a)
    step.solution = replace(step.solution, residual=step.relative, info=dict(solved.info),
                            timings=dict(solved.timings))
    return step


__all__ = ["iterate", "newton", "evaluate", "StepResidual", "jacobian_vector", "fgmres", "line_search", "forcing", "Iterate"]
