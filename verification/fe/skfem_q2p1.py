"""Q2P-1 finite-element Stokes solver built on scikit-fem.

Discretisation
--------------
* Velocity: continuous biquadratic Lagrange (``ElementVector(ElementQuad2())``),
  isoparametric cells (bilinear geometry on the straight structured meshes,
  biquadratic on the interface-fitted SolVI mesh).
* Pressure: discontinuous *linear* P-1, three basis functions per cell
  ``1, (x - xc)/h, (y - yc)/h`` in **physical** coordinates (``xc`` the image of the
  reference centre, ``h = sqrt|det J|`` there): :class:`ElementQuadP1Physical`. This
  is the "unmapped" P-1 that keeps inf-sup stability and optimal order on
  non-affine cells; the "mapped" variant (``1, X - 1/2, Y - 1/2`` in reference
  coordinates, :class:`ElementQuadP1Mapped`) is available with
  ``pressure="mapped"``. On axis-aligned rectangles both span the same space.
* Weak form: ``int 2 eta eps(u):eps(v) - int p div v - int q div u
  = int f . v`` with ``f = (0, -rho)`` (``g = (0, -1)``).
* Viscosity and density are sampled at the quadrature points (tensor
  Gauss-Legendre, ``quad_degree``). With ``conforming=True`` the mesh follows the
  viscosity interface and every cell takes the constant viscosity of its region.
* Boundary conditions: free slip by fixing the normal velocity component on each
  side (tangential traction natural), or the analytic velocity on all sides
  (SolVI), imposed strongly at the Q2 nodes.
* Pressure constant: the constant pressure DOF of cell 0 is pinned to zero and
  the domain mean ``int p / |Omega|`` is subtracted after the solve, so the
  returned pressure has zero mean to round-off. (A Lagrange multiplier for
  ``int p = 0`` gives the same solution, but its dense row and column made the
  SuperLU factorisation 14x slower at 64 x 64 cells: 35 s against 2.5 s.)
* Linear solver: sparse LU (:func:`scipy.sparse.linalg.splu`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import (Basis, BilinearForm, ElementQuad2, ElementVector, LinearForm, MeshQuad1,
                   MeshQuad2, asm, condense)
from skfem.element import Element, ElementH1
from skfem.element.discrete_field import DiscreteField
from skfem.helpers import ddot, div, sym_grad
from skfem.refdom import RefQuad

from fdmm.verification.cases import Case, get

from .meshes import QuadMesh, case_mesh, fe_params, quadrature_errors

__all__ = ["ElementQuadP1Physical", "ElementQuadP1Mapped", "FESolution", "solve", "to_skfem_mesh"]

_CENTRE = np.array([[0.5], [0.5]])


class ElementQuadP1Physical(Element):
    """Discontinuous linear (P-1) pressure element on quadrilaterals, physical coordinates.

    Basis on each cell: ``1``, ``(x - xc) / h``, ``(y - yc) / h`` with ``(xc, yc)`` the
    image of the reference centre and ``h = sqrt(|det DF|)`` there (scaling keeps
    the three functions O(1)). All three are interior DOFs, so the space is
    discontinuous across cells.
    """

    interior_dofs = 3
    maxdeg = 1
    dofnames = ["p", "p_x", "p_y"]
    doflocs = np.array([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]])
    refdom = RefQuad

    def gbasis(self, mapping, X, i, tind=None):
        """Evaluate basis function ``i`` at the reference points ``X``.

        Parameters
        ----------
        mapping : skfem.mapping.Mapping
            Reference-to-physical map of the mesh.
        X : numpy.ndarray
            ``(2, Npoints)`` or ``(2, Nelems, Npoints)`` reference points.
        i : int
            Basis function index (0, 1, 2).
        tind : numpy.ndarray, optional
            Cells to evaluate on (default: all).

        Returns
        -------
        tuple of DiscreteField
            Value ``(Nelems, Npoints)`` and gradient ``(2, Nelems, Npoints)``.
        """
        if tind is None:
            tind = np.arange(mapping.mesh.t.shape[1])
        x = mapping.F(X, tind)  # (2, nel, npts)
        c = mapping.F(_CENTRE, tind)  # (2, nel, 1)
        h = np.sqrt(np.abs(mapping.detDF(_CENTRE, tind)))  # (nel, 1)
        grad = np.zeros_like(x)
        if i == 0:
            value = np.ones_like(x[0])
        elif i in (1, 2):
            d = i - 1
            value = (x[d] - c[d]) / h
            grad[d] = np.broadcast_to(1.0 / h, x[d].shape)
        else:
            self._index_error()
        return (DiscreteField(value=value, grad=grad),)


class ElementQuadP1Mapped(ElementH1):
    """Discontinuous linear pressure in reference coordinates: ``1, X - 1/2, Y - 1/2``.

    The "mapped" P-1 (a subspace of mapped Q1); equal to
    :class:`ElementQuadP1Physical` on parallelograms, but it loses optimal
    convergence on general non-affine quadrilaterals.
    """

    interior_dofs = 3
    maxdeg = 1
    dofnames = ["p", "p_x", "p_y"]
    doflocs = np.array([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]])
    refdom = RefQuad

    def lbasis(self, X, i):
        """Reference basis function ``i`` and its reference gradient.

        Parameters
        ----------
        X : numpy.ndarray
            Reference points, ``(2, ...)``.
        i : int
            Basis function index (0, 1, 2).

        Returns
        -------
        tuple of numpy.ndarray
            ``(phi, dphi)``.
        """
        x, y = X[0], X[1]
        if i == 0:
            return np.ones_like(x), np.zeros_like(X)
        if i == 1:
            return x - 0.5, np.array([np.ones_like(x), np.zeros_like(x)])
        if i == 2:
            return y - 0.5, np.array([np.zeros_like(x), np.ones_like(x)])
        self._index_error()


def to_skfem_mesh(qm: QuadMesh):
    """Convert a :class:`~verification.fe.meshes.QuadMesh` to a scikit-fem mesh.

    Straight structured meshes become :class:`skfem.MeshQuad1` (vertices only); other
    meshes become isoparametric :class:`skfem.MeshQuad2` with all nine nodes.

    Parameters
    ----------
    qm : QuadMesh
        The mesh in lattice ordering.

    Returns
    -------
    skfem.MeshQuad1 or skfem.MeshQuad2
        Cells in the same order as ``qm.cells``.
    """
    corners = qm.cells[:, [0, 2, 8, 6]]  # counter-clockwise
    if qm.structured is not None:
        used, inv = np.unique(corners, return_inverse=True)
        t = inv.reshape(corners.shape).T
        return MeshQuad1(np.ascontiguousarray(qm.nodes[used].T), np.ascontiguousarray(t))
    # scikit-fem local order: 4 vertices, edges (01, 12, 23, 03), centre
    t9 = qm.cells[:, [0, 2, 8, 6, 1, 5, 7, 3, 4]].T
    return MeshQuad2(np.ascontiguousarray(qm.nodes.T), np.ascontiguousarray(t9))


@BilinearForm
def _viscous(u, v, w):
    return 2.0 * w.eta * ddot(sym_grad(u), sym_grad(v))


@BilinearForm
def _divergence(u, q, w):
    return -div(u) * q


@LinearForm
def _body_force(v, w):
    return -w.rho * v[1]


@LinearForm
def _mean(q, w):
    return q


def _locate(qm: QuadMesh, mapping, x: np.ndarray, y: np.ndarray, tol: float = 1e-9):
    """Cell index and reference coordinates of points (cell -1 where outside)."""
    npts = x.size
    cells = np.full(npts, -1, dtype=np.int64)
    X = np.full((2, npts), np.nan)
    if qm.structured is not None:
        x0, x1, y0, y1, nx, ny = qm.structured
        sx = (x - x0) / (x1 - x0) * nx
        sy = (y - y0) / (y1 - y0) * ny
        inside = (sx >= -tol) & (sx <= nx + tol) & (sy >= -tol) & (sy <= ny + tol)
        ix = np.clip(np.floor(sx), 0, nx - 1)
        iy = np.clip(np.floor(sy), 0, ny - 1)
        cells[inside] = (ix + nx * iy)[inside].astype(np.int64)
        X[0, inside] = np.clip(sx - ix, 0.0, 1.0)[inside]
        X[1, inside] = np.clip(sy - iy, 0.0, 1.0)[inside]
        return cells, X
    from scipy.spatial import cKDTree

    cen = qm.nodes[qm.cells[:, 4]]
    k = min(12, qm.ncells)
    _, cand = cKDTree(cen).query(np.column_stack([x, y]), k=k)
    cand = np.atleast_2d(cand.reshape(npts, k))
    target = np.vstack([x, y])[:, :, None]
    for j in range(k):
        todo = np.flatnonzero(cells < 0)
        if todo.size == 0:
            break
        tind = cand[todo, j]
        Xj = np.full((2, todo.size, 1), 0.5)
        for _ in range(30):
            F = mapping.F(Xj, tind)
            dX = np.einsum("ijkl,jkl->ikl", mapping.invDF(Xj, tind), target[:, todo] - F)
            Xj = np.clip(Xj + dX, -1.0, 2.0)
            if np.max(np.abs(dX)) < 1e-13:
                break
        Xj = Xj[:, :, 0]
        ok = np.all((Xj >= -tol) & (Xj <= 1 + tol), axis=0)
        ok &= np.all(np.abs(mapping.F(np.clip(Xj, 0, 1)[:, :, None], tind)[:, :, 0]
                            - target[:, todo, 0]) < 1e-8, axis=0)
        cells[todo[ok]] = tind[ok]
        X[:, todo[ok]] = np.clip(Xj[:, ok], 0.0, 1.0)
    return cells, X


@dataclass
class FESolution:
    """A solved Q2P-1 Stokes problem.

    Attributes
    ----------
    case : verification.cases.Case
        The benchmark.
    params : dict
        Full case parameters used.
    n : int
        Resolution (cells per side for structured meshes).
    conforming : bool
        Whether the mesh follows the viscosity interface.
    qmesh : QuadMesh
        The mesh in lattice ordering.
    mesh : skfem.Mesh
        The scikit-fem mesh.
    basis_u, basis_p : skfem.CellBasis
        Velocity and pressure bases (assembly quadrature).
    u, p : numpy.ndarray
        Velocity and pressure DOF vectors (pressure with zero domain mean).
    timings : dict
        Seconds spent in ``"mesh"``, ``"assemble"``, ``"solve"`` and ``"total"``.
    error_degree : int
        Quadrature degree of :meth:`errors`.
    """

    case: Case
    params: dict
    n: int
    conforming: bool
    qmesh: QuadMesh
    mesh: object
    basis_u: object
    basis_p: object
    u: np.ndarray
    p: np.ndarray
    timings: dict = field(default_factory=dict)
    error_degree: int = 10

    @property
    def ndofs(self) -> dict:
        """Numbers of velocity and pressure DOFs."""
        return {"velocity": int(self.basis_u.N), "pressure": int(self.basis_p.N)}

    def evaluate(self, x, y) -> dict:
        """Evaluate the solution at arbitrary points.

        Parameters
        ----------
        x, y : array_like
            Coordinates (same shape). Points outside the mesh give NaN.

        Returns
        -------
        dict
            ``"vx"``, ``"vy"``, ``"p"`` arrays of the input shape. On a cell
            boundary the (discontinuous) pressure of one adjacent cell is returned.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast(x, y).shape
        xf = np.broadcast_to(x, shape).ravel()
        yf = np.broadcast_to(y, shape).ravel()
        mapping = self.basis_u.mapping
        cells, X = _locate(self.qmesh, mapping, xf, yf)
        found = np.flatnonzero(cells >= 0)
        out = {k: np.full(xf.size, np.nan) for k in ("vx", "vy", "p")}
        if found.size:
            tind = cells[found]
            Xl = X[:, found][:, :, None]
            for key, basis, vec in (("v", self.basis_u, self.u), ("p", self.basis_p, self.p)):
                dofs = basis.element_dofs[:, tind]  # (nbfun, npts)
                acc = None
                for k in range(basis.Nbfun):
                    val = np.asarray(basis.elem.gbasis(mapping, Xl, k, tind=tind)[0])
                    term = val[..., 0] * vec[dofs[k]]
                    acc = term if acc is None else acc + term
                if key == "v":
                    out["vx"][found], out["vy"][found] = acc[0], acc[1]
                else:
                    out["p"][found] = acc
        return {k: v.reshape(shape) for k, v in out.items()}

    def quadrature_values(self, degree: int | None = None) -> dict:
        """The solution at the points of a tensor Gauss rule on every cell.

        Parameters
        ----------
        degree : int, optional
            Quadrature degree (default :attr:`error_degree`).

        Returns
        -------
        dict
            Flat arrays ``"x"``, ``"y"``, ``"w"`` (physical weights),
            ``"vx"``, ``"vy"``, ``"p"``.
        """
        degree = self.error_degree if degree is None else int(degree)
        bu = Basis(self.mesh, self.basis_u.elem, intorder=degree)
        bp = bu.with_element(self.basis_p.elem)
        xq = bu.mapping.F(bu.X)
        uv = np.asarray(bu.interpolate(self.u))
        pv = np.asarray(bp.interpolate(self.p))
        return {"x": xq[0].ravel(), "y": xq[1].ravel(), "w": bu.dx.ravel(),
                "vx": uv[0].ravel(), "vy": uv[1].ravel(), "p": pv.ravel()}

    def errors(self, degree: int | None = None) -> dict:
        """Errors against the analytic solution, by quadrature.

        Parameters
        ----------
        degree : int, optional
            Quadrature degree (default :attr:`error_degree`, 6 Gauss points per
            direction for 10).

        Returns
        -------
        dict
            ``{"vx": {"L1", "L2", "Linf"}, "vy": {...}, "p": {...}}``: ``L2`` is the
            RMS ``sqrt(int e^2 / |Omega|)``, ``L1`` the mean ``int |e| / |Omega|``,
            ``Linf`` the maximum over the quadrature points. Pressures are compared
            after removing each one's domain mean.
        """
        q = self.quadrature_values(degree)
        return quadrature_errors(self.case, q["x"], q["y"], q["w"], q["vx"], q["vy"], q["p"],
                                 **self.params)

    def pressure_mean(self) -> float:
        """Domain mean of the pressure, ``int p / |Omega|``."""
        q = self.quadrature_values(4)
        return float(np.sum(q["p"] * q["w"]) / np.sum(q["w"]))

    def boundary_normal_velocity(self) -> float:
        """Largest ``|v . n|`` over the velocity nodes on the boundary.

        Returns
        -------
        float
            Zero (to round-off) for free slip; for Dirichlet cases the largest
            deviation of the normal velocity from the analytic one.
        """
        x0, x1, y0, y1 = self.case.domain
        loc = self.basis_u.doflocs
        comp = np.empty(self.basis_u.N, dtype=int)
        comp[self.basis_u.nodal_dofs[0]] = 0
        comp[self.basis_u.nodal_dofs[1]] = 1
        if self.basis_u.facet_dofs.size:
            comp[self.basis_u.facet_dofs[0]] = 0
            comp[self.basis_u.facet_dofs[1]] = 1
        if self.basis_u.interior_dofs.size:
            comp[self.basis_u.interior_dofs[0]] = 0
            comp[self.basis_u.interior_dofs[1]] = 1
        tol = 1e-12
        on_x = (np.abs(loc[0] - x0) < tol) | (np.abs(loc[0] - x1) < tol)
        on_y = (np.abs(loc[1] - y0) < tol) | (np.abs(loc[1] - y1) < tol)
        sel = (on_x & (comp == 0)) | (on_y & (comp == 1))
        vals = self.u[sel]
        if self.case.boundary == "exact_velocity":
            ex = self.case.exact(loc[0, sel], loc[1, sel], **self.params)
            ref = np.where(comp[sel] == 0, ex["vx"], ex["vy"])
            vals = vals - ref
        return float(np.max(np.abs(vals))) if vals.size else 0.0


