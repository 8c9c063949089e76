"""Value types of model files, shared by the sections of the schema.

Each is an ``Annotated`` type: the pydantic validator that reads the value from a
file (numbers, integers, choices from a registry, expressions, durations, property
laws) and a small description object the reference docs read (:class:`Doc`,
:class:`Choice`). Validators that depend on the rest of the file read the
validation context that :func:`fdmm.config.load.load_model` passes: ``si``,
``constants``, ``materials`` (the material names) and ``source``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any, Callable, Mapping, Sequence

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, ValidationInfo

from fdmm.config.errors import describe, problem, problems
from fdmm.config.paths import input_names
from fdmm.config.units import parse_time
from fdmm.expressions import Expression, ExpressionError
from fdmm.laws import PROPERTIES, Constant, Law, MaterialError, make_law
from fdmm.spelling import suggestion


def context(info: ValidationInfo | None) -> Mapping[str, Any]:
    """The validation context (``{}`` when the schema is used without :func:`load_model`)."""
    return (info.context if info is not None else None) or {}


def is_si(info: ValidationInfo | None) -> bool:
    """Whether the model being validated uses SI units (the default)."""
    return bool(context(info).get("si", True))


def is_number(v: object) -> bool:
    """A TOML number (not a boolean)."""
    return not isinstance(v, bool) and isinstance(v, (int, float))


def toml_value(v: Any) -> Any:
    """A validated value as TOML types: sections as tables, laws as tables, expressions as text."""
    if isinstance(v, Section):
        return v.to_dict()
    if isinstance(v, Law):
        return v.to_dict()
    if isinstance(v, Expression):
        return v.text
    if isinstance(v, (tuple, list)):
        return [toml_value(x) for x in v]
    if isinstance(v, Mapping):
        return {k: toml_value(x) for k, x in v.items() if x is not None}
    return v


class Section(BaseModel):
    """Base of the model-file tables: frozen, strict types, unknown keys refused, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False,
                              arbitrary_types_allowed=True)

    def to_dict(self) -> dict[str, Any]:
        """The table as TOML types (``None`` values left out); read back to an equal section."""
        out = {}
        for key, name in input_names(type(self)).items():
            v = getattr(self, name)
            if v is not None:
                out[key] = toml_value(v)
        return out


@dataclass(frozen=True)
class Doc:
    """How the reference docs name a value type (``"number or expression in x, y, t"``)."""

    type: str


@dataclass(frozen=True)
class Choice:
    """A string from a fixed or registry-supplied list; validates and documents it.

    Parameters
    ----------
    what : str
        What the value is, for messages (``"solver backend"``).
    names : tuple of str or callable
        The allowed values, or a function returning them (read when validating).
    """

    what: str
    names: tuple[str, ...] | Callable[[], Sequence[str]]

    def allowed(self) -> tuple[str, ...]:
        """The allowed values now."""
        return tuple(self.names() if callable(self.names) else self.names)

    def __call__(self, value: str) -> str:
        allowed = self.allowed()
        if value not in allowed:
            raise problem(f"unknown {self.what} {value!r}{suggestion(value, allowed)} "
                          f"(allowed: {', '.join(allowed)})")
        return value


def choice(what: str, names: tuple[str, ...] | Callable[[], Sequence[str]]) -> Any:
    """A string type limited to ``names`` (see :class:`Choice`)."""
    c = Choice(what, names)
    return Annotated[str, AfterValidator(c), c]


def _integral(v: Any) -> Any:
    return int(v) if isinstance(v, float) and v.is_integer() else v


#: An integer (a float with an integral value is read as one).
Integer = Annotated[int, BeforeValidator(_integral), Doc("integer")]
#: A finite number.
Number = Annotated[float, Doc("number")]


def _number_or_expression(variables: tuple[str, ...], unit: str) -> Callable[[Any, ValidationInfo], Any]:
    def check(v: Any, info: ValidationInfo) -> Any:
        if isinstance(v, (Expression, float)) and not isinstance(v, bool):
            return v
        if isinstance(v, str):
            try:
                return Expression(v, variables, context(info).get("constants", {}))
            except ExpressionError as exc:
                raise problem(str(exc)) from None
        if is_number(v):
            if not math.isfinite(v):
                raise problem(f"must be finite, got {v!r}")
            return float(v)
        raise problem(f"must be a number{' in ' + unit if unit else ''}, or an expression string "
                      f"in {', '.join(variables)}, got {describe(v)}")
    return check


