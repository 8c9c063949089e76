"""Model files: TOML validated into typed, frozen configuration objects.

A model file (format reference: ``docs/model-files.md``; examples: the built-in
models in ``fdmm/models/``) is read with :mod:`tomllib` and checked section by
section. Every problem is collected and reported together in one
:class:`ConfigError`, each line naming the key path (``materials.block.viscosity.law``),
the bad value and what is allowed; unknown keys come with the nearest valid
spelling. Formulas in the file are :class:`fdmm.expressions.Expression` objects
(parsed, never executed as Python).

Entry points
------------
load_model
    A path, a TOML text, a built-in model name or a dict -> :class:`ModelConfig`.
apply_overrides
    ``["time.steps=10", "domain.nx=51"]`` (the CLI's ``--set``) applied to a raw dict.
builtin_models
    The model files shipped in ``fdmm/models/``.
layout_phase, initial_temperature
    The layout and the initial temperature evaluated at marker coordinates.
rayleigh_number
    The Rayleigh number of a thermal model (nondimensional models may be given by it).
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, ClassVar, Iterable, Mapping, Sequence

import numpy as np

from fdmm.boundary import VELOCITY_KINDS
from fdmm.boundary import SIDES, BoundaryConditionError, SideBC, VelocityBCs
from fdmm.expressions import BUILTIN_CONSTANTS, FUNCTIONS, Expression, ExpressionError
from fdmm.grid import Grid
from fdmm.laws import PROPERTIES, Constant, Law, MaterialError, ThermalExpansion, make_law

# ---------------------------------------------------------------------------
# Units
# ---------------------------------------------------------------------------

#: Seconds in a Julian year (365.25 days).
YEAR: float = 365.25 * 86400.0
#: Time units accepted in unit strings (``"20 Myr"``) and as display units: seconds per unit.
TIME_UNITS: dict[str, float] = {"s": 1.0, "yr": YEAR, "kyr": 1e3 * YEAR, "Myr": 1e6 * YEAR}
#: Display length units: metres per unit.
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "km": 1e3}
#: Display velocity units: m/s per unit.
VELOCITY_UNITS: dict[str, float] = {"m/s": 1.0, "m/yr": 1.0 / YEAR, "cm/yr": 0.01 / YEAR, "mm/yr": 1e-3 / YEAR}
#: Unit systems.
UNIT_SYSTEMS: tuple[str, ...] = ("si", "nondimensional")

# ---------------------------------------------------------------------------
# The schema: allowed keys per section (used by validation and by overrides)
# ---------------------------------------------------------------------------

MODEL_KEYS = ("name", "description", "background")
DOMAIN_KEYS = ("x0", "x1", "y0", "y1", "width", "height", "nx", "ny")
UNITS_KEYS = ("system", "time", "length", "velocity")
PHYSICS_KEYS = ("gravity", "energy", "radiogenic_heating", "shear_heating", "adiabatic_heating", "adiabatic_form",
                "rayleigh")
MATERIAL_KEYS = ("density", "viscosity", "conductivity", "heat_capacity", "radiogenic_heat", "expansivity",
                 "temperature")
INITIAL_TEMPERATURE_KEYS = ("expression",)
BOUNDARY_KEYS = ("velocity", "temperature")
VELOCITY_SIDE_KEYS = ("kind", "vx", "vy")
TEMPERATURE_SIDE_KEYS = ("kind", "value")
INTERPOLATOR_RESERVED = ("name", "viscosity_averaging")
MARKERS_KEYS = ("per_cell", "layout", "seed", "min_per_cell", "max_per_cell", "outside", "subgrid_diffusion")
TIME_KEYS = ("steps", "end_time", "courant", "max_dt", "max_temperature_change", "steady_tolerance",
             "steady_window")
OUTPUT_KEYS = ("every", "fields", "png", "paraview", "checkpoint_every", "markers_in_png", "directory")
SOLVER_KEYS = ("backend",)

#: Top-level sections, in file order.
SECTIONS: tuple[str, ...] = ("model", "domain", "units", "physics", "constants", "materials", "layout",
                             "initial_temperature", "boundary", "interpolator", "markers", "time", "output",
                             "solver")
_FIXED_SECTIONS: dict[str, tuple[str, ...]] = {
    "model": MODEL_KEYS, "domain": DOMAIN_KEYS, "units": UNITS_KEYS, "physics": PHYSICS_KEYS,
    "initial_temperature": INITIAL_TEMPERATURE_KEYS, "markers": MARKERS_KEYS, "time": TIME_KEYS,
    "output": OUTPUT_KEYS, "solver": SOLVER_KEYS,
}

#: Temperature boundary-condition kinds.
TEMPERATURE_KINDS: tuple[str, ...] = ("fixed", "insulating", "flux")
#: What happens to markers that leave the domain.
OUTSIDE_POLICIES: tuple[str, ...] = ("remove", "clamp")
#: Forms of the adiabatic heating term ``alpha T Dp/Dt``: with the dynamic pressure, or hydrostatic ``-rho g.v``.
ADIABATIC_FORMS: tuple[str, ...] = ("pressure", "hydrostatic")
#: Marker -> grid averaging of viscosity (``interpolators.base.AVERAGINGS``).
VISCOSITY_AVERAGINGS: tuple[str, ...] = ("arithmetic", "harmonic", "geometric")
#: Default output fields (grid shorthand of ``fdmm``: rho, eta_s, T, vx, vy, p; phase on markers).
DEFAULT_OUTPUT_FIELDS: tuple[str, ...] = ("phase", "rho", "eta_s", "T", "vx", "vy", "p")

_NAME_RE = re.compile(r"^[A-Za-z0-9_-]+$")


class ConfigError(ValueError):
    """An invalid model file; all problems found, one per line.

    Attributes
    ----------
    errors : list of str
        Each problem, ``"key.path: what is wrong"``.
    source : str or None
        The file (or ``"<text>"``) the problems were found in.
    """

    def __init__(self, errors: Sequence[str] | str, source: str | None = None) -> None:
        self.errors = [errors] if isinstance(errors, str) else list(errors)
        self.source = source
        where = f"model {source}" if source else "model"
        if len(self.errors) == 1:
            msg = f"{where}: {self.errors[0]}"
        else:
            msg = f"{where} has {len(self.errors)} errors:\n" + "\n".join(f"  - {e}" for e in self.errors)
        super().__init__(msg)


# ---------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------

class _Bad:
    """Marks a value that failed validation (already reported)."""

    def __repr__(self) -> str:  # pragma: no cover
        return "<invalid>"


BAD = _Bad()
_REQUIRED = object()


def _describe(v: object) -> str:
    kinds = {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
             dict: "a table"}
    kind = kinds.get(type(v), type(v).__name__)
    text = json.dumps(v) if isinstance(v, (str, bool, int, float, list, dict)) else repr(v)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({kind})"


def _suggestion(word: str, allowed: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(allowed), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _is_number(v: object) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float))


class _Checker:
    """Collects errors while reading a raw TOML dict."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def error(self, path: str, message: str) -> _Bad:
        self.errors.append(f"{path}: {message}" if path else message)
        return BAD

    def unknown(self, key: str, path: str, allowed: Sequence[str], what: str = "key") -> None:
        where = f" in {path}" if path else ""
        self.errors.append(f"unknown {what} {key!r}{where}{_suggestion(key, allowed)} "
                           f"(allowed: {', '.join(allowed)})")

    def table(self, value: object, path: str, allowed: Sequence[str] | None = None) -> dict:
        """``value`` as a dict (``{}`` if absent or invalid), unknown keys reported."""
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.error(path, f"must be a table, got {_describe(value)}")
            return {}
        if allowed is not None:
            for key in value:
                if key not in allowed:
                    self.unknown(key, path, allowed)
        return value

    # -- scalars ----------------------------------------------------------
    def number(self, d: Mapping, key: str, path: str, default: Any = _REQUIRED, *, gt: float | None = None,
               ge: float | None = None, le: float | None = None, unit: str = "") -> Any:
        p = f"{path}.{key}"
        if key not in d:
            if default is _REQUIRED:
                return self.error(p, f"required (a number{', ' + unit if unit else ''})")
            return default
        v = d[key]
        if not _is_number(v):
            return self.error(p, f"must be a number{' (' + unit + ')' if unit else ''}, got {_describe(v)}")
        return self._bounds(p, float(v), gt, ge, le)

    def _bounds(self, p: str, v: float, gt, ge, le) -> Any:
        if not math.isfinite(v):
            return self.error(p, f"must be finite, got {v!r}")
        if gt is not None and not v > gt:
            return self.error(p, f"must be > {gt:g}, got {v!r}")
        if ge is not None and not v >= ge:
            return self.error(p, f"must be >= {ge:g}, got {v!r}")
        if le is not None and not v <= le:
            return self.error(p, f"must be <= {le:g}, got {v!r}")
        return v

    def integer(self, d: Mapping, key: str, path: str, default: Any = _REQUIRED, *, ge: int | None = None) -> Any:
        p = f"{path}.{key}"
        if key not in d:
            return self.error(p, "required (an integer)") if default is _REQUIRED else default
        v = d[key]
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int):
            return self.error(p, f"must be an integer, got {_describe(v)}")
        if ge is not None and v < ge:
            return self.error(p, f"must be >= {ge}, got {v}")
        return v

    def boolean(self, d: Mapping, key: str, path: str, default: bool) -> Any:
        if key not in d:
            return default
        v = d[key]
        if not isinstance(v, bool):
            return self.error(f"{path}.{key}", f"must be true or false, got {_describe(v)}")
        return v

    def string(self, d: Mapping, key: str, path: str, default: Any = _REQUIRED,
               choices: Sequence[str] | None = None, what: str = "value") -> Any:
        p = f"{path}.{key}"
        if key not in d:
            return self.error(p, "required (a string)") if default is _REQUIRED else default
        v = d[key]
        if not isinstance(v, str):
            allowed = f" (one of {', '.join(repr(c) for c in choices)})" if choices else ""
            return self.error(p, f"must be a string{allowed}, got {_describe(v)}")
        if choices is not None and v not in choices:
            return self.error(p, f"unknown {what} {v!r}{_suggestion(v, choices)} "
                                 f"(allowed: {', '.join(repr(c) for c in choices)})")
        return v

    def duration(self, d: Mapping, key: str, path: str, si: bool, *, positive: bool = True) -> Any:
        """A time: a number (seconds, or model units) or, in SI, a string ``"<number> <unit>"``."""
        p = f"{path}.{key}"
        if key not in d:
            return None
        v = d[key]
        if isinstance(v, str):
            if not si:
                return self.error(p, f"unit strings need units.system = 'si'; give a number, got {_describe(v)}")
            try:
                seconds = parse_time(v)
            except ValueError as exc:
                return self.error(p, str(exc))
            return self._bounds(p, seconds, 0.0 if positive else None, None, None)
        if not _is_number(v):
            units = "s, yr, kyr or Myr" if si else ""
            hint = f' or a string like "20 Myr" ({units})' if si else ""
            return self.error(p, f"must be a number{' of seconds' if si else ''}{hint}, got {_describe(v)}")
        return self._bounds(p, float(v), 0.0 if positive else None, None, None)

    def expression(self, value: object, path: str, variables: Sequence[str], constants: Mapping[str, float]) -> Any:
        try:
            return Expression(value, variables, constants)
        except ExpressionError as exc:
            return self.error(path, str(exc))

    def number_or_expression(self, d: Mapping, key: str, path: str, variables: Sequence[str],
                             constants: Mapping[str, float], default: Any = _REQUIRED, unit: str = "") -> Any:
        p = f"{path}.{key}"
        if key not in d:
            return self.error(p, f"required (a number{' in ' + unit if unit else ''}, or an expression string)") \
                if default is _REQUIRED else default
        v = d[key]
        if isinstance(v, str):
            return self.expression(v, p, variables, constants)
        if not _is_number(v):
            return self.error(p, f"must be a number{' in ' + unit if unit else ''}, or an expression string "
                                 f"in {', '.join(variables)}, got {_describe(v)}")
        return self._bounds(p, float(v), None, None, None)


