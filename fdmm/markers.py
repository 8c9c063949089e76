"""Lagrangian markers: struct-of-arrays storage, seeding and an O(N) cell index.

A :class:`Markers` object holds positions ``x, y`` (float64), persistent integer
``ids`` (int64) and any number of named per-marker fields (``"phase"``, ``"T"``,
``"eta"``, ...), each a 1-D NumPy array of length ``len(markers)``. There are no
per-marker Python objects: 16 million markers with four float fields take about
0.9 GB.

The cell index (:class:`CellIndex`) is a counting sort of the markers by *index
cell*: the grid cells subdivided ``refine x refine`` times (``refine=2`` by
default, so index cells are quarter cells of size ``dx/2 x dy/2``). With
``refine=2`` every point of every grid location (nodes, centres, vx, vy) lies on
an index-cell corner, so the support of a grid point (the 4 cells around it for
marker-in-cell, a disc of radius ``max(dx, dy)`` for the SPH kernels) is a block
of whole index cells, read as contiguous runs of sorted markers. Index cells are
numbered row-major, ``cell = by * nbx + bx``, so one row of index cells is one
contiguous run.

Typical use, once per time step after advection::

    order = markers.sort(grid)   # rebuild the index and reorder all arrays by cell

:meth:`Markers.sort` reorders the marker arrays physically (locality: the
interpolators then stream them); :meth:`Markers.cell_index` builds the same index
without moving data. Assigning ``markers.x`` / ``markers.y`` drops the index; after
editing positions *in place* call :meth:`Markers.moved` (or simply ``sort``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numba
import numpy as np

from fdmm import marker_kernels
from fdmm.grid import Grid

#: Seeding layouts accepted by :meth:`Markers.seed`.
LAYOUTS: tuple[str, ...] = ("regular", "jittered", "random")

#: Names that cannot be used for per-marker fields.
RESERVED_NAMES: tuple[str, ...] = ("x", "y", "id", "ids")


class MarkerError(ValueError):
    """Raised for invalid marker data, seeding arguments or field names."""


def _permute(a: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Return ``a[order]`` (a new array), in parallel for plain numeric dtypes."""
    if a.dtype.kind in "biuf" and a.ndim == 1:
        out = np.empty_like(a)
        marker_kernels.take(a, order, out)
        return out
    return np.take(a, order, axis=0)


