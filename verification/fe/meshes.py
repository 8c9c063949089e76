"""Case descriptions, quadrilateral meshes and error norms shared by the FE solvers.

Everything here is plain numpy so that both finite-element back ends use the same
definitions:

* the benchmarks themselves (domain, boundary condition, material fields, analytic
  solution, conforming mesh) are the registered cases of :mod:`verification.cases`;
* :func:`structured_mesh` and :func:`solvi_fitted_mesh` build quadratic
  (9-node) quadrilateral meshes as arrays of node coordinates and cells;
* :func:`quadrature_errors` turns field values sampled at quadrature points into
  the L1 / L2 / Linf errors reported by both solvers.

Mesh format
-----------
A mesh is a :class:`QuadMesh`: ``nodes`` of shape ``(N, 2)`` and ``cells`` of shape
``(M, 9)`` holding, for each cell, the node of local lattice position ``(i, j)``
(``i, j`` in ``{0, 1, 2}``, reference coordinates ``(i/2, j/2)``) in column
``i + 3 j``. Each solver permutes these columns into its own node ordering.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # for the annotation only: the case modules import this one (for their meshes)
    from fdmm.verification.cases import Case

__all__ = [
    "QuadMesh",
    "fe_params",
    "structured_mesh",
    "solvi_fitted_mesh",
    "case_mesh",
    "quadrature_errors",
    "gauss_legendre_square",
    "fitted_slope",
]


def fe_params(case, **params) -> dict:
    """The case's parameters as floats, as both FE solvers pass them on.

    Parameters
    ----------
    case : verification.cases.Case
    **params
        Overrides of the defaults (unknown names raise).

    Returns
    -------
    dict
    """
    return {k: float(v) for k, v in case.params(**params).items()}


@dataclass
class QuadMesh:
    """A 9-node quadrilateral mesh in lattice ordering (see the module docstring).

    Attributes
    ----------
    nodes : numpy.ndarray
        ``(N, 2)`` node coordinates.
    cells : numpy.ndarray
        ``(M, 9)`` node indices, column ``i + 3 j`` is lattice node ``(i, j)``.
    region : numpy.ndarray
        ``(M,)`` material region of each cell for interface-fitted meshes (0 / 1),
        ``None`` for a mesh that does not follow the interface.
    structured : tuple or None
        ``(x0, x1, y0, y1, nx, ny)`` for a uniform rectangular mesh (cells
        numbered ``ix + nx * iy``), else ``None``.
    """

    nodes: np.ndarray
    cells: np.ndarray
    region: np.ndarray | None = None
    structured: tuple | None = None

    @property
    def ncells(self) -> int:
        """Number of cells."""
        return int(self.cells.shape[0])

    def boundary_nodes(self, domain, tol=1e-12) -> np.ndarray:
        """Indices of the nodes on the boundary of the rectangle ``domain``.

        Parameters
        ----------
        domain : tuple of float
            ``(x0, x1, y0, y1)``.
        tol : float
            Absolute tolerance.

        Returns
        -------
        numpy.ndarray of int
        """
        x0, x1, y0, y1 = domain
        x, y = self.nodes[:, 0], self.nodes[:, 1]
        on = ((np.abs(x - x0) < tol) | (np.abs(x - x1) < tol)
              | (np.abs(y - y0) < tol) | (np.abs(y - y1) < tol))
        return np.flatnonzero(on)


def _merge_nodes(points: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident points; returns (unique points, inverse index)."""
    key = np.round(points / scale * 1e9).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return points[first], inverse.reshape(-1)