_TIME_HINTS = {"Ma": "Myr", "My": "Myr", "myr": "Myr", "ka": "kyr", "Ky": "kyr", "a": "yr", "y": "yr",
               "year": "yr", "years": "yr", "sec": "s", "seconds": "s", "Gyr": "Myr (1 Gyr = 1000 Myr)"}


def parse_time(text: str) -> float:
    """Seconds in a time string ``"<number> <unit>"``, unit one of :data:`TIME_UNITS`.

    Examples
    --------
    >>> parse_time("20 Myr") == 20e6 * YEAR
    True
    """
    parts = text.split()
    if len(parts) == 2:
        num, unit = parts
    else:
        m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*([A-Za-z]+)\s*", text)
        num, unit = (m.group(1), m.group(2)) if m else (text, "")
    try:
        value = float(num)
    except ValueError:
        raise ValueError(f"cannot read time {text!r}: expected '<number> <unit>' with unit one of "
                         f"{', '.join(TIME_UNITS)}") from None
    if unit not in TIME_UNITS:
        hint = _TIME_HINTS.get(unit)
        hint = f"; did you mean {hint!r}?" if hint else _suggestion(unit, TIME_UNITS)
        raise ValueError(f"unknown time unit {unit!r} in {text!r}{hint} "
                         f"(allowed: {', '.join(TIME_UNITS)})")
    return value * TIME_UNITS[unit]


# ---------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ModelInfo:
    """``[model]``: name, description and the background material (the phase before any layout shape)."""

    name: str
    description: str = ""
    background: str = ""


@dataclass(frozen=True)
class DomainConfig:
    """``[domain]``: the box ``[x0, x1] x [y0, y1]`` (metres in SI; y up) and ``nx x ny`` basic nodes."""

    x0: float
    x1: float
    y0: float
    y1: float
    nx: int
    ny: int

    @property
    def width(self) -> float:
        """``x1 - x0``."""
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        """``y1 - y0``."""
        return self.y1 - self.y0

    def grid(self) -> Grid:
        """The :class:`fdmm.grid.Grid`."""
        return Grid(self.nx, self.ny, self.x0, self.x1, self.y0, self.y1)


@dataclass(frozen=True)
class UnitsConfig:
    """``[units]``: the unit system and, for SI, the units used for display (output, plots, logs).

    Computation is always in the base units (SI: m, s, kg, K, Pa); the display
    units only scale what is shown.
    """

    system: str = "si"
    time: str = "Myr"
    length: str = "km"
    velocity: str = "cm/yr"

    @property
    def si(self) -> bool:
        """True for SI units."""
        return self.system == "si"

    @property
    def time_scale(self) -> float:
        """Seconds per display time unit (1 for nondimensional models)."""
        return TIME_UNITS[self.time] if self.si else 1.0

    @property
    def length_scale(self) -> float:
        """Metres per display length unit (1 for nondimensional models)."""
        return LENGTH_UNITS[self.length] if self.si else 1.0

    @property
    def velocity_scale(self) -> float:
        """m/s per display velocity unit (1 for nondimensional models)."""
        return VELOCITY_UNITS[self.velocity] if self.si else 1.0


@dataclass(frozen=True)
class PhysicsConfig:
    """``[physics]``: gravity (y up) and the switches of the energy equation's terms.

    ``rayleigh`` (nondimensional models only) is the Rayleigh number the model was
    given by; ``gravity`` is then derived from it (:func:`rayleigh_number`, docs/thermal.md).
    """

    gravity: tuple[float, float] = (0.0, -9.81)
    energy: bool = True
    radiogenic_heating: bool = False
    shear_heating: bool = False
    adiabatic_heating: bool = False
    adiabatic_form: str = "pressure"
    rayleigh: float | None = None


@dataclass(frozen=True)
class MaterialConfig:
    """``[materials.NAME]``: one phase.

    Attributes
    ----------
    name : str
    id : int
        Phase id (position in the file, from 0).
    density, viscosity, conductivity, heat_capacity, radiogenic_heat, expansivity : fdmm.materials.Law
    temperature : float or Expression or None
        Initial temperature of the material (``None``: the model default).
    """

    name: str
    id: int
    density: Law
    viscosity: Law
    conductivity: Law
    heat_capacity: Law
    radiogenic_heat: Law
    expansivity: Law
    temperature: float | Expression | None = None

    def to_dict(self) -> dict[str, Any]:
        """The material as a model-file table."""
        out: dict[str, Any] = {p: getattr(self, p).to_dict() for p in PROPERTIES}
        if self.temperature is not None:
            out["temperature"] = self.temperature.text if isinstance(self.temperature, Expression) \
                else self.temperature
        return out


# -- layout shapes -----------------------------------------------------------

