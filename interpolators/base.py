"""The interpolator interface: markers <-> grid for one scheme.

An interpolator is a small validating front around numba kernels. Subclasses set
``name``, ``description`` and a :class:`InterpolatorParameters` dataclass
``Parameters``, and implement two hooks:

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

Empty support: a grid point that no marker reaches raises :class:`EmptySupportError`
naming the location, the point index ``(ix, iy)`` and its coordinates (the
default, ``empty="error"``), or, with ``empty="nearest"``, takes the value of the
nearest marker. Filled points are counted in ``diagnostics["empty_filled"]`` and
listed (``(ix, iy)`` rows) in ``diagnostics["empty_points"]``; ``to_markers`` does the
same with the nearest grid point (``"empty_markers_filled"``, ``"empty_markers"``).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, ClassVar, Literal, Mapping

import numpy as np

from fdmm.grid import LOCATIONS, Grid
from fdmm.markers import CellIndex, Markers
from fdmm.interpolators import _kernels

#: Averaging names accepted by :meth:`Interpolator.to_grid`.
AVERAGINGS: tuple[str, ...] = ("arithmetic", "harmonic", "geometric")

#: Empty-support policies (the ``empty`` parameter every scheme has).
EMPTY_POLICIES: tuple[str, ...] = ("error", "nearest")

#: Index cells per grid cell used by the interpolators (every location's points on index-cell corners).
INDEX_REFINE = 2


class InterpolatorError(ValueError):
    """Base class of interpolation errors (invalid input, parameters, empty support)."""


class ParameterError(InterpolatorError):
    """An invalid interpolator parameter (unknown key, wrong type or value)."""


class EmptySupportError(InterpolatorError):
    """A grid point that no marker reaches (or a marker that no grid point reaches).

    Attributes
    ----------
    location : str
        Grid location.
    ix, iy : int or None
        Index of the first empty grid point (None for markers).
    marker : int or None
        Storage index of the first empty marker (None for grid points).
    x, y : float
        Coordinates of that point or marker.
    count : int
        Number of empty points (or markers).
    """

    def __init__(self, message: str, *, location: str, x: float, y: float, count: int,
                 ix: int | None = None, iy: int | None = None, marker: int | None = None) -> None:
        super().__init__(message)
        self.location = location
        self.ix = ix
        self.iy = iy
        self.marker = marker
        self.x = x
        self.y = y
        self.count = count


# ----------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------
def _choices(tp) -> tuple | None:
    if typing.get_origin(tp) is Literal:
        return typing.get_args(tp)
    return None


def _coerce(name: str, value: Any, tp) -> Any:
    """Check/convert one parameter value against its annotation."""
    where = f"parameter {name!r}"
    choices = _choices(tp)
    if choices is not None:
        if value not in choices:
            raise ParameterError(f"{where} must be one of {', '.join(map(repr, choices))}; got {value!r}")
        return value
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        tp = next(a for a in args if a is not type(None))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ParameterError(f"{where} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"{where} must be finite, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ParameterError(f"{where} must be an integer, got {value!r}")
        return int(value)
    if tp is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ParameterError(f"{where} must be true or false, got {value!r}")
        return bool(value)
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(f"{where} must be a string, got {value!r}")
        return value
    return value


@dataclasses.dataclass(frozen=True)
class InterpolatorParameters:
    """Parameters common to every scheme; subclass (as a frozen dataclass) to add more.

    Give each field a default and, optionally, ``metadata={"doc": "..."}`` (shown by
    :func:`interpolators.describe`). Annotations drive validation: ``float``, ``int``,
    ``bool``, ``str`` and ``Literal[...]`` choices are checked; override
    :meth:`validate` for ranges.

    Attributes
    ----------
    empty : {"error", "nearest"}
        What to do with a grid point no marker reaches: raise
        :class:`EmptySupportError` (default) or take the nearest marker's value.
    """

    empty: Literal["error", "nearest"] = dataclasses.field(
        default="error",
        metadata={"doc": "grid point with no marker in its support: 'error' raises, "
                         "'nearest' copies the nearest marker (counted in diagnostics['empty_filled'])"})

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            value = _coerce(f.name, getattr(self, f.name), hints.get(f.name))
            object.__setattr__(self, f.name, value)
        self.validate()

    def validate(self) -> None:
        """Check ranges; raise :class:`ParameterError` naming the parameter. Override to extend."""

    @classmethod
    def from_mapping(cls, section: Mapping[str, Any] | None, scheme: str = "") -> "InterpolatorParameters":
        """Build from a model-file section, rejecting unknown keys.

        Parameters
        ----------
        section : mapping or None
            Parameter name -> value (e.g. a parsed TOML table).
        scheme : str, optional
            Scheme name for error messages.

        Raises
        ------
        ParameterError
            Naming an unknown key and listing the allowed ones, or a bad value.
        """
        section = dict(section or {})
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = [k for k in section if k not in allowed]
        if unknown:
            who = f" for interpolator {scheme!r}" if scheme else ""
            raise ParameterError(f"unknown parameter {unknown[0]!r}{who}; allowed: {', '.join(allowed)}")
        try:
            return cls(**section)
        except ParameterError as exc:
            if scheme:
                raise ParameterError(f"interpolator {scheme!r}: {exc}") from None
            raise

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Parameter name -> default value."""
        return {f.name: f.default for f in dataclasses.fields(cls)}

    @classmethod
    def info(cls) -> dict[str, dict[str, Any]]:
        """Parameter name -> ``{"default", "type", "choices", "doc"}`` (for docs and the CLI)."""
        hints = typing.get_type_hints(cls)
        out = {}
        for f in dataclasses.fields(cls):
            tp = hints.get(f.name)
            choices = _choices(tp)
            out[f.name] = {
                "default": f.default,
                "type": "choice" if choices else getattr(tp, "__name__", str(tp)),
                "choices": list(choices) if choices else None,
                "doc": f.metadata.get("doc", ""),
            }
        return out