def number_or_expression(variables: tuple[str, ...], unit: str = "") -> Any:
    """A number or an expression string in ``variables`` (with the file's constants)."""
    return Annotated[Any, BeforeValidator(_number_or_expression(variables, unit)),
                     Doc(f"number{' (' + unit + ')' if unit else ''} or expression in {', '.join(variables)}")]


def _expression(variables: tuple[str, ...], numbers: bool) -> Callable[[Any, ValidationInfo], Any]:
    def check(v: Any, info: ValidationInfo) -> Any:
        if isinstance(v, Expression):
            return v
        if numbers and is_number(v):
            v = repr(float(v))
        if not isinstance(v, str):
            raise problem(f"must be an expression string, got {describe(v)}")
        try:
            return Expression(v, variables, context(info).get("constants", {}))
        except ExpressionError as exc:
            raise problem(str(exc)) from None
    return check


def expression(variables: tuple[str, ...], numbers: bool = False) -> Any:
    """An expression string in ``variables`` (a number too where ``numbers``)."""
    return Annotated[Any, BeforeValidator(_expression(variables, numbers)),
                     Doc(f"expression in {', '.join(variables)}")]


def _duration(v: Any, info: ValidationInfo) -> Any:
    if isinstance(v, str):
        if not is_si(info):
            raise problem(f"unit strings need units.system = 'si'; give a number, got {describe(v)}")
        try:
            v = parse_time(v)
        except ValueError as exc:
            raise problem(str(exc)) from None
    elif not is_number(v):
        hint = ' or a string like "20 Myr" (s, yr, kyr or Myr)' if is_si(info) else ""
        raise problem(f"must be a number{' of seconds' if is_si(info) else ''}{hint}, got {describe(v)}")
    v = float(v)
    if not math.isfinite(v):
        raise problem(f"must be finite, got {v!r}")
    if not v > 0:
        raise problem(f"must be > 0, got {v!r}")
    return v


#: A time: seconds (SI) or model units, or in SI a string ``"<number> <unit>"``.
Duration = Annotated[Any, BeforeValidator(_duration), Doc('time: number, or in SI a string like "20 Myr"')]


@dataclass(frozen=True)
class LawDoc:
    """Marks a property-law value (:mod:`fdmm.laws`) for the docs and the ``--set`` walker."""

    prop: str


def _law(prop: str, defaults: tuple[float, float] | None) -> Callable[[Any, ValidationInfo], Any]:
    spec = PROPERTIES[prop]

    def check(v: Any, info: ValidationInfo) -> Any:
        if v is None and defaults is not None:
            return Constant(defaults[0] if is_si(info) else defaults[1])
        if isinstance(v, Law):
            return v
        if spec.laws == ("constant",) and not is_number(v):
            raise problem(f"must be a number ({spec.unit}), got {describe(v)}")
        try:
            return make_law(prop, v)
        except MaterialError as exc:
            raise problems([(key or "", msg) for key, msg in exc.problems]) from None
    return check


def law(prop: str, defaults: tuple[float, float] | None = None) -> Any:
    """The law of material property ``prop``: a number or a law table (``defaults``: SI, nondimensional)."""
    spec = PROPERTIES[prop]
    kind = "number" if spec.laws == ("constant",) else f"number or law table ({', '.join(spec.laws)})"
    return Annotated[Any, BeforeValidator(_law(prop, defaults)), LawDoc(prop), Doc(f"{kind}, {spec.unit}")]


def string_list(v: Any) -> Any:
    """An array of non-empty, distinct strings, as a tuple."""
    if not (isinstance(v, (list, tuple)) and all(isinstance(s, str) and s.strip() for s in v)):
        raise problem(f"must be an array of field names, got {describe(v)}")
    if len(set(v)) != len(v):
        dup = sorted({s for s in v if list(v).count(s) > 1})
        raise problem(f"duplicate field names: {', '.join(dup)}")
    return tuple(v)


def number_pair(what: str) -> Callable[[Any], Any]:
    """A validator of ``[a, b]``: two finite numbers, as a tuple of floats."""
    def check(v: Any) -> Any:
        if isinstance(v, (list, tuple)) and len(v) == 2 and all(is_number(x) and math.isfinite(x) for x in v):
            return (float(v[0]), float(v[1]))
        raise problem(f"must be an array {what} of two numbers, got {describe(v)}")
    return check


def _material_name(v: str, info: ValidationInfo) -> str:
    names = context(info).get("materials")
    if names is not None and v not in names and (names or v):  # no materials at all is reported once
        raise problem(f"unknown material {v!r}{suggestion(v, names)} "
                      f"(materials: {', '.join(names) or 'none defined'})")
    return v


#: The name of a material of the file.
MaterialName = Annotated[str, AfterValidator(_material_name), Doc("material name")]