@dataclass(frozen=True)
class Shape:
    """Base of the layout shapes: a material and a point test :meth:`contains`."""

    material: str

    #: The ``shape`` name in model files (set by the registration decorator).
    shape: ClassVar[str] = ""
    #: The keys of the shape's ``[[layout]]`` table.
    KEYS: ClassVar[tuple[str, ...]] = ()

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """Boolean mask of the points ``(x, y)`` inside the shape (boundary included)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """The shape as a ``[[layout]]`` table."""
        out: dict[str, Any] = {"shape": self.shape, "material": self.material}
        for key in self.KEYS:
            if key in ("shape", "material"):
                continue
            v = getattr(self, key)
            if v is None:
                continue
            if isinstance(v, Expression):
                v = v.text
            elif isinstance(v, tuple):
                v = [list(p) for p in v]
            out[key] = v
        return out


def _shape(name: str, keys: tuple[str, ...]):
    def deco(cls):
        cls.shape = name
        cls.KEYS = ("shape", "material", *keys)
        SHAPES[name] = cls
        return cls
    return deco


#: Layout shape classes by name.
SHAPES: dict[str, type[Shape]] = {}


@_shape("all", ())
@dataclass(frozen=True)
class AllShape(Shape):
    """The whole domain (``{shape = "all", material}``)."""

    def contains(self, x, y):
        return np.ones(np.broadcast_shapes(np.shape(x), np.shape(y)), dtype=bool)


@_shape("rectangle", ("x0", "x1", "y0", "y1"))
@dataclass(frozen=True)
class Rectangle(Shape):
    """``x0 <= x <= x1`` and ``y0 <= y <= y1``."""

    x0: float
    x1: float
    y0: float
    y1: float

    def contains(self, x, y):
        x = np.asarray(x)
        y = np.asarray(y)
        return (x >= self.x0) & (x <= self.x1) & (y >= self.y0) & (y <= self.y1)


@_shape("circle", ("x", "y", "radius"))
@dataclass(frozen=True)
class Circle(Shape):
    """``(x - xc)^2 + (y - yc)^2 <= radius^2``."""

    x: float
    y: float
    radius: float

    def contains(self, x, y):
        return (np.asarray(x) - self.x) ** 2 + (np.asarray(y) - self.y) ** 2 <= self.radius ** 2


@_shape("polygon", ("points",))
@dataclass(frozen=True)
class Polygon(Shape):
    """A simple or self-intersecting polygon, even-odd rule; ``points = [[x, y], ...]`` (at least 3)."""

    points: tuple[tuple[float, float], ...]

    def contains(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        x, y = np.broadcast_arrays(x, y)
        inside = np.zeros(x.shape, dtype=bool)
        on_edge = np.zeros(x.shape, dtype=bool)
        pts = self.points
        n = len(pts)
        for k in range(n):  # loop over the (few) edges, vectorised over the points
            (xa, ya), (xb, yb) = pts[k], pts[(k + 1) % n]
            # even-odd crossing test with the half-open rule (ya <= y < yb or yb <= y < ya)
            crosses = (ya > y) != (yb > y)
            if ya != yb:
                with np.errstate(divide="ignore", invalid="ignore"):
                    xint = xa + (y - ya) * (xb - xa) / (yb - ya)
                inside ^= crosses & (x < xint)
            # points on the edge count as inside
            cross = (xb - xa) * (y - ya) - (yb - ya) * (x - xa)
            scale = max(abs(xb - xa), abs(yb - ya), 1e-300)
            on_edge |= ((np.abs(cross) <= 1e-12 * scale * max(scale, 1.0))
                        & (x >= min(xa, xb)) & (x <= max(xa, xb)) & (y >= min(ya, yb)) & (y <= max(ya, yb)))
        return inside | on_edge


@_shape("layer", ("y0", "y1"))
@dataclass(frozen=True)
class Layer(Shape):
    """A horizontal band ``y0 <= y <= y1`` (either bound may be omitted: unbounded)."""

    y0: float | None = None
    y1: float | None = None

    def contains(self, x, y):
        y = np.broadcast_to(np.asarray(y), np.broadcast_shapes(np.shape(x), np.shape(y)))
        lo = -np.inf if self.y0 is None else self.y0
        hi = np.inf if self.y1 is None else self.y1
        return (y >= lo) & (y <= hi)


@_shape("expression", ("where",))
@dataclass(frozen=True)
class ExpressionShape(Shape):
    """Where a predicate ``where = "<expression in x, y>"`` is true (non-zero)."""

    where: Expression

    def contains(self, x, y):
        return self.where.mask(x=x, y=y)


# -- boundary conditions -----------------------------------------------------

@dataclass(frozen=True)
class VelocitySideConfig:
    """One side of ``[boundary.velocity]``: a kind and, for ``velocity``, ``vx``/``vy`` (numbers or expressions)."""

    kind: str = "free_slip"
    vx: float | Expression = 0.0
    vy: float | Expression = 0.0

    @property
    def time_dependent(self) -> bool:
        """Whether a prescribed component uses ``t``."""
        return any(isinstance(v, Expression) and "t" in v.variables_used for v in (self.vx, self.vy))

    def side_bc(self, t: float = 0.0) -> SideBC:
        """The :class:`fdmm.boundary.SideBC` at time ``t`` (expressions become ``f(x, y)``)."""
        if self.kind != "velocity":
            return SideBC(self.kind)
        comps = [v.bind(t=float(t)) if isinstance(v, Expression) else v for v in (self.vx, self.vy)]
        return SideBC("velocity", *comps)

    def to_dict(self) -> str | dict[str, Any]:
        """A kind string, or a table for prescribed velocities."""
        if self.kind != "velocity":
            return self.kind
        return {"kind": "velocity", **{c: (v.text if isinstance(v, Expression) else v)
                                       for c, v in (("vx", self.vx), ("vy", self.vy))}}


@dataclass(frozen=True)
class TemperatureSideConfig:
    """One side of ``[boundary.temperature]``.

    ``fixed``: ``T = value`` on the side; ``insulating``: zero heat flux;
    ``flux``: prescribed conductive heat flux ``q = -k dT/dn`` (W/m^2), ``n`` the
    **outward** normal, so ``q > 0`` is heat leaving the box.
    """

    kind: str = "insulating"
    value: float | Expression | None = None

    def values(self, x, y, t: float = 0.0) -> np.ndarray:
        """The prescribed temperature (``fixed``) or outward flux (``flux``) at points ``(x, y)``; zeros for
        ``insulating``."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape)
        if self.kind == "insulating" or self.value is None:
            return np.zeros(shape)
        if isinstance(self.value, Expression):
            return np.broadcast_to(self.value(x=x, y=y, t=t), shape).copy()
        return np.full(shape, float(self.value))

    @property
    def time_dependent(self) -> bool:
        """Whether the value uses ``t``."""
        return isinstance(self.value, Expression) and "t" in self.value.variables_used

    def to_dict(self) -> str | dict[str, Any]:
        """The side as a model-file value: ``"insulating"``, or a table with ``kind`` and ``value``."""
        if self.kind == "insulating":
            return "insulating"
        out: dict[str, Any] = {"kind": self.kind}
        if self.value is not None:
            out["value"] = self.value.text if isinstance(self.value, Expression) else self.value
        return out


@dataclass(frozen=True)
class BoundaryConfig:
    """``[boundary.velocity]`` and ``[boundary.temperature]``, one entry per side of :data:`fdmm.boundary.SIDES`."""

    velocity: Mapping[str, VelocitySideConfig]
    temperature: Mapping[str, TemperatureSideConfig]

    def velocity_bcs(self, t: float = 0.0) -> VelocityBCs:
        """The :class:`fdmm.boundary.VelocityBCs` at time ``t``."""
        return VelocityBCs(**{s: self.velocity[s].side_bc(t) for s in SIDES})

    def temperature_bcs(self, t: float = 0.0):
        """The :class:`fdmm.energy.TemperatureBCs` at time ``t`` (expressions become ``f(x, y)``)."""
        from fdmm.boundary import TemperatureBC, TemperatureBCs

        sides = {}
        for s in SIDES:
            side = self.temperature[s]
            if side.kind == "insulating":
                sides[s] = TemperatureBC("insulating")
            else:
                v = side.value.bind(t=float(t)) if isinstance(side.value, Expression) else side.value
                sides[s] = TemperatureBC(side.kind, v)
        return TemperatureBCs(**sides)

    @property
    def temperature_time_dependent(self) -> bool:
        """Whether any temperature boundary value depends on ``t``."""
        return any(v.time_dependent for v in self.temperature.values())

    @property
    def velocity_time_dependent(self) -> bool:
        """Whether any prescribed velocity depends on ``t`` (rebuild :meth:`velocity_bcs` every step)."""
        return any(v.time_dependent for v in self.velocity.values())


# -- numerics ----------------------------------------------------------------

