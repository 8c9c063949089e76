"""The parameters of an interpolation scheme: a frozen dataclass validated by pydantic.

Every scheme has a ``Parameters`` class, a frozen dataclass derived from
:class:`InterpolatorParameters` whose fields carry their defaults and, in
``metadata={"doc": ...}``, the text the docs and ``fdmm interpolators`` show. The
annotations are the validation: from the fields a pydantic model is generated once
per class (:func:`field_model`) that checks and converts the values (``float``,
``int``, ``bool`` and ``str`` strictly: no strings for numbers, no numbers for
booleans, numbers finite; ``Literal[...]`` choices; other annotations as pydantic
validates them). Ranges are checked by the :meth:`InterpolatorParameters.validate`
hook. Third-party schemes subclass :class:`InterpolatorParameters` as an ordinary
frozen dataclass; nothing else is needed.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from typing import Annotated, Any, Mapping

import numpy as np
import pydantic

from fdmm.interpolators.errors import ParameterError
from fdmm.spelling import suggestion

#: What a value of a scalar annotation must be, by pydantic error type.
_EXPECTED = {
    "float_type": "must be a number",
    "finite_number": "must be finite",
    "int_type": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
}

_STRICT_TYPES = (float, int, bool, str)


def _plain_scalar(value: Any) -> Any:
    """NumPy scalars as the Python scalars they hold (``np.int64(3)`` is an integer, ``np.bool_`` a bool)."""
    return value.item() if isinstance(value, np.generic) else value


def _is_strict_scalar(tp: Any) -> bool:
    """Whether ``tp`` is ``float``, ``int``, ``bool`` or ``str``, possibly ``| None``."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return len(args) == 1 and args[0] in _STRICT_TYPES
    return tp in _STRICT_TYPES


@functools.cache
def field_model(cls: type) -> type[pydantic.BaseModel]:
    """The pydantic model that validates the fields of the parameters dataclass ``cls``.

    Parameters
    ----------
    cls : type
        A dataclass (an :class:`InterpolatorParameters` subclass).

    Returns
    -------
    type
        A :class:`pydantic.BaseModel` with one required field per dataclass field, of the
        same annotation; scalar fields are strict, every number finite.
    """
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if _is_strict_scalar(tp):
            tp = Annotated[tp, pydantic.Strict()]
        fields[f.name] = (Annotated[tp, pydantic.BeforeValidator(_plain_scalar)], ...)
    config = pydantic.ConfigDict(allow_inf_nan=False, arbitrary_types_allowed=True)
    return pydantic.create_model(f"{cls.__name__}Fields", __config__=config, **fields)


def _choices(cls: type, name: str) -> list | None:
    """The allowed values of field ``name`` (from its JSON schema ``enum``), or None."""
    try:
        schema = field_model(cls).model_json_schema()["properties"][name]
    except pydantic.PydanticUserError:  # e.g. an annotation with no JSON schema
        return None
    if "enum" in schema:
        return list(schema["enum"])
    return [schema["const"]] if "const" in schema else None


def _message(cls: type, error: Mapping[str, Any]) -> str:
    name = str(error["loc"][0])
    value = error["input"]
    where = f"parameter {name!r}"
    if error["type"] == "literal_error":
        choices = _choices(cls, name) or []
        return f"{where} must be one of {', '.join(map(repr, choices))}; got {value!r}"
    if error["type"] in _EXPECTED:
        return f"{where} {_EXPECTED[error['type']]}, got {value!r}"
    return f"{where}: {error['msg']}, got {value!r}"


def check_fields(cls: type, values: Mapping[str, Any]) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """Validate and convert parameter values against the annotations of ``cls``.

    Parameters
    ----------
    cls : type
        The parameters dataclass.
    values : mapping
        Field name -> value, for every field of ``cls``.

    Returns
    -------
    values : dict
        The converted values (empty when there are problems).
    problems : list of (str, str)
        ``(field name, message)``, one per invalid field, every one of them.
    """
    try:
        model = field_model(cls).model_validate(dict(values))
    except pydantic.ValidationError as exc:
        problems: dict[str, str] = {}
        for error in exc.errors():
            problems.setdefault(str(error["loc"][0]), _message(cls, error))
        return {}, list(problems.items())
    return {f.name: getattr(model, f.name) for f in dataclasses.fields(cls)}, []


