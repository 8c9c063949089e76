"""Errors of model files: :class:`ConfigError`, and pydantic's validation errors turned into its lines.

Each line reads ``key.path: what is wrong``, with the nearest valid spelling where
there is one (``difflib``, cutoff 0.6) and the allowed values. Validators of the
schema report problems below their own key (or several at once) with
:func:`problems`; :func:`format_errors` expands those.
"""

from __future__ import annotations

import json
from typing import Any, Sequence

from pydantic import BaseModel, ValidationError
from pydantic_core import PydanticCustomError

from fdmm.config.paths import Step, input_fields, join, walk
from fdmm.spelling import suggestion

#: The pydantic error type of :func:`problems`.
PROBLEMS = "fdmm_problems"


class ConfigError(ValueError):
    """An invalid model file; all problems found, one per line.

    Parameters
    ----------
    errors : sequence of str or str
        The problems, ``"key.path: what is wrong"``.
    source : str, optional
        The file (or ``"<text>"``, ``"<dict>"``) they were found in.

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


def describe(v: object) -> str:
    """A value as a message shows it: ``'"eleven" (a string)'``, ``'3 (an integer)'``."""
    kinds = {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
             dict: "a table"}
    kind = kinds.get(type(v), type(v).__name__)
    try:
        text = json.dumps(v) if isinstance(v, (str, bool, int, float, list, dict)) else repr(v)
    except (TypeError, ValueError):
        text = repr(v)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({kind})"


def problems(items: Sequence[tuple[str, str]]) -> PydanticCustomError:
    """A pydantic error carrying several problems, each ``(key, message)`` below the validated value.

    ``key`` is a dotted path relative to the value (``""``: the value itself);
    ``"../name"`` is a sibling key of the value.
    """
    items = [(str(k), str(m)) for k, m in items]
    return PydanticCustomError(PROBLEMS, "{summary}", {"summary": "; ".join(m for _, m in items), "items": items})


def problem(message: str, key: str = "") -> PydanticCustomError:
    """:func:`problems` with one problem."""
    return problems([(key, message)])


def _show(value: Any, limit: Any) -> str:
    if isinstance(limit, float) and isinstance(value, (int, float)) and not isinstance(value, bool):
        return repr(float(value))
    return repr(value)


_TYPES = {"int_type": "an integer", "int_parsing": "an integer", "int_from_float": "an integer",
          "float_type": "a number", "float_parsing": "a number", "bool_type": "true or false",
          "bool_parsing": "true or false", "string_type": "a string", "model_type": "a table",
          "dict_type": "a table", "model_attributes_type": "a table", "tuple_type": "an array",
          "list_type": "an array"}
_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"),
           "less_than_equal": ("le", "<=")}


def _message(err: dict, steps: list[Step], root_keys: tuple[str, ...]) -> tuple[str, str]:
    """``(extra path, message)`` of one pydantic error whose location walked to ``steps``."""
    kind, value, ctx = err["type"], err.get("input"), err.get("ctx") or {}
    where = steps[-2].path if len(steps) > 1 else ""
    if kind == "extra_forbidden":
        key = steps[-1].key
        allowed = steps[-2].keys if len(steps) > 1 else root_keys
        what = f"unknown key {key!r} in {where}{steps[-2].note}" if where else f"unknown section {key!r}"
        return "", f"{what}{suggestion(key, allowed)} (allowed: {', '.join(allowed)})"
    if kind == "missing":
        top = len(steps) == 1
        return "", f"required section: [{steps[-1].key}]" if top else "required"
    if kind in _TYPES:
        return "", f"must be {_TYPES[kind]}, got {describe(value)}"
    if kind in _BOUNDS:
        name, op = _BOUNDS[kind]
        return "", f"must be {op} {ctx[name]:g}, got {_show(value, ctx[name])}"
    if kind == "finite_number":
        return "", f"must be finite, got {value!r}"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        key = str(ctx.get("discriminator", "")).strip("'")
        if kind == "union_tag_not_found":
            return key, "required"
        tags = [t.strip(" '") for t in str(ctx.get("expected_tags", "")).split(",")]
        return key, f"unknown {key} {ctx['tag']!r}{suggestion(ctx['tag'], tags)} (allowed: {', '.join(tags)})"
    if kind == "literal_error":
        return "", f"must be one of {ctx.get('expected')}, got {describe(value)}"
    return "", err["msg"]


def _join(parts: tuple[str, ...], key: str) -> str:
    parts = list(parts)
    while key.startswith("../") or key == "..":
        parts = parts[:-1]
        key = key[3:]
    parts += [k for k in key.split(".") if k]
    return join(parts)


def format_errors(exc: ValidationError, root: type[BaseModel]) -> list[str]:
    """The lines of a :class:`ConfigError` for a pydantic ``ValidationError`` of ``root``.

    Parameters
    ----------
    exc : pydantic.ValidationError
    root : type of pydantic.BaseModel
        The model that was validated (walked to name the keys of each location).

    Returns
    -------
    list of str
        ``"key.path: message"``, in the order pydantic found them.
    """
    out: list[str] = []
    for err in exc.errors(include_url=False):
        steps = walk(root, err["loc"])
        parts = steps[-1].parts if steps else ()
        if err["type"] == PROBLEMS:
            out.extend(f"{_join(parts, k)}: {m}" if _join(parts, k) else m for k, m in err["ctx"]["items"])
            continue
        extra, msg = _message(err, steps, tuple(input_fields(root)))
        full = _join(parts, extra)
        out.append(f"{full}: {msg}" if full else msg)
    return out