@dataclass(frozen=True)
class InterpolatorConfig:
    """``[interpolator]``: the scheme name, the viscosity averaging and the scheme's raw parameters.

    ``params`` is passed unchanged to ``interpolators.create(name, params)``, which validates it.
    """

    name: str = "mic"
    viscosity_averaging: str = "arithmetic"
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class MarkersConfig:
    """``[markers]``: seeding and population control.

    ``min_per_cell`` / ``max_per_cell`` of ``None`` mean the defaults
    ``max(1, per_cell // 4)`` and ``4 * per_cell`` (see :attr:`limits`).
    ``subgrid_diffusion`` is the coefficient ``d`` of the markers' subgrid
    temperature diffusion (:mod:`fdmm.subgrid`); 0 (the default) switches it off.
    """

    per_cell: int = 16
    layout: str = "regular"
    seed: int = 0
    min_per_cell: int | None = None
    max_per_cell: int | None = None
    outside: str = "remove"
    subgrid_diffusion: float = 0.0

    @property
    def limits(self) -> tuple[int, int]:
        """``(min, max)`` markers per cell for population control, defaults resolved."""
        lo = self.min_per_cell if self.min_per_cell is not None else max(1, self.per_cell // 4)
        hi = self.max_per_cell if self.max_per_cell is not None else 4 * self.per_cell
        return lo, hi


@dataclass(frozen=True)
class TimeConfig:
    """``[time]``: when to stop and how large a step may be.

    Times are in seconds (SI) or model units. The run stops after ``steps``
    steps or at ``end_time``, whichever comes first (either may be ``None``,
    not both). Each step's ``dt`` is the smallest of: ``courant`` times the
    time to cross a cell at the largest velocity, ``max_dt``, and the step
    that keeps the largest temperature change below ``max_temperature_change``.
    With ``steady_tolerance`` set the run also stops at a steady state: when the
    means of the Nusselt numbers and vrms over the last ``steady_window`` steps and
    over the window before differ by less than it, relative, for ``steady_window``
    steps in a row (:mod:`fdmm.steady`).
    """

    steps: int | None = None
    end_time: float | None = None
    courant: float = 0.5
    max_dt: float | None = None
    max_temperature_change: float | None = None
    steady_tolerance: float | None = None
    steady_window: int = 10


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: what to write and how often (``every`` steps; ``checkpoint_every = 0``: never)."""

    every: int = 10
    fields: tuple[str, ...] = DEFAULT_OUTPUT_FIELDS
    png: bool = True
    paraview: bool = True
    checkpoint_every: int = 0
    markers_in_png: int = 0
    directory: str | None = None


@dataclass(frozen=True)
class SolverConfig:
    """``[solver]``: the direct-solver backend (``"auto"`` or a name of :mod:`fdmm.linalg`)."""

    backend: str = "auto"


# ---------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ModelConfig:
    """A validated model file. Build with :func:`load_model`.

    Attributes
    ----------
    model, domain, units, physics : section objects
    constants : mapping of str to float
        The ``[constants]`` table (usable in every expression).
    materials : tuple of MaterialConfig
        In phase-id order.
    layout : tuple of Shape
        Applied in order after the background material; later shapes win.
    initial_temperature : Expression or None
        ``[initial_temperature] expression``, overriding per-material temperatures.
    boundary, interpolator, markers, time, output, solver : section objects
    source : str or None
        Where the model was read from.
    """

    model: ModelInfo
    domain: DomainConfig
    units: UnitsConfig
    physics: PhysicsConfig
    constants: Mapping[str, float]
    materials: tuple[MaterialConfig, ...]
    layout: tuple[Shape, ...]
    initial_temperature: Expression | None
    boundary: BoundaryConfig
    interpolator: InterpolatorConfig
    markers: MarkersConfig
    time: TimeConfig
    output: OutputConfig
    solver: SolverConfig
    source: str | None = field(default=None, compare=False)

    # ------------------------------------------------------------- helpers
    def grid(self) -> Grid:
        """The :class:`fdmm.grid.Grid` of ``[domain]``."""
        return self.domain.grid()

    @property
    def material_ids(self) -> dict[str, int]:
        """Material name -> phase id."""
        return {m.name: m.id for m in self.materials}

    def material(self, name: str) -> MaterialConfig:
        """The material called ``name``."""
        for m in self.materials:
            if m.name == name:
                return m
        raise KeyError(f"unknown material {name!r}{_suggestion(name, self.material_ids)}; "
                       f"materials: {', '.join(self.material_ids)}")

    def velocity_bcs(self, t: float = 0.0) -> VelocityBCs:
        """The velocity boundary conditions at time ``t`` (see :meth:`BoundaryConfig.velocity_bcs`)."""
        return self.boundary.velocity_bcs(t)

    def temperature_bcs(self, t: float = 0.0):
        """The :class:`fdmm.energy.TemperatureBCs` at time ``t`` (see :meth:`BoundaryConfig.temperature_bcs`)."""
        return self.boundary.temperature_bcs(t)

    def expression(self, text: str, variables: Sequence[str] = ("x", "y", "t")) -> Expression:
        """Parse ``text`` with this model's constants."""
        return Expression(text, variables, self.constants)

    @property
    def default_temperature(self) -> float:
        """Temperature of materials without one: 273.15 K (SI) or 0 (nondimensional)."""
        return 273.15 if self.units.si else 0.0

    # -------------------------------------------------------------- output
    def to_dict(self) -> dict[str, Any]:
        """The model as a plain dict of TOML types; ``load_model(cfg.to_dict()) == cfg``.

        Defaults are written out, times are in seconds (or model units), ``None`` values are omitted.
        """
        def clean(d: Mapping[str, Any]) -> dict[str, Any]:
            return {k: v for k, v in d.items() if v is not None}

        out: dict[str, Any] = {
            "model": clean({"name": self.model.name, "description": self.model.description,
                            "background": self.model.background}),
            "domain": {k: getattr(self.domain, k) for k in ("x0", "x1", "y0", "y1", "nx", "ny")},
            "units": ({"system": self.units.system, "time": self.units.time, "length": self.units.length,
                       "velocity": self.units.velocity} if self.units.si else {"system": self.units.system}),
            "physics": {**({"rayleigh": self.physics.rayleigh} if self.physics.rayleigh is not None
                           else {"gravity": list(self.physics.gravity)}),
                        "energy": self.physics.energy,
                        "radiogenic_heating": self.physics.radiogenic_heating,
                        "shear_heating": self.physics.shear_heating,
                        "adiabatic_heating": self.physics.adiabatic_heating,
                        "adiabatic_form": self.physics.adiabatic_form},
            "constants": dict(self.constants),
            "materials": {m.name: m.to_dict() for m in self.materials},
            "layout": [s.to_dict() for s in self.layout],
        }
        if self.initial_temperature is not None:
            out["initial_temperature"] = {"expression": self.initial_temperature.text}
        out["boundary"] = {"velocity": {s: v.to_dict() for s, v in self.boundary.velocity.items()},
                           "temperature": {s: v.to_dict() for s, v in self.boundary.temperature.items()}}
        out["interpolator"] = {"name": self.interpolator.name,
                               "viscosity_averaging": self.interpolator.viscosity_averaging,
                               **copy.deepcopy(dict(self.interpolator.params))}
        mk = self.markers
        out["markers"] = clean({"per_cell": mk.per_cell, "layout": mk.layout, "seed": mk.seed,
                                "min_per_cell": mk.min_per_cell, "max_per_cell": mk.max_per_cell,
                                "outside": mk.outside, "subgrid_diffusion": mk.subgrid_diffusion})
        tm = self.time
        out["time"] = clean({"steps": tm.steps, "end_time": tm.end_time, "courant": tm.courant,
                             "max_dt": tm.max_dt, "max_temperature_change": tm.max_temperature_change,
                             "steady_tolerance": tm.steady_tolerance, "steady_window": tm.steady_window})
        op = self.output
        out["output"] = clean({"every": op.every, "fields": list(op.fields), "png": op.png,
                               "paraview": op.paraview, "checkpoint_every": op.checkpoint_every,
                               "markers_in_png": op.markers_in_png, "directory": op.directory})
        out["solver"] = {"backend": self.solver.backend}
        if not out["constants"]:
            del out["constants"]
        if not out["layout"]:
            del out["layout"]
        return out

    def to_toml(self) -> str:
        """:meth:`to_dict` written as TOML text (readable back with :func:`load_model`)."""
        return dumps_toml(self.to_dict())


# ---------------------------------------------------------------------------
# Building a ModelConfig from a raw dict
# ---------------------------------------------------------------------------

_RESERVED_NAMES = ("x", "y", "t", *BUILTIN_CONSTANTS, *FUNCTIONS)


def _build(raw: Mapping[str, Any], source: str | None) -> ModelConfig:
    c = _Checker()
    if not isinstance(raw, Mapping):
        raise ConfigError([f"a model must be a table, got {_describe(raw)}"], source)
    for key in raw:
        if key not in SECTIONS:
            c.unknown(key, "", SECTIONS, what="section")

    # [model]
    m = c.table(raw.get("model"), "model", MODEL_KEYS)
    default_name = Path(source).stem if source and source not in ("<text>", "<dict>") else "model"
    name = c.string(m, "name", "model", default_name)
    description = c.string(m, "description", "model", "")
    background = c.string(m, "background", "model", None)

    # [units]
    u = c.table(raw.get("units"), "units", UNITS_KEYS)
    system = c.string(u, "system", "units", "si", UNIT_SYSTEMS, what="unit system")
    si = system != "nondimensional"
    units_kw: dict[str, Any] = {"system": system}
    for key, table in (("time", TIME_UNITS), ("length", LENGTH_UNITS), ("velocity", VELOCITY_UNITS)):
        if key in u and not si:
            units_kw[key] = c.error(f"units.{key}", "display units apply to system = 'si' only")
        elif key in u:
            units_kw[key] = c.string(u, key, "units", None, tuple(table), what=f"{key} unit")
    units = UnitsConfig() if any(v is BAD for v in units_kw.values()) else UnitsConfig(**units_kw)

    # [domain]
    if "domain" not in raw:
        c.error("domain", "required section: [domain] with nx, ny and x1 (or width), y1 (or height)")
    d = c.table(raw.get("domain"), "domain", DOMAIN_KEYS)
    bounds = {}
    for lo, hi, size in (("x0", "x1", "width"), ("y0", "y1", "height")):
        a = c.number(d, lo, "domain", 0.0)
        if hi in d and size in d:
            c.error(f"domain.{size}", f"give either domain.{hi} or domain.{size}, not both")
            b = BAD
        elif size in d:
            w = c.number(d, size, "domain", gt=0.0)
            b = BAD if w is BAD or a is BAD else a + w
        elif hi in d:
            b = c.number(d, hi, "domain")
            if b is not BAD and a is not BAD and not b > a:
                b = c.error(f"domain.{hi}", f"must be greater than domain.{lo} = {a:g}, got {b:g}")
        else:
            b = BAD if "domain" not in raw else c.error(f"domain.{hi}", f"required: give {hi} or {size}")
        bounds[lo], bounds[hi] = a, b
    nx = c.integer(d, "nx", "domain", ge=3) if "domain" in raw else BAD
    ny = c.integer(d, "ny", "domain", ge=3) if "domain" in raw else BAD

    # [physics]
    ph = c.table(raw.get("physics"), "physics", PHYSICS_KEYS)
    gravity: Any = (0.0, -9.81) if si else (0.0, -1.0)
    if "gravity" in ph:
        g = ph["gravity"]
        if not (isinstance(g, list) and len(g) == 2 and all(_is_number(v) and math.isfinite(v) for v in g)):
            gravity = c.error("physics.gravity", f"must be an array [gx, gy] of two numbers (y up), got {_describe(g)}")
        else:
            gravity = (float(g[0]), float(g[1]))
    physics_kw = {"gravity": gravity}
    for key, default in (("energy", True), ("radiogenic_heating", False), ("shear_heating", False),
                         ("adiabatic_heating", False)):
        physics_kw[key] = c.boolean(ph, key, "physics", default)
    physics_kw["adiabatic_form"] = c.string(ph, "adiabatic_form", "physics", "pressure", ADIABATIC_FORMS,
                                            what="form")
    rayleigh = c.number(ph, "rayleigh", "physics", None, gt=0.0)
    if rayleigh is not None and rayleigh is not BAD:
        if si:
            rayleigh = c.error("physics.rayleigh", "a Rayleigh number defines nondimensional models only "
                                                   "(set units.system = 'nondimensional'); SI models give gravity")
        elif "gravity" in ph:
            rayleigh = c.error("physics.rayleigh", "give either physics.rayleigh or physics.gravity, not both "
                                                   "(the Rayleigh number sets gravity)")

    # [constants]
    constants: dict[str, float] = {}
    for key, v in c.table(raw.get("constants"), "constants").items():
        p = f"constants.{key}"
        if not key.isidentifier():
            c.error(p, "a constant's name must be an identifier (letters, digits, '_', not starting with a digit)")
        elif key in _RESERVED_NAMES:
            c.error(p, f"{key!r} is reserved (variables x, y, t; constants pi, e; function names)")
        elif not _is_number(v) or not math.isfinite(v):
            c.error(p, f"must be a finite number, got {_describe(v)}")
        else:
            constants[key] = float(v)

    # [materials.NAME]
    materials: list[MaterialConfig] = []
    mats_raw = c.table(raw.get("materials"), "materials")
    if not mats_raw:
        if "materials" not in raw or isinstance(raw.get("materials"), dict):
            c.error("materials", "at least one material is required ([materials.NAME] with density and viscosity)")
    defaults = {"conductivity": 3.0 if si else 1.0, "heat_capacity": 1000.0 if si else 1.0,
                "radiogenic_heat": 0.0}
    for mid, (mname, mt) in enumerate(mats_raw.items()):
        path = f"materials.{mname}"
        if not _NAME_RE.match(mname):
            c.error(path, "a material name may use letters, digits, '_' and '-' only")
        if not isinstance(mt, dict):
            c.error(path, f"must be a table (density, viscosity, ...), got {_describe(mt)}")
            continue
        c.table(mt, path, MATERIAL_KEYS)
        laws: dict[str, Any] = {}
        for prop in ("density", "viscosity", "conductivity", "heat_capacity", "radiogenic_heat", "expansivity"):
            ppath = f"{path}.{prop}"
            if prop not in mt:
                if prop in ("density", "viscosity"):
                    laws[prop] = c.error(ppath, f"required ({PROPERTIES[prop].unit}: a number or a law table)")
                    continue
                if prop == "expansivity":
                    dens = laws.get("density")
                    value = dens.alpha if isinstance(dens, ThermalExpansion) else 0.0
                else:
                    value = defaults[prop]
                laws[prop] = Constant(value)
                continue
            spec = mt[prop]
            if PROPERTIES[prop].laws == ("constant",) and not _is_number(spec):
                laws[prop] = c.error(ppath, f"must be a number ({PROPERTIES[prop].unit}), got {_describe(spec)}")
                continue
            try:
                laws[prop] = make_law(prop, spec)
            except MaterialError as exc:
                for key, msg in exc.problems:
                    c.error(f"{ppath}.{key}" if key else ppath, msg)
                laws[prop] = BAD
        temperature: Any = None
        if "temperature" in mt:
            temperature = c.number_or_expression(mt, "temperature", path, ("x", "y"), constants, unit="K")
            if _is_number(temperature) and si and temperature < 0:
                temperature = c.error(f"{path}.temperature", f"must be >= 0 K, got {temperature!r}")
        if all(v is not BAD for v in laws.values()) and temperature is not BAD:
            materials.append(MaterialConfig(mname, mid, temperature=temperature, **laws))
    material_names = tuple(mats_raw) if mats_raw else ()

    def check_material(value: Any, path: str) -> Any:
        if not isinstance(value, str):
            return c.error(path, f"must be a material name (a string), got {_describe(value)}")
        if value not in material_names:
            return c.error(path, f"unknown material {value!r}{_suggestion(value, material_names)} "
                                 f"(materials: {', '.join(material_names) or 'none defined'})")
        return value

    if background is not None and background is not BAD:
        background = check_material(background, "model.background")
    elif background is None:
        background = material_names[0] if material_names else ""

    # [[layout]]
    layout: list[Shape] = []
    lay_raw = raw.get("layout", [])
    if not isinstance(lay_raw, list):
        c.error("layout", f"must be an array of tables ([[layout]]), got {_describe(lay_raw)}")
        lay_raw = []
    for i, st in enumerate(lay_raw):
        path = f"layout[{i}]"
        if not isinstance(st, dict):
            c.error(path, f"must be a table, got {_describe(st)}")
            continue
        shape_name = c.string(st, "shape", path, choices=tuple(SHAPES), what="shape")
        if shape_name is BAD:
            continue
        shape = _build_shape(c, SHAPES[shape_name], st, path, constants, check_material)
        if shape is not BAD:
            layout.append(shape)

    # [initial_temperature]
    it = c.table(raw.get("initial_temperature"), "initial_temperature", INITIAL_TEMPERATURE_KEYS)
    initial_temperature = None
    if "initial_temperature" in raw and isinstance(raw["initial_temperature"], dict):
        if "expression" not in it:
            c.error("initial_temperature.expression", "required (an expression in x, y)")
        else:
            v = it["expression"]
            if _is_number(v):
                initial_temperature = Expression(repr(float(v)), ("x", "y"), constants)
            elif not isinstance(v, str):
                c.error("initial_temperature.expression", f"must be an expression string, got {_describe(v)}")
            else:
                initial_temperature = c.expression(v, "initial_temperature.expression", ("x", "y"), constants)

    # [boundary]
    b = c.table(raw.get("boundary"), "boundary", BOUNDARY_KEYS)
    velocity = _build_velocity_bcs(c, c.table(b.get("velocity"), "boundary.velocity", SIDES), constants)
    temperature_bcs = _build_temperature_bcs(c, c.table(b.get("temperature"), "boundary.temperature", SIDES),
                                             constants, si)

    # [interpolator]
    ip = c.table(raw.get("interpolator"), "interpolator")
    iname = c.string(ip, "name", "interpolator", "mic")
    if isinstance(iname, str) and not iname.strip():
        iname = c.error("interpolator.name", "must not be empty")
    averaging = c.string(ip, "viscosity_averaging", "interpolator", "arithmetic", VISCOSITY_AVERAGINGS,
                         what="averaging")
    params = {k: copy.deepcopy(v) for k, v in ip.items() if k not in INTERPOLATOR_RESERVED}

    # [markers]
    mk = c.table(raw.get("markers"), "markers", MARKERS_KEYS)
    markers_kw = _build_markers(c, mk)

    # [time]
    if "time" not in raw:
        c.error("time", "required section: [time] with steps and/or end_time")
    tt = c.table(raw.get("time"), "time", TIME_KEYS)
    steps = c.integer(tt, "steps", "time", None, ge=0)
    end_time = c.duration(tt, "end_time", "time", si)
    if "time" in raw and isinstance(raw["time"], dict) and "steps" not in tt and "end_time" not in tt:
        c.error("time", "give steps, end_time, or both (the run stops at whichever comes first)")
    courant = c.number(tt, "courant", "time", 0.5, gt=0.0, le=1.0)
    max_dt = c.duration(tt, "max_dt", "time", si)
    max_dT = c.number(tt, "max_temperature_change", "time", None, gt=0.0, unit="K per step")
    steady_tol = c.number(tt, "steady_tolerance", "time", None, gt=0.0)
    steady_window = c.integer(tt, "steady_window", "time", 10, ge=2)

    # [output]
    op = c.table(raw.get("output"), "output", OUTPUT_KEYS)
    out_kw: dict[str, Any] = {
        "every": c.integer(op, "every", "output", 10, ge=1),
        "png": c.boolean(op, "png", "output", True),
        "paraview": c.boolean(op, "paraview", "output", True),
        "checkpoint_every": c.integer(op, "checkpoint_every", "output", 0, ge=0),
        "markers_in_png": c.integer(op, "markers_in_png", "output", 0, ge=0),
        "directory": c.string(op, "directory", "output", None),
    }
    if "fields" in op:
        f = op["fields"]
        if not (isinstance(f, list) and all(isinstance(s, str) and s.strip() for s in f)):
            out_kw["fields"] = c.error("output.fields", f"must be an array of field names, got {_describe(f)}")
        elif len(set(f)) != len(f):
            dup = sorted({s for s in f if f.count(s) > 1})
            out_kw["fields"] = c.error("output.fields", f"duplicate field names: {', '.join(dup)}")
        else:
            out_kw["fields"] = tuple(f)

    # [solver]
    sv = c.table(raw.get("solver"), "solver", SOLVER_KEYS)
    from fdmm.linalg import PREFERENCE  # the backend names live with the backends

    backend = c.string(sv, "backend", "solver", "auto", ("auto", *PREFERENCE), what="solver backend")

    if rayleigh is not None and rayleigh is not BAD and not c.errors:
        mat = next(mt for mt in materials if mt.name == background)
        try:
            ref = _rayleigh_reference(mat, temperature_bcs, bounds["x0"], bounds["x1"], bounds["y0"], bounds["y1"])
        except ValueError as exc:
            rayleigh = c.error("physics.rayleigh", str(exc))
        else:
            physics_kw["gravity"] = (0.0, -float(rayleigh) / ref["scale"])
            physics_kw["rayleigh"] = float(rayleigh)

    if c.errors:
        raise ConfigError(c.errors, source)

    return ModelConfig(
        model=ModelInfo(name, description, background),
        domain=DomainConfig(bounds["x0"], bounds["x1"], bounds["y0"], bounds["y1"], nx, ny),
        units=units,
        physics=PhysicsConfig(**physics_kw),
        constants=MappingProxyType(constants),
        materials=tuple(materials),
        layout=tuple(layout),
        initial_temperature=initial_temperature,
        boundary=BoundaryConfig(MappingProxyType(velocity), MappingProxyType(temperature_bcs)),
        interpolator=InterpolatorConfig(iname, averaging, MappingProxyType(params)),
        markers=MarkersConfig(**markers_kw),
        time=TimeConfig(steps, end_time, courant, max_dt, max_dT, steady_tol, steady_window),
        output=OutputConfig(**{k: v for k, v in out_kw.items()}),
        solver=SolverConfig(backend),
        source=source,
    )


def _rayleigh_reference(material: MaterialConfig, temperature: Mapping[str, TemperatureSideConfig],
                        x0: float, x1: float, y0: float, y1: float) -> dict[str, float]:
    """Reference values of the Rayleigh number ``Ra = rho0 alpha |g| dT H^3 / (kappa0 eta0)``.

    ``rho0``, ``alpha``: the material's ``thermal_expansion`` density law; ``dT``: mean
    bottom minus mean top temperature (both sides ``fixed``); ``H = y1 - y0``;
    ``eta0`` and ``kappa0 = k / (rho0 Cp)``: the material's laws at the top temperature.
    Returns those values and ``scale = Ra / |g|``; raises ``ValueError`` saying what is missing.
    """
    dens = material.density
    if not isinstance(dens, ThermalExpansion) or not dens.alpha > 0:
        raise ValueError(f"a Rayleigh number needs thermal buoyancy: the background material "
                         f"{material.name!r} must have density = {{law = \"thermal_expansion\", rho0, alpha > 0}}")
    sides = {}
    for side, y in (("top", y1), ("bottom", y0)):
        bc = temperature[side]
        if bc.kind != "fixed":
            raise ValueError(f"a Rayleigh number needs fixed temperatures on top and bottom "
                             f"(boundary.temperature.{side} is {bc.kind!r})")
        sides[side] = float(np.mean(bc.values(np.linspace(x0, x1, 101), np.full(101, y))))
    dT = sides["bottom"] - sides["top"]
    if not dT > 0:
        raise ValueError(f"a Rayleigh number needs the bottom hotter than the top (got bottom "
                         f"{sides['bottom']:g}, top {sides['top']:g})")
    T = np.array([sides["top"]])
    try:
        eta0 = float(material.viscosity.evaluate(T)[0])
        k0 = float(material.conductivity.evaluate(T)[0])
        cp0 = float(material.heat_capacity.evaluate(T)[0])
    except (MaterialError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot evaluate the reference properties of {material.name!r} at the top "
                         f"temperature {sides['top']:g}: {exc}") from None
    if not (eta0 > 0 and k0 > 0 and cp0 > 0 and math.isfinite(eta0 * k0 * cp0)):
        raise ValueError(f"reference properties of {material.name!r} at the top temperature must be positive "
                         f"(eta0 = {eta0:g}, k = {k0:g}, Cp = {cp0:g})")
    H = y1 - y0
    kappa0 = k0 / (dens.rho0 * cp0)
    scale = dens.rho0 * dens.alpha * dT * H ** 3 / (kappa0 * eta0)
    return {"rho0": dens.rho0, "alpha": dens.alpha, "dT": dT, "H": H, "eta0": eta0, "kappa0": kappa0,
            "T_top": sides["top"], "scale": scale}


def rayleigh_number(config: "ModelConfig") -> float:
    """The model's Rayleigh number ``Ra = rho0 alpha |g| dT H^3 / (kappa0 eta0)``.

    Reference values are those of the background material (its ``thermal_expansion``
    density law for ``rho0`` and ``alpha``; viscosity ``eta0`` and diffusivity
    ``kappa0 = k / (rho0 Cp)`` at the top temperature), ``dT`` the bottom minus the top
    temperature and ``H`` the box height. For a nondimensional model given by
    ``physics.rayleigh`` this returns that number (gravity was derived from it);
    for other models (SI too) it is computed from their gravity.

    Parameters
    ----------
    config : ModelConfig

    Returns
    -------
    float

    Raises
    ------
    ValueError
        The model has no thermal buoyancy or no fixed top and bottom temperatures.
    """
    d = config.domain
    ref = _rayleigh_reference(config.material(config.model.background), config.boundary.temperature,
                              d.x0, d.x1, d.y0, d.y1)
    return float(ref["scale"] * math.hypot(*config.physics.gravity))


def _build_shape(c: _Checker, cls: type[Shape], st: dict, path: str, constants: Mapping[str, float],
                 check_material: Callable[[Any, str], Any]) -> Any:
    ok = True
    for key in st:
        if key not in cls.KEYS:
            c.unknown(key, f"{path} (shape {cls.shape!r})", cls.KEYS)
            ok = False
    material = check_material(st.get("material"), f"{path}.material") if "material" in st \
        else c.error(f"{path}.material", "required (the material inside the shape)")
    ok &= material is not BAD
    kw: dict[str, Any] = {}
    if cls is Rectangle:
        for key in ("x0", "x1", "y0", "y1"):
            kw[key] = c.number(st, key, path)
        for lo, hi in (("x0", "x1"), ("y0", "y1")):
            if kw[lo] is not BAD and kw[hi] is not BAD and not kw[hi] > kw[lo]:
                kw[hi] = c.error(f"{path}.{hi}", f"must be greater than {lo} = {kw[lo]:g}, got {kw[hi]:g}")
    elif cls is Circle:
        kw["x"] = c.number(st, "x", path)
        kw["y"] = c.number(st, "y", path)
        kw["radius"] = c.number(st, "radius", path, gt=0.0)
    elif cls is Layer:
        kw["y0"] = c.number(st, "y0", path, None)
        kw["y1"] = c.number(st, "y1", path, None)
        if kw["y0"] is None and kw["y1"] is None:
            kw["y0"] = c.error(path, "a layer needs y0, y1 or both")
        elif _is_number(kw["y0"]) and _is_number(kw["y1"]) and not kw["y1"] > kw["y0"]:
            kw["y1"] = c.error(f"{path}.y1", f"must be greater than y0 = {kw['y0']:g}, got {kw['y1']:g}")
    elif cls is Polygon:
        pts = st.get("points")
        if pts is None:
            kw["points"] = c.error(f"{path}.points", "required: [[x, y], ...] with at least 3 points")
        elif not (isinstance(pts, list) and len(pts) >= 3 and all(
                isinstance(p, list) and len(p) == 2 and all(_is_number(v) and math.isfinite(v) for v in p)
                for p in pts)):
            kw["points"] = c.error(f"{path}.points", f"must be an array of at least 3 [x, y] number pairs, "
                                                     f"got {_describe(pts)}")
        else:
            kw["points"] = tuple((float(a), float(b)) for a, b in pts)
    elif cls is ExpressionShape:
        w = st.get("where")
        if w is None:
            kw["where"] = c.error(f"{path}.where", "required: a predicate in x, y, e.g. \"x**2 + y**2 < 1\"")
        elif not isinstance(w, str):
            kw["where"] = c.error(f"{path}.where", f"must be an expression string, got {_describe(w)}")
        else:
            kw["where"] = c.expression(w, f"{path}.where", ("x", "y"), constants)
    if not ok or any(v is BAD for v in kw.values()):
        return BAD
    return cls(material, **kw)


def _build_velocity_bcs(c: _Checker, vt: dict, constants: Mapping[str, float]) -> dict[str, VelocitySideConfig]:
    out: dict[str, VelocitySideConfig] = {}
    for side in SIDES:
        path = f"boundary.velocity.{side}"
        if side not in vt:
            out[side] = VelocitySideConfig()
            continue
        v = vt[side]
        table = v if isinstance(v, dict) else {"kind": v}
        if isinstance(v, dict):
            c.table(v, path, VELOCITY_SIDE_KEYS)
            if "kind" not in v:
                c.error(f"{path}.kind", f"required (one of {', '.join(VELOCITY_KINDS)})")
                continue
        kpath = f"{path}.kind" if isinstance(v, dict) else path
        kind = table["kind"]
        if not isinstance(kind, str):
            c.error(kpath, f"must be a kind name (one of {', '.join(VELOCITY_KINDS)}) or a table "
                           f"{{kind = ..., vx = ..., vy = ...}}, got {_describe(kind)}")
            continue
        try:
            kind_n = SideBC(kind.strip().lower().replace("-", "_").replace(" ", "_")).kind
        except BoundaryConditionError:
            c.error(kpath, f"unknown velocity boundary condition {kind!r}{_suggestion(kind, VELOCITY_KINDS)} "
                           f"(allowed: {', '.join(VELOCITY_KINDS)})")
            continue
        comps: dict[str, Any] = {}
        for comp in ("vx", "vy"):
            if comp in table and kind_n != "velocity":
                c.error(f"{path}.{comp}", f"applies to kind = 'velocity' only (this side is {kind_n!r})")
                comps[comp] = BAD
            elif kind_n == "velocity":
                comps[comp] = c.number_or_expression(table, comp, path, ("x", "y", "t"), constants, 0.0, "m/s")
        if any(v is BAD for v in comps.values()):
            continue
        out[side] = VelocitySideConfig(kind_n, **comps)
    return out


def _build_temperature_bcs(c: _Checker, tt: dict, constants: Mapping[str, float],
                           si: bool) -> dict[str, TemperatureSideConfig]:
    out: dict[str, TemperatureSideConfig] = {}
    for side in SIDES:
        path = f"boundary.temperature.{side}"
        if side not in tt:
            out[side] = TemperatureSideConfig()
            continue
        v = tt[side]
        table = v if isinstance(v, dict) else {"kind": v}
        if isinstance(v, dict):
            c.table(v, path, TEMPERATURE_SIDE_KEYS)
            if "kind" not in v:
                c.error(f"{path}.kind", f"required (one of {', '.join(TEMPERATURE_KINDS)})")
                continue
        kpath = f"{path}.kind" if isinstance(v, dict) else path
        kind = table["kind"]
        if isinstance(kind, str):
            kind = kind.strip().lower().replace("-", "_").replace(" ", "_")
        if not isinstance(kind, str) or kind not in TEMPERATURE_KINDS:
            hint = _suggestion(kind, TEMPERATURE_KINDS) if isinstance(kind, str) else ""
            c.error(kpath, f"unknown temperature boundary condition {kind!r}{hint} "
                           f"(allowed: {', '.join(TEMPERATURE_KINDS)})")
            continue
        if kind == "insulating":
            if "value" in table:
                c.error(f"{path}.value", "an insulating side takes no value")
                continue
            out[side] = TemperatureSideConfig("insulating")
            continue
        unit = "K" if kind == "fixed" else "W/m^2 (outward positive)"
        value = c.number_or_expression(table, "value", path, ("x", "y", "t"), constants, unit=unit)
        if kind == "fixed" and si and _is_number(value) and value < 0:
            value = c.error(f"{path}.value", f"must be >= 0 K, got {value!r}")
        if value is BAD:
            continue
        out[side] = TemperatureSideConfig(kind, value)
    return out


def _build_markers(c: _Checker, mk: dict) -> dict[str, Any]:
    from fdmm.markers import LAYOUTS  # the seeding layouts live with the markers

    per_cell = c.integer(mk, "per_cell", "markers", 16, ge=1)
    layout = c.string(mk, "layout", "markers", "regular", tuple(LAYOUTS), what="marker layout")
    if isinstance(per_cell, int) and layout in ("regular", "jittered"):
        k = math.isqrt(per_cell)
        if k * k != per_cell:
            per_cell = c.error("markers.per_cell", f"layout {layout!r} needs a perfect square (k x k markers per "
                                                   f"cell), got {per_cell}; nearest: {k * k} or {(k + 1) ** 2}")
    seed = c.integer(mk, "seed", "markers", 0, ge=0)
    lo = c.integer(mk, "min_per_cell", "markers", None, ge=0)
    hi = c.integer(mk, "max_per_cell", "markers", None, ge=1)
    if isinstance(per_cell, int):
        if isinstance(lo, int) and lo > per_cell:
            lo = c.error("markers.min_per_cell", f"must be <= per_cell = {per_cell}, got {lo}")
        if isinstance(hi, int) and hi < per_cell:
            hi = c.error("markers.max_per_cell", f"must be >= per_cell = {per_cell}, got {hi}")
    outside = c.string(mk, "outside", "markers", "remove", OUTSIDE_POLICIES, what="policy")
    subgrid = c.number(mk, "subgrid_diffusion", "markers", 0.0, ge=0.0)
    return {"per_cell": per_cell, "layout": layout, "seed": seed, "min_per_cell": lo, "max_per_cell": hi,
            "outside": outside, "subgrid_diffusion": subgrid}


# ---------------------------------------------------------------------------
# Loading, overrides, built-in models
# ---------------------------------------------------------------------------

def builtin_models() -> dict[str, Path]:
    """The model files shipped with fdmm (``fdmm/models/*.toml``).

    Returns
    -------
    dict of str to pathlib.Path
        Model name (file stem) -> path, sorted by name.
    """
    root = resources.files("fdmm") / "models"
    out = {}
    if root.is_dir():
        for entry in root.iterdir():
            if entry.name.endswith(".toml") and entry.is_file():
                out[entry.name[: -len(".toml")]] = Path(str(entry))
    return dict(sorted(out.items()))


def _read_source(source: str | os.PathLike | Mapping[str, Any]) -> tuple[dict[str, Any], str]:
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source)), "<dict>"
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source and "=" not in source
                                           and "[" not in source):
        path = Path(source)
        if not path.exists():
            models = builtin_models()
            if isinstance(source, str) and source in models:
                path = models[source]
            else:
                raise ConfigError([f"no model file {str(source)!r}{_suggestion(str(source), models)}; built-in "
                                   f"models: {', '.join(models) or 'none'}"])
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError([f"cannot read model file: {exc}"], str(path)) from None
        label = str(path)
    elif isinstance(source, str):
        text, label = source, "<text>"
    else:
        raise ConfigError([f"expected a path, TOML text or a dict, got {type(source).__name__}"])
    try:
        return tomllib.loads(text), label
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError([f"TOML syntax error: {exc}"], label) from None


