"""The sections of a model file other than the layout and the boundary: the schema's tables.

Each class is one TOML table; its fields are the keys, with their types, defaults,
limits and descriptions (the reference docs are generated from them,
:mod:`fdmm.config.docs`). Choices come from their registries: marker layouts
(:data:`fdmm.markers.LAYOUTS`), solver backends (:data:`fdmm.linalg.PREFERENCE`),
interpolators (:func:`fdmm.interpolators.available`, parameters checked by
:func:`fdmm.interpolators.parameter_problems`), viscosity averagings
(:data:`fdmm.interpolators.base.AVERAGINGS`), property laws (:data:`fdmm.laws.LAWS`).
"""

import re
from pathlib import Path, PurePath
from types import MappingProxyType
from typing import Annotated, Any, ClassVar, Mapping

from pydantic import AfterValidator, BeforeValidator, Field, ValidationInfo, field_validator, model_validator

from fdmm.config.errors import problem, problems
from fdmm.config.rheology import PlasticityConfig
from fdmm.config.values import (Doc, Duration, Integer, MaterialName, Number, Section, choice, context, expression,
                                is_number, is_si, law, number_or_expression, number_pair, string_list)
from fdmm.config.units import LENGTH_UNITS, TIME_UNITS, UNIT_SYSTEMS, VELOCITY_UNITS
from fdmm.fields import WRITABLE
from fdmm.grid import Grid
from fdmm.laws import Constant, ThermalExpansion
from fdmm.spelling import closest

#: Forms of the adiabatic heating term ``alpha T Dp/Dt``: with the dynamic pressure, or hydrostatic ``-rho g.v``.
ADIABATIC_FORMS: tuple[str, ...] = ("pressure", "hydrostatic")
#: Default output fields (grid shorthand of ``fdmm``: rho, eta_s, T, vx, vy, p; phase on markers).
DEFAULT_OUTPUT_FIELDS: tuple[str, ...] = ("phase", "rho", "eta_s", "T", "vx", "vy", "p")

_NAME_RE = re.compile(r"^[A-Za-z0-9_-]+$")


def _averagings() -> tuple[str, ...]:
    from fdmm.interpolators.base import AVERAGINGS  # the one definition, with the schemes

    return tuple(AVERAGINGS)


def _backends() -> tuple[str, ...]:
    from fdmm.linalg import NAMES  # the backend names live with the backends

    return ("auto", *NAMES)


class ModelInfo(Section):
    """``[model]``: name, description and the background material (the phase before any layout shape)."""

    name: str = Field(None, validate_default=True, description="Model name (default: the file name).")
    description: str = Field("", description="One line on what the model is.")
    background: MaterialName = Field(None, validate_default=True,
                                     description="The material everywhere before the layout (default: the first).")

    @field_validator("name", mode="before")
    @classmethod
    def _default_name(cls, v: Any, info: ValidationInfo) -> Any:
        if v is not None:
            return v
        source = context(info).get("source")
        return Path(source).stem if source and source not in ("<text>", "<dict>") else "model"

    @field_validator("background", mode="before")
    @classmethod
    def _default_background(cls, v: Any, info: ValidationInfo) -> Any:
        if v is not None:
            return v
        names = context(info).get("materials") or ()
        return names[0] if names else ""


def _greater(lo: str):
    def check(v: Any, info: ValidationInfo) -> Any:
        a = info.data.get(lo, 0.0)
        if v is not None and a is not None and not v > a:
            raise problem(f"must be greater than domain.{lo} = {a:g}, got {v:g}")
        return v
    return check


