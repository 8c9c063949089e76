"""Steady convection on the grid alone: the staggered discretisation's own Blankenbach 1a and 2a.

A marker model's Nusselt number and vrms carry two errors: the grid's (the staggered Stokes
equations and the conservative energy equation) and the markers' (the temperature carried on
markers, interpolated to the grid every step, and the first-order time step). This solves the
steady state of the same grid equations with the temperature as a grid field, so the first
can be measured alone: the Stokes system of :class:`fdmm.stokes.StokesSolver` (free slip,
buoyancy ``Ra T`` at the ``vy`` points), the conduction operator of
:class:`fdmm.energy.EnergySolver` (``T`` at the cell centres, fixed top and bottom, insulating
sides), and advection on the grid in conservative flux form, where the marker runs carry the
temperature on markers instead: central face values ``vx (T_left + T_right) / 2`` (second order),
or fourth-order ones away from the walls, which separate the grid advection's own share of the
error from the Stokes and conduction operators' (the walls carry no flux, the flow being free
slip). The two are coupled by Picard iteration: ``T_{k+1}`` solves ``(K + C(v_k)) T = g`` with ``v_k`` the flow of
``T_k``, under-relaxed by ``relax``. Central differences are stable for the steady problem while
the cell Peclet number ``vmax h / kappa`` stays near 2 or below: 1a (vmax about 70) at 33 nodes
and finer.

Cases 1b and 1c are 1a at ``Ra = 1e5`` and ``1e6`` (:data:`CASES`). Case 2a (``viscosity_contrast = 1000``: ``eta = exp(-ln(1000) T)``, Ra 1e4 at the top's
viscosity) takes the viscosity at the centres from their temperature and at the basic nodes
from the mean temperature of the four cells around them (the geometric mean of their
viscosities; the wall temperature on a fixed wall), as the marker runs' geometric averaging
has it. Its cell Peclet number is about 16 at 65 nodes; central faces still converge there.

Results (``python -m fdmm.verification.steady_convection``) are in docs/thermal.md,
"Blankenbach 1a at 65 and 129 nodes" and "Blankenbach 2a on the grid alone".
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fdmm.boundary import TemperatureBCs, VelocityBCs
from fdmm.energy import EnergySolver
from fdmm.grid import Grid
from fdmm.heat_flow import nusselt
from fdmm.stokes import StokesSolution, StokesSolver

#: Blankenbach et al. (1989), case 1a (Ra = 1e4): best estimates of Nu and vrms (units kappa / H).
BLANKENBACH_1A = {"nu": 4.884409, "vrms": 42.864947}
#: Blankenbach et al. (1989), cases 1b (Ra = 1e5) and 1c (Ra = 1e6), isoviscous: best estimates.
BLANKENBACH_1B = {"nu": 10.534368, "vrms": 193.21454}
BLANKENBACH_1C = {"nu": 21.972465, "vrms": 833.98977}
#: Blankenbach et al. (1989), case 2a (Ra = 1e4, viscosity contrast 1000): best estimates.
BLANKENBACH_2A = {"nu": 10.0660, "vrms": 480.4334}
#: The cases :func:`main` runs: reference and the :func:`steady_convection` arguments (the
#: relaxation each needs to converge from the one-cell start).
CASES = {
    "1a": (BLANKENBACH_1A, {"rayleigh": 1e4}),
    "1b": (BLANKENBACH_1B, {"rayleigh": 1e5, "relax": 0.5, "tol": 1e-9}),
    "1c": (BLANKENBACH_1C, {"rayleigh": 1e6, "relax": 0.3, "tol": 1e-9}),
    "2a": (BLANKENBACH_2A, {"rayleigh": 1e4, "viscosity_contrast": 1000.0, "relax": 0.5, "tol": 1e-9}),
}


class SteadyConvectionError(RuntimeError):
    """The Picard iteration did not converge (names the iteration count and the last change)."""


@dataclass
class SteadyConvection:
    """The converged steady state.

    Attributes
    ----------
    T : ndarray, shape ``grid.shape("centres")``
    solution : StokesSolution
        The flow of ``T``.
    nu_top, nu_bottom : float
        Nusselt numbers from the discrete wall flux (:func:`fdmm.heat_flow.nusselt`, ``order=1``).
    vrms : float
        :meth:`fdmm.stokes.StokesSolution.vrms` (staggered quadrature).
    iterations : int
    change : float
        Largest temperature change of the last iteration.
    """

    T: np.ndarray
    solution: StokesSolution
    nu_top: float
    nu_bottom: float
    vrms: float
    iterations: int
    change: float


#: Face-value weights of the advective flux: the cells upstream-left to downstream-right of the face.
FACE_WEIGHTS = {"central": (0.5, 0.5), "fourth": (-1.0 / 12, 7.0 / 12, 7.0 / 12, -1.0 / 12)}


def _faces(cells: np.ndarray, flux: np.ndarray, scheme: str) -> tuple[list, list, list]:
    """Triplets of the advective flux through the faces between consecutive columns of ``cells``.

    ``cells[:, i]`` and ``cells[:, i + 1]`` share face ``i`` carrying ``flux[:, i]`` (velocity times
    face length) from the first to the second; the face value is the weighted mean of ``FACE_WEIGHTS``
    over the two cells (``"central"``) or four (``"fourth"``, where both neighbours exist; the faces
    next to a wall keep the two-cell mean).
    """
    rows, cols, vals = [], [], []
    nf = flux.shape[1]
    for f in range(nf):
        w = FACE_WEIGHTS[scheme] if scheme == "central" or 1 <= f <= nf - 2 else FACE_WEIGHTS["central"]
        off = -(len(w) // 2 - 1)
        for k, wk in enumerate(w):
            src = cells[:, f + off + k]
            for target, sign in ((cells[:, f], 1.0), (cells[:, f + 1], -1.0)):
                rows.append(target)
                cols.append(src)
                vals.append(sign * wk * flux[:, f])
    return rows, cols, vals


def advection_matrix(grid: Grid, vx: np.ndarray, vy: np.ndarray, scheme: str = "central") -> sp.csr_matrix:
    """Net advective outflow of each cell, ``C T``, for ``T`` at the centres.

    Parameters
    ----------
    grid : Grid
    vx, vy : ndarray
        Velocities at their staggered points (``grid.shape("vx")``, ``grid.shape("vy")``); the
        wall-normal ones are not used (no flux through a free-slip wall).
    scheme : {"central", "fourth"}
        Face values: the mean of the two cells beside the face (second order), or the
        fourth-order ``(-1, 7, 7, -1) / 12`` over four cells away from the walls.

    Returns
    -------
    scipy.sparse.csr_matrix
        ``(n, n)`` with ``n`` the number of cells, row-major like ``T.ravel()``.
    """
    if scheme not in FACE_WEIGHTS:
        raise ValueError(f"advection scheme must be one of {', '.join(FACE_WEIGHTS)}, got {scheme!r}")
    ny, nx = grid.shape("centres")
    idx = np.arange(nx * ny).reshape(ny, nx)
    rx, cx, vxs = _faces(idx, vx[:, 1:-1] * grid.dy, scheme)
    ry, cy, vys = _faces(idx.T, (vy[1:-1, :] * grid.dx).T, scheme)
    return sp.csr_matrix((np.concatenate(vxs + vys), (np.concatenate(rx + ry), np.concatenate(cx + cy))),
                         shape=(nx * ny, nx * ny))


def _buoyancy(T: np.ndarray) -> np.ndarray:
    """``-T`` at the vy points (the density anomaly; gravity ``-Ra`` gives the force ``Ra T``)."""
    rho = np.zeros((T.shape[0] + 1, T.shape[1]))
    rho[1:-1, :] = -0.5 * (T[1:, :] + T[:-1, :])
    rho[0, :], rho[-1, :] = -1.0, 0.0  # the wall temperatures (the wall-normal vy there is 0 anyway)
    return rho


def viscosities(T: np.ndarray, contrast: float, top: float = 0.0, bottom: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``eta = contrast^(-T)`` at the basic nodes and the centres (``eta_s``, ``eta_n``).

    The nodes take the mean temperature of the four cells around them (the geometric mean of
    their viscosities); on the bottom and top walls the wall temperatures ``bottom`` and
    ``top``, on the side walls the mean of the two cells beside the node.
    """
    b = np.log(contrast)
    Te = np.pad(T, 1, mode="edge")  # insulating sides: the cell beside the wall
    Tn = 0.25 * (Te[1:, 1:] + Te[:-1, 1:] + Te[1:, :-1] + Te[:-1, :-1])
    Tn[0, :], Tn[-1, :] = bottom, top  # the wall rows: the padded rows reach only these
    return np.exp(-b * Tn), np.exp(-b * T)