def load_model(source: str | os.PathLike | Mapping[str, Any],
               overrides: Sequence[str] | None = None) -> ModelConfig:
    """Read and validate a model.

    Parameters
    ----------
    source : path-like, str or mapping
        A model file path, a built-in model name (see :func:`builtin_models`),
        TOML text (any string with a newline, ``=`` or ``[``), or a dict as
        from :meth:`ModelConfig.to_dict`.
    overrides : sequence of str, optional
        ``"key.path=value"`` items applied before validation (:func:`apply_overrides`).

    Returns
    -------
    ModelConfig

    Raises
    ------
    ConfigError
        Listing every problem found.
    """
    raw, label = _read_source(source)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return _build(raw, label)


def _parse_value(text: str) -> Any:
    """A TOML value (number, boolean, string, array, inline table); unparseable text is a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _law_keys(current: Any) -> tuple[str, ...]:
    from fdmm.laws import LAWS

    law = current.get("law", "constant") if isinstance(current, dict) else "constant"
    cls = LAWS.get(law)
    return ("law", *cls.parameters()) if cls else ("law",)


def apply_overrides(config: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Apply ``--set key.path=value`` items to a raw model dict.

    Parameters
    ----------
    config : mapping
        A raw model dict (from the TOML file, or :meth:`ModelConfig.to_dict`); not modified.
    overrides : iterable of str
        ``"section.key=value"``; the value is read as a TOML value (``10``,
        ``2.5e3``, ``true``, ``"text"``, ``[0, -10]``, ``{law = "constant", value = 1e21}``);
        text that is not valid TOML is taken as a string (``interpolator.name=mic``,
        ``time.end_time=20 Myr``). Paths: ``time.steps``, ``materials.block.viscosity``,
        ``materials.block.viscosity.eta0``, ``constants.H`` (existing constants),
        ``layout.1.radius`` (by index), ``boundary.velocity.top``,
        ``boundary.temperature.top.value``, ``interpolator.<any parameter>``.

    Returns
    -------
    dict
        A new dict with the overrides applied (validate with :func:`load_model`).

    Raises
    ------
    ConfigError
        A malformed item or an unknown key path (with the nearest valid spelling).
    """
    data = copy.deepcopy(dict(config))
    errors = []
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            errors.append(f"override {item!r}: expected KEY=VALUE, e.g. time.steps=10")
            continue
        key, _, text = item.partition("=")
        key = key.strip()
        try:
            _set_path(data, [p.strip() for p in key.split(".")], _parse_value(text.strip()))
        except _OverrideError as exc:
            errors.append(f"override {item!r}: {exc}")
    if errors:
        raise ConfigError(errors)
    return data


