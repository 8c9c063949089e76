"""The interpolator interface: markers <-> grid for one scheme.

An interpolator is a small validating front around numba kernels. Subclasses set
``name``, ``description`` and a parameters dataclass ``Parameters`` (an
:class:`~fdmm.interpolators.parameters.InterpolatorParameters`), and implement two hooks:

* ``_gather(xs, ys, vs, index, grid, location, averaging, out, wsum)``: given the
  markers in cell-index order (``vs`` already transformed for the averaging: 1/v for
  harmonic, log v for geometric), write the normalised value at every point of
  ``location`` into ``out`` (0 where empty) and the total weight into ``wsum``
  (``<= 0`` marks an empty support);
* ``_interpolate(field, grid, location, x, y, out)``: grid field -> markers, NaN where
  a marker has no grid point within reach.

Everything else (input validation, averaging, the empty-support policy,
diagnostics) is done here, once for all schemes.

Averaging (Deubelbeiss & Kaus 2008; Schmeling et al. 2008), with normalised
weights ``w_i / sum w``:

* arithmetic: ``sum w v / sum w``;
* harmonic: ``1 / (sum w / v / sum w)``;
* geometric: ``exp(sum w log v / sum w)``.

Empty support: a grid point that no marker reaches raises
:class:`~fdmm.interpolators.errors.EmptySupportError`
naming the location, the point index ``(ix, iy)`` and its coordinates (the
default, ``empty="error"``), or, with ``empty="nearest"``, takes the value of the
nearest marker. Filled points are counted in ``diagnostics["empty_filled"]`` and
listed (``(ix, iy)`` rows) in ``diagnostics["empty_points"]``; ``to_markers`` does the
same with the nearest grid point (``"empty_markers_filled"``, ``"empty_markers"``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Mapping, NamedTuple

import numpy as np

from fdmm.grid import LOCATIONS, Grid
from fdmm.markers import CellIndex, Markers
from fdmm.interpolators import _kernels
from fdmm.interpolators.errors import EmptySupportError, InterpolatorError, ParameterError
from fdmm.interpolators.parameters import InterpolatorParameters

#: Averaging names accepted by :meth:`Interpolator.to_grid`.
AVERAGINGS: tuple[str, ...] = ("arithmetic", "harmonic", "geometric")

#: Empty-support policies (the ``empty`` parameter every scheme has).
EMPTY_POLICIES: tuple[str, ...] = ("error", "nearest")

#: Index cells per grid cell used by the interpolators (every location's points on index-cell corners).
INDEX_REFINE = 2

#: Shapes of a to-grid support (:class:`Support`).
SUPPORT_KINDS: tuple[str, ...] = ("ellipse", "box")


class Support(NamedTuple):
    """The to-grid support of every point of one location (:meth:`Interpolator.support`).

    The support of point ``(i, j)`` at ``(xp[i], yp[j])`` is the open region
    ``(u / rx[i])**2 + (v / ry[j])**2 < 1`` (``kind = "ellipse"``) or
    ``max(|u| / rx[i], |v| / ry[j]) < 1`` (``kind = "box"``) of the offsets ``(u, v)``
    from the point, cut by the domain's walls; a marker in it has positive weight.

    Attributes
    ----------
    kind : {"ellipse", "box"}
        Shape of the support.
    rx : ndarray
        Semi-axis along x of each column of points (length ``xp.size``).
    ry : ndarray
        Semi-axis along y of each row of points (length ``yp.size``).
    """

    kind: str
    rx: np.ndarray
    ry: np.ndarray


# ----------------------------------------------------------------------------
# the interface
# ----------------------------------------------------------------------------
#: Below this many values the finiteness checks use numpy's vectorised sum; above it the parallel kernel
#: (on shared cores a parallel kernel's thread start costs a millisecond or more: 2.4 ms against 0.05 ms for
#: 70 000 markers, measured on the spiegelman-2016 model).
PARALLEL_CHECK = 1 << 20


def all_finite(v: np.ndarray) -> bool:
    """Whether every entry of the contiguous float array ``v`` is finite.

    A finite sum proves it; a sum that overflows (or is NaN) is checked entry by entry.
    """
    if v.size >= PARALLEL_CHECK:
        return _kernels.nonfinite_probe(v) == 0.0
    return bool(np.isfinite(v.sum()) or np.isfinite(v).all())


def fixed_stencil_fits(radius: float, grid: Grid, shape: tuple[int, int]) -> bool:
    """Whether the fixed 4 x 4 to-markers stencil (:func:`interpolators._kernels.block4_start`) applies.

    It holds every point within reach when ``radius <= 2 min(dx, dy)`` and needs at least
    4 points of the location along each axis.
    """
    return radius <= 2.0 * min(grid.dx, grid.dy) * (1.0 + 1e-12) and min(shape) >= 4


def wall_scales(points: np.ndarray, lo: float, hi: float, radius: float, symmetric: bool) -> np.ndarray:
    """Per-point factors on one axis's offsets that keep a support of ``radius`` symmetric next to the walls.

    Parameters
    ----------
    points : ndarray
        Coordinates of a location's points along one axis.
    lo, hi : float
        The domain's walls on that axis.
    radius : float
        Support radius ``R``.
    symmetric : bool
        False gives all ones (the truncated, one-sided support).

    Returns
    -------
    ndarray
        ``R / d`` for a point at distance ``0 < d < R`` from the nearer wall (the support
        along this axis then ends at the wall), 1 elsewhere: on a wall, outside the domain
        (ghost points) and far from the walls.
    """
    f = np.ones(points.size)
    if symmetric:
        d = np.minimum(points - lo, hi - points)
        tol = 1e-9 * (hi - lo)
        near = (d > tol) & (d < radius * (1.0 - 1e-12))
        f[near] = radius / d[near]
    return f


def lattice(grid: Grid, location: str, refine: int = INDEX_REFINE) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Point coordinates of ``location`` and the index-cell offset of its point ``(0, 0)``.

    Returns
    -------
    xp, yp : ndarray
        ``grid.axes(location)``.
    offx, offy : int
        Index-cell coordinates of ``(xp[0], yp[0])``: 0 for node axes, ``refine // 2`` for centre axes.
    """
    xp, yp = grid.axes(location)
    offx = int(round((xp[0] - grid.x0) / grid.dx * refine))
    offy = int(round((yp[0] - grid.y0) / grid.dy * refine))
    return xp, yp, offx, offy


