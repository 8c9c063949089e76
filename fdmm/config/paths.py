"""Key paths through the model-file schema: what keys a table takes and what lies below a key.

Error messages (:mod:`fdmm.config.errors`), the ``--set`` walker
(:mod:`fdmm.config.overrides`) and the reference docs (:mod:`fdmm.config.docs`) read
the schema through these few functions, so that it is written once, in
:mod:`fdmm.config.schema`.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Union

from pydantic import BaseModel
from pydantic.fields import FieldInfo


def input_names(model: type[BaseModel]) -> dict[str, str]:
    """The keys a model-file table of ``model`` takes -> the attribute names, in schema order.

    Fields whose validation alias starts with ``#`` are filled in by the schema itself
    (a material's name, an interpolator's collected parameters) and are left out.
    """
    out = {}
    for name, f in model.model_fields.items():
        key = f.validation_alias if isinstance(f.validation_alias, str) else (f.alias or name)
        if not key.startswith("#"):
            out[key] = name
    return out


def input_fields(model: type[BaseModel]) -> dict[str, FieldInfo]:
    """The keys a model-file table of ``model`` takes -> their fields, in schema order."""
    return {key: model.model_fields[name] for key, name in input_names(model).items()}


def unwrap(tp: Any) -> Any:
    """``tp`` without ``Annotated`` metadata and without ``None`` in an optional."""
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp
            tp = args[0]
        else:
            return tp


def is_model(tp: Any) -> bool:
    """Whether ``tp`` is a pydantic model class."""
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def union_models(tp: Any) -> dict[str, type[BaseModel]]:
    """The models of a tagged union (the layout shapes) by tag; ``{}`` for other types."""
    if typing.get_origin(tp) not in (Union, types.UnionType):
        return {}
    out = {}
    for arg in typing.get_args(tp):
        arg = unwrap(arg)
        if is_model(arg) and getattr(arg, "TAG", None):
            out[arg.TAG] = arg
    return out


@dataclass(frozen=True)
class Step:
    """One key of a path: the key, the path so far, and what lies there.

    Attributes
    ----------
    key : str or int
    parts : tuple of str
        Display segments so far (``("layout", "[0]", "radius")``).
    tp : object
        The type at this key (a model, a container type or a value type).
    keys : tuple of str
        The keys the table here takes, if it is a model.
    note : str
        Said after the path in messages (``" (shape 'circle')"``).
    """

    key: Any
    parts: tuple[str, ...]
    tp: Any
    keys: tuple[str, ...] = ()
    note: str = ""

    @property
    def path(self) -> str:
        """The dotted display path (``layout[0].radius``)."""
        return join(self.parts)


def join(parts: tuple[str, ...] | list[str]) -> str:
    """Display segments as a dotted path; index segments ``[i]`` attach to the key before them."""
    return "".join(p if p.startswith("[") else f".{p}" for p in parts).lstrip(".")


def child(tp: Any, key: Any) -> tuple[Any, Any, str]:
    """``(type below key, key as shown in the path or None, note)`` one step below a value of type ``tp``."""
    tp = unwrap(tp)
    if is_model(tp):
        if isinstance(key, str) and key in tp.model_fields:  # errors of defaults name the attribute
            key = next((k for k, name in input_names(tp).items() if name == key), key)
        f = input_fields(tp).get(key) if isinstance(key, str) else None
        return (f.annotation if f is not None else None), key, ""
    tags = union_models(tp)
    if tags:
        return (tags[key], None, f" ({tags[key].TAG_KEY} {key!r})") if key in tags else (None, key, "")
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (dict, Mapping) and args:
        return args[1], key, ""
    if origin is tuple and args:
        return args[0], key, ""
    return None, key, ""


def is_table(tp: Any) -> bool:
    """Whether a value of type ``tp`` is a table or an array of tables (it has keys below it)."""
    tp = unwrap(tp)
    if typing.get_origin(tp) is tuple:  # an array of tables (the layout), not an array of values
        inner = unwrap(typing.get_args(tp)[0])
        return is_model(inner) or bool(union_models(inner))
    return is_model(tp) or bool(union_models(tp)) or typing.get_origin(tp) in (dict, Mapping)


def walk(root: type[BaseModel], loc: tuple) -> list[Step]:
    """The steps of a pydantic error location ``loc`` below ``root``.

    Parameters
    ----------
    root : type of pydantic.BaseModel
    loc : tuple of str or int
        As in ``ValidationError.errors()``; ``"[key]"`` items (errors in a dict key) are skipped.

    Returns
    -------
    list of Step
    """
    steps: list[Step] = []
    tp: Any = root
    parts: list[str] = []
    for key in loc:
        if key == "[key]":
            continue
        tp, shown, note = child(tp, key)
        inner = unwrap(tp)
        keys = tuple(input_fields(inner)) if is_model(inner) else ()
        if shown is None:  # a union tag: the entry above is that model
            if steps:
                steps[-1] = Step(steps[-1].key, steps[-1].parts, tp, keys, note)
            continue
        parts.append(f"[{shown}]" if isinstance(shown, int) else str(shown))
        steps.append(Step(shown, tuple(parts), tp, keys))
    return steps