class _OverrideError(Exception):
    pass


def _need(name: str, allowed: Sequence[str], where: str) -> None:
    if name not in allowed:
        where_txt = f" in {where}" if where else ""
        raise _OverrideError(f"unknown key {name!r}{where_txt}{_suggestion(name, allowed)} "
                             f"(allowed: {', '.join(allowed) or 'none'})")


def _sub(d: dict, key: str, path: str) -> dict:
    v = d.setdefault(key, {})
    if not isinstance(v, dict):
        raise _OverrideError(f"{path} is {_describe(v)}, not a table; set it as a whole, e.g. "
                             f"{path}={{...}}")
    return v


def _set_path(data: dict, parts: list[str], value: Any) -> None:
    if not parts or not parts[0]:
        raise _OverrideError("empty key")
    sec = parts[0]
    _need(sec, SECTIONS, "")
    rest = parts[1:]
    if not rest:
        if not isinstance(value, (dict, list)):
            raise _OverrideError(f"{sec} is a section; give a key inside it, e.g. {sec}.<key>=value")
        data[sec] = value
        return
    if "" in rest:
        raise _OverrideError("empty key component")

    def leaf(n: int, path: str) -> None:
        if len(rest) > n:
            raise _OverrideError(f"{path} takes a value, not sub-keys ({'.'.join(rest[n:])!r})")

    if sec in _FIXED_SECTIONS:
        _need(rest[0], _FIXED_SECTIONS[sec], sec)
        leaf(1, f"{sec}.{rest[0]}")
        _sub(data, sec, sec)[rest[0]] = value
    elif sec == "constants":
        consts = _sub(data, sec, sec)
        _need(rest[0], tuple(consts), "constants (add new constants in the file)")
        leaf(1, f"constants.{rest[0]}")
        consts[rest[0]] = value
    elif sec == "interpolator":
        leaf(1, f"interpolator.{rest[0]}")
        _sub(data, sec, sec)[rest[0]] = value
    elif sec == "materials":
        mats = _sub(data, sec, sec)
        _need(rest[0], tuple(mats), "materials (the materials of the file)")
        mat = _sub(mats, rest[0], f"materials.{rest[0]}")
        if len(rest) == 1:
            if not isinstance(value, dict):
                raise _OverrideError(f"materials.{rest[0]} is a material; give a property, e.g. "
                                     f"materials.{rest[0]}.density=3300")
            mats[rest[0]] = value
            return
        _need(rest[1], MATERIAL_KEYS, f"materials.{rest[0]}")
        if len(rest) == 2:
            mat[rest[1]] = value
            return
        leaf(3, f"materials.{rest[0]}.{rest[1]}.{rest[2]}")
        if rest[1] not in ("density", "viscosity", "conductivity"):
            raise _OverrideError(f"materials.{rest[0]}.{rest[1]} is a number; set it as a whole")
        current = mat.get(rest[1])
        if not isinstance(current, dict):
            raise _OverrideError(f"materials.{rest[0]}.{rest[1]} is {_describe(current) if current is not None else 'not set'}, "
                                 f"not a law table; set it as a whole, e.g. "
                                 f"materials.{rest[0]}.{rest[1]}={{law = \"...\", ...}}")
        _need(rest[2], _law_keys(current), f"materials.{rest[0]}.{rest[1]}")
        current[rest[2]] = value
    elif sec == "layout":
        shapes = data.get("layout")
        if not isinstance(shapes, list) or not shapes:
            raise _OverrideError("the model has no [[layout]] entries")
        try:
            i = int(rest[0])
        except ValueError:
            raise _OverrideError(f"layout entries are numbered 0..{len(shapes) - 1}; got {rest[0]!r}") from None
        if not 0 <= i < len(shapes):
            raise _OverrideError(f"layout index {i} out of range 0..{len(shapes) - 1}")
        if len(rest) == 1:
            if not isinstance(value, dict):
                raise _OverrideError(f"layout.{i} is a shape table; give a key, e.g. layout.{i}.material=...")
            shapes[i] = value
            return
        leaf(2, f"layout.{i}.{rest[1]}")
        entry = shapes[i]
        cls = SHAPES.get(entry.get("shape")) if isinstance(entry, dict) else None
        allowed = cls.KEYS if cls else ("shape", "material")
        _need(rest[1], allowed, f"layout.{i} (shape {entry.get('shape')!r})")
        entry[rest[1]] = value
    elif sec == "boundary":
        _need(rest[0], BOUNDARY_KEYS, "boundary")
        if len(rest) == 1:
            raise _OverrideError(f"boundary.{rest[0]} needs a side: boundary.{rest[0]}.<{'|'.join(SIDES)}>")
        _need(rest[1], SIDES, f"boundary.{rest[0]}")
        sides = _sub(_sub(data, "boundary", "boundary"), rest[0], f"boundary.{rest[0]}")
        if len(rest) == 2:
            sides[rest[1]] = value
            return
        leaf(3, f"boundary.{rest[0]}.{rest[1]}.{rest[2]}")
        keys = VELOCITY_SIDE_KEYS if rest[0] == "velocity" else TEMPERATURE_SIDE_KEYS
        _need(rest[2], keys, f"boundary.{rest[0]}.{rest[1]}")
        current = sides.get(rest[1])
        if isinstance(current, str):
            current = {"kind": current}
        elif not isinstance(current, dict):
            current = {}
        current[rest[2]] = value
        sides[rest[1]] = current