class Interpolator:
    """Base class of marker <-> grid interpolation schemes.

    Parameters
    ----------
    params : InterpolatorParameters, optional
        An instance of ``self.Parameters``; default: all defaults.
    **overrides
        Parameter values overriding ``params`` (validated like a config section).

    Attributes
    ----------
    name : str
        Registry name (class attribute).
    description : str
        One-line description (class attribute).
    Parameters : type
        The parameters dataclass (class attribute).
    params : InterpolatorParameters
        This instance's parameters.
    diagnostics : dict
        Updated by every call: ``"empty_filled"`` (int) and ``"empty_points"`` (``(n, 2)``
        array of ``(ix, iy)``) after :meth:`to_grid`; ``"empty_markers_filled"`` and
        ``"empty_markers"`` (storage indices) after :meth:`to_markers`; schemes add
        their own keys (see their docs).
    bounds_preserving : bool
        Class attribute: results lie within the min/max of the inputs (positive weights).
    to_grid_exact, to_markers_exact : str
        Class attributes: the fields each direction reproduces exactly:
        ``"constant"``, ``"linear"`` or ``"bilinear"``.
    order_to_grid, order_to_markers : float
        Class attributes: observed convergence order for a smooth field when grid and
        markers are refined together (tests assert the fitted slope against these).
    convergence_layout : str
        Class attribute: marker layout for which ``order_to_grid`` holds.
    min_support_markers : int
        Class attribute: fewest markers the to-grid support of a point needs (1: a
        weighted mean; MLS: 3 for its linear fit); population control
        (:mod:`fdmm.population`) adds markers where a support holds fewer.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Parameters: ClassVar[type[InterpolatorParameters]] = InterpolatorParameters

    bounds_preserving: ClassVar[bool] = True
    to_grid_exact: ClassVar[str] = "constant"
    to_markers_exact: ClassVar[str] = "constant"
    order_to_grid: ClassVar[float] = 2.0
    order_to_markers: ClassVar[float] = 2.0
    convergence_layout: ClassVar[str] = "regular"
    min_support_markers: ClassVar[int] = 1

    def __init__(self, params: InterpolatorParameters | None = None, **overrides: Any) -> None:
        if params is None:
            params = self.Parameters.from_mapping(overrides, scheme=self.name)
        else:
            if not isinstance(params, self.Parameters):
                raise ParameterError(f"interpolator {self.name!r} needs {self.Parameters.__qualname__} "
                                     f"parameters, got {type(params).__qualname__}")
            if overrides:  # unknown keys are rejected, with the allowed ones, by from_mapping
                merged = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
                params = self.Parameters.from_mapping({**merged, **overrides}, scheme=self.name)
        self.params = params
        self.diagnostics: dict[str, Any] = {}
        self._setup()

    def _setup(self) -> None:
        """Specialise at construction (choose kernels); override in subclasses."""

    @classmethod
    def from_config(cls, section: Mapping[str, Any] | None = None) -> "Interpolator":
        """Build from a model-file section (parameter name -> value).

        Raises
        ------
        ParameterError
            For an unknown key (the message lists the allowed ones) or an invalid value.
        """
        return cls(cls.Parameters.from_mapping(section, scheme=cls.name))

    def __repr__(self) -> str:
        args = ", ".join(f"{f.name}={getattr(self.params, f.name)!r}" for f in dataclasses.fields(self.params))
        return f"{type(self).__name__}({args})"

    def support(self, grid: Grid, location: str) -> Support | None:
        """The to-grid support of every point of ``location``, for population control.

        Parameters
        ----------
        grid : Grid
        location : {"nodes", "centres", "vx", "vy"}

        Returns
        -------
        Support or None
            None (the default, e.g. for a plugin scheme) where the scheme does not describe
            its support: population control then finds empty supports from the scheme's own
            weights (:meth:`_gather` with unit values) and counts them as a fallback.
        """
        return None

    # ------------------------------------------------------------- validation
    @staticmethod
    def _check_location(location: str) -> str:
        if location not in LOCATIONS:
            raise InterpolatorError(f"unknown grid location {location!r}; allowed: {', '.join(LOCATIONS)}")
        return location

    @staticmethod
    def _check_averaging(averaging: str) -> str:
        if averaging not in AVERAGINGS:
            raise InterpolatorError(f"unknown averaging {averaging!r}; allowed: {', '.join(AVERAGINGS)}")
        return averaging

    @staticmethod
    def _marker_values(markers: Markers, values, averaging: str) -> np.ndarray:
        if isinstance(values, str):
            values = markers[values]
        v = np.asarray(values)
        if v.ndim != 1 or v.size != len(markers):
            raise InterpolatorError(f"values has shape {v.shape}, expected ({len(markers)},) (one per marker)")
        if v.dtype != np.float64 or not v.flags.c_contiguous:
            v = np.ascontiguousarray(v, dtype=np.float64)
        if not all_finite(v):
            bad = np.flatnonzero(~np.isfinite(v))
            raise InterpolatorError(f"{bad.size} marker value(s) are not finite; first is marker {int(bad[0])} "
                                    f"(value {float(v[bad[0]])!r})")
        if averaging != "arithmetic" and not v.min() > 0.0:
            first = int(np.argmin(v))
            raise InterpolatorError(f"{averaging} averaging needs positive values; marker {first} has {float(v[first])!r}")
        return v

    @staticmethod
    def _check_out(out, shape: tuple[int, ...], what: str) -> np.ndarray:
        if out is None:
            return np.empty(shape, dtype=np.float64)
        if not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != np.float64 \
                or not out.flags.c_contiguous or not out.flags.writeable:
            got = (out.shape, out.dtype) if isinstance(out, np.ndarray) else type(out).__name__
            raise InterpolatorError(f"out must be a writeable C-contiguous float64 array of shape {shape} "
                                    f"for {what}; got {got}")
        return out

    # ------------------------------------------------------------- to the grid
    def to_grid(self, markers: Markers, values, grid: Grid, location: str, averaging: str = "arithmetic",
                out: np.ndarray | None = None) -> np.ndarray:
        """Interpolate marker values to the points of a grid location.

        Parameters
        ----------
        markers : Markers
            The markers (their cell index is built if missing; see :meth:`Markers.sort`).
        values : array_like or str
            One value per marker (storage order), or the name of a marker field.
        grid : Grid
        location : {"nodes", "centres", "vx", "vy"}
        averaging : {"arithmetic", "harmonic", "geometric"}, optional
            Weighted mean used (harmonic and geometric need positive values).
        out : ndarray, optional
            Float64 array of shape ``grid.shape(location)`` to write into.

        Returns
        -------
        ndarray
            Shape ``grid.shape(location)``, indexed ``[iy, ix]``.

        Raises
        ------
        InterpolatorError
            Invalid location, averaging, values or ``out``.
        EmptySupportError
            A point no marker reaches, unless ``empty="nearest"``.
        """
        loc = self._check_location(location)
        averaging = self._check_averaging(averaging)
        if len(markers) == 0:
            raise InterpolatorError("cannot interpolate to the grid: there are no markers")
        v = self._marker_values(markers, values, averaging)
        shape = grid.shape(loc)
        out = self._check_out(out, shape, f"location {loc!r}")
        index = markers.index_for(grid, INDEX_REFINE)

        if index.is_sorted:
            xs, ys = markers.x, markers.y
            vs = v if averaging == "arithmetic" else np.empty_like(v)
        else:
            order = index.order
            xs = np.empty_like(markers.x)
            ys = np.empty_like(markers.y)
            _kernels.take(markers.x, order, xs)
            _kernels.take(markers.y, order, ys)
            vs = np.empty_like(v)
            _kernels.take(v, order, vs)
            v = vs
        if averaging == "harmonic":
            np.reciprocal(v, out=vs)
        elif averaging == "geometric":
            np.log(v, out=vs)

        wsum = np.empty(shape, dtype=np.float64)
        self._gather(xs, ys, vs, index, grid, loc, averaging, out, wsum)
        self._fill_empty_points(out, wsum, xs, ys, vs, index, grid, loc)
        if averaging == "harmonic":
            np.reciprocal(out, out=out)
        elif averaging == "geometric":
            np.exp(out, out=out)
        return out

    def _fill_empty_points(self, out, wsum, xs, ys, vs, index: CellIndex, grid: Grid, loc: str) -> None:
        empty = np.flatnonzero(~(wsum > 0.0))
        npx = out.shape[1]
        points = np.stack([empty % npx, empty // npx], axis=1) if empty.size else np.empty((0, 2), np.int64)
        self.diagnostics["empty_filled"] = 0
        self.diagnostics["empty_points"] = np.empty((0, 2), np.int64)
        if not empty.size:
            return
        xp, yp = grid.axes(loc)
        ix, iy = int(points[0, 0]), int(points[0, 1])
        if self.params.empty == "error":
            raise EmptySupportError(
                f"{empty.size} point(s) of location {loc!r} have no marker in the support of interpolator "
                f"{self.name!r}; first: (ix, iy) = ({ix}, {iy}) at (x, y) = ({xp[ix]:.6g}, {yp[iy]:.6g}). "
                f"Seed more markers per cell, or set empty = \"nearest\" to copy the nearest marker.",
                location=loc, ix=ix, iy=iy, x=float(xp[ix]), y=float(yp[iy]), count=int(empty.size))
        bdx, bdy = index.bin_size
        flat = out.reshape(-1)
        for (px, py), e in zip(points, empty):
            k = _kernels.nearest_marker(xs, ys, index.cell_start, index.nbx, index.nby, grid.x0, grid.y0,
                                        bdx, bdy, xp[px], yp[py])
            flat[e] = vs[k]
        self.diagnostics["empty_filled"] = int(empty.size)
        self.diagnostics["empty_points"] = points

    def _gather(self, xs, ys, vs, index: CellIndex, grid: Grid, location: str, averaging: str,
                out: np.ndarray, wsum: np.ndarray) -> None:
        """Kernel hook: normalised values into ``out`` (0 where empty), total weights into ``wsum``."""
        raise NotImplementedError(f"{type(self).__name__} does not implement _gather")

    # ---------------------------------------------------------- to the markers
    def to_markers(self, field, grid: Grid, location: str, markers: Markers,
                   out: np.ndarray | None = None) -> np.ndarray:
        """Interpolate a grid field at ``location`` to the markers.

        Parameters
        ----------
        field : array_like
            Shape ``grid.shape(location)``, indexed ``[iy, ix]``; finite.
        grid : Grid
        location : {"nodes", "centres", "vx", "vy"}
        markers : Markers
        out : ndarray, optional
            Float64 array of length ``len(markers)`` to write into.

        Returns
        -------
        ndarray
            One value per marker, in the markers' storage order.

        Raises
        ------
        InterpolatorError
            Invalid location, field or ``out``.
        EmptySupportError
            A marker no grid point reaches, unless ``empty="nearest"``.
        """
        loc = self._check_location(location)
        shape = grid.shape(loc)
        f = np.asarray(field)
        if f.shape != shape:
            raise InterpolatorError(f"field has shape {f.shape}, expected {shape} for location {loc!r}")
        f = np.ascontiguousarray(f, dtype=np.float64)
        if not np.isfinite(f).all():
            bad = np.argwhere(~np.isfinite(f))
            iy, ix = bad[0]
            raise InterpolatorError(f"{len(bad)} grid value(s) are not finite; first at (ix, iy) = ({ix}, {iy})")
        out = self._check_out(out, (len(markers),), "the markers")
        self._interpolate(f, grid, loc, markers.x, markers.y, out)
        self.diagnostics["empty_markers_filled"] = 0
        self.diagnostics["empty_markers"] = np.empty(0, np.int64)
        nbad = _kernels.count_nan(out) if len(markers) and not all_finite(out) else 0
        if nbad:
            idx = np.flatnonzero(np.isnan(out))
            m = int(idx[0])
            if self.params.empty == "error":
                raise EmptySupportError(
                    f"{nbad} marker(s) have no point of location {loc!r} within the support of interpolator "
                    f"{self.name!r}; first: marker {m} (id {int(markers.ids[m])}) at (x, y) = "
                    f"({markers.x[m]:.6g}, {markers.y[m]:.6g}). Remove markers outside the domain, or set "
                    f"empty = \"nearest\".",
                    location=loc, marker=m, x=float(markers.x[m]), y=float(markers.y[m]), count=int(nbad))
            xp, yp = grid.axes(loc)
            ii = np.clip(np.rint((markers.x[idx] - xp[0]) / grid.dx), 0, xp.size - 1).astype(np.int64)
            jj = np.clip(np.rint((markers.y[idx] - yp[0]) / grid.dy), 0, yp.size - 1).astype(np.int64)
            out[idx] = f[jj, ii]
            self.diagnostics["empty_markers_filled"] = int(nbad)
            self.diagnostics["empty_markers"] = idx
        return out

    def _interpolate(self, field: np.ndarray, grid: Grid, location: str, x: np.ndarray, y: np.ndarray,
                     out: np.ndarray) -> None:
        """Kernel hook: field values at the markers into ``out`` (NaN where no point is in reach)."""
        raise NotImplementedError(f"{type(self).__name__} does not implement _interpolate")