class DomainConfig(Section):
    """``[domain]``: the box ``[x0, x1] x [y0, y1]`` (metres in SI; y up) and ``nx x ny`` basic nodes."""

    x0: Number = Field(0.0, description="Left edge.")
    x1: Number | None = Field(None, description="Right edge (or give width).")
    y0: Number = Field(0.0, description="Bottom edge.")
    y1: Number | None = Field(None, description="Top edge (or give height).")
    width_: float | None = Field(None, gt=0.0, validation_alias="width", description="x1 - x0 (instead of x1).")
    height_: float | None = Field(None, gt=0.0, validation_alias="height", description="y1 - y0 (instead of y1).")
    nx: Integer = Field(ge=3, description="Basic nodes in x.")
    ny: Integer = Field(ge=3, description="Basic nodes in y.")

    _x1 = field_validator("x1")(_greater("x0"))
    _y1 = field_validator("y1")(_greater("y0"))

    @model_validator(mode="after")
    def _sizes(self) -> "DomainConfig":
        found = []
        for lo, hi, size in (("x0", "x1", "width"), ("y0", "y1", "height")):
            b, w = getattr(self, hi), getattr(self, size + "_")
            if b is not None and w is not None:
                found.append((size, f"give either domain.{hi} or domain.{size}, not both"))
            elif b is None and w is None:
                found.append((hi, f"required: give {hi} or {size}"))
            elif w is not None:  # the size becomes the upper bound; only the bounds are kept
                self.__dict__[hi] = getattr(self, lo) + w
                self.__dict__[size + "_"] = None
        if found:
            raise problems(found)
        return self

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


UnitSystem = choice("unit system", UNIT_SYSTEMS)
TimeUnit = choice("time unit", tuple(TIME_UNITS))
LengthUnit = choice("length unit", tuple(LENGTH_UNITS))
VelocityUnit = choice("velocity unit", tuple(VELOCITY_UNITS))


def _si_only(v: Any, info: ValidationInfo) -> Any:
    if info.data.get("system") == "nondimensional":
        raise problem("display units apply to system = 'si' only")
    return v


class UnitsConfig(Section):
    """``[units]``: the unit system and, for SI, the units used for display (messages, plots, progress).

    Computation is always in the base units (SI: m, s, kg, K, Pa); the display
    units only scale what is shown; the output files are in SI with their units stated.
    """

    system: UnitSystem = Field("si", description="Unit system.")
    time: TimeUnit = Field("Myr", description="Display time unit (SI).")
    length: LengthUnit = Field("km", description="Display length unit (SI).")
    velocity: VelocityUnit = Field("cm/yr", description="Display velocity unit (SI).")

    _display = field_validator("time", "length", "velocity")(_si_only)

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

    def to_dict(self) -> dict[str, Any]:
        """The table; a nondimensional model writes its system only."""
        return super().to_dict() if self.si else {"system": self.system}


def _gravity(v: Any, info: ValidationInfo) -> Any:
    if v is None:
        return (0.0, -9.81) if is_si(info) else (0.0, -1.0)
    return number_pair("[gx, gy]")(v) if not isinstance(v, tuple) else v


AdiabaticForm = choice("form", ADIABATIC_FORMS)