# ----------------------------------------------------------------------------
# the interface
# ----------------------------------------------------------------------------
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

    def __init__(self, params: InterpolatorParameters | None = None, **overrides: Any) -> None:
        if params is None:
            params = self.Parameters.from_mapping(overrides, scheme=self.name)
        else:
            if not isinstance(params, self.Parameters):
                raise ParameterError(f"interpolator {self.name!r} needs {self.Parameters.__qualname__} "
                                     f"parameters, got {type(params).__qualname__}")
            if overrides:
                merged = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
                unknown = [k for k in overrides if k not in merged]
                if unknown:
                    raise ParameterError(f"unknown parameter {unknown[0]!r} for interpolator {self.name!r}; "
                                         f"allowed: {', '.join(merged)}")
                merged.update(overrides)
                params = self.Parameters.from_mapping(merged, scheme=self.name)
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
        if _kernels.nonfinite_probe(v) != 0.0:
            bad = np.flatnonzero(~np.isfinite(v))
            raise InterpolatorError(f"{bad.size} marker value(s) are not finite; first is marker {int(bad[0])} "
                                    f"(value {v[bad[0]]!r})")
        if averaging != "arithmetic" and not v.min() > 0.0:
            first = int(np.argmin(v))
            raise InterpolatorError(f"{averaging} averaging needs positive values; marker {first} has {v[first]!r}")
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
        nbad = _kernels.count_nan(out) if len(markers) else 0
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


# ----------------------------------------------------------------------------
# the SPH family
# ----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SPHParameters(InterpolatorParameters):
    """Parameters of the ``sph-*`` schemes.

    Attributes
    ----------
    h_factor : float
        To grid: smoothing length ``h = h_factor * max(dx, dy)``. Default 0.5: the compact
        kernels reach ``2h = max(dx, dy)``, the half-width of the 4-cell MIC stencil.
    h_factor_markers : float
        To markers: ``h_m = h_factor_markers * max(dx, dy)``. Default 1: support
        ``2 max(dx, dy)``. With a support of one spacing, Shepard interpolation from a
        lattice has flat spots at the points and is only first order; from about
        ``h_m = dx`` on, the lattice sums approximate the kernel's vanishing first
        moment and the interpolation is second order in the interior.
    boundary : {"symmetric", "truncated"}
        To grid, points closer to a wall than the support radius ``R`` (the first rows of
        centres, vx or vy points): ``"symmetric"`` (default) shrinks the support along that
        axis to the distance ``d`` to the wall (the kernel of ``(dx, dy R / d)``), so it
        stays symmetric about the point and inside the domain; ``"truncated"`` cuts the
        disc at the wall (one-sided: a linear field's Shepard mean is biased toward the
        interior, e.g. ``0.021 dy |grad|`` for ``sph-cubic`` at the first row of centres).
        Points on a wall keep the one-sided support either way.
    """

    h_factor: float = dataclasses.field(
        default=0.5, metadata={"doc": "to grid: smoothing length h = h_factor * max(dx, dy); support radius 2h"})
    h_factor_markers: float = dataclasses.field(
        default=1.0, metadata={"doc": "to markers: smoothing length h = h_factor_markers * max(dx, dy)"})
    boundary: Literal["symmetric", "truncated"] = dataclasses.field(
        default="symmetric",
        metadata={"doc": "to grid, next to a wall: 'symmetric' shrinks the support along that axis to the "
                         "distance to the wall (unbiased for linear fields); 'truncated' cuts the disc at the "
                         "wall (one-sided, biased toward the interior)"})

    def validate(self) -> None:
        super().validate()
        for name in ("h_factor", "h_factor_markers"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"parameter {name!r} must be positive, got {getattr(self, name)!r}")


