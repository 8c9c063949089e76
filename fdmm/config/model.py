"""The whole model file: :class:`ModelConfig`, the root of the schema.

Its fields are the file's sections (:mod:`fdmm.config.sections`,
:mod:`fdmm.config.layout`, :mod:`fdmm.config.sides`); checks that span sections
(gravity from a Rayleigh number) run once the sections are valid.
"""

import math
from types import MappingProxyType
from typing import Annotated, Any, Mapping, Sequence

from pydantic import BeforeValidator, Field, PrivateAttr, model_validator

from fdmm.boundary import TemperatureBCs, VelocityBCs
from fdmm.config.errors import describe, problem, problems
from fdmm.config.values import Section, is_number
from fdmm.config.layout import ShapeEntry
from fdmm.config.rayleigh import rayleigh_reference
from fdmm.config.free_surface import FreeSurfaceConfig, check_free_surface
from fdmm.config.rheology import ElasticityConfig, check_elasticity
from fdmm.config.markers import MarkersConfig
from fdmm.config.sections import (DomainConfig, InitialTemperatureConfig, InterpolatorConfig, MaterialConfig,
                                  Materials, ModelInfo, NonlinearConfig, OutputConfig, PhysicsConfig, SolverConfig,
                                  TimeConfig, UnitsConfig)
from fdmm.config.sides import BoundaryConfig
from fdmm.expressions import BUILTIN_CONSTANTS, FUNCTIONS, Expression
from fdmm.grid import Grid
from fdmm.spelling import suggestion

#: Names a constant may not take: the variables, the built-in constants and the functions of expressions.
RESERVED_NAMES: tuple[str, ...] = ("x", "y", "t", *BUILTIN_CONSTANTS, *FUNCTIONS)


#: Smallest and largest cell size (model length units): 1/h^2 and h^2 stay finite, normal doubles.
CELL_SIZE = (1e-100, 1e100)


def constant_problem(key: str, value: Any) -> str | None:
    """What is wrong with the constant ``key = value``, or ``None``."""
    if not key.isidentifier():
        return "a constant's name must be an identifier (letters, digits, '_', not starting with a digit)"
    if key in RESERVED_NAMES:
        return f"{key!r} is reserved (variables x, y, t; constants pi, e; function names)"
    if not is_number(value) or not math.isfinite(value):
        return f"must be a finite number, got {describe(value)}"
    return None


def _constants(v: Any) -> Any:
    if v is None:
        return {}
    if not isinstance(v, dict):
        return v
    found = [(k, m) for k, x in v.items() if (m := constant_problem(k, x)) is not None]
    if found:
        raise problems(found)
    return MappingProxyType({k: float(x) for k, x in v.items()})