# ---------------------------------------------------------------------------
# Evaluating the layout and the initial temperature
# ---------------------------------------------------------------------------

def layout_phase(config: ModelConfig, x, y) -> np.ndarray:
    """Phase id of each point from the model's layout.

    Every point starts as the background material (``[model] background``, by
    default the first material); the ``[[layout]]`` shapes are then applied in
    order, later shapes overriding earlier ones.

    Parameters
    ----------
    config : ModelConfig
    x, y : array_like
        Point (marker) coordinates, broadcast together.

    Returns
    -------
    ndarray of int32
        Phase ids (see :attr:`ModelConfig.material_ids`), of the broadcast shape.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    shape = np.broadcast_shapes(x.shape, y.shape)
    ids = config.material_ids
    phase = np.full(shape, ids[config.model.background], dtype=np.int32)
    for s in config.layout:
        mask = np.broadcast_to(s.contains(x, y), shape)
        phase[mask] = ids[s.material]
    return phase


def initial_temperature(config: ModelConfig, x, y, phase=None) -> np.ndarray:
    """Initial temperature at points ``(x, y)``.

    ``[initial_temperature] expression`` if given; otherwise each material's
    ``temperature`` (number or expression) on the points of that phase, and
    :attr:`ModelConfig.default_temperature` where a material has none.

    Parameters
    ----------
    config : ModelConfig
    x, y : array_like
        Coordinates.
    phase : array_like of int, optional
        Phase ids of the points (default: :func:`layout_phase`).

    Returns
    -------
    ndarray
        Temperatures (K in SI), float, of the broadcast shape.

    Raises
    ------
    ConfigError
        The expression gives non-finite (or, in SI, negative) values somewhere.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    shape = np.broadcast_shapes(x.shape, y.shape)
    x, y = np.broadcast_to(x, shape), np.broadcast_to(y, shape)
    if config.initial_temperature is not None:
        T = config.initial_temperature(x=x, y=y)
        _check_temperature(config, T, "initial_temperature.expression")
        return T
    if phase is None:
        phase = layout_phase(config, x, y)
    phase = np.broadcast_to(np.asarray(phase), shape)
    T = np.full(shape, config.default_temperature, dtype=float)
    for m in config.materials:
        if m.temperature is None:
            continue
        mask = phase == m.id
        if not mask.any():
            continue
        if isinstance(m.temperature, Expression):
            vals = m.temperature(x=x[mask], y=y[mask])
            _check_temperature(config, vals, f"materials.{m.name}.temperature")
            T[mask] = vals
        else:
            T[mask] = m.temperature
    return T


