"""Verification cases: an analytic Stokes solution plus its set-up and error measure.

Each case is a plugin-like record in :data:`CASES` (see ``docs/benchmarks.md`` for the
definitions). :func:`run_case` builds the grid, samples the material fields (directly
on the grid, or from markers through an interpolator), solves with the staggered
Stokes solver and measures the error at each variable's own staggered points.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fdmm.boundary import SideBC, VelocityBCs
from fdmm.grid import Grid
from fdmm.stokes import StokesSolution, StokesSolver
# The package exposes the solution *functions* under the module names, so fetch the modules explicitly.
_solcx = importlib.import_module("fdmm.verification.analytic.solcx")
_solkz = importlib.import_module("fdmm.verification.analytic.solkz")
_solvi = importlib.import_module("fdmm.verification.analytic.solvi")


class CaseError(ValueError):
    """Raised for an unknown case or an invalid case parameter."""


@dataclass(frozen=True)
class Case:
    """One analytic benchmark.

    Attributes
    ----------
    name : str
    description : str
    domain : (x0, x1, y0, y1)
    defaults : dict
        Case parameters and their default values.
    exact : callable
        ``exact(x, y, **params) -> {"vx", "vy", "p", ...}``.
    viscosity, density : callable
        ``f(x, y, **params)`` material fields.
    boundary : str
        ``"free_slip"`` or ``"analytic"`` (the exact velocity on all four sides).
    """

    name: str
    description: str
    domain: tuple[float, float, float, float]
    defaults: dict
    exact: Callable
    viscosity: Callable
    density: Callable
    boundary: str = "free_slip"
    gravity: tuple[float, float] = (0.0, -1.0)
    discontinuous: bool = field(default=True)

    def params(self, **overrides) -> dict:
        """Default parameters updated with ``overrides`` (``None`` values ignored); unknown keys raise."""
        unknown = set(k for k, v in overrides.items() if v is not None) - set(self.defaults)
        if unknown:
            raise CaseError(f"case {self.name!r} has no parameter(s) {sorted(unknown)}; "
                            f"allowed: {', '.join(sorted(self.defaults)) or 'none'}")
        out = dict(self.defaults)
        out.update({k: v for k, v in overrides.items() if v is not None})
        return out

    def grid(self, nx: int, ny: int | None = None) -> Grid:
        """The case's grid with ``nx`` x ``ny`` basic nodes."""
        x0, x1, y0, y1 = self.domain
        return Grid(nx, nx if ny is None else ny, x0, x1, y0, y1)

    def bcs(self, **params) -> VelocityBCs:
        """The case's velocity boundary conditions."""
        if self.boundary == "free_slip":
            return VelocityBCs()
        p = self.params(**params)
        vx = lambda x, y: self.exact(x, y, **p)["vx"]  # noqa: E731
        vy = lambda x, y: self.exact(x, y, **p)["vy"]  # noqa: E731
        side = SideBC("velocity", vx, vy)
        return VelocityBCs(side, side, side, side)


CASES: dict[str, Case] = {
    "solcx": Case("solcx", "viscosity step 1 | 1e6 at x = 0.5, free slip (Zhong 1996; Duretz et al. 2011)",
                  _solcx.DOMAIN, {"eta_a": 1.0, "eta_b": 1e6, "xc": 0.5},
                  _solcx.solcx, _solcx.viscosity, _solcx.density),
    "solkz": Case("solkz", "viscosity exp(2 B y), contrast 1e6, free slip (Revenaugh & Parsons; Duretz et al. 2011)",
                  _solkz.DOMAIN, {"B": float(np.log(1e6) / 2)},
                  _solkz.solkz, _solkz.viscosity, _solkz.density, discontinuous=False),
    "solvi": Case("solvi", "circular inclusion 1e3 in pure shear, analytic velocity on all sides "
                  "(Schmid & Podladchikov 2003)",
                  _solvi.DOMAIN, {"radius": 0.2, "eta_matrix": 1.0, "eta_inclusion": 1e3, "strain_rate": -1.0},
                  _solvi.solvi, _solvi.viscosity, _solvi.density, boundary="analytic"),
}


def get_case(name: str) -> Case:
    """Look a case up by name; an unknown name lists the valid ones."""
    try:
        return CASES[name.lower()]
    except KeyError:
        raise CaseError(f"unknown verification case {name!r}; allowed: {', '.join(CASES)}") from None


def error_norms(numerical: np.ndarray, exact: np.ndarray) -> dict[str, float]:
    """L1 (mean absolute), L2 (root mean square) and Linf (maximum) of the pointwise error."""
    e = np.abs(np.asarray(numerical) - np.asarray(exact)).ravel()
    return {"L1": float(e.mean()), "L2": float(np.sqrt(np.mean(e * e))), "Linf": float(e.max())}