def steady_convection(nodes: int, rayleigh: float = 1e4, viscosity_contrast: float = 1.0, relax: float = 0.7,
                      tol: float = 1e-11, max_iterations: int = 500, advection: str = "central") -> SteadyConvection:
    """Steady convection in the unit box, heated from below, on the grid (Blankenbach 1a, 2a).

    Parameters
    ----------
    nodes : int
        Basic nodes a side.
    rayleigh : float
        At the viscosity of the top (``T = 0``).
    viscosity_contrast : float
        ``eta(0) / eta(1)``; ``eta = viscosity_contrast^(-T)`` (:func:`viscosities`), 1 isoviscous.
    relax : float
        Under-relaxation of the Picard update, in ``(0, 1]``.
    tol : float
        Stop when the largest temperature change of an iteration falls below it.
    max_iterations : int
    advection : {"central", "fourth"}
        Face values of the advective flux (:func:`advection_matrix`).

    Returns
    -------
    SteadyConvection

    Raises
    ------
    SteadyConvectionError
        No convergence within ``max_iterations``.
    """
    grid = Grid(nodes, nodes)
    stokes = StokesSolver(grid, VelocityBCs(), backend="superlu")
    bcs = TemperatureBCs(bottom=("fixed", 1.0), top=("fixed", 0.0))
    op = EnergySolver(grid, bcs).conduction(1.0)
    X, Y = grid.coords("centres")
    T = 1.0 - Y + 0.1 * np.cos(np.pi * X) * np.sin(np.pi * Y)  # one cell, rising on the left wall

    def flow(T):
        eta_s, eta_n = viscosities(T, viscosity_contrast)
        return stokes.solve(eta_s, eta_n, rho_vy=_buoyancy(T), gravity=(0.0, -rayleigh))

    change = np.inf
    for it in range(1, max_iterations + 1):
        sol = flow(T)
        A = (op.K + advection_matrix(grid, sol.vx, sol.vy, advection)).tocsc()
        T_next = spla.spsolve(A, op.g).reshape(T.shape)
        change = float(np.abs(T_next - T).max())
        T = T + relax * (T_next - T)
        if change < tol:
            sol = flow(T)
            nu = [nusselt(T, 1.0, bcs, grid, side=s) for s in ("top", "bottom")]
            return SteadyConvection(T, sol, nu[0], nu[1], sol.vrms(), it, change)
    raise SteadyConvectionError(f"steady convection at {nodes} nodes (viscosity contrast {viscosity_contrast:g}): no "
                                f"convergence in {max_iterations} Picard iterations (last largest temperature change "
                                f"{change:.2e}, tol {tol:.1e})")


