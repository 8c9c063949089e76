#!/usr/bin/python3
"""Q2P-1 (Q2 x DPC1) Stokes solver on DOLFINx 0.5, run by Debian's system Python.

This script runs under ``/usr/bin/python3`` with Debian 12's ``python3-dolfinx-real``
(DOLFINx 0.5, numpy 1.24) and therefore cannot import the project's virtualenv
(numpy 2). Of fdmm it imports only the case's module, the case registry and the
analytic solution (numpy only, :func:`load_case`). The fdmm side
(:mod:`verification.fe.fenicsx_runner`) talks to it through plain files:

Input (``INPUT.json``)::

    {"case": "solkz", "params": {...}, "n": 16, "conforming": false,
     "domain": [x0, x1, y0, y1], "boundary": "free_slip" | "exact_velocity",
     "case_module": "fdmm.verification.cases.solkz",
     "packages": {"fdmm": ".../fdmm", "fdmm.verification": ".../verification"},
     "quad_degree": 6, "error_degree": 10,
     "mesh_npz": null | "mesh.npz",      # nodes (N, 2), cells (M, 9) lattice order
     "bc_npz": null | "bc.npz",          # points (K, 2), vx (K,), vy (K,)
     "points_npz": null | "points.npz",  # x (P,), y (P,)
     "output_json": "out.json", "output_npz": "out.npz"}

Output: ``output_json`` (timings, DOF counts, pressure mean, boundary and
divergence checks, versions) and ``output_npz`` with the solution at the points
of a tensor Gauss rule of degree ``error_degree`` on every cell (``qx``, ``qy``,
``qw`` physical weights, ``qvx``, ``qvy``, ``qp``, and the sampled ``qeta``,
``qrho``) and at the requested points (``vx``, ``vy``, ``p``; NaN outside the
mesh). The error norms are computed on the fdmm side from the quadrature data,
against the analytic solutions of :mod:`verification.analytic`.

Discretisation: continuous Q2 vector velocity and discontinuous linear pressure
``DPC1`` (basix; defined on the reference cell, i.e. the "mapped" P-1, which on
the axis-aligned rectangles of the structured meshes equals the physical P-1).
Viscosity and density are UFL expressions of the spatial coordinate evaluated
at the quadrature points of a ``quad_degree`` tensor Gauss rule; with
``conforming`` the viscosity is a cell-wise constant (DG0) interpolated at cell
midpoints (the mesh must follow the interface). Free slip fixes the normal
velocity component; Dirichlet data are looked up from ``bc_npz``. The pressure
constant is fixed by pinning the first pressure DOF of one cell and removing the
domain mean afterwards. Direct solve with MUMPS through PETSc. Runs in parallel
under ``mpirun -n N``: quadrature data and point values are gathered on rank 0,
which alone writes the outputs.

The material fields come from the case's ``ufl_materials``
(:class:`verification.cases.FEProblem`: the analytic module's formulas, same ``<=``
rule on interfaces); the runner's tests compare the sampled ``qeta`` / ``qrho`` with
the analytic modules.

Usage: ``python3 fenicsx_q2p1.py INPUT.json [--verbose]`` (``--verbose`` prints a
summary on rank 0, for debugging only).
"""

import json
import logging
import sys
import time

T_START = time.perf_counter()

import numpy as np  # noqa: E402
import ufl  # noqa: E402
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

import basix  # noqa: E402
import dolfinx  # noqa: E402
import dolfinx.fem.petsc  # noqa: E402
from dolfinx import fem, geometry, mesh  # noqa: E402

T_IMPORT = time.perf_counter()
logging.getLogger().setLevel(logging.WARNING)

# dolfinx node order of a 9-node quadrilateral from the lattice order (i + 3 j):
# vertices (0,0) (1,0) (0,1) (1,1), edges v0v1 v0v2 v1v3 v2v3, centre
LATTICE_TO_DOLFINX = [0, 2, 6, 8, 1, 3, 5, 7, 4]