class PhysicsConfig(Section):
    """``[physics]``: gravity (y up) and the switches of the energy equation's terms.

    ``rayleigh`` (nondimensional models only) is the Rayleigh number the model was
    given by; ``gravity`` is then derived from it (:func:`fdmm.config.rayleigh.rayleigh_number`,
    docs/thermal.md).
    """

    gravity: Annotated[tuple[float, float], BeforeValidator(_gravity)] = Field(
        None, validate_default=True, description="Gravity [gx, gy] (y up); default [0, -9.81] (SI), [0, -1].")
    energy: bool = Field(True, description="Solve the energy equation.")
    radiogenic_heating: bool = Field(False, description="Heating term: radiogenic heat of the materials.")
    shear_heating: bool = Field(False, description="Heating term: shear (viscous) heating.")
    adiabatic_heating: bool = Field(False, description="Heating term: adiabatic heating alpha T Dp/Dt.")
    adiabatic_form: AdiabaticForm = Field(
        "pressure", description="Adiabatic term with the dynamic pressure or hydrostatic (-rho g.v).")
    rayleigh: float | None = Field(None, gt=0.0, description="Rayleigh number (nondimensional models; sets "
                                                             "gravity).")
    boussinesq: bool = Field(False, description=(
        "Boussinesq energy equation: rho Cp = rho_ref Cp with each material's reference_density (constant in "
        "T); the density law enters the buoyancy only, and density 0 is allowed (docs/thermal.md)."))
    eta_min: float | None = Field(None, gt=0.0, allow_inf_nan=False, description=(
        "Viscosity cut-off (Pa s in SI): markers' viscosities below it are raised to it before they reach "
        "the grid; the diagnostics count them (eta_cut_min)."))
    eta_max: float | None = Field(None, gt=0.0, allow_inf_nan=False, description=(
        "Viscosity cut-off (Pa s in SI): markers' viscosities above it are lowered to it before they reach "
        "the grid; the diagnostics count them (eta_cut_max)."))

    @model_validator(mode="after")
    def _cutoffs(self) -> "PhysicsConfig":
        if self.eta_min is not None and self.eta_max is not None and not self.eta_min < self.eta_max:
            raise problem(f"must be greater than physics.eta_min = {self.eta_min:g}, got {self.eta_max:g}",
                          "eta_max")
        return self

    @model_validator(mode="after")
    def _rayleigh(self, info: ValidationInfo) -> "PhysicsConfig":
        if self.rayleigh is None:
            return self
        if is_si(info):
            raise problem("a Rayleigh number defines nondimensional models only (set units.system = "
                          "'nondimensional'); SI models give gravity", "rayleigh")
        if "gravity" in self.model_fields_set:
            raise problem("give either physics.rayleigh or physics.gravity, not both (the Rayleigh number "
                          "sets gravity)", "rayleigh")
        return self

    def to_dict(self) -> dict[str, Any]:
        """The table: ``rayleigh`` instead of ``gravity`` for a model given by its Rayleigh number."""
        out = super().to_dict()
        if self.rayleigh is None:
            return out
        del out["gravity"]
        return {"rayleigh": out.pop("rayleigh"), **out}


def _temperature(v: Any, info: ValidationInfo) -> Any:
    if is_number(v) and is_si(info) and v < 0:
        raise problem(f"must be >= 0 K, got {float(v)!r}")
    return v


MaterialTemperature = Annotated[number_or_expression(("x", "y"), "K"), AfterValidator(_temperature)]
Density, Viscosity, Expansivity = law("density"), law("viscosity"), law("expansivity")
Conductivity = law("conductivity", (3.0, 1.0))
HeatCapacity = law("heat_capacity", (1000.0, 1.0))
RadiogenicHeat = law("radiogenic_heat", (0.0, 0.0))


class MaterialConfig(Section):
    """``[materials.NAME]``: one phase.

    Attributes
    ----------
    name : str
    id : int
        Phase id (position in the file, from 0).
    density, viscosity, conductivity, heat_capacity, radiogenic_heat, expansivity : fdmm.laws.Law
    reference_density : float or None
    temperature : float or Expression or None
        Initial temperature of the material (``None``: the model default).
    shear_modulus : float or None
        Maxwell viscoelasticity (``None``: viscous).
    plasticity : PlasticityConfig or None
        Drucker-Prager yield (:mod:`fdmm.config.rheology`).
    """

    name: str = Field(validation_alias="#name", exclude=True)
    id: int = Field(validation_alias="#id", exclude=True)
    density: Density = Field(description="Density.")
    reference_density: float | None = Field(None, gt=0.0, description=(
        "rho_ref of rho Cp with physics.boussinesq = true (kg/m^3 in SI); default: the density law's rho0 or "
        "its constant value; needed where the density is 0."))
    viscosity: Viscosity = Field(description="Viscosity.")
    conductivity: Conductivity = Field(None, validate_default=True, description="Conductivity; default 3 (SI), 1.")
    heat_capacity: HeatCapacity = Field(None, validate_default=True, description="Heat capacity; default 1000 (SI), 1.")
    radiogenic_heat: RadiogenicHeat = Field(None, validate_default=True, description="Radiogenic heat production; default 0.")
    expansivity: Expansivity = Field(None, validate_default=True, description=(
        "Thermal expansivity (for adiabatic heating); default: the density law's alpha, else 0."))
    temperature: MaterialTemperature = Field(
        None, description="Initial temperature of the material (default 273.15 K in SI, 0).")
    shear_modulus: float | None = Field(None, gt=0.0, description=(
        "Shear modulus G (Pa in SI): the material is Maxwell viscoelastic (docs/rheology.md); default: "
        "purely viscous."))
    plasticity: Annotated[PlasticityConfig | None, Doc("table (keys below)")] = Field(None, description=(
        "Drucker-Prager plasticity (docs/rheology.md); default: none."))

    @field_validator("expansivity", mode="before")
    @classmethod
    def _expansivity(cls, v: Any, info: ValidationInfo) -> Any:
        if v is not None:
            return v
        dens = info.data.get("density")
        return Constant(dens.alpha if isinstance(dens, ThermalExpansion) else 0.0)