def steady_1a(nodes: int, **kwargs) -> SteadyConvection:
    """Blankenbach case 1a on the grid: :func:`steady_convection` with ``CASES["1a"]``'s arguments (``kwargs`` win)."""
    return steady_convection(nodes, **{**CASES["1a"][1], **kwargs})


def steady_2a(nodes: int, **kwargs) -> SteadyConvection:
    """Blankenbach case 2a on the grid: :func:`steady_convection` with ``CASES["2a"]``'s arguments (viscosity
    contrast 1000, relaxation 0.5, tolerance 1e-9; ``kwargs`` win)."""
    return steady_convection(nodes, **{**CASES["2a"][1], **kwargs})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, nargs="+", default=[33, 65, 129])
    ap.add_argument("--advection", nargs="+", choices=sorted(FACE_WEIGHTS), default=["central", "fourth"])
    ap.add_argument("--case", nargs="+", choices=sorted(CASES), default=["1a"])
    args = ap.parse_args(argv)
    print(f"{'case':<4} {'advection':<9} {'nodes':>5} {'its':>4} {'Nu top':>18} {'Nu bottom':>18} {'vrms':>19} "
          f"{'vrms centres':>19}")
    for case in args.case:
        ref, kwargs = CASES[case]
        for scheme in args.advection:
            for n in args.nodes:
                s = steady_convection(n, advection=scheme, **kwargs)
                vc = s.solution.vrms("centres")
                cells = [f"{v:.5f} ({(v / r - 1) * 100:+.3f} %)" for v, r in
                         ((s.nu_top, ref["nu"]), (s.nu_bottom, ref["nu"]), (s.vrms, ref["vrms"]), (vc, ref["vrms"]))]
                print(f"{case:<4} {scheme:<9} {n:>5} {s.iterations:>4} " + " ".join(f"{c:>18}" for c in cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