def _block_cells(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cells of a block whose (2m+1) x (2n+1) lattice of node positions is given.

    ``X[a, b]``, ``Y[a, b]`` with ``a`` along the first block direction. Returns the
    block's points ``(P, 2)`` and cells ``(m n, 9)`` in lattice ordering, indices
    local to the block.
    """
    na, nb = X.shape
    m, n = (na - 1) // 2, (nb - 1) // 2
    pts = np.column_stack([X.ravel(), Y.ravel()])
    idx = np.arange(na * nb).reshape(na, nb)
    cells = np.empty((m * n, 9), dtype=np.int64)
    c = 0
    for jb in range(n):
        for ia in range(m):
            for j in range(3):
                for i in range(3):
                    cells[c, i + 3 * j] = idx[2 * ia + i, 2 * jb + j]
            c += 1
    return pts, cells


def _graded(length: float, h0: float, h1: float) -> np.ndarray:
    """Lattice parameters in [0, 1] of a 1-D mesh graded from cell size h0 to ~h1.

    Cell ends follow ``v(s) = (exp(beta s) - 1) / (exp(beta) - 1)`` on a uniform ``s``
    with the first cell of size ``h0`` (relative to ``length``); midpoints are the
    averages of their cell ends, so straight edges keep their mid-node in the
    middle. Returns the ``2 nr + 1`` lattice values.
    """
    if h1 <= h0 * 1.05 or length <= h1:
        nr = max(1, int(round(length / max(h0, h1))))
        ends = np.linspace(0.0, 1.0, nr + 1)
    else:
        q = (length - h0) / (length - h1)  # geometric ratio from h0 to h1 summing to length
        nr = max(2, int(round(np.log(h1 / h0) / np.log(q))) + 1)
        target = h0 / length
        if target >= 1.0 / nr:
            ends = np.linspace(0.0, 1.0, nr + 1)
        else:
            lo, hi = 1e-9, 200.0
            for _ in range(200):  # first fraction decreases with beta
                beta = 0.5 * (lo + hi)
                first = np.expm1(beta / nr) / np.expm1(beta)
                lo, hi = (beta, hi) if first > target else (lo, beta)
            ends = np.expm1(beta * np.arange(nr + 1) / nr) / np.expm1(beta)
    lattice = np.empty(2 * ends.size - 1)
    lattice[0::2] = ends
    lattice[1::2] = 0.5 * (ends[:-1] + ends[1:])
    return lattice


def structured_mesh(domain, nx: int, ny: int | None = None) -> QuadMesh:
    """Uniform ``nx`` x ``ny`` mesh of a rectangle (straight, axis-aligned cells).

    Parameters
    ----------
    domain : tuple of float
        ``(x0, x1, y0, y1)``.
    nx, ny : int
        Cells in x and y (``ny`` defaults to ``nx``).

    Returns
    -------
    QuadMesh
        Cells numbered ``ix + nx * iy``; lattice ``(i, j)`` of a cell is the node at
        ``(x0 + (ix + i/2) hx, y0 + (iy + j/2) hy)``.
    """
    ny = nx if ny is None else ny
    if nx < 1 or ny < 1:
        raise ValueError("need at least one cell in each direction")
    x0, x1, y0, y1 = (float(v) for v in domain)
    xs = np.linspace(x0, x1, 2 * nx + 1)
    ys = np.linspace(y0, y1, 2 * ny + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts, cells = _block_cells(X, Y)
    return QuadMesh(pts, cells, None, (x0, x1, y0, y1, int(nx), int(ny)))


def solvi_fitted_mesh(n: int, radius: float = 0.2, half_width: float = 1.0) -> QuadMesh:
    """Block-structured mesh of ``[-L, L]^2`` whose cell edges follow the circle ``r = R``.

    Nine blocks, each a transfinite (linear-blend) map of a square lattice: a central
    square ``[-R/2, R/2]^2``, four blocks between its sides and the four quarter arcs
    of the circle (inside the inclusion) and four between the arcs and the sides of
    the outer square (matrix). Block boundaries are straight rays from the corners
    of the inner square through the 45-degree points of the circle to the corners of
    the outer square, so every node has four cells except the outer corners. The
    nodes of each quadratic cell (corners, edge midpoints and centre) are placed by
    the block map, so the three nodes of every edge on the interface lie on the
    circle: with isoparametric (Q2 geometry) cells the interface is represented to
    O(h^3), and every cell lies entirely in one material.

    Parameters
    ----------
    n : int
        Resolution: ``n // 2`` cells along each side of the outer square (so the
        outer boundary spacing is ``4 L / n``). Radially the inner blocks are
        uniform and the outer blocks graded geometrically from the arc spacing
        ``pi R / n`` to the outer spacing, giving nearly square cells. The mesh
        has about ``1.6 n^2`` cells for ``R = 0.2`` (compare the ``n^2`` of
        :func:`structured_mesh`), concentrated around the inclusion.
    radius : float
        Circle radius ``R`` (``0 < R < L``).
    half_width : float
        ``L``.

    Returns
    -------
    QuadMesh
        ``region`` is 1 for the cells inside the circle, 0 outside.
    """
    R, L = float(radius), float(half_width)
    if not 0 < R < L:
        raise ValueError("need 0 < radius < half_width")
    return _merge_blocks(_solvi_blocks(R, L, max(2, int(n) // 2)), L)


def _rot(X, Y, k):
    """Rotate lattice positions by ``k`` quarter turns (exact signs)."""
    c, s_ = np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)
    c, s_ = np.round(c), np.round(s_)
    return c * X - s_ * Y, s_ * X + c * Y


def _solvi_blocks(R: float, L: float, nt: int) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """The nine blocks of :func:`solvi_fitted_mesh` as (X, Y, region) lattices; ``nt`` cells per arc."""
    a = 0.5 * R  # half side of the central square
    nr_in = max(1, int(round((R - a) / (2 * a / nt))))
    # outer blocks: geometric grading from the arc spacing to the outer spacing
    h0, h1, ell = R * (np.pi / 2) / nt, 2 * L / nt, L - R
    v_out = _graded(ell, h0, h1)

    u = np.linspace(0.0, 1.0, 2 * nt + 1)  # tangential parameter (lattice)
    blocks = []  # (X, Y, region)

    # central square
    s = -a + 2 * a * u
    Xc, Yc = np.meshgrid(s, s, indexing="ij")
    blocks.append((Xc, Yc, 1))

    # the east blocks, rotated by multiples of 90 degrees
    theta = -np.pi / 4 + (np.pi / 2) * u
    v_in = np.linspace(0.0, 1.0, 2 * nr_in + 1)
    # inner square side x = a, y from -a to a  ->  arc
    C0x, C0y = np.full_like(u, a), -a + 2 * a * u
    Ax, Ay = R * np.cos(theta), R * np.sin(theta)
    # outer square side x = L, y from -L to L
    C1x, C1y = np.full_like(u, L), -L + 2 * L * u
    Xi = (1 - v_in)[None, :] * C0x[:, None] + v_in[None, :] * Ax[:, None]
    Yi = (1 - v_in)[None, :] * C0y[:, None] + v_in[None, :] * Ay[:, None]
    Xo = (1 - v_out)[None, :] * Ax[:, None] + v_out[None, :] * C1x[:, None]
    Yo = (1 - v_out)[None, :] * Ay[:, None] + v_out[None, :] * C1y[:, None]
    for k in range(4):
        blocks.append((*_rot(Xi, Yi, k), 1))
        blocks.append((*_rot(Xo, Yo, k), 0))
    return blocks


def _merge_blocks(blocks, scale: float) -> QuadMesh:
    """One mesh from block lattices: cells oriented counter-clockwise, coincident nodes merged."""
    all_pts, all_cells, regions = [], [], []
    offset = 0
    for X, Y, reg in blocks:
        pts, cells = _block_cells(X, Y)
        # orient every cell counter-clockwise (lattice i along +x-like direction)
        p00 = pts[cells[:, 0]]
        p20 = pts[cells[:, 2]]
        p02 = pts[cells[:, 6]]
        e1, e2 = p20 - p00, p02 - p00
        if np.any(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] <= 0):
            # swap the lattice directions i <-> j
            perm = [0, 3, 6, 1, 4, 7, 2, 5, 8]
            cells = cells[:, perm]
        all_pts.append(pts)
        all_cells.append(cells + offset)
        regions.append(np.full(cells.shape[0], reg, dtype=int))
        offset += pts.shape[0]
    pts = np.vstack(all_pts)
    cells = np.vstack(all_cells)
    nodes, inverse = _merge_nodes(pts, scale)
    cells = inverse[cells]
    return QuadMesh(nodes, cells, np.concatenate(regions), None)


def case_mesh(case, n: int, conforming: bool = False, **params) -> QuadMesh:
    """The mesh a solver uses for ``case`` at resolution ``n``.

    Parameters
    ----------
    case : verification.cases.Case
        The benchmark.
    n : int
        Cells per side (structured meshes); see the case's conforming mesh otherwise.
    conforming : bool
        Request a mesh whose cell edges follow the viscosity interface
        (:attr:`verification.cases.FEProblem.conforming_mesh`: for SolCx the step
        ``x = xc`` must then fall on a grid line, for SolVI the block-structured mesh of
        :func:`solvi_fitted_mesh`). Ignored for a case without interface (SolKz).
    **params
        Case parameters.

    Returns
    -------
    QuadMesh
        With ``region`` set when the mesh conforms to an interface.

    Raises
    ------
    ValueError
        If the case cannot fit its mesh at this resolution (SolCx with ``xc`` off the grid lines).
    """
    p = case.params(**params)
    if conforming and case.fe is not None and case.fe.conforming_mesh is not None:
        return case.fe.conforming_mesh(n, **p)
    return structured_mesh(case.domain, n)


def gauss_legendre_square(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Legendre rule on the reference square ``[0, 1]^2``.

    Uses ``ceil((degree + 1) / 2)`` points per direction, the rule both
    scikit-fem (``intorder=degree``) and basix (Gauss-Jacobi, ``degree``) pick.

    Parameters
    ----------
    degree : int
        Polynomial degree integrated exactly per direction.

    Returns
    -------
    points : numpy.ndarray
        ``(2, q)`` reference points, first coordinate varying slowest.
    weights : numpy.ndarray
        ``(q,)`` weights summing to 1.
    """
    m = max(1, int(np.ceil((max(int(degree), 1) + 1) / 2.0)))
    X, W = np.polynomial.legendre.leggauss(m)
    X = 0.5 * X + 0.5
    W = 0.5 * W
    px, py = np.meshgrid(X, X, indexing="ij")
    wx, wy = np.meshgrid(W, W, indexing="ij")
    return np.vstack([px.ravel(), py.ravel()]), (wx * wy).ravel()