def _material_key(name: str) -> str:
    if not _NAME_RE.match(name):
        raise problem("a material name may use letters, digits, '_' and '-' only")
    return name


def _number_materials(v: Any) -> Any:
    if v is None:
        return {}
    if not isinstance(v, dict):
        return v
    return {k: ({**m, "#name": k, "#id": i} if isinstance(m, dict) else m) for i, (k, m) in enumerate(v.items())}


def _some_materials(v: Mapping[str, MaterialConfig]) -> Mapping[str, MaterialConfig]:
    if not v:
        raise problem("at least one material is required ([materials.NAME] with density and viscosity)")
    return MappingProxyType(dict(v))


#: ``[materials]``: the materials by name, in file order (phase ids from 0).
Materials = Annotated[dict[Annotated[str, AfterValidator(_material_key)], MaterialConfig],
                      BeforeValidator(_number_materials), AfterValidator(_some_materials)]


def _registry_problems(name: Any, params: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Registry problems of an interpolator name and its parameters, keys relative to the section."""
    from fdmm import interpolators  # the registry validates names and parameters without building a scheme

    found = interpolators.parameter_problems(name, params)
    if found and found[0][0] == "name":  # a misspelt name: check the parameters against the scheme meant
        meant = closest(name, interpolators.available())
        if meant is not None:
            found += [p for p in interpolators.parameter_problems(meant, params) if p[0] != "name"]
    return [(f"../{key}" if key else "..", msg) for key, msg in found]


Averaging = choice("averaging", _averagings)


class InterpolatorConfig(Section):
    """``[interpolator]``: the scheme name, the viscosity averaging and the scheme's raw parameters.

    ``params`` is passed unchanged to ``interpolators.create(name, params)``; it was
    checked against the registry when the file was read.
    """

    #: Any further key is a parameter of the scheme.
    OPEN: ClassVar[bool] = True

    name: str = Field("mic", description="A registered scheme (the built-in ones are in the table below; "
                                         "`fdmm interpolators` lists all).")
    viscosity_averaging: Averaging = Field(
        "arithmetic", description="Marker -> grid averaging of viscosity.")
    params: Mapping[str, Any] = Field(default_factory=dict, validation_alias="#params", strict=False)

    @model_validator(mode="before")
    @classmethod
    def _collect(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "#params" in data:
            return data
        fixed = ("name", "viscosity_averaging")
        return {**{k: v for k, v in data.items() if k in fixed},
                "#params": {k: v for k, v in data.items() if k not in fixed}}

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v.strip():
            raise problem("must not be empty")
        return v

    @field_validator("params")
    @classmethod
    def _params(cls, v: Mapping[str, Any], info: ValidationInfo) -> Mapping[str, Any]:
        name = info.data.get("name")
        found = _registry_problems(name, v) if isinstance(name, str) else []
        if found:
            raise problems(found)
        return MappingProxyType(dict(v))

    def to_dict(self) -> dict[str, Any]:
        """The table: name, averaging and the scheme's parameters."""
        import copy

        return {"name": self.name, "viscosity_averaging": self.viscosity_averaging,
                **copy.deepcopy(dict(self.params))}


class TimeConfig(Section):
    """``[time]``: when to stop and how large a step may be.

    Times are in seconds (SI) or model units. The run stops after ``steps``
    steps or at ``end_time``, whichever comes first (either may be ``None``,
    not both). Each step's ``dt`` is the smallest of: ``courant`` times the
    time to cross a cell at the largest velocity, ``max_dt``, and the step
    that keeps the largest temperature change below ``max_temperature_change``
    (``energy_theta``: 1 backward Euler, 0.5 Crank-Nicolson; docs/energy.md).
    With ``steady_tolerance`` set the run also stops at a steady state: when the
    means of the Nusselt numbers and vrms over the last ``steady_window`` steps and
    over the window before differ by less than it plus two standard errors of their
    noise, relative, for ``steady_window`` steps in a row (:mod:`fdmm.steady`).
    """

    steps: Integer | None = Field(None, ge=0, description="Number of steps.")
    end_time: Duration = Field(None, description="Model time to stop at.")
    courant: float = Field(0.5, gt=0.0, le=1.0, description="Courant number of the step.")
    max_dt: Duration = Field(None, description="Largest step.")
    max_temperature_change: float | None = Field(None, gt=0.0, description="Largest temperature change per step (K per step).")
    steady_tolerance: float | None = Field(None, gt=0.0, description="Stop at a steady state: window means "
                                                                     "within this relative change, beyond their noise.")
    steady_window: Integer = Field(10, ge=2, description="Steps averaged by the steady-state test.")
    energy_theta: float = Field(1.0, ge=0.5, le=1.0, description="Energy step's theta: 1 backward Euler, 0.5 Crank-Nicolson.")

    @model_validator(mode="after")
    def _stop(self) -> "TimeConfig":
        if self.steps is None and self.end_time is None:
            raise problem("give steps, end_time, or both (the run stops at whichever comes first)")
        return self


OutputField = choice("output field", tuple(WRITABLE))


class OutputConfig(Section):
    """``[output]``: what to write and how often (``every`` steps; ``checkpoint_every = 0``: never)."""

    every: Integer = Field(10, ge=1, description="Write output every this many steps.")
    fields: Annotated[tuple[OutputField, ...], BeforeValidator(string_list)] = Field(
        DEFAULT_OUTPUT_FIELDS, description="Grid fields written to the ParaView files (vx or vy: the velocity "
                                           "vector; T and k in thermal models only).")
    png: bool = Field(True, description="Write PNG images.")
    paraview: bool = Field(True, description="Write ParaView files.")
    checkpoint_every: Integer = Field(0, ge=0, description="Checkpoint every this many steps (0: never).")
    markers_in_png: Integer = Field(0, ge=0, description="Markers drawn in the images.")
    directory: str | None = Field(None, description="Output directory, relative to where the run is started "
                                                     "(the command line's --out wins).")

    @field_validator("directory")
    @classmethod
    def _relative(cls, v: str | None) -> str | None:
        if v is None:
            return v
        path = PurePath(v)
        if not v.strip():
            raise problem("must name a folder (or leave the key out: the default is 'out')")
        if path.is_absolute() or ".." in path.parts:
            raise problem(f"must be a path relative to where the run is started, without '..', got {v!r} "
                          "(give an absolute path on the command line: --out)")
        return v


Backend = choice("solver backend", _backends)


class SolverConfig(Section):
    """``[solver]``: the direct-solver backend (``"auto"`` or a name of :mod:`fdmm.linalg`) and the
    accuracy a Stokes solve must reach."""

    backend: Backend = Field("auto", description=(
        "Linear-solver backend: a direct one, or 'petsc-iterative' for grids too large to factorise "
        "(docs/scaling.md); 'auto' takes the fastest installed direct one (under mpiexec: 'petsc')."))
    tolerance: float = Field(1e-5, gt=0.0, lt=1.0, allow_inf_nan=False, description=(
        "Largest estimated relative error of a Stokes solve's velocities; a solve that misses it stops the "
        "run (docs/solvers.md, 'Viscosity contrast')."))
    petsc: dict[str, str | bool | int | float] = Field(default_factory=dict, description=(
        "PETSc options of the Stokes solver for the 'petsc' backends, names without the leading '-' and "
        "without the 'stokes_' prefix, e.g. {mat_mumps_icntl_14 = 50} or {fieldsplit_u_ksp_rtol = 1e-3}; "
        "PETSC_OPTIONS in the environment applies on top (docs/scaling.md)."),
        json_schema_extra={"any_key": True, "keys": "PETSc option names"})

    @model_validator(mode="after")
    def _petsc_needs_petsc(self) -> "SolverConfig":
        if self.petsc and not str(self.backend).startswith("petsc"):
            raise ValueError(f"solver.petsc options apply only to the 'petsc' and 'petsc-iterative' backends, "
                             f"but solver.backend = {self.backend!r}")
        for key in self.petsc:
            if not key.strip("-") or any(c.isspace() for c in key):
                raise ValueError(f"solver.petsc: {key!r} is not a PETSc option name")
        return self


#: What a time step does when its nonlinear iterations miss the tolerance.
NONLINEAR_FAILURE: tuple[str, ...] = ("stop", "continue")
OnFailure = choice("nonlinear on_failure", NONLINEAR_FAILURE)
#: The nonlinear methods of a time step (fdmm.newton.iterate dispatches on them).
NONLINEAR_METHODS: tuple[str, ...] = ("picard", "newton", "picard-newton")
Method = choice("nonlinear method", NONLINEAR_METHODS)


class NonlinearConfig(Section):
    """``[nonlinear]``: the iterations of a time step whose viscosity depends on the strain rate.

    Each iteration evaluates the viscosity at the markers from the current iterate's strain-rate
    invariant (and pressure), interpolates it to the grid and solves the Stokes equations (Picard) or
    takes a Newton step (``method``; docs/rheology.md, 'Newton iterations'), until the relative nonlinear residual
    ``||A(x) x - b(x)|| / ||b(x)||`` of the momentum and continuity equations is at most ``rtol`` or
    its absolute value at most ``atol`` (docs/rheology.md). Models without a strain-rate-dependent
    law take one solve and ignore these keys.
    """

    max_iterations: Integer = Field(20, ge=1, description=(
        "Most Stokes solves (Picard iterations, Newton steps) per time step."))
    rtol: float = Field(1e-6, gt=0.0, lt=1.0, allow_inf_nan=False, description=(
        "Relative nonlinear residual ||A(x) x - b(x)|| / ||b(x)|| (2-norm) at or below which the iterations stop."))
    atol: float | None = Field(None, gt=0.0, allow_inf_nan=False, description=(
        "Absolute nonlinear residual ||A(x) x - b(x)|| (2-norm; Pa/m in SI models) at or below which the "
        "iterations stop; default none (only rtol)."))
    on_failure: OnFailure = Field("stop", description=(
        "When max_iterations solves miss the tolerances: 'stop' the run with an error, or 'continue' with a "
        "warning (counted in diagnostics.csv, column nonlinear_unconverged)."))
    method: Method = Field("picard", description=(
        "'picard' (solve with the viscosity of the last iterate), 'newton' (Jacobian-free Newton-Krylov, "
        "preconditioned by the Picard matrix), or 'picard-newton' (Picard until the relative residual is at "
        "most switch_rtol, then Newton); docs/rheology.md, 'Newton iterations'."))
    switch_rtol: float = Field(1e-1, gt=0.0, lt=1.0, allow_inf_nan=False, description=(
        "method = 'picard-newton': the relative nonlinear residual at or below which Newton takes over."))
    line_search: bool = Field(True, description=(
        "Newton: backtrack along each step until ||F|| falls (Armijo); false takes every full step."))
    inner_rtol: float | None = Field(None, gt=0.0, lt=1.0, allow_inf_nan=False, description=(
        "Newton: relative residual of the inner GMRES solve of J dx = -F; default none: adaptive "
        "(Eisenstat-Walker, at most 0.1)."))
    max_inner_iterations: Integer = Field(40, ge=1, description=(
        "Newton: most GMRES iterations (Jacobian-vector products) per Newton step."))


TemperatureExpression = expression(("x", "y"), numbers=True)


class InitialTemperatureConfig(Section):
    """``[initial_temperature]``: one expression for the initial temperature, overriding the materials'."""

    expression: TemperatureExpression = Field(description="Initial temperature in x, y.")