class SPHInterpolator(Interpolator):
    """Shepard-normalised SPH kernel interpolation (the shared front of the ``sph-*`` schemes).

    To grid: ``v(x_p) = sum_i W(|x_p - x_i|, h) v_i / sum_i W(|x_p - x_i|, h)`` over the
    markers within the support radius ``R`` of the point. To markers: the same sum over
    grid points. Subclasses provide the profile ``f(q)`` (``shape``: one Python function
    that runs on NumPy arrays and is compiled by numba into the scheme's entry points
    ``_to_grid_kernel``, ``_to_markers_kernel``, ``_to_markers_4x4_kernel``), the 2-D
    constant ``a_D h^2`` (``normalisation``) and the support ``q_max = R / h``.
    """

    Parameters: ClassVar[type[InterpolatorParameters]] = SPHParameters

    #: numba entry points ``(xs, ys, vs, cell_start, nbx, nby, refine, xp, yp, offx, offy,
    #: radius, rbx, rby, inv_h2, fx, fy, out, wsum)`` (``fx, fy``: :func:`wall_scales`) and (twice: general, and fixed 4 x 4 stencil
    #: for ``R <= 2 min(dx, dy)``) ``(field, xp, yp, inv_dx, inv_dy, xm, ym, radius, inv_h2,
    #: out)``, ``inv_h2 = 1 / h^2``; set by each scheme module.
    _to_grid_kernel: ClassVar[Any] = None
    _to_markers_kernel: ClassVar[Any] = None
    _to_markers_4x4_kernel: ClassVar[Any] = None

    @staticmethod
    def shape(q: np.ndarray) -> np.ndarray:
        """Un-normalised kernel profile ``f(q)``, ``q = r / h``, valid for ``0 <= q <= q_max``."""
        raise NotImplementedError

    def support_q(self) -> float:
        """Support radius in units of ``h`` (2 for the compact kernels)."""
        return 2.0

    def normalisation(self) -> float:
        """2-D constant ``a_D h^2``: ``W(r, h) = a_D f(r / h)`` integrates to 1 over the plane."""
        raise NotImplementedError

    def smoothing_length(self, grid: Grid) -> float:
        """To grid: ``h = h_factor * max(dx, dy)``."""
        return self.params.h_factor * max(grid.dx, grid.dy)

    def smoothing_length_markers(self, grid: Grid) -> float:
        """To markers: ``h_m = h_factor_markers * max(dx, dy)``."""
        return self.params.h_factor_markers * max(grid.dx, grid.dy)

    def support_radius(self, grid: Grid) -> float:
        """To-grid support radius ``R = q_max * h``."""
        return self.support_q() * self.smoothing_length(grid)

    def kernel(self, r, h: float) -> np.ndarray:
        """Normalised 2-D kernel ``W(r, h) = a_D f(r / h)`` for ``r < q_max h``, else 0."""
        q = np.asarray(r, dtype=float) / h
        return np.where(q < self.support_q(), self.normalisation() / h**2 * self.shape(q), 0.0)

    def _setup(self) -> None:
        cls = type(self)
        if None in (cls._to_grid_kernel, cls._to_markers_kernel, cls._to_markers_4x4_kernel):
            raise NotImplementedError(f"{cls.__name__} must set _to_grid_kernel, _to_markers_kernel and "
                                      f"_to_markers_4x4_kernel")
        self._grid_fn = cls._to_grid_kernel
        self._marker_fn = cls._to_markers_kernel
        self._marker_fn_4x4 = cls._to_markers_4x4_kernel

    def _gather(self, xs, ys, vs, index, grid, location, averaging, out, wsum) -> None:
        xp, yp, offx, offy = lattice(grid, location, index.refine)
        h = self.smoothing_length(grid)
        radius = self.support_q() * h
        bdx, bdy = index.bin_size
        symmetric = self.params.boundary == "symmetric"
        fx = wall_scales(xp, grid.x0, grid.x1, radius, symmetric)
        fy = wall_scales(yp, grid.y0, grid.y1, radius, symmetric)
        self._grid_fn(xs, ys, vs, index.cell_start, index.nbx, index.nby, index.refine, xp, yp, offx, offy,
                      radius, radius / bdx, radius / bdy, 1.0 / h**2, fx, fy, out, wsum)

    def _interpolate(self, field, grid, location, x, y, out) -> None:
        xp, yp = grid.axes(location)
        h = self.smoothing_length_markers(grid)
        radius = self.support_q() * h
        fn = self._marker_fn_4x4 if fixed_stencil_fits(radius, grid, field.shape) else self._marker_fn
        fn(field, xp, yp, 1.0 / grid.dx, 1.0 / grid.dy, x, y, radius, 1.0 / h**2, out)