def _unknown_message(key: str, allowed: list[str], scheme: str) -> str:
    who = f" for interpolator {scheme!r}" if scheme else ""
    return f"unknown parameter {key!r}{who}{suggestion(key, allowed)} (allowed: {', '.join(allowed)})"


@dataclasses.dataclass(frozen=True)
class InterpolatorParameters:
    """Parameters common to every scheme; subclass (as a frozen dataclass) to add more.

    Give each field a default and, optionally, ``metadata={"doc": "..."}`` (shown by
    :func:`interpolators.describe`). Annotations drive validation (see the module
    docstring): ``float``, ``int``, ``bool``, ``str`` and ``Literal[...]`` choices are
    checked; override :meth:`validate` for ranges.

    Attributes
    ----------
    empty : {"error", "nearest"}
        What to do with a grid point no marker reaches: raise
        :class:`~fdmm.interpolators.errors.EmptySupportError` (default) or take the
        nearest marker's value.

    Raises
    ------
    ParameterError
        On construction, naming every field of the wrong type, or the range problem
        :meth:`validate` finds.
    """

    empty: typing.Literal["error", "nearest"] = dataclasses.field(
        default="error",
        metadata={"doc": "grid point with no marker in its support: 'error' raises, "
                         "'nearest' copies the nearest marker (counted in diagnostics['empty_filled'])"})

    def __post_init__(self) -> None:
        cls = type(self)
        values, problems = check_fields(cls, {f.name: getattr(self, f.name) for f in dataclasses.fields(cls)})
        if problems:
            raise ParameterError("; ".join(message for _, message in problems), key=problems[0][0])
        for name, value in values.items():
            object.__setattr__(self, name, value)
        self.validate()

    def validate(self) -> None:
        """Check ranges; raise :class:`ParameterError` naming the parameter. Override to extend."""

    @classmethod
    def problems(cls, section: Mapping[str, Any] | None, scheme: str = "") -> list[tuple[str, str]]:
        """Every problem with a model-file section, without raising.

        Parameters
        ----------
        section : mapping or None
            Parameter name -> value (e.g. a parsed TOML table).
        scheme : str, optional
            Scheme name for the messages.

        Returns
        -------
        list of (str, str)
            ``(key, message)``: every unknown key (with the nearest allowed spelling),
            every value of the wrong type, and, when the types are right, the range
            problem :meth:`validate` finds (``key`` is ``""`` where it names none).
        """
        section = dict(section or {})
        allowed = [f.name for f in dataclasses.fields(cls)]
        found = [(key, _unknown_message(key, allowed, scheme)) for key in section if key not in allowed]
        known = {**cls.defaults(), **{k: v for k, v in section.items() if k in allowed}}
        prefix = f"interpolator {scheme!r}: " if scheme else ""
        _, wrong = check_fields(cls, known)
        found += [(key, prefix + message) for key, message in wrong]
        if not wrong:
            try:
                cls(**known)
            except ParameterError as exc:
                found.append((exc.key, prefix + str(exc)))
        return found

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
            Naming every unknown key (with the allowed ones) and every bad value
            (:meth:`problems`).
        """
        section = dict(section or {})
        allowed = {f.name for f in dataclasses.fields(cls)}
        if allowed.issuperset(section):
            try:
                return cls(**section)
            except ParameterError:
                pass  # collected, with the scheme's name, below
        found = cls.problems(section, scheme)
        raise ParameterError("; ".join(message for _, message in found), key=found[0][0])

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
            choices = _choices(cls, f.name)
            out[f.name] = {
                "default": f.default,
                "type": "choice" if choices else getattr(tp, "__name__", str(tp)),
                "choices": choices,
                "doc": f.metadata.get("doc", ""),
            }
        return out