def measure_errors(case: Case, sol: StokesSolution, **params) -> dict[str, dict[str, float]]:
    """Errors of a solution against the case's exact solution at each variable's own points.

    Pressure is compared with both fields shifted to zero mean over the cell centres.
    """
    p = case.params(**params)
    g = sol.grid
    out = {}
    for name, loc, num in (("vx", "vx", sol.vx), ("vy", "vy", sol.vy), ("p", "centres", sol.p)):
        X, Y = g.coords(loc)
        ex = np.asarray(case.exact(X, Y, **p)[name], dtype=float)
        if name == "p":
            ex = ex - ex.mean()
            num = num - num.mean()
        out[name] = error_norms(num, ex)
    return out


#: Ways of putting a case's viscosity on the grid (``grid_materials``).
SAMPLINGS: tuple[str, ...] = ("harmonic", "arithmetic", "geometric", "point")


def grid_materials(case: Case, grid: Grid, sampling: str = "harmonic", subsamples: int = 8,
                   **params) -> dict[str, np.ndarray]:
    """The case's material fields defined directly on the grid points that need them.

    Parameters
    ----------
    case : Case
    grid : Grid
    sampling : {"harmonic", "arithmetic", "geometric", "point"}
        ``point`` evaluates the viscosity at each node and centre. The averages take
        the mean over the point's control volume (a ``dx`` x ``dy`` box centred on it,
        clipped to the domain), from ``subsamples`` x ``subsamples`` evaluations. A
        control-volume average is what markers converge to as they are refined, and it
        is far less sensitive than point sampling to where a sharp interface happens
        to cut the grid (``docs/stokes.md`` gives both sets of numbers).
    subsamples : int
        Evaluations per direction for the averages (>= 1).
    **params
        Case parameters.

    Returns
    -------
    dict
        ``eta_s`` (nodes), ``eta_n`` (centres), ``rho_vx``, ``rho_vy`` (density at the
        velocity points, always point values: the cases' densities are smooth).
    """
    if sampling not in SAMPLINGS:
        raise CaseError(f"unknown viscosity sampling {sampling!r}; allowed: {', '.join(SAMPLINGS)}")
    if int(subsamples) < 1:
        raise CaseError(f"subsamples must be >= 1, got {subsamples!r}")
    p = case.params(**params)
    mat = {}
    offsets = (np.arange(int(subsamples)) + 0.5) / int(subsamples) - 0.5
    x0, x1, y0, y1 = grid.x0, grid.x1, grid.y0, grid.y1
    for key, loc in (("eta_s", "nodes"), ("eta_n", "centres")):
        X, Y = grid.coords(loc)
        if sampling == "point":
            mat[key] = np.broadcast_to(case.viscosity(X, Y, **p), X.shape).astype(float)
            continue
        # Clip the box to the domain: sub-samples are spread over the part inside.
        lox, hix = np.maximum(X - grid.dx / 2, x0), np.minimum(X + grid.dx / 2, x1)
        loy, hiy = np.maximum(Y - grid.dy / 2, y0), np.minimum(Y + grid.dy / 2, y1)
        acc = np.zeros(X.shape)
        for ox in offsets:
            xs = 0.5 * (lox + hix) + ox * (hix - lox)
            for oy in offsets:
                ys = 0.5 * (loy + hiy) + oy * (hiy - loy)
                v = np.broadcast_to(case.viscosity(xs, ys, **p), X.shape).astype(float)
                acc += v if sampling == "arithmetic" else (1.0 / v if sampling == "harmonic" else np.log(v))
        acc /= offsets.size ** 2
        mat[key] = acc if sampling == "arithmetic" else (1.0 / acc if sampling == "harmonic" else np.exp(acc))
    for key, loc in (("rho_vx", "vx"), ("rho_vy", "vy")):
        X, Y = grid.coords(loc)
        mat[key] = np.broadcast_to(case.density(X, Y, **p), X.shape).astype(float)
    return mat


