"""``--set key.path=value``: overrides of a raw model dict, along the key paths of the schema.

The paths are those of :class:`fdmm.config.ModelConfig` (its sections and their
fields, read through :mod:`fdmm.config.paths`): ``time.steps``,
``materials.block.viscosity``, ``materials.block.viscosity.eta0`` (a key of the law
table), ``constants.H`` (existing constants), ``layout.1.radius`` (by index),
``boundary.velocity.top``, ``boundary.temperature.top.value``,
``interpolator.<any parameter>``.
"""

from __future__ import annotations

import copy
import tomllib
import typing
from collections import abc
from typing import Any, Iterable, Mapping

from fdmm.config.errors import ConfigError, describe
from fdmm.config.values import LawDoc
from fdmm.config.paths import input_fields, is_model, is_table, union_models, unwrap
from fdmm.laws import LAWS, PROPERTIES
from fdmm.spelling import suggestion


class _OverrideError(Exception):
    pass


def _parse_value(text: str) -> Any:
    """A TOML value (number, boolean, string, array, inline table); unparseable text is a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:  # the reader recurses once per level of nesting
        raise _OverrideError("the value nests arrays or tables too deeply to read") from None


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
        ``time.end_time=20 Myr``). Paths are the keys of the schema (module docstring).

    Returns
    -------
    dict
        A new dict with the overrides applied (validate with :func:`fdmm.config.load_model`).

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
        try:
            set_path(data, [p.strip() for p in key.strip().split(".")], _parse_value(text.strip()))
        except _OverrideError as exc:
            shown = item if len(item) <= 80 else f"{item[:60]}...({len(item)} characters)"
            errors.append(f"override {shown!r}: {exc}")
    if errors:
        raise ConfigError(errors)
    return data


def _need(name: str, allowed: Iterable[str], where: str) -> None:
    allowed = list(allowed)
    if name not in allowed:
        where_txt = f" in {where}" if where else ""
        raise _OverrideError(f"unknown key {name!r}{where_txt}{suggestion(name, allowed)} "
                             f"(allowed: {', '.join(allowed) or 'none'})")


def _table(container: Any, key: Any, path: str, short_form: str | None = None) -> dict:
    """The table at ``container[key]``, made if absent (a bare kind string becomes ``{kind = ...}``)."""
    v = container[key] if isinstance(container, list) else container.setdefault(key, {})
    if isinstance(v, str) and short_form:
        v = container[key] = {short_form: v}
    if not isinstance(v, dict):
        raise _OverrideError(f"{path} is {describe(v)}, not a table; set it as a whole, e.g. {path}={{...}}")
    return v


def _law_path(table: dict, prop: str, rest: list[str], path: str, value: Any) -> None:
    if len(rest) > 1:
        raise _OverrideError(f"{path}.{rest[0]} takes a value, not sub-keys ({'.'.join(rest[1:])!r})")
    if PROPERTIES[prop].laws == ("constant",):
        raise _OverrideError(f"{path} is a number; set it as a whole")
    current = table.get(prop)
    if not isinstance(current, dict):
        got = describe(current) if current is not None else "not set"
        raise _OverrideError(f"{path} is {got}, not a law table; set it as a whole, e.g. "
                             f"{path}={{law = \"...\", ...}}")
    cls = LAWS.get(current.get("law", "constant"))
    _need(rest[0], ("law", *cls.parameters()) if cls else ("law",), path)
    current[rest[0]] = value


def _index(shapes: Any, key: str) -> int:
    if not isinstance(shapes, list) or not shapes:
        raise _OverrideError("the model has no [[layout]] entries")
    try:
        i = int(key)
    except ValueError:
        raise _OverrideError(f"layout entries are numbered 0..{len(shapes) - 1}; got {key!r}") from None
    if not 0 <= i < len(shapes):
        raise _OverrideError(f"layout index {i} out of range 0..{len(shapes) - 1}")
    return i


def _step(tp: Any, above: Any, container: Any, parts: list[str], i: int) -> tuple[Any, Any, Any, Any]:
    """``(key, type below, field, table model)`` for ``parts[i]`` below a value of type ``tp``.

    ``above`` is the field ``tp`` came from (its ``keys`` note names what a per-file table holds).
    """
    key, where = parts[i], ".".join(parts[:i])
    node = unwrap(tp)
    tags = union_models(node)
    if tags:  # a layout entry: the shape it names
        shape = container.get("shape") if isinstance(container, dict) else None
        node = tags.get(shape)
        _need(key, input_fields(node) if node else ("shape", "material"), f"{where} (shape {shape!r})")
    if is_model(node):
        fields = input_fields(node)
        if key not in fields and not getattr(node, "OPEN", False):
            _need(key, fields, where)
        f = fields.get(key)
        return key, (f.annotation if f is not None else None), f, node
    origin = typing.get_origin(node)
    if origin in (dict, abc.Mapping):
        extra = (above.json_schema_extra or {}) if above is not None else {}
        note = extra.get("keys", "")
        if not extra.get("any_key"):  # a table of free keys (solver.petsc) takes new ones
            _need(key, list(container), f"{where} ({note})" if note else where)
        return key, typing.get_args(node)[1], None, None
    if origin is tuple:
        return _index(container, key), typing.get_args(node)[0], None, None
    return key, None, None, None


def _assign(container: dict, key: Any, value: Any, below: Any, node: Any, path: str) -> None:
    if is_table(below) and not isinstance(value, (dict, list)) and not getattr(below, "SHORT_FORM", None):
        raise _OverrideError(f"{path} is a table; give a key inside it, e.g. {path}.<key>=value")
    if getattr(node, "OPEN", False) and key == "name" and container.get("name") != value:
        # the further keys of an open table are parameters of what it names: a new name starts afresh
        for k in [k for k in container if k not in input_fields(node)]:
            del container[k]
    container[key] = value


def set_path(data: dict, parts: list[str], value: Any) -> None:
    """Set ``data[parts[0]][parts[1]]... = value`` after checking each key against the schema.

    Parameters
    ----------
    data : dict
        A raw model dict, changed in place.
    parts : list of str
        The key path, split at the dots.
    value : object
        The new value.
    """
    from fdmm.config.model import ModelConfig

    if not parts or not parts[0]:
        raise _OverrideError("empty key")
    if "" in parts:
        raise _OverrideError("empty key component")
    tp: Any = ModelConfig
    container: Any = data
    field = None
    for i in range(len(parts)):
        path = ".".join(parts[: i + 1])
        key, tp, field, node = _step(tp, field, container, parts, i)
        if field is not None and any(isinstance(m, LawDoc) for m in field.metadata) and i + 1 < len(parts):
            return _law_path(container, key, parts[i + 1:], path, value)
        below = unwrap(tp)
        if i + 1 == len(parts):
            return _assign(container, key, value, below, node, path)
        if not is_table(below):
            raise _OverrideError(f"{path} takes a value, not sub-keys ({'.'.join(parts[i + 1:])!r})")
        if typing.get_origin(below) is tuple:
            container = container.get(key) if isinstance(container, dict) else None
        else:
            container = _table(container, key, path, getattr(below, "SHORT_FORM", None))
