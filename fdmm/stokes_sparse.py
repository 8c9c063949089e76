"""Sparse bookkeeping of the Stokes assembly (:mod:`fdmm.stokes`).

:class:`Numbering` numbers the unknowns ``vx``, ``vy``, ``p`` of the staggered grid,
:class:`Triplets` collects the stencil entries, moving fixed values and ghost constants
to the right-hand side, and :class:`Pattern` maps the entries to CSR once per sparsity
pattern, so that later assemblies only recompute values.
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
    ref_cell : (int, int)
        ``(ix, iy)`` of the cell whose pressure is eliminated.
    """

    vx: np.ndarray  # (ny-1, nx)
    vy: np.ndarray  # (ny, nx-1)
    p: np.ndarray   # (ny-1, nx-1)
    n: int
    ref_cell: tuple[int, int]

    @classmethod
    def build(cls, grid: Grid, ref_cell: tuple[int, int]) -> "Numbering":
        """Number the interior velocities (vx first, x fastest), then every pressure but ``ref_cell``'s."""
        nx, ny = grid.nx, grid.ny
        vx = -np.ones((ny - 1, nx), dtype=np.int64)
        vy = -np.ones((ny, nx - 1), dtype=np.int64)
        p = -np.ones((ny - 1, nx - 1), dtype=np.int64)
        nvx = (ny - 1) * (nx - 2)
        nvy = (ny - 2) * (nx - 1)
        vx[:, 1:-1] = np.arange(nvx).reshape(ny - 1, nx - 2)
        vy[1:-1, :] = nvx + np.arange(nvy).reshape(ny - 2, nx - 1)
        mask = np.ones(p.shape, dtype=bool)
        mask[ref_cell[1], ref_cell[0]] = False
        p[mask] = nvx + nvy + np.arange(mask.sum())
        return cls(vx, vy, p, int(nvx + nvy + mask.sum()), ref_cell)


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