def load_case(cfg):
    """The registered case of ``cfg`` (:mod:`verification.cases`), imported without the venv.

    ``cfg["packages"]`` maps ``fdmm`` and ``fdmm.verification`` to their folders; both
    become bare namespace modules here, so importing the case module
    ``cfg["case_module"]`` runs only it, the registry and the analytic module (numpy),
    not the rest of the package (numba, scipy) that this Python does not have.

    Parameters
    ----------
    cfg : dict
        The input configuration.

    Returns
    -------
    verification.cases.Case
    """
    import importlib
    import types

    for name, path in cfg["packages"].items():  # parents first
        if name not in sys.modules:
            pkg = types.ModuleType(name)
            pkg.__path__ = [path]
            sys.modules[name] = pkg
    importlib.import_module(cfg["case_module"])
    from fdmm.verification.cases import get

    return get(cfg["case"])


def materials(cfg, prm, x, msh, conforming):
    """Viscosity and density of the case as UFL expressions (the case's ``ufl_materials``).

    Parameters
    ----------
    cfg : dict
        The input configuration (``case``, ``case_module``, ``packages``).
    prm : dict
        Case parameters.
    x : ufl.SpatialCoordinate
        The spatial coordinate of the mesh.
    msh : dolfinx.mesh.Mesh
        The mesh.
    conforming : bool
        Replace a discontinuous viscosity by its cell-wise (DG0) value at the
        cell midpoints (for meshes that follow the interface).

    Returns
    -------
    eta, rho
        UFL expressions (or a DG0 function / a constant).
    """
    eta, rho, eta_np = load_case(cfg).fe.ufl_materials(ufl, x, **prm)
    if rho is None:
        rho = fem.Constant(msh, PETSc.ScalarType(0.0))  # a literal zero would empty the form
    if conforming and eta_np is not None:
        Q0 = fem.FunctionSpace(msh, ("DG", 0))
        eta_c = fem.Function(Q0)
        eta_c.interpolate(eta_np)  # DG0: evaluated at the cell midpoints
        eta = eta_c
    return eta, rho


def build_mesh(comm, cfg):
    """Create the mesh: uniform quadrilaterals, or the 9-node mesh in ``mesh_npz``.

    Parameters
    ----------
    comm : mpi4py.MPI.Comm
        Communicator; rank 0 reads the mesh file and DOLFINx distributes it.
    cfg : dict
        The input configuration (``domain``, ``n``, ``mesh_npz``).

    Returns
    -------
    (dolfinx.mesh.Mesh, bool)
        The mesh and whether its cells are curved (Q2 geometry).
    """
    x0, x1, y0, y1 = cfg["domain"]
    if cfg.get("mesh_npz"):
        domain = ufl.Mesh(ufl.VectorElement("Lagrange", ufl.quadrilateral, 2))
        if comm.rank == 0:
            data = np.load(cfg["mesh_npz"])
            nodes = np.ascontiguousarray(data["nodes"], dtype=np.float64)
            cells = np.ascontiguousarray(data["cells"][:, LATTICE_TO_DOLFINX], dtype=np.int64)
        else:
            nodes = np.zeros((0, 2), dtype=np.float64)
            cells = np.zeros((0, 9), dtype=np.int64)
        return mesh.create_mesh(comm, cells, nodes, domain), True
    n = int(cfg["n"])
    msh = mesh.create_rectangle(comm, [np.array([x0, y0]), np.array([x1, y1])], [n, n],
                                mesh.CellType.quadrilateral)
    return msh, False