def marker_materials(case: Case, grid: Grid, interpolator: str = "mic", markers_per_cell: int = 16,
                     seed: int = 0, layout: str = "random", averaging: str = "harmonic",
                     interpolator_params: dict | None = None, **params) -> tuple[dict[str, np.ndarray], dict]:
    """The case's material fields carried on markers and interpolated to the grid.

    Markers are seeded (``markers_per_cell`` in each cell, ``layout``, ``seed``), get the
    case's viscosity and density at their positions, and the chosen scheme moves them to
    the grid: viscosity to nodes and centres with ``averaging``, density to the vx and vy
    points (arithmetic).

    Returns
    -------
    materials : dict
        ``eta_s``, ``eta_n``, ``rho_vx``, ``rho_vy``.
    info : dict
        ``markers`` (count), ``interpolator``, ``averaging``, ``layout``, ``seed``, timings, the
        scheme's diagnostics.
    """
    from fdmm import interpolators
    from fdmm.markers import Markers

    p = case.params(**params)
    t0 = time.perf_counter()
    m = Markers.seed(grid, markers_per_cell, layout, seed)
    m.sort(grid)
    eta = np.broadcast_to(case.viscosity(m.x, m.y, **p), m.x.shape).astype(float)
    rho = np.broadcast_to(case.density(m.x, m.y, **p), m.x.shape).astype(float)
    scheme = interpolators.create(interpolator, interpolator_params)
    t1 = time.perf_counter()
    mat = {
        "eta_s": scheme.to_grid(m, eta, grid, "nodes", averaging),
        "eta_n": scheme.to_grid(m, eta, grid, "centres", averaging),
        "rho_vx": scheme.to_grid(m, rho, grid, "vx"),
        "rho_vy": scheme.to_grid(m, rho, grid, "vy"),
    }
    t2 = time.perf_counter()
    info = {"markers": len(m), "interpolator": scheme.name, "averaging": averaging, "layout": layout, "seed": seed,
            "seed_s": t1 - t0, "to_grid_s": t2 - t1,
            "diagnostics": {k: v for k, v in scheme.diagnostics.items() if np.isscalar(v)}}
    return mat, info


def run_case(name: str, nx: int, ny: int | None = None, backend: str = "auto", materials: dict | None = None,
             sampling: str = "harmonic", interpolator: str | None = None, markers_per_cell: int = 16, seed: int = 0,
             layout: str = "random", averaging: str = "harmonic", **params) -> tuple[dict, StokesSolution]:
    """Solve one verification case and measure its errors.

    Parameters
    ----------
    name : {"solcx", "solkz", "solvi"}
    nx, ny : int
        Basic nodes per side (``ny`` defaults to ``nx``).
    backend : str
        Linear-solver backend.
    materials : dict, optional
        Precomputed ``eta_s``, ``eta_n``, ``rho_vx``, ``rho_vy`` (e.g. from markers);
        default: defined directly on the grid with :func:`grid_materials`.
    sampling : str
        Grid sampling of the viscosity when neither ``materials`` nor ``interpolator`` is given
        (see :func:`grid_materials`).
    interpolator : str, optional
        Carry the properties on markers and move them to the grid with this scheme
        (:func:`marker_materials`, with ``markers_per_cell``, ``seed``, ``layout``, ``averaging``).
    **params
        Case parameters (e.g. ``radius`` for SolVI).

    Returns
    -------
    result : dict
        ``{"case", "nx", "ny", "params", "interpolator", "markers_per_cell", "errors", "timings", "residual"}``.
    solution : StokesSolution
    """
    case = get_case(name)
    p = case.params(**params)
    grid = case.grid(nx, ny)
    t0 = time.perf_counter()
    marker_info = None
    if materials is not None:
        mat = materials
    elif interpolator is not None:
        mat, marker_info = marker_materials(case, grid, interpolator, markers_per_cell, seed, layout, averaging, **p)
    else:
        mat = grid_materials(case, grid, sampling, **p)
    t_mat = time.perf_counter() - t0
    solver = StokesSolver(grid, case.bcs(**p), backend=backend)
    sol = solver.solve(mat["eta_s"], mat["eta_n"], mat["rho_vx"], mat["rho_vy"], case.gravity)
    result = {
        "case": case.name,
        "nx": grid.nx,
        "ny": grid.ny,
        "params": p,
        "sampling": None if (materials is not None or interpolator is not None) else sampling,
        "interpolator": marker_info["interpolator"] if marker_info else None,
        "markers_per_cell": markers_per_cell if marker_info else None,
        "errors": measure_errors(case, sol, **p),
        "timings": {"assemble_s": sol.timings["assemble_s"], "solve_s": sol.timings["solve_s"],
                    "materials_s": t_mat},
        "residual": sol.residual,
        "backend": sol.info["backend"],
    }
    if marker_info:
        result["markers"] = marker_info

    return result, sol


def observed_orders(resolutions, errors) -> float:
    """Fitted slope of ``log(error)`` against ``log(h)`` (``h`` = 1 / (n - 1)), the observed order."""
    h = 1.0 / (np.asarray(resolutions, dtype=float) - 1.0)
    slope, _ = np.polyfit(np.log(h), np.log(np.asarray(errors, dtype=float)), 1)
    return float(slope)
