"""Sparse bookkeeping of the Stokes assembly (:mod:`fdmm.stokes`).

:class:`Numbering` numbers the unknowns ``vx``, ``vy``, ``p`` of the staggered grid,
:class:`Triplets` collects the stencil entries, moving fixed values and ghost constants
to the right-hand side, and :class:`Pattern` maps the entries to CSR once per sparsity
pattern, so that later assemblies only recompute values. :class:`StokesSystem` is the
assembled system: the matrix, its right-hand side and what unpacks a solution vector.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from fdmm.grid import Grid


@dataclass(frozen=True)
class Numbering:
    """Global unknown numbers of the Stokes system: -1 where the value is fixed (Dirichlet) or eliminated.

    Attributes
    ----------
    vx, vy, p : ndarray of int64
        Unknown number of every vx point ``(ny-1, nx)``, vy point ``(ny, nx-1)`` and
        cell-centre pressure ``(ny-1, nx-1)``, ``[iy, ix]``.
    n : int
        Number of unknowns.
    ref_cell : (int, int) or None
        ``(ix, iy)`` of the cell whose pressure is eliminated; ``None`` with an open top
        (the boundary fixes the pressure level, every cell keeps its unknown).
    open_top : bool
        Whether the top row of vy points are unknowns (an open top).
    """

    vx: np.ndarray  # (ny-1, nx)
    vy: np.ndarray  # (ny, nx-1)
    p: np.ndarray   # (ny-1, nx-1)
    n: int
    ref_cell: tuple[int, int] | None
    open_top: bool = False

    @classmethod
    def build(cls, grid: Grid, ref_cell: tuple[int, int] | None, open_top: bool = False) -> "Numbering":
        """Number the interior velocities (vx first, x fastest), then every pressure but ``ref_cell``'s.

        With ``open_top`` the top row of vy points follows the interior vy points, and
        ``ref_cell`` must be ``None``: no pressure is eliminated.
        """
        if open_top and ref_cell is not None:
            raise ValueError("an open top fixes the pressure level: no reference cell is eliminated")
        nx, ny = grid.nx, grid.ny
        vx = -np.ones((ny - 1, nx), dtype=np.int64)
        vy = -np.ones((ny, nx - 1), dtype=np.int64)
        p = -np.ones((ny - 1, nx - 1), dtype=np.int64)
        nvx = (ny - 1) * (nx - 2)
        nvy = (ny - 2) * (nx - 1)
        vx[:, 1:-1] = np.arange(nvx).reshape(ny - 1, nx - 2)
        vy[1:-1, :] = nvx + np.arange(nvy).reshape(ny - 2, nx - 1)
        if open_top:
            vy[-1, :] = nvx + nvy + np.arange(nx - 1)
            nvy += nx - 1
        mask = np.ones(p.shape, dtype=bool)
        if ref_cell is not None:
            mask[ref_cell[1], ref_cell[0]] = False
        p[mask] = nvx + nvy + np.arange(mask.sum())
        return cls(vx, vy, p, int(nvx + nvy + mask.sum()), ref_cell, bool(open_top))


class Triplets:
    """Collects matrix entries and right-hand-side contributions, resolving ghosts and fixed values.

    Parameters
    ----------
    num : Numbering
    fixed : dict
        ``"vx"``, ``"vy"``, ``"p"``: the known values where ``num`` has -1.
    ghosts : dict
        Side name -> ``(sign, constant per boundary point)``: a tangential velocity one
        row or column outside the domain is ``sign * inside + constant``.

    Attributes
    ----------
    rows, cols, vals : list of ndarray
        The COO entries, one array per :meth:`add`.
    rhs : ndarray
        The right-hand side.
    """

    def __init__(self, num: Numbering, fixed: dict[str, np.ndarray], ghosts: dict[str, Any]):
        self.num = num
        self.fixed = fixed
        self.ghosts = ghosts
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.rhs = np.zeros(num.n)

    def add(self, rows: np.ndarray, field_name: str, ix: np.ndarray, iy: np.ndarray, coef) -> None:
        """Add ``coef * field[iy, ix]`` to equations ``rows``; out-of-range indices are ghosts."""
        ix = np.asarray(ix, dtype=np.int64).copy()
        iy = np.asarray(iy, dtype=np.int64).copy()
        coef = np.broadcast_to(np.asarray(coef, dtype=float), rows.shape)
        sign = np.ones(rows.shape)
        const = np.zeros(rows.shape)
        ids_arr = getattr(self.num, field_name)
        if field_name == "vx":  # ghosts below the bottom and above the top
            for side, bad, mirror in (("bottom", iy < 0, 0), ("top", iy > ids_arr.shape[0] - 1, ids_arr.shape[0] - 1)):
                if bad.any():
                    s, c = self.ghosts[side]
                    iy[bad] = mirror
                    sign[bad] = s
                    const[bad] = c[ix[bad]]
        elif field_name == "vy":  # ghosts left of the left and right of the right side
            for side, bad, mirror in (("left", ix < 0, 0), ("right", ix > ids_arr.shape[1] - 1, ids_arr.shape[1] - 1)):
                if bad.any():
                    s, c = self.ghosts[side]
                    ix[bad] = mirror
                    sign[bad] = s
                    const[bad] = c[iy[bad]]
        ids = ids_arr[iy, ix]
        known = ids < 0
        if field_name in self.fixed and known.any():
            const[known] += sign[known] * self.fixed[field_name][iy[known], ix[known]]
        unknown = ~known
        self.rows.append(rows[unknown])
        self.cols.append(ids[unknown])
        self.vals.append((coef * sign)[unknown])
        # Known parts move to the right-hand side.
        np.subtract.at(self.rhs, rows, coef * const)

    def source(self, rows: np.ndarray, values: np.ndarray) -> None:
        """Add ``values`` to the right-hand side of ``rows``."""
        np.add.at(self.rhs, rows, values)


@dataclass
class Pattern:
    """Cached COO -> CSR map for a fixed sparsity pattern.

    Attributes
    ----------
    rows, cols : ndarray
        The COO entries it was built from (duplicates included).
    inverse : ndarray
        For every COO entry, its position in the CSR data.
    indptr, indices : ndarray
        The CSR structure.
    n : int
        Matrix size.
    entry_rows : ndarray
        Row of every CSR entry.
    """

    rows: np.ndarray
    cols: np.ndarray
    inverse: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    n: int
    entry_rows: np.ndarray

    @classmethod
    def build(cls, rows: np.ndarray, cols: np.ndarray, n: int) -> "Pattern":
        """The pattern of the COO entries ``(rows, cols)`` of an ``n x n`` matrix (duplicates summed)."""
        key = rows * n + cols
        order = np.argsort(key, kind="stable")  # radix sort for integer keys: several times faster than unique
        sorted_key = key[order]
        first = np.empty(key.size, dtype=bool)
        first[0] = True
        np.not_equal(sorted_key[1:], sorted_key[:-1], out=first[1:])
        inverse = np.empty(key.size, dtype=np.int64)
        inverse[order] = np.cumsum(first) - 1
        kept = order[first]
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows[kept], minlength=n), out=indptr[1:])
        return cls(rows, cols, inverse, indptr, cols[kept].astype(np.int32), n, rows[kept])

    def matches(self, rows: np.ndarray, cols: np.ndarray) -> bool:
        """Whether ``(rows, cols)`` are exactly the entries this pattern was built from."""
        return (rows.shape == self.rows.shape and np.array_equal(rows, self.rows)
                and np.array_equal(cols, self.cols))

    def matrix(self, vals: np.ndarray) -> sp.csr_matrix:
        """The CSR matrix with COO values ``vals`` (in the order of :attr:`rows`)."""
        data = np.bincount(self.inverse, weights=vals, minlength=self.indices.size)
        return sp.csr_matrix((data, self.indices, self.indptr.astype(np.int32)), shape=(self.n, self.n))


@dataclass
class StokesSystem:
    """An assembled, scaled Stokes system ``A x = b`` and what is needed to unpack ``x``.

    Attributes
    ----------
    matrix : scipy.sparse.csr_matrix
        Symmetric system matrix (momentum rows, then ``Kcont``-scaled continuity rows).
    rhs : ndarray
    kcont : float
        Continuity/pressure scale; the pressure unknowns are ``p / kcont``.
    pressure : "mean", "cell" or "open"
        How the pressure level is fixed: zero mean (after :meth:`unpack`), a reference cell,
        or by an open top (the pressure is absolute, :meth:`unpack` does not shift it).
    flux_imbalance : float
        Relative net outflow of the prescribed boundary velocities of a closed box (0 with an
        open top, which takes up any imbalance).
    inflow : float
        Net inflow of the prescribed boundary velocities (volume per time and unit depth): with
        an open top it leaves through the top; in a closed box minus the small imbalance.
    """

    grid: Grid
    matrix: sp.csr_matrix
    rhs: np.ndarray
    kcont: float
    numbering: Numbering
    fixed: dict[str, np.ndarray]
    pressure: Any
    flux_imbalance: float = 0.0
    entry_rows: np.ndarray | None = None  # row of every stored entry (cached with the pattern)
    inflow: float = 0.0

    @property
    def velocity_mask(self) -> np.ndarray:
        """Boolean mask of the velocity unknowns (vx and vy) among all unknowns."""
        mask = np.zeros(self.matrix.shape[0], dtype=bool)
        for ids in (self.numbering.vx, self.numbering.vy):
            mask[ids[ids >= 0]] = True
        return mask

    def rigid_body_modes(self) -> np.ndarray:
        """The two translations and the rotation about the box centre, as unknown vectors (pressures 0).

        The near-null space of the velocity block that algebraic multigrid needs (``petsc-iterative``);
        shape ``(3, n)``.
        """
        g = self.grid
        xc, yc = 0.5 * (g.xv[0] + g.xv[-1]), 0.5 * (g.yv[0] + g.yv[-1])
        modes = np.zeros((3, self.matrix.shape[0]))
        for location, ids, axis in (("vx", self.numbering.vx, 0), ("vy", self.numbering.vy, 1)):
            X, Y = g.coords(location)
            k = ids >= 0
            modes[axis, ids[k]] = 1.0
            modes[2, ids[k]] = (-(Y - yc) if axis == 0 else (X - xc))[k]
        return modes

    def equilibrated(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """Symmetric diagonal scaling ``S A S`` that the direct solver factorises.

        Velocity rows and columns are scaled by ``1 / sqrt(|A_ii|)`` (Jacobi), then each
        pressure row and column by ``1 / sqrt(max_j |(S A S)_ij|)``, so that every row of the
        factorised matrix has entries of order one whatever the viscosity contrast. Symmetry
        is kept. Without it MKL PARDISO perturbed pivots and returned a wrong answer (backward
        error ~1) on the falling block with a 1e6 contrast at 201 x 201 nodes; with it there
        are no perturbed pivots. Solve ``(S A S) y = S b`` and take ``x = S y``.

        Returns
        -------
        matrix : scipy.sparse.csr_matrix
        scale : ndarray
            The diagonal of ``S``.
        """
        A = self.matrix
        rows = self.entry_rows if self.entry_rows is not None else np.repeat(np.arange(A.shape[0]),
                                                                              np.diff(A.indptr))
        diag = np.abs(A.diagonal())
        scale = np.ones(A.shape[0])
        vel = diag > 0
        scale[vel] = 1.0 / np.sqrt(diag[vel])
        data = A.data * scale[rows] * scale[A.indices]
        rowmax = np.maximum.reduceat(np.abs(data), A.indptr[:-1]) if data.size else np.ones(0)
        pres = ~vel & (rowmax > 0)
        extra = np.ones(A.shape[0])
        extra[pres] = 1.0 / np.sqrt(rowmax[pres])
        data *= extra[rows] * extra[A.indices]
        scale *= extra
        return sp.csr_matrix((data, A.indices, A.indptr), shape=A.shape), scale

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Split a solution vector into full ``vx``, ``vy`` and ``p`` arrays (boundary values filled).

        The pressure is shifted to zero mean with ``pressure == "mean"`` only; with an open top
        it is the absolute pressure the boundary fixes.
        """
        num = self.numbering
        out = []
        for name in ("vx", "vy", "p"):
            ids = getattr(num, name)
            arr = self.fixed[name].copy()
            m = ids >= 0
            arr[m] = x[ids[m]]
            out.append(arr)
        vx, vy, p = out
        p = p * self.kcont
        if self.pressure == "mean":
            p -= p.mean()
        return vx, vy, p
