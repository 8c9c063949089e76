"""FD vs FE vs analytic: the cross-check behind ``fdmm crosscheck``.

The finite-difference solution (grid-defined properties, :func:`verification.fd.run_case`)
and a Q2P-1 finite-element solution (:mod:`verification.fe`) of the same case are both
compared with the analytic solution, and with each other at the FD points (each
variable at its own staggered points; pressures at zero mean over the cell centres).
"""

from __future__ import annotations

import numpy as np

from fdmm.verification import fe
from fdmm.verification.cases import get
from fdmm.verification.fd import error_norms, run_case


def crosscheck(case: str, fe_backend: str = "skfem", nx: int = 101, ne: int | None = None,
               conforming: bool | None = None, sampling: str = "harmonic", **params) -> dict:
    """Solve ``case`` with FD and FE and compare.

    Parameters
    ----------
    case : str
        A registered case with an FE problem (:attr:`verification.cases.Case.fe`).
    fe_backend : {"skfem", "fenicsx"}
    nx : int
        FD basic nodes per side.
    ne : int, optional
        FE cells per side; default ``(nx - 1) // 2`` (the same number of velocity nodes).
    conforming : bool, optional
        FE mesh fitted to the viscosity interface (default: yes where the case has one, e.g. SolCx and SolVI).
    sampling : str
        FD viscosity sampling (:func:`verification.fd.grid_materials`).
    **params
        Case parameters (e.g. ``radius``).

    Returns
    -------
    dict
        ``{"case", "fe", "nx", "ne", "conforming", "params", "errors", "fd_errors", "fd_vs_fe", "timings"}``:
        ``errors`` are the FE errors against the analytic solution (same shape and norms as
        ``fdmm verify``), ``fd_errors`` the FD ones, ``fd_vs_fe`` the norms of the difference
        at the FD points.
    """
    c = get(case)
    p = c.params(**params)
    if ne is None:
        ne = max((nx - 1) // 2, 2)
    fitted = c.fe is not None and c.fe.conforming_mesh is not None
    if conforming is None:
        conforming = fitted
    if conforming and fitted and c.fe.even_cells and ne % 2:
        ne += 1  # e.g. SolCx: the step at x = 0.5 must be a mesh line
    fd, sol = run_case(c.name, nx, sampling=sampling, **p)
    g = sol.grid
    locs = {"vx": "vx", "vy": "vy", "p": "centres"}
    coords = {name: g.coords(loc) for name, loc in locs.items()}
    xs = np.concatenate([coords[k][0].ravel() for k in locs])
    ys = np.concatenate([coords[k][1].ravel() for k in locs])
    # With ne = (nx - 1) / 2 the FD cell centres (pressure points) never lie on an FE cell edge,
    # where the discontinuous FE pressure would be ambiguous.
    res = fe.solve(fe_backend, c.name, ne, conforming=conforming, points=(xs, ys), **p)
    pts = res["points"]
    diff = {}
    start = 0
    fd_fields = {"vx": sol.vx, "vy": sol.vy, "p": sol.p}
    for name in locs:
        size = coords[name][0].size
        fe_vals = np.asarray(pts[name][start:start + size]).reshape(coords[name][0].shape)
        start += size
        fd_vals = fd_fields[name]
        ok = np.isfinite(fe_vals)
        if name == "p":
            fe_vals = fe_vals - fe_vals[ok].mean()
            fd_vals = fd_vals - fd_vals.mean()
        diff[name] = error_norms(fd_vals[ok], fe_vals[ok])
    return {"case": c.name, "fe": fe_backend, "nx": g.nx, "ne": ne, "conforming": bool(conforming), "params": p,
            "errors": res["errors"], "fd_errors": fd["errors"], "fd_vs_fe": diff,
            "timings": {"fd_assemble_s": fd["timings"]["assemble_s"], "fd_solve_s": fd["timings"]["solve_s"],
                        **{f"fe_{k}": v for k, v in res.get("timings", {}).items()}}}
