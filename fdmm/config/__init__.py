"""Model files: TOML validated into typed, frozen configuration objects.

A model file (format reference: ``docs/model-files.md``; examples: the built-in
models in ``fdmm/models/``) is read with :mod:`tomllib` and validated by one
schema: the pydantic models of :mod:`fdmm.config.sections`, :mod:`~fdmm.config.layout`,
:mod:`~fdmm.config.sides` and :mod:`~fdmm.config.model`. Every problem
is collected and reported together in one :class:`ConfigError`, each line naming
the key path (``materials.block.viscosity.law``), the bad value and what is
allowed; unknown keys and names come with the nearest valid spelling. Formulas in
the file are :class:`fdmm.expressions.Expression` objects (parsed, never executed
as Python).

Modules
-------
errors
    :class:`ConfigError`; pydantic's errors as ``key.path: message`` lines.
paths
    Key paths through the schema (for messages, ``--set`` and the docs).
values
    Value types: numbers, choices from registries, expressions, laws.
sections, layout, sides, model
    The schema: the file's tables, the layout shapes, the boundary sides, the root.
load
    :func:`load_model`, :func:`builtin_models`.
overrides
    :func:`apply_overrides` (the CLI's ``--set``).
temperature, rayleigh
    The initial temperature at marker coordinates; the Rayleigh number.
toml, docs
    Writing a model back as TOML; the generated reference in ``docs/model-files.md``.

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

from fdmm.config.errors import ConfigError
from fdmm.config.layout import (SHAPES, AllShape, Circle, ExpressionShape, Layer, Polygon, Rectangle, Shape,
                                layout_phase)
from fdmm.config.load import builtin_models, load_model
from fdmm.config.model import ModelConfig
from fdmm.config.overrides import apply_overrides
from fdmm.config.rayleigh import rayleigh_number
from fdmm.config.markers import OUTSIDE_POLICIES, MarkersConfig
from fdmm.config.sections import (ADIABATIC_FORMS, DEFAULT_OUTPUT_FIELDS, DomainConfig, InterpolatorConfig,
                                  MaterialConfig, ModelInfo, NonlinearConfig, OutputConfig, PhysicsConfig, SolverConfig,
                                  TimeConfig, UnitsConfig)
from fdmm.config.sides import BoundaryConfig, TemperatureSideConfig, VelocitySideConfig
from fdmm.config.temperature import initial_temperature
from fdmm.config.toml import dumps_toml
from fdmm.config.units import LENGTH_UNITS, TIME_UNITS, UNIT_SYSTEMS, VELOCITY_UNITS, YEAR, parse_time

__all__ = [
    "ConfigError", "load_model", "apply_overrides", "builtin_models", "layout_phase", "initial_temperature",
    "rayleigh_number", "parse_time", "dumps_toml", "ModelConfig", "ModelInfo", "DomainConfig", "UnitsConfig",
    "PhysicsConfig", "MaterialConfig", "BoundaryConfig", "VelocitySideConfig", "TemperatureSideConfig",
    "InterpolatorConfig", "MarkersConfig", "TimeConfig", "OutputConfig", "SolverConfig", "NonlinearConfig", "Shape", "SHAPES",
    "AllShape", "Rectangle", "Circle", "Polygon", "Layer", "ExpressionShape", "YEAR", "TIME_UNITS",
    "LENGTH_UNITS", "VELOCITY_UNITS", "UNIT_SYSTEMS", "OUTSIDE_POLICIES", "ADIABATIC_FORMS",
    "DEFAULT_OUTPUT_FIELDS",
]
