"""Finite-difference verification: solve a registered case on the staggered grid and measure its errors.

:func:`run_case` builds the case's grid, puts its material fields on the grid (directly,
:func:`grid_materials`, or from markers through an interpolator, :func:`marker_materials`),
solves with the staggered Stokes solver and measures the error at each variable's own
staggered points (:func:`measure_errors`). The cases come from the registry
:mod:`verification.cases`.
"""

from __future__ import annotations

import time

import numpy as np

from fdmm.boundary import SideBC, VelocityBCs
from fdmm.grid import Grid
from fdmm.stokes import StokesSolution, StokesSolver
from fdmm.verification.cases import Case, CaseError, get


def velocity_bcs(case: Case, **params) -> VelocityBCs:
    """The FD velocity boundary conditions of a case's :attr:`~verification.cases.Case.boundary`.

    Parameters
    ----------
    case : Case
    **params
        Case parameters (the exact velocity of ``exact_velocity`` depends on them).

    Returns
    -------
    fdmm.boundary.VelocityBCs
        Free slip on every side, or the exact velocity prescribed on every side.
    """
    if case.boundary == "free_slip":
        return VelocityBCs()
    p = case.params(**params)
    side = SideBC("velocity", lambda x, y: case.exact(x, y, **p)["vx"], lambda x, y: case.exact(x, y, **p)["vy"])
    return VelocityBCs(side, side, side, side)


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


def exact_on_grid(case, grid, params) -> dict:
    """The case's exact ``vx``, ``vy``, ``p`` at their staggered points of ``grid``.

    Parameters
    ----------
    case : verification.cases.Case
    grid : fdmm.grid.Grid
    params : dict
        Case parameters.

    Returns
    -------
    dict
    """
    out = {}
    for f, loc in (("vx", "vx"), ("vy", "vy"), ("p", "centres")):
        X, Y = grid.coords(loc)
        out[f] = np.asarray(np.broadcast_to(case.exact(X, Y, **params)[f], X.shape), dtype=float)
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


def _spec_value(text: str):
    """A ``key=value`` value: int, float, true/false, else the string."""
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def parse_interpolator(spec: str) -> tuple[str, dict | None]:
    """Split an interpolator spec ``"NAME[:key=value[,key=value]]"`` into name and parameters.

    Parameters
    ----------
    spec : str
        E.g. ``"mic"`` or ``"mic:stencil=1-cell,weighting=quadrant"`` (the parameters of a
        model file's ``[interpolator]`` section; numbers and ``true``/``false`` are converted).

    Returns
    -------
    name : str
    params : dict or None
        None when the spec names no parameter.

    Raises
    ------
    CaseError
        For an item that is not ``key=value``.
    """
    name, _, rest = str(spec).partition(":")
    params = {}
    for item in filter(None, (t.strip() for t in rest.split(","))):
        key, eq, val = item.partition("=")
        if not eq or not key.strip():
            raise CaseError(f"interpolator {spec!r}: parameter {item!r} is not key=value")
        params[key.strip()] = _spec_value(val.strip())
    return name.strip(), params or None


def marker_materials(case: Case, grid: Grid, interpolator: str = "mic", markers_per_cell: int = 16,
                     seed: int = 0, layout: str = "random", averaging: str = "harmonic",
                     interpolator_params: dict | None = None, **params) -> tuple[dict[str, np.ndarray], dict]:
    """The case's material fields carried on markers and interpolated to the grid.

    Markers are seeded (``markers_per_cell`` in each cell, ``layout``, ``seed``), get the
    case's viscosity and density at their positions, and the chosen scheme moves them to
    the grid: viscosity to nodes and centres with ``averaging``, density to the vx and vy
    points (arithmetic). ``interpolator`` may carry parameters, ``"NAME:key=value,..."``
    (:func:`parse_interpolator`); ``interpolator_params`` override them.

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
    name, spec_params = parse_interpolator(interpolator)
    merged = {**(spec_params or {}), **(interpolator_params or {})}
    scheme = interpolators.create(name, merged or None)
    t1 = time.perf_counter()
    mat = {
        "eta_s": scheme.to_grid(m, eta, grid, "nodes", averaging),
        "eta_n": scheme.to_grid(m, eta, grid, "centres", averaging),
        "rho_vx": scheme.to_grid(m, rho, grid, "vx"),
        "rho_vy": scheme.to_grid(m, rho, grid, "vy"),
    }
    t2 = time.perf_counter()
    info = {"markers": len(m), "interpolator": scheme.name, "interpolator_params": merged or None,
            "averaging": averaging, "layout": layout, "seed": seed,
            "seed_s": t1 - t0, "to_grid_s": t2 - t1,
            "diagnostics": {k: v for k, v in scheme.diagnostics.items() if np.isscalar(v)}}
    return mat, info


def run_case(name: str, nx: int, ny: int | None = None, backend: str = "auto", materials: dict | None = None,
             sampling: str = "harmonic", interpolator: str | None = None, markers_per_cell: int = 16, seed: int = 0,
             layout: str = "random", averaging: str = "harmonic", **params) -> tuple[dict, StokesSolution]:
    """Solve one verification case and measure its errors.

    Parameters
    ----------
    name : str
        A registered case (:func:`verification.cases.available`).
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
        Carry the properties on markers and move them to the grid with this scheme, ``NAME`` or
        ``NAME:key=value,...`` (:func:`marker_materials`, with ``markers_per_cell``, ``seed``,
        ``layout``, ``averaging``).
    **params
        Case parameters (e.g. ``radius`` for SolVI).

    Returns
    -------
    result : dict
        ``{"case", "nx", "ny", "params", "interpolator", "markers_per_cell", "errors", "timings", "residual"}``.
    solution : StokesSolution
    """
    case = get(name)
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
    solver = StokesSolver(grid, velocity_bcs(case, **p), backend=backend)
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
        result["interpolator_params"] = marker_info["interpolator_params"]

    return result, sol


def observed_orders(resolutions, errors) -> float:
    """Fitted slope of ``log(error)`` against ``log(h)`` (``h`` = 1 / (n - 1)), the observed order."""
    h = 1.0 / (np.asarray(resolutions, dtype=float) - 1.0)
    slope, _ = np.polyfit(np.log(h), np.log(np.asarray(errors, dtype=float)), 1)
    return float(slope)