def _check_temperature(config: ModelConfig, T: np.ndarray, path: str) -> None:
    bad = ~np.isfinite(T)
    if bad.any():
        raise ConfigError([f"{path}: the expression is not finite at {int(bad.sum())} of {T.size} points"],
                          config.source)
    if config.units.si and T.size and T.min() < 0:
        raise ConfigError([f"{path}: the expression gives negative absolute temperatures "
                           f"(min {T.min():.6g} K)"], config.source)


# ---------------------------------------------------------------------------
# A small TOML writer for to_dict() output
# ---------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write a dict of TOML types as TOML text (tables, arrays of tables, inline values).

    Parameters
    ----------
    data : mapping
        Nested dicts, lists, str, int, float, bool; ``None`` values are skipped.

    Returns
    -------
    str
    """
    lines: list[str] = []

    def emit(table: Mapping[str, Any], path: list[str]) -> None:
        scalars = [(k, v) for k, v in table.items()
                   if v is not None and not isinstance(v, Mapping)
                   and not (isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v))]
        for k, v in scalars:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in table.items():  # sub-tables and arrays of tables, in their order
            sub = [*path, k]
            if isinstance(v, Mapping):
                has_scalars = any(x is not None and not isinstance(x, Mapping) for x in v.values())
                if has_scalars or not v:
                    lines.append("")
                    lines.append("[" + ".".join(_toml_key(p) for p in sub) + "]")
                emit(v, sub)
                continue
            if not (isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v)):
                continue
            for item in v:
                lines.append("")
                lines.append("[[" + ".".join(_toml_key(p) for p in sub) + "]]")
                for ik, iv in item.items():
                    if iv is not None:
                        lines.append(f"{_toml_key(ik)} = {_toml_value(iv)}")

    emit(data, [])
    return "\n".join(lines).lstrip("\n") + "\n"