def boundary_lookup(points, values, tol, domain):
    """Interpolation callable returning Dirichlet data stored at boundary points.

    Parameters
    ----------
    points : numpy.ndarray
        ``(K, 2)`` boundary points with data.
    values : numpy.ndarray
        ``(K, 2)`` velocity at those points.
    tol : float
        Matching tolerance (distance).
    domain : sequence of float
        ``(x0, x1, y0, y1)``; a boundary point without data raises.

    Returns
    -------
    callable
        ``f(x) -> (2, N)`` for :meth:`dolfinx.fem.Function.interpolate`; zero at
        interior points (only boundary DOFs are used).
    """
    x0, x1, y0, y1 = domain

    def f(x):
        out = np.zeros((2, x.shape[1]))
        if points.shape[0] == 0 or x.shape[1] == 0:
            return out
        xy = x[:2].T
        for start in range(0, xy.shape[0], 4096):
            blk = xy[start:start + 4096]
            d2 = ((blk[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
            j = np.argmin(d2, axis=1)
            ok = d2[np.arange(blk.shape[0]), j] <= tol * tol
            on_bnd = ((np.abs(blk[:, 0] - x0) < tol) | (np.abs(blk[:, 0] - x1) < tol)
                      | (np.abs(blk[:, 1] - y0) < tol) | (np.abs(blk[:, 1] - y1) < tol))
            if np.any(on_bnd & ~ok):
                bad = blk[np.flatnonzero(on_bnd & ~ok)[0]]
                raise RuntimeError(f"no Dirichlet data for boundary point {bad.tolist()}")
            out[0, start:start + blk.shape[0]] = np.where(ok, values[j, 0], 0.0)
            out[1, start:start + blk.shape[0]] = np.where(ok, values[j, 1], 0.0)
        return out
    return f


def _owned_cells(msh):
    return np.arange(msh.topology.index_map(msh.topology.dim).size_local, dtype=np.int32)


def _gather_concat(comm, arr):
    parts = comm.gather(np.asarray(arr), root=0)
    if comm.rank == 0:
        return np.concatenate(parts) if parts else np.zeros(0)
    return None


def evaluate_points(msh, w_u, w_p, px, py, curved):
    """Evaluate velocity and pressure at the points that lie in locally owned cells.

    Parameters
    ----------
    msh : dolfinx.mesh.Mesh
        The mesh.
    w_u, w_p : dolfinx.fem.Function
        Collapsed velocity and pressure.
    px, py : numpy.ndarray
        Point coordinates.
    curved : bool
        Resolve several candidate cells by pulling the point back (curved cells).

    Returns
    -------
    numpy.ndarray
        ``(P, 3)``: ``vx, vy, p``; NaN for points not in an owned cell.
    """
    npts = px.size
    vals = np.full((npts, 3), np.nan)
    if npts == 0:
        return vals
    pts = np.zeros((npts, 3))
    pts[:, 0], pts[:, 1] = px, py
    ncells = msh.topology.index_map(2).size_local
    tree = geometry.BoundingBoxTree(msh, 2, entities=np.arange(ncells, dtype=np.int32))
    cand = geometry.compute_collisions(tree, pts)
    coll = geometry.compute_colliding_cells(msh, cand, pts)
    gx = msh.geometry.x
    gdm = msh.geometry.dofmap
    cmap = msh.geometry.cmap
    offs = np.asarray(coll.offsets)
    arr = np.asarray(coll.array)
    count = offs[1:] - offs[:-1]
    idx = np.flatnonzero(count > 0)
    cells = arr[offs[:-1][idx]].astype(np.int32)
    if curved:
        # curved cells: among several candidates take the one whose pull-back lies in
        # the reference square (the collision test uses the convex hull of the nodes)
        for j in np.flatnonzero(count[idx] > 1):
            i = idx[j]
            for c in coll.links(i):
                X = cmap.pull_back(pts[i:i + 1, :2], gx[gdm.links(c), :2])
                if np.all(X >= -1e-10) and np.all(X <= 1 + 1e-10):
                    cells[j] = c
                    break
    if idx.size:
        vals[idx, :2] = np.reshape(w_u.eval(pts[idx], cells), (idx.size, 2))
        vals[idx, 2] = np.reshape(w_p.eval(pts[idx], cells), (idx.size, -1))[:, 0]
    return vals


def boundary_conditions(msh, W, cfg):
    """Velocity boundary conditions of ``cfg["boundary"]`` and the pinned pressure DOF.

    Parameters
    ----------
    msh : dolfinx.mesh.Mesh
        The mesh.
    W : dolfinx.fem.FunctionSpace
        The mixed velocity-pressure space.
    cfg : dict
        The input configuration (``domain``, ``boundary``, ``bc_npz``).

    Returns
    -------
    bcs : list
        Dirichlet conditions (the last one pins the pressure).
    bc_dofs : dict
        Constrained velocity DOFs: per component (free slip) or ``"all"``.
    ubc : dolfinx.fem.Function or None
        The prescribed velocity (``exact_velocity``).
    """
    x0, x1, y0, y1 = (float(v) for v in cfg["domain"])
    tdim = msh.topology.dim
    tol = 1e-10 * max(x1 - x0, y1 - y0)
    bcs, bc_dofs, ubc = [], {}, None
    if cfg["boundary"] == "free_slip":
        for comp, (lo, hi) in ((0, (x0, x1)), (1, (y0, y1))):
            Vc, _ = W.sub(0).sub(comp).collapse()
            def on_side(X, lo=lo, hi=hi, c=comp):
                return np.isclose(X[c], lo, atol=tol) | np.isclose(X[c], hi, atol=tol)

            facets = mesh.locate_entities_boundary(msh, tdim - 1, on_side)
            dofs = fem.locate_dofs_topological((W.sub(0).sub(comp), Vc), tdim - 1, facets)
            zero = fem.Function(Vc)
            bcs.append(fem.dirichletbc(zero, dofs, W.sub(0).sub(comp)))
            bc_dofs[comp] = dofs
    elif cfg["boundary"] == "exact_velocity":
        V, _ = W.sub(0).collapse()
        data = np.load(cfg["bc_npz"])
        pts = np.asarray(data["points"], dtype=float)
        vals = np.column_stack([data["vx"], data["vy"]])
        ubc = fem.Function(V)
        ubc.interpolate(boundary_lookup(pts, vals, 1e-9 * max(x1 - x0, y1 - y0), (x0, x1, y0, y1)))
        facets = mesh.locate_entities_boundary(msh, tdim - 1, lambda X: np.full(X.shape[1], True))
        dofs = fem.locate_dofs_topological((W.sub(0), V), tdim - 1, facets)
        bcs.append(fem.dirichletbc(ubc, dofs, W.sub(0)))
        bc_dofs["all"] = dofs
    else:
        raise ValueError(f"unknown boundary {cfg['boundary']!r}")
    # pin one pressure DOF (rank 0, cell 0) to remove the constant null space
    if msh.comm.rank == 0:
        pin = np.array([W.sub(1).dofmap.cell_dofs(0)[0]], dtype=np.int32)
    else:
        pin = np.zeros(0, dtype=np.int32)
    bcs.append(fem.dirichletbc(PETSc.ScalarType(0.0), pin, W.sub(1)))
    return bcs, bc_dofs, ubc


def boundary_deviation(comm, wh, cfg, bc_dofs, ubc):
    """Max ``|v.n|`` (free slip) or max ``|v - v_bc|`` (exact velocity) at the boundary DOFs, all ranks."""
    bmax = 0.0
    if cfg["boundary"] == "free_slip":
        for comp, dofs in bc_dofs.items():
            vals_ = wh.x.array[dofs[0]]
            bmax = max(bmax, float(np.max(np.abs(vals_))) if vals_.size else 0.0)
    else:
        dofs = bc_dofs["all"]
        vals_ = wh.x.array[dofs[0]] - ubc.x.array[dofs[1]]
        bmax = float(np.max(np.abs(vals_))) if vals_.size else 0.0
    return comm.allreduce(bmax, op=MPI.MAX)


def quadrature_data(comm, msh, x, uh, ph, eta, rho, p_mean, edeg):
    """Solution, materials and physical weights at a degree-``edeg`` Gauss rule, gathered on rank 0.

    Returns
    -------
    gathered : dict or None
        ``qx``, ``qy``, ``qw``, ``qvx``, ``qvy``, ``qp`` (zero mean), ``qeta``, ``qrho`` (rank 0).
    ncells : int
        Locally owned cells.
    """
    Xq, Wq = basix.make_quadrature(basix.CellType.quadrilateral, edeg)
    cells = _owned_cells(msh)
    nq = Wq.size

    def ev(expr):
        return fem.Expression(expr, Xq).eval(cells).reshape(cells.size, nq, -1)

    xq = ev(x)
    uq = ev(uh)
    pq = ev(ph)[..., 0] - p_mean
    detj = np.abs(ev(ufl.JacobianDeterminant(msh))[..., 0])
    etaq = ev(eta + 0.0 * x[0])[..., 0]
    rhoq = ev(rho + 0.0 * x[0])[..., 0]
    wq = detj * Wq[None, :]
    gathered = {k: _gather_concat(comm, arr.ravel()) for k, arr in (
        ("qx", xq[..., 0]), ("qy", xq[..., 1]), ("qw", wq), ("qvx", uq[..., 0]),
        ("qvy", uq[..., 1]), ("qp", pq), ("qeta", etaq), ("qrho", rhoq))}
    return gathered, int(cells.size)


def point_values(comm, msh, wh, cfg, p_mean, curved):
    """Velocity and pressure (zero mean) at the points of ``points_npz``, on rank 0; else ``None``."""
    if not cfg.get("points_npz"):
        return None
    data = np.load(cfg["points_npz"])
    px = np.asarray(data["x"], dtype=float).ravel()
    py = np.asarray(data["y"], dtype=float).ravel()
    # Function.eval does not take mixed functions: collapse the two parts
    u_f = wh.sub(0).collapse()
    p_f = wh.sub(1).collapse()
    local = evaluate_points(msh, u_f, p_f, px, py, curved)
    parts = comm.gather(local, root=0)
    if comm.rank != 0:
        return None
    pvals = np.full_like(local, np.nan)
    for part in parts:
        fill = np.isnan(pvals[:, 0]) & ~np.isnan(part[:, 0])
        pvals[fill] = part[fill]
    pvals[:, 2] -= p_mean
    return pvals


def write_outputs(cfg, gathered, pvals, info, timings, verbose):
    """Rank 0: the NPZ (quadrature data, point values) and the JSON summary."""
    out = {k: v for k, v in gathered.items()}
    if pvals is not None:
        out["vx"], out["vy"], out["p"] = pvals[:, 0], pvals[:, 1], pvals[:, 2]
    t0 = time.perf_counter()
    np.savez(cfg["output_npz"], **out)
    timings["write"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - T_START
    info = {**info, "pressure_mean": float(np.sum(gathered["qp"] * gathered["qw"]) / np.sum(gathered["qw"])),
            "timings": timings,
            "versions": {"dolfinx": dolfinx.__version__, "basix": basix.__version__,
                         "ufl": getattr(ufl, "__version__", "?"), "numpy": np.__version__,
                         "petsc": ".".join(str(v) for v in PETSc.Sys.getVersion()),
                         "python": sys.version.split()[0]}}
    with open(cfg["output_json"], "w") as fh:
        json.dump(info, fh, indent=1)
    if verbose:
        print(json.dumps(info, indent=1))


def run(cfg, verbose=False):
    """Solve the problem described by ``cfg`` and write the output files.

    Parameters
    ----------
    cfg : dict
        The input configuration (see the module docstring).
    verbose : bool
        Print the JSON summary on rank 0 (debugging).
    """
    comm = MPI.COMM_WORLD
    timings = {"import": T_IMPORT - T_START}
    t0 = time.perf_counter()
    prm = {k: float(v) for k, v in cfg["params"].items()}
    x0, x1, y0, y1 = (float(v) for v in cfg["domain"])
    area = (x1 - x0) * (y1 - y0)
    conforming = bool(cfg.get("conforming", False))
    msh, curved = build_mesh(comm, cfg)
    msh.topology.create_connectivity(msh.topology.dim - 1, msh.topology.dim)
    timings["mesh"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    cell = msh.ufl_cell()
    W = fem.FunctionSpace(msh, ufl.MixedElement([ufl.VectorElement("Lagrange", cell, 2),
                                                 ufl.FiniteElement("DPC", cell, 1)]))
    (u, p), (v, q) = ufl.TrialFunctions(W), ufl.TestFunctions(W)
    x = ufl.SpatialCoordinate(msh)
    eta, rho = materials(cfg, prm, x, msh, conforming)
    dx = ufl.Measure("dx", domain=msh, metadata={"quadrature_degree": int(cfg.get("quad_degree", 6))})

    def eps(w):
        return ufl.sym(ufl.grad(w))

    a = (2.0 * eta * ufl.inner(eps(u), eps(v)) - p * ufl.div(v) - q * ufl.div(u)) * dx
    L = -rho * v[1] * dx
    bcs, bc_dofs, ubc = boundary_conditions(msh, W, cfg)
    timings["setup"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    problem = dolfinx.fem.petsc.LinearProblem(
        a, L, bcs=bcs,
        petsc_options={"ksp_type": "preonly", "pc_type": "lu",
                       "pc_factor_mat_solver_type": "mumps"})
    timings["jit"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    wh = problem.solve()
    wh.x.scatter_forward()
    timings["solve"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    edeg = int(cfg.get("error_degree", 10))
    uh, ph = ufl.split(wh)
    dxe = ufl.Measure("dx", domain=msh, metadata={"quadrature_degree": edeg})
    p_mean = comm.allreduce(fem.assemble_scalar(fem.form(ph * dxe)), op=MPI.SUM) / area
    div_l2 = np.sqrt(comm.allreduce(fem.assemble_scalar(fem.form(ufl.div(uh) ** 2 * dxe)),
                                    op=MPI.SUM) / area)
    bmax = boundary_deviation(comm, wh, cfg, bc_dofs, ubc)
    gathered, ncells = quadrature_data(comm, msh, x, uh, ph, eta, rho, p_mean, edeg)
    pvals = point_values(comm, msh, wh, cfg, p_mean, curved)
    timings["postprocess"] = time.perf_counter() - t0

    ndofs = W.dofmap.index_map.size_global * W.dofmap.index_map_bs
    ncells_global = comm.allreduce(ncells, op=MPI.SUM)
    if comm.rank == 0:
        info = {"case": cfg["case"], "n": int(cfg["n"]), "conforming": conforming, "params": prm,
                "ranks": comm.size, "ndofs": int(ndofs), "ncells": int(ncells_global),
                "pressure_mean_before_shift": float(p_mean), "boundary_max": bmax, "div_l2": float(div_l2),
                "ksp_converged_reason": int(problem.solver.getConvergedReason())}
        write_outputs(cfg, gathered, pvals, info, timings, verbose)


def main(argv=None):
    """Command-line entry point: ``fenicsx_q2p1.py INPUT.json [--verbose]``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    with open(argv[0]) as fh:
        cfg = json.load(fh)
    try:
        run(cfg, verbose="--verbose" in argv[1:])
    except BaseException:
        if MPI.COMM_WORLD.size > 1:
            # one failing rank must not leave the others waiting in a collective
            import traceback
            traceback.print_exc()
            sys.stderr.flush()
            MPI.COMM_WORLD.Abort(1)
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