def _boundary_dofs(basis, mesh, case: Case):
    """DOFs to fix and their component: dict name -> (dofs, component)."""
    x0, x1, y0, y1 = case.domain
    tol = 1e-10 * max(x1 - x0, y1 - y0)
    sides = {
        "left": lambda p: np.abs(p[0] - x0) < tol,
        "right": lambda p: np.abs(p[0] - x1) < tol,
        "bottom": lambda p: np.abs(p[1] - y0) < tol,
        "top": lambda p: np.abs(p[1] - y1) < tol,
    }
    out = {}
    for name, test in sides.items():
        facets = mesh.facets_satisfying(test, boundaries_only=True)
        dv = basis.get_dofs(facets)
        out[name] = (dv.all("u^1"), dv.all("u^2"))
    return out


def _materials(fc: Case, qm: QuadMesh, bu, params: dict) -> tuple[np.ndarray, np.ndarray]:
    """Viscosity and density at the assembly quadrature points (cell-wise viscosity on a fitted mesh)."""
    xq = bu.mapping.F(bu.X)  # (2, nel, nq)
    if qm.region is not None:
        eta = np.repeat(fc.fe.region_viscosity(qm.region, **params)[:, None], xq.shape[2], axis=1)
    else:
        eta = fc.viscosity(xq[0], xq[1], **params)
    rho = fc.density(xq[0], xq[1], **params)
    return eta, rho