# ----------------------------------------------------------------------------
# the cell index (its numba kernels are in fdmm.marker_kernels)
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CellIndex:
    """A counting sort of markers by index cell (grid cells split ``refine x refine``).

    Attributes
    ----------
    grid : Grid
        The grid the index was built for.
    refine : int
        Index cells per grid cell along each axis (2: quarter cells).
    nbx, nby : int
        Number of index cells along x and y: ``refine * (nx - 1)``, ``refine * (ny - 1)``.
    cell : ndarray of int32, shape (N,)
        Index cell ``by * nbx + bx`` of every marker, in the markers' storage order.
    cell_start : ndarray of int64, shape (nbx * nby + 1,)
        Sorted positions ``cell_start[b]:cell_start[b+1]`` hold the markers of index cell ``b``.
    is_sorted : bool
        True when the marker arrays themselves are stored in cell order (after
        :meth:`Markers.sort`); then :attr:`order` is the identity.
    """

    grid: Grid
    refine: int
    nbx: int
    nby: int
    cell: np.ndarray
    cell_start: np.ndarray
    _order: np.ndarray | None

    @property
    def is_sorted(self) -> bool:
        """Whether the markers are physically stored in cell order."""
        return self._order is None

    @property
    def order(self) -> np.ndarray:
        """Sorted position -> storage index (``arange(N)`` when :attr:`is_sorted`)."""
        if self._order is None:
            return np.arange(self.cell.size, dtype=np.int64)
        return self._order

    @property
    def nmarkers(self) -> int:
        """Number of markers indexed."""
        return int(self.cell.size)

    @property
    def bin_size(self) -> tuple[float, float]:
        """Size ``(dx / refine, dy / refine)`` of an index cell."""
        return self.grid.dx / self.refine, self.grid.dy / self.refine

    def counts(self) -> np.ndarray:
        """Markers per index cell, shape ``(nby, nbx)``."""
        return np.diff(self.cell_start).reshape(self.nby, self.nbx)

    def grid_cell_counts(self) -> np.ndarray:
        """Markers per grid cell, shape ``(ny - 1, nx - 1)`` (for population control)."""
        r = self.refine
        c = self.counts()
        return c.reshape(self.nby // r, r, self.nbx // r, r).sum(axis=(1, 3))

    def is_current(self, markers: "Markers") -> bool:
        """Check, in O(N), that every marker still lies in the index cell recorded for it.

        Parameters
        ----------
        markers : Markers
            The markers this index was built for.

        Returns
        -------
        bool
            False if the number of markers changed or any marker has moved to another cell.
        """
        if len(markers) != self.nmarkers:
            return False
        bdx, bdy = self.bin_size
        order = self._order if self._order is not None else np.empty(0, np.int64)
        bad = marker_kernels.check_index(markers.x, markers.y, order, self._order is None, self.grid.x0,
                                         self.grid.y0, 1.0 / bdx, 1.0 / bdy, self.nbx, self.nby, self.cell_start,
                                         self.cell)
        return bad == 0


def build_cell_index(x: np.ndarray, y: np.ndarray, grid: Grid, refine: int = 2) -> CellIndex:
    """Counting-sort positions ``x, y`` by index cell without moving them.

    Parameters
    ----------
    x, y : ndarray of float64
        Marker positions.
    grid : Grid
        Grid defining the cells.
    refine : int, optional
        Index cells per grid cell along each axis (default 2).

    Returns
    -------
    CellIndex
        With :attr:`CellIndex.order` the sorting permutation.

    Raises
    ------
    MarkerError
        If a position is not finite or ``refine`` is not a positive integer.
    """
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or refine < 1:
        raise MarkerError(f"refine must be a positive integer, got {refine!r}")
    refine = int(refine)
    nbx = refine * (grid.nx - 1)
    nby = refine * (grid.ny - 1)
    nbins = nbx * nby
    if nbins >= 2**31:
        raise MarkerError(f"cell index too large: {nbins} index cells")
    n = x.size
    cell = np.empty(n, dtype=np.int32)
    bad = marker_kernels.bin_markers(x, y, grid.x0, grid.y0, refine / grid.dx, refine / grid.dy, nbx, nby, cell)
    if bad:
        first = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))[0])
        raise MarkerError(f"{bad} marker position(s) are not finite; first is marker {first} "
                          f"at ({float(x[first])!r}, {float(y[first])!r})")
    order = np.empty(n, dtype=np.int64)
    cell_start = np.empty(nbins + 1, dtype=np.int64)
    nchunks = max(1, min(numba.get_num_threads(), max(1, n // 65536)))
    marker_kernels.counting_sort(cell, nbins, nchunks, order, cell_start)
    return CellIndex(grid=grid, refine=refine, nbx=nbx, nby=nby, cell=cell, cell_start=cell_start, _order=order)


# ----------------------------------------------------------------------------
# markers
# ----------------------------------------------------------------------------
def _as_float_vector(a, name: str, n: int | None = None) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 1:
        raise MarkerError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise MarkerError(f"{name} has {arr.size} entries, expected {n} (one per marker)")
    return arr


class Markers:
    """Lagrangian markers in struct-of-arrays form.

    Parameters
    ----------
    x, y : array_like
        Marker positions (converted to contiguous float64).
    fields : mapping of str to array_like, optional
        Per-marker fields, each 1-D of length ``len(x)``; dtypes are kept.
    ids : array_like of int, optional
        Persistent marker ids (default ``0 .. N-1``). They travel with the markers
        through :meth:`sort`, :meth:`keep` and :meth:`append`.

    Attributes
    ----------
    next_id : int
        Id given to the next appended marker.

    Examples
    --------
    >>> from fdmm.grid import Grid
    >>> grid = Grid(nx=11, ny=11)
    >>> m = Markers.seed(grid, per_cell=16, layout="jittered", seed=1)
    >>> T = m.add_field("T", fill=273.0)
    >>> order = m.sort(grid)
    """

    def __init__(self, x, y, fields: Mapping[str, np.ndarray] | None = None, ids=None) -> None:
        self._x = _as_float_vector(x, "x")
        self._y = _as_float_vector(y, "y", self._x.size)
        n = self._x.size
        if ids is None:
            self._ids = np.arange(n, dtype=np.int64)
        else:
            self._ids = np.ascontiguousarray(ids, dtype=np.int64)
            if self._ids.shape != (n,):
                raise MarkerError(f"ids has shape {self._ids.shape}, expected ({n},)")
        self.next_id = int(self._ids.max()) + 1 if n else 0
        self._fields: dict[str, np.ndarray] = {}
        self._index: CellIndex | None = None
        for name, values in (fields or {}).items():
            self.add_field(name, values=values)

    # ----------------------------------------------------------------- seeding
    @classmethod
    def seed(cls, grid: Grid, per_cell: int, layout: str = "regular", seed=0) -> "Markers":
        """Seed markers cell by cell.

        Parameters
        ----------
        grid : Grid
            Grid whose cells are filled.
        per_cell : int
            Total markers per cell, ``K``. For ``"regular"`` and ``"jittered"`` it must be a
            perfect square, ``K = k * k``.
        layout : {"regular", "jittered", "random"}
            ``"regular"``: a ``k x k`` lattice at the sub-cell centres (independent of ``seed``);
            ``"jittered"``: one marker uniformly at random in each of the ``k x k`` sub-cells;
            ``"random"``: ``K`` markers uniformly at random in each cell.
        seed : int, numpy.random.Generator or None, optional
            Seed of ``numpy.random.default_rng`` (default 0, so runs are reproducible).

        Returns
        -------
        Markers
            ``(nx - 1) * (ny - 1) * K`` markers without fields, ids ``0 .. N-1``, in cell order.
        """
        if isinstance(per_cell, bool) or not isinstance(per_cell, (int, np.integer)) or per_cell < 1:
            raise MarkerError(f"per_cell must be a positive integer, got {per_cell!r}")
        per_cell = int(per_cell)
        if layout not in LAYOUTS:
            raise MarkerError(f"unknown marker layout {layout!r}; allowed: {', '.join(LAYOUTS)}")
        ncx, ncy = grid.nx - 1, grid.ny - 1
        n = ncx * ncy * per_cell
        x = np.empty(n, dtype=np.float64)
        y = np.empty(n, dtype=np.float64)
        if layout == "random":
            rng = np.random.default_rng(seed)
            rng.random(out=x)
            rng.random(out=y)
            marker_kernels.seed_uniform(x, y, ncx, per_cell, grid.x0, grid.y0, grid.dx, grid.dy)
        else:
            k = math.isqrt(per_cell)
            if k * k != per_cell:
                lo, hi = k * k, (k + 1) * (k + 1)
                raise MarkerError(f"layout {layout!r} needs a perfect square per_cell (k x k markers), "
                                  f"got {per_cell}; nearest: {lo} or {hi}")
            if layout == "regular":
                x.fill(0.5)
                y.fill(0.5)
            else:
                rng = np.random.default_rng(seed)
                rng.random(out=x)
                rng.random(out=y)
            marker_kernels.seed_lattice(x, y, ncx, k, grid.x0, grid.y0, grid.dx, grid.dy)
        return cls(x, y)

    # --------------------------------------------------------------- positions
    @property
    def x(self) -> np.ndarray:
        """Marker x coordinates (float64). Assigning drops the cell index."""
        return self._x

    @x.setter
    def x(self, value) -> None:
        self._x = _as_float_vector(value, "x", len(self))
        self._index = None

    @property
    def y(self) -> np.ndarray:
        """Marker y coordinates (float64). Assigning drops the cell index."""
        return self._y

    @y.setter
    def y(self, value) -> None:
        self._y = _as_float_vector(value, "y", len(self))
        self._index = None

    @property
    def ids(self) -> np.ndarray:
        """Persistent marker ids (int64); do not edit in place."""
        return self._ids

    def moved(self) -> None:
        """Declare that positions were edited in place: drops the cell index."""
        self._index = None

    # ------------------------------------------------------------------ fields
    @property
    def fields(self) -> Mapping[str, np.ndarray]:
        """Read-only mapping of field name to per-marker array."""
        return MappingProxyType(self._fields)

    @property
    def field_names(self) -> list[str]:
        """Names of the per-marker fields, in insertion order."""
        return list(self._fields)

    def add_field(self, name: str, dtype=None, fill=0, values=None) -> np.ndarray:
        """Add (or replace) a per-marker field.

        Parameters
        ----------
        name : str
            Field name (not one of ``x``, ``y``, ``id``, ``ids``).
        dtype : dtype, optional
            Dtype of the field. Default: float64 for a filled field, the dtype of ``values``
            otherwise.
        fill : scalar, optional
            Initial value of every marker (default 0).
        values : array_like, optional
            Initial values, one per marker (always copied).

        Returns
        -------
        ndarray
            The stored array (edit it in place to update the field).
        """
        if not isinstance(name, str) or not name:
            raise MarkerError(f"field name must be a non-empty string, got {name!r}")
        if name in RESERVED_NAMES:
            raise MarkerError(f"{name!r} is reserved; choose another field name")
        n = len(self)
        if values is None:
            arr = np.full(n, fill, dtype=np.float64 if dtype is None else dtype)
        else:
            arr = np.array(values, dtype=dtype, copy=True, order="C")  # never alias the caller's array
            if arr.ndim != 1 or arr.size != n:
                raise MarkerError(f"field {name!r} has shape {arr.shape}, expected ({n},) (one value per marker)")
        self._fields[name] = arr
        return arr

    def remove_field(self, name: str) -> None:
        """Delete a field."""
        try:
            del self._fields[name]
        except KeyError:
            raise MarkerError(f"no marker field {name!r}; fields: {', '.join(self._fields) or '(none)'}") from None

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._fields[name]
        except KeyError:
            raise KeyError(f"no marker field {name!r}; fields: {', '.join(self._fields) or '(none)'}") from None

    def __setitem__(self, name: str, values) -> None:
        self.add_field(name, values=values)

    def __contains__(self, name: object) -> bool:
        return name in self._fields

    def __len__(self) -> int:
        return int(self._x.size)

    def __repr__(self) -> str:
        return f"Markers(n={len(self)}, fields={self.field_names}, sorted={self.is_sorted})"

    @property
    def nbytes(self) -> int:
        """Bytes held by positions, ids, fields and the cell index."""
        total = self._x.nbytes + self._y.nbytes + self._ids.nbytes + sum(a.nbytes for a in self._fields.values())
        if self._index is not None:
            total += self._index.cell.nbytes + self._index.cell_start.nbytes
            if self._index._order is not None:
                total += self._index._order.nbytes
        return total

    # ------------------------------------------------------------------- index
    @property
    def index(self) -> CellIndex | None:
        """The current cell index, or None (see :meth:`sort`, :meth:`cell_index`)."""
        return self._index

    @property
    def is_sorted(self) -> bool:
        """Whether the arrays are stored in cell order for the current index."""
        return self._index is not None and self._index.is_sorted

    def cell_index(self, grid: Grid, refine: int = 2) -> CellIndex:
        """Rebuild the cell index without reordering the marker arrays.

        Parameters
        ----------
        grid : Grid
        refine : int, optional
            Index cells per grid cell along each axis (default 2).

        Returns
        -------
        CellIndex
            Also stored as :attr:`index`.
        """
        self._index = build_cell_index(self._x, self._y, grid, refine)
        return self._index

    def index_for(self, grid: Grid, refine: int = 2) -> CellIndex:
        """The stored index if it was built for ``grid`` and ``refine``, else a new one (no reorder).

        The stored index is trusted: after editing positions in place, call :meth:`moved`
        or :meth:`sort` first.
        """
        idx = self._index
        if idx is None or idx.refine != refine or idx.grid != grid or idx.nmarkers != len(self):
            idx = self.cell_index(grid, refine)
        return idx

    def sort(self, grid: Grid, refine: int = 2) -> np.ndarray:
        """Rebuild the cell index and reorder every marker array by index cell (O(N)).

        Parameters
        ----------
        grid : Grid
        refine : int, optional
            Index cells per grid cell along each axis (default 2).

        Returns
        -------
        order : ndarray of int64
            The permutation applied: new position ``k`` holds the marker formerly at
            ``order[k]``. Apply it to any per-marker array kept outside this object.
        """
        idx = build_cell_index(self._x, self._y, grid, refine)
        order = idx._order
        for name in ("_x", "_y", "_ids"):
            setattr(self, name, _permute(getattr(self, name), order))
        for name in list(self._fields):
            self._fields[name] = _permute(self._fields[name], order)
        cell = idx.cell
        marker_kernels.fill_sorted_cells(idx.cell_start, cell)  # reuse the buffer: cells are now non-decreasing
        self._index = CellIndex(grid=grid, refine=idx.refine, nbx=idx.nbx, nby=idx.nby, cell=cell,
                                cell_start=idx.cell_start, _order=None)
        return order

    # ------------------------------------------------------- population changes
    def keep(self, mask) -> None:
        """Keep only the markers where ``mask`` is true (ids are preserved).

        Parameters
        ----------
        mask : array_like of bool, shape (N,)
        """
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (len(self),):
            raise MarkerError(f"mask has shape {mask.shape}, expected ({len(self)},)")
        self._x = self._x[mask]
        self._y = self._y[mask]
        self._ids = self._ids[mask]
        for name in list(self._fields):
            self._fields[name] = self._fields[name][mask]
        self._index = None

    def append(self, x, y, fields: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Append markers; they get fresh ids from :attr:`next_id`.

        Parameters
        ----------
        x, y : array_like
            Positions of the new markers.
        fields : mapping, optional
            Values of *every* existing field for the new markers.

        Returns
        -------
        ndarray of int64
            The ids given to the new markers.
        """
        x = _as_float_vector(x, "x")
        y = _as_float_vector(y, "y", x.size)
        fields = dict(fields or {})
        missing = [f for f in self._fields if f not in fields]
        extra = [f for f in fields if f not in self._fields]
        if missing or extra:
            raise MarkerError(f"append needs exactly the existing fields {self.field_names}; "
                              f"missing {missing}, unknown {extra}")
        new_ids = np.arange(self.next_id, self.next_id + x.size, dtype=np.int64)
        for name, values in fields.items():
            v = np.asarray(values, dtype=self._fields[name].dtype)
            if v.shape != x.shape:
                raise MarkerError(f"field {name!r} for the new markers has shape {v.shape}, expected {x.shape}")
            self._fields[name] = np.concatenate([self._fields[name], v])
        self._x = np.concatenate([self._x, x])
        self._y = np.concatenate([self._y, y])
        self._ids = np.concatenate([self._ids, new_ids])
        self.next_id += x.size
        self._index = None
        return new_ids