def _norms(err: np.ndarray, w: np.ndarray, area: float) -> dict:
    a = np.abs(err)
    return {
        "L1": float(np.sum(a * w) / area),
        "L2": float(np.sqrt(np.sum(err * err * w) / area)),
        "Linf": float(np.max(a)) if a.size else 0.0,
    }


def quadrature_errors(case: Case, x, y, w, vx, vy, p, **params) -> dict:
    """Errors of numerical fields given at quadrature points.

    Parameters
    ----------
    case : verification.cases.Case
        The benchmark (provides the analytic solution).
    x, y, w : array_like
        Quadrature points and weights (physical, ``sum(w)`` is the domain area).
    vx, vy, p : array_like
        The numerical solution at those points.
    **params
        Case parameters.

    Returns
    -------
    dict
        ``{"vx": {...}, "vy": {...}, "p": {...}}`` with ``"L1"`` (mean absolute
        error, ``int |e| / |Omega|``), ``"L2"`` (root mean square,
        ``sqrt(int e^2 / |Omega|)``) and ``"Linf"`` (max over the quadrature
        points). Both pressures have their own domain mean removed first.
    """
    x, y, w = (np.asarray(v, dtype=float).ravel() for v in (x, y, w))
    vals = {"vx": np.asarray(vx, float).ravel(), "vy": np.asarray(vy, float).ravel(),
            "p": np.asarray(p, float).ravel()}
    area = float(np.sum(w))
    ex = case.exact(x, y, **params)
    out = {}
    for key in ("vx", "vy", "p"):
        num, ref = vals[key], np.asarray(ex[key], dtype=float).ravel()
        if key == "p":
            num = num - np.sum(num * w) / area
            ref = ref - np.sum(ref * w) / area
        out[key] = _norms(num - ref, w, area)
    return out


def fitted_slope(ns, errs) -> float:
    """Convergence order: minus the least-squares slope of log(err) vs log(n).

    Parameters
    ----------
    ns : sequence of int
        Resolutions (cells per side, ``h ~ 1/n``).
    errs : sequence of float
        Errors.

    Returns
    -------
    float
    """
    ns = np.asarray(ns, dtype=float)
    errs = np.asarray(errs, dtype=float)
    return float(-np.polyfit(np.log(ns), np.log(errs), 1)[0])