def _velocity_constraints(bu, mesh, fc: Case, params: dict, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Prescribed values (``size`` DOFs) and the fixed velocity DOFs of the case's boundary condition."""
    xfix = np.zeros(size)
    sides = _boundary_dofs(bu, mesh, fc)
    if fc.boundary == "free_slip":
        fixed = np.unique(np.concatenate([sides["left"][0], sides["right"][0],
                                          sides["bottom"][1], sides["top"][1]]))
    elif fc.boundary == "exact_velocity":
        cx = np.unique(np.concatenate([s[0] for s in sides.values()]))
        cy = np.unique(np.concatenate([s[1] for s in sides.values()]))
        loc = bu.doflocs
        xfix[cx] = fc.exact(loc[0, cx], loc[1, cx], **params)["vx"]
        xfix[cy] = fc.exact(loc[0, cy], loc[1, cy], **params)["vy"]
        fixed = np.concatenate([cx, cy])
    else:  # pragma: no cover - guarded by verification.cases.BOUNDARIES
        raise ValueError(f"unknown boundary type {fc.boundary!r}")
    return xfix, fixed


def solve(case: str, n: int, conforming: bool = False, pressure: str = "physical",
          quad_degree: int = 6, error_degree: int = 10, **case_params) -> FESolution:
    """Solve a benchmark with Q2P-1 elements.

    Parameters
    ----------
    case : str
        A registered case (:func:`verification.cases.available`).
    n : int
        Cells per side of the structured mesh (for ``solvi`` with
        ``conforming=True`` the resolution of
        :func:`~verification.fe.meshes.solvi_fitted_mesh`).
    conforming : bool, optional
        Use a mesh that follows the viscosity interface (SolCx: ``xc`` on a grid
        line, e.g. even ``n``; SolVI: the circle-fitted block mesh) with a constant
        viscosity per cell. Default ``False``: viscosity sampled at the
        quadrature points of a uniform mesh.
    pressure : {"physical", "mapped"}, optional
        P-1 basis in physical (default) or reference coordinates.
    quad_degree : int, optional
        Degree of the tensor Gauss rule used for assembly (default 6, i.e. 4 x 4
        points per cell); also where viscosity and density are sampled.
    error_degree : int, optional
        Degree of the rule used by :meth:`FESolution.errors` (default 10).
    **case_params
        Case parameters (e.g. ``eta_b`` for SolCx, ``B`` for SolKz, ``radius``,
        ``eta_inclusion``, ``strain_rate`` for SolVI).

    Returns
    -------
    FESolution
    """
    t_start = time.perf_counter()
    fc = get(case)
    params = fe_params(fc, **case_params)
    qm = case_mesh(fc, int(n), conforming=conforming, **params)
    mesh = to_skfem_mesh(qm)
    t_mesh = time.perf_counter()

    if pressure == "physical":
        ep = ElementQuadP1Physical()
    elif pressure == "mapped":
        ep = ElementQuadP1Mapped()
    else:
        raise ValueError("pressure must be 'physical' or 'mapped'")
    bu = Basis(mesh, ElementVector(ElementQuad2()), intorder=quad_degree)
    bp = bu.with_element(ep)

    eta, rho = _materials(fc, qm, bu, params)

    A = asm(_viscous, bu, eta=eta)
    B = asm(_divergence, bu, bp)
    f = asm(_body_force, bu, rho=rho)
    m = asm(_mean, bp)
    nu, npr = bu.N, bp.N
    K = sp.bmat([[A, B.T], [B, None]], format="csr")
    rhs = np.concatenate([f, np.zeros(npr)])

    xfix, fixed = _velocity_constraints(bu, mesh, fc, params, nu + npr)
    # pin the constant pressure mode of cell 0 (p = 0 there), remove the mean afterwards
    pin = nu + int(bp.element_dofs[0, 0])
    fixed = np.concatenate([fixed, [pin]])
    t_asm = time.perf_counter()

    Kc, bc, x, interior = condense(K, rhs, x=xfix, D=fixed)
    x = x.copy()
    x[interior] = splu(Kc.tocsc()).solve(bc)
    u, p = x[:nu], x[nu:]
    # the constant function is basis function 0 of every cell: shift those DOFs
    shift = float(m @ p) / float(np.sum(m))
    p[bp.element_dofs[0]] -= shift
    t_solve = time.perf_counter()

    return FESolution(
        case=fc, params=params, n=int(n), conforming=bool(conforming), qmesh=qm, mesh=mesh,
        basis_u=bu, basis_p=bp, u=u, p=p,
        timings={"mesh": t_mesh - t_start, "assemble": t_asm - t_mesh,
                 "solve": t_solve - t_asm, "total": t_solve - t_start},
        error_degree=int(error_degree),
    )
