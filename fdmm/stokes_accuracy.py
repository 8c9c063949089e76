"""How a Stokes solve is judged: refinement on the system itself, the velocities' error estimate, messages.

The backend solves the equilibrated system and refines it until its backward error is at
rounding level. That is not enough at large viscosity contrasts: on the falling block (51 x 51
nodes) a 1e15 contrast gave a componentwise backward error of 2e-13 and velocities wrong by a
factor of 3. The residual ``||Ax - b|| / ||b||`` is no judge either: a stiff buoyancy problem
has a legitimate floor of ``eps |A||x| / |b|`` (docs/solvers.md, 'Accuracy').

What decides is the size of the correction a refinement step computes from the residual,
``max|dv| / max|v|`` over the velocity unknowns: an estimate of the relative error of the
velocities. Against velocities refined with extended-precision residuals it was within a
factor of 3 of the error at every contrast and grid where such a reference exists
(1e6 to 1e9 at 51 to 201 nodes; ``benchmarks/viscosity_contrast.py``, docs/solvers.md,
'Viscosity contrast').
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fdmm import linalg
from fdmm.linalg.base import backward_error

#: Most refinement steps taken here (while each still halves the residual).
MAX_STEPS = 3

#: Componentwise backward error ``max_i |A x - b|_i / (|A| |x| + |b|)_i`` at which refinement stops:
#: rounding level (45 eps). Below it a correction computed from a double-precision residual is noise;
#: on falling-block-1e27 at 201 x 201 the first step reached 3.7e-16 and the next three moved the
#: velocities by 1e-9 at random (the residual stayed at its floor, 2.3e-10, one wasted solve a step).
ROUNDING_BACKWARD_ERROR = 1e-14


class Refined(NamedTuple):
    """The result of :func:`refine`."""

    x: np.ndarray
    residual: float
    """``||A x - b|| / ||b||`` of the system as assembled."""
    refinements: int
    estimate: float | None
    """Estimated relative error of the velocities; None when the residual was within ``residual_tol``."""


def refine(linear: linalg.DirectSolver, system, sc: np.ndarray, x: np.ndarray, residual_tol: float) -> Refined:
    """Refine ``x`` on the unscaled system and estimate the error of its velocities.

    While the relative residual is above ``residual_tol`` or the componentwise backward error
    above the backend's ``refine_tol`` (the criterion the backend's own refinement would apply), and
    the residual still halves, up to :data:`MAX_STEPS` steps ``x -= A^-1 (A x - b)`` follow, each
    one plain application of the factorisation ``linear`` holds (of the system equilibrated by
    ``sc``); they stop after a step that brings the backward error to rounding level
    (:data:`ROUNDING_BACKWARD_ERROR`), where the residual is at its floor. The backend takes no
    refinement step of its own before (``Stokes._linear_solve``), only those its checks require:
    this loop is the one refinement, so a step is not paid twice.
    Measured on falling-block-1e27 at 201 x 201 after a refactorisation: the backend's solve has a
    componentwise backward error of 1.3e-12 to 2.8e-12 (equilibrated system); one step here brings
    it to 2.8e-16 to 3.2e-16, the residual to 2.2e-10 to 2.4e-10, the estimate is 3e-9 to 4e-9. At least one
    correction is computed whenever the residual is above ``residual_tol``: its size is the
    estimate, and a small backward error alone does not bound the error at large contrasts.

    Parameters
    ----------
    linear : DirectSolver
        The backend, holding the factorisation of the equilibrated matrix.
    system : fdmm.stokes.StokesSystem
    sc : ndarray
        The symmetric equilibration: the factorised matrix is ``diag(sc) A diag(sc)``.
    x : ndarray
        The solution to refine.
    residual_tol : float
        Relative residual at or below which no estimate is made, and nothing is done when the
        backward error is at most ``linear.refine_tol`` too.

    Returns
    -------
    Refined
        The estimate is the size of the last correction computed, ``max|dv| / max|v|``, whether
        or not the step was kept (it then failed to halve the residual).

    Raises
    ------
    fdmm.linalg.SolverError
        From the backend.
    """
    A, b = system.matrix, system.rhs
    bnorm = np.linalg.norm(b)
    scale = bnorm if bnorm > 0 else 1.0
    res_vec = A @ x - b
    residual = float(np.linalg.norm(res_vec) / scale)
    velocity = system.velocity_mask
    refinements, estimate, absA = 0, None, abs(A)
    bwe = backward_error(absA, x, b, res_vec)  # invariant under the equilibration: the backend's own number
    # Only a residual above residual_tol makes the corrections an estimate: a solve refined for its
    # backward error alone may have velocities at rounding level (a state at rest), whose relative
    # correction means nothing (0.9 on blankenbach-1a below the critical Rayleigh number).
    estimating = residual > residual_tol
    while (residual > residual_tol or bwe > linear.refine_tol) and refinements < MAX_STEPS:
        dx = sc * linear.apply_inverse(sc * res_vec)
        if not np.all(np.isfinite(dx)):
            estimate = float("inf")
            break
        if estimating:
            estimate = _relative(dx[velocity], x[velocity])
        x_new = x - dx
        r_new = A @ x_new - b
        res_new = float(np.linalg.norm(r_new) / scale)
        if not res_new < 0.5 * residual:
            break
        x, res_vec, residual = x_new, r_new, res_new
        refinements += 1
        bwe = backward_error(absA, x, b, res_vec)
        if bwe <= ROUNDING_BACKWARD_ERROR:
            break
    return Refined(x, residual, refinements, estimate)


def _relative(dv: np.ndarray, v: np.ndarray) -> float:
    """``max|dv| / max|v|``; 0 for no change, inf for a change of nothing."""
    dvmax = float(np.max(np.abs(dv))) if dv.size else 0.0
    vmax = float(np.max(np.abs(v))) if v.size else 0.0
    if dvmax == 0.0:
        return 0.0
    return dvmax / vmax if vmax > 0 else float("inf")


def viscosity_contrast(eta_s, eta_n) -> str:
    """The viscosity range on the grid in words, with the remedies when it is large (1e6 or more)."""
    eta = [np.asarray(e, dtype=float) for e in (eta_s, eta_n)]
    lo, hi = min(float(e.min()) for e in eta), max(float(e.max()) for e in eta)
    said = f"The viscosity on the grid spans {lo:.3g} to {hi:.3g} (contrast {hi / lo:.3g})"
    if hi / lo < 1e6:
        return said
    return (f"{said}: at this contrast and resolution a direct solve in double precision does not reach "
            "the tolerance (docs/solvers.md, 'Viscosity contrast'); limit the contrast with physics.eta_min / "
            "physics.eta_max, raise solver.tolerance, or try another solver.backend")


def missed_tolerance(backend: str, refined: Refined, tolerance: float, eta_s, eta_n) -> str:
    """The message of a solve whose velocities miss ``tolerance``: the numbers, the likely cause, the remedies."""
    return (f"Stokes solve missed its tolerance ({backend}): the estimated relative error of the "
            f"velocities is {refined.estimate:.3g} > solver.tolerance = {tolerance:g} (relative residual "
            f"{refined.residual:.3g} after {refined.refinements} refinement step(s)). "
            f"{viscosity_contrast(eta_s, eta_n)}")


def forces(rho_vx, rho_vy, gravity) -> str:
    """The sizes that drive a Stokes solve, for the message of an overflow."""
    rho = max(float(np.max(np.abs(np.asarray(r, dtype=float)))) for r in (rho_vx, rho_vy))
    g = float(np.hypot(*np.asarray(gravity, dtype=float)))
    return (f"the largest density is {rho:.3g} and gravity {g:.3g}, with the prescribed boundary velocities "
            "times viscosity over cell size squared: one of them is far outside its usual range (materials' "
            "density, physics.gravity, boundary.velocity)")