def _layout(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(v)
    if v is None:
        return ()
    if not isinstance(v, tuple):
        raise problem(f"must be an array of tables ([[layout]]), got {describe(v)}")
    return v


def _table(v: Any) -> Any:
    return {} if v is None else v


def section(cls: type[Section]) -> Any:
    """An optional section: absent means every key at its default (validated, so defaults see the context)."""
    return Annotated[cls, BeforeValidator(_table)]


class ModelConfig(Section):
    """A validated model file. Build with :func:`fdmm.config.load_model`.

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
    boundary, interpolator, markers, time, output, solver, nonlinear, elasticity : section objects
    free_surface : FreeSurfaceConfig or None
    source : str or None
        Where the model was read from.
    """

    model: section(ModelInfo) = Field(None, validate_default=True, description="Name and background.")
    domain: DomainConfig = Field(description="The box and the grid (required).")
    units: section(UnitsConfig) = Field(None, validate_default=True, description="Unit system, display units.")
    physics: section(PhysicsConfig) = Field(None, validate_default=True, description="Gravity, energy terms.")
    constants: Annotated[Mapping[str, float], BeforeValidator(_constants)] = Field(
        default_factory=dict, strict=False, description="Named numbers for the expressions.",
        json_schema_extra={"keys": "add new constants in the file"})
    material_table: Materials = Field(None, validate_default=True, validation_alias="materials",
                                      description="The materials by name (phase ids in file order).",
                                      json_schema_extra={"keys": "the materials of the file"})
    layout: Annotated[tuple[ShapeEntry, ...], BeforeValidator(_layout)] = Field(
        (), description="Shapes applied in order after the background material.")
    initial_temperature_: InitialTemperatureConfig | None = Field(
        None, validation_alias="initial_temperature", description="One expression for the initial temperature.")
    boundary: section(BoundaryConfig) = Field(None, validate_default=True, description="Boundary conditions.")
    interpolator: section(InterpolatorConfig) = Field(None, validate_default=True,
                                                      description="Marker <-> grid interpolation.")
    markers: section(MarkersConfig) = Field(None, validate_default=True, description="Markers.")
    time: TimeConfig = Field(description="When to stop, step size (required).")
    output: section(OutputConfig) = Field(None, validate_default=True, description="Output.")
    solver: section(SolverConfig) = Field(None, validate_default=True, description="Linear solver.")
    nonlinear: section(NonlinearConfig) = Field(None, validate_default=True,
                                                description="Picard iterations of strain-rate-dependent models.")
    elasticity: section(ElasticityConfig) = Field(None, validate_default=True,
                                                  description="Elastic time step of Maxwell materials.")
    free_surface: FreeSurfaceConfig | None = Field(None, description=(
        "Sticky air, free-surface stabilisation, the tracked surface (docs/free-surface.md); default: none."))

    _source: str | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _cell_size(self) -> "ModelConfig":
        """A cell's width and height, their squares and inverse squares must be finite doubles."""
        d = self.domain
        found = [(f"domain.{hi}", f"the cell {what} ({hi} - {lo}) / ({n} - 1) = {h:.3g} is outside "
                  f"[{CELL_SIZE[0]:g}, {CELL_SIZE[1]:g}]: the discretisation divides by its square")
                 for what, lo, hi, n, h in (("width", "x0", "x1", "nx", (d.x1 - d.x0) / (d.nx - 1)),
                                             ("height", "y0", "y1", "ny", (d.y1 - d.y0) / (d.ny - 1)))
                 if not CELL_SIZE[0] <= h <= CELL_SIZE[1]]
        if found:
            raise problems(found)
        return self

    @model_validator(mode="after")
    def _elastic_time_step(self) -> "ModelConfig":
        check_elasticity(self)
        return self

    @model_validator(mode="after")
    def _free_surface(self) -> "ModelConfig":
        check_free_surface(self)
        return self

    @model_validator(mode="after")
    def _gravity_from_rayleigh(self) -> "ModelConfig":
        ra = self.physics.rayleigh
        if ra is None:
            return self
        d = self.domain
        try:
            ref = rayleigh_reference(self.material(self.model.background), self.boundary.temperature,
                                     d.x0, d.x1, d.y0, d.y1)
        except ValueError as exc:
            raise problem(str(exc), "physics.rayleigh") from None
        self.__dict__["physics"] = self.physics.model_copy(update={"gravity": (0.0, -float(ra) / ref["scale"])})
        return self

    def __eq__(self, other: object) -> bool:  # the source is not part of the model
        return type(other) is type(self) and self.__dict__ == other.__dict__

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------- helpers
    @property
    def source(self) -> str | None:
        """Where the model was read from."""
        return self._source

    @property
    def materials(self) -> tuple[MaterialConfig, ...]:
        """The materials in phase-id order."""
        return tuple(self.material_table.values())

    @property
    def initial_temperature(self) -> Expression | None:
        """``[initial_temperature] expression``, or ``None``."""
        return None if self.initial_temperature_ is None else self.initial_temperature_.expression

    def grid(self) -> Grid:
        """The :class:`fdmm.grid.Grid` of ``[domain]``."""
        return self.domain.grid()

    @property
    def material_ids(self) -> dict[str, int]:
        """Material name -> phase id."""
        return {m.name: m.id for m in self.materials}

    def material(self, name: str) -> MaterialConfig:
        """The material called ``name``."""
        if name in self.material_table:
            return self.material_table[name]
        raise KeyError(f"unknown material {name!r}{suggestion(name, self.material_ids)}; "
                       f"materials: {', '.join(self.material_ids)}")

    def velocity_bcs(self, t: float = 0.0) -> VelocityBCs:
        """The velocity boundary conditions at time ``t`` (see :meth:`BoundaryConfig.velocity_bcs`)."""
        return self.boundary.velocity_bcs(t)

    def temperature_bcs(self, t: float = 0.0) -> TemperatureBCs:
        """The :class:`fdmm.boundary.TemperatureBCs` at time ``t`` (see :meth:`BoundaryConfig.temperature_bcs`)."""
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
        out = super().to_dict()
        for key in ("constants", "layout"):
            if not out.get(key):
                out.pop(key, None)
        return out

    def to_toml(self) -> str:
        """:meth:`to_dict` written as TOML text (readable back with :func:`fdmm.config.load_model`)."""
        from fdmm.config.toml import dumps_toml

        return dumps_toml(self.to_dict())
