"""Reading a model: from a file, a built-in name, TOML text or a dict, validated by the schema."""

from __future__ import annotations

import copy
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

from pydantic import ValidationError

from fdmm.config.errors import ConfigError, describe, format_errors
from fdmm.config.model import ModelConfig, constant_problem
from fdmm.spelling import suggestion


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


def _read_path(source: str | os.PathLike) -> tuple[str, str]:
    path = Path(source)
    if not path.exists():
        models = builtin_models()
        if isinstance(source, str) and source in models:
            path = models[source]
        else:
            raise ConfigError([f"no model file {str(source)!r}{suggestion(str(source), models)}; built-in "
                               f"models: {', '.join(models) or 'none'}"])
    if path.is_dir():
        raise ConfigError(["is a folder, not a model file (a TOML file, or a built-in model name)"], str(path))
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError([f"cannot read model file: {exc.strerror or exc}"], str(path)) from None
    return _decode(data, str(path)), str(path)


def _decode(data: bytes, label: str) -> str:
    """A model file's text: UTF-8 (TOML's encoding; a byte-order mark is dropped)."""
    if data.startswith(b"PK") and label.endswith(".npz"):
        raise ConfigError([f"is a checkpoint, not a model file: continue it with fdmm run --restart {label}"], label)
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ConfigError(["is UTF-16 text; TOML files are UTF-8: save it as UTF-8"], label)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at position {exc.start}); a model "
                           f"file is TOML text, not a binary file"], label) from None


def _names_a_file(text: str) -> bool:
    """Whether a string is a path or a built-in model name rather than TOML text.

    A one-line string is a path when such a file exists (its name may contain ``=`` or
    ``[``), and otherwise unless it looks like TOML (a key assignment or a table header).
    """
    if "\n" in text:
        return False
    if Path(text).is_file():
        return True
    return "=" not in text and "[" not in text


def read_source(source: str | os.PathLike | Mapping[str, Any]) -> tuple[dict[str, Any], str]:
    """The raw dict of a model source and its label (the path, ``"<text>"`` or ``"<dict>"``).

    Parameters
    ----------
    source : path-like, str or mapping
        As for :func:`load_model`.

    Returns
    -------
    (dict, str)
    """
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source)), "<dict>"
    if isinstance(source, os.PathLike) or (isinstance(source, str) and _names_a_file(source)):
        text, label = _read_path(source)
    elif isinstance(source, str):
        text, label = source, "<text>"
    else:
        raise ConfigError([f"expected a path, TOML text or a dict, got {type(source).__name__}"])
    try:
        return tomllib.loads(text), label
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError([f"TOML syntax error: {exc}"], label) from None
    except RecursionError:  # the reader recurses once per level of nesting
        raise ConfigError([f"arrays or tables are nested too deeply to read (a model nests at most "
                           f"{MAX_NESTING} levels)"], label) from None


#: Deepest nesting of tables and arrays a model may have (the schema's own deepest is 5 levels).
MAX_NESTING = 32


def _too_deep(raw: Any) -> str | None:
    """The key path of the first value nested deeper than :data:`MAX_NESTING`, else None."""
    stack = [(raw, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        if depth > MAX_NESTING:
            return path or "(top)"
        if isinstance(value, Mapping):
            stack.extend((v, f"{path}.{k}" if path else str(k), depth + 1) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(value))
    return None


def validation_context(raw: Mapping[str, Any], label: str | None) -> dict[str, Any]:
    """What the schema's validators read from the rest of the file: units, constants, material names."""
    units = raw.get("units")
    si = not (isinstance(units, dict) and units.get("system") == "nondimensional")
    consts = raw.get("constants")
    constants = {k: float(v) for k, v in consts.items() if constant_problem(k, v) is None} \
        if isinstance(consts, dict) else {}
    mats = raw.get("materials")
    return {"si": si, "constants": constants, "materials": tuple(mats) if isinstance(mats, dict) else (),
            "source": label}


def validate(raw: Any, label: str | None = None) -> ModelConfig:
    """A raw model dict validated into a :class:`ModelConfig`; every problem in one :class:`ConfigError`.

    Parameters
    ----------
    raw : mapping
        As read from TOML.
    label : str, optional
        The source, for messages and the default model name.

    Returns
    -------
    ModelConfig
    """
    if not isinstance(raw, Mapping):
        raise ConfigError([f"a model must be a table, got {describe(raw)}"], label)
    deep = _too_deep(raw)
    if deep is not None:
        raise ConfigError([f"{deep.split('[')[0]}: arrays or tables nested more than {MAX_NESTING} levels deep"],
                          label)
    try:
        cfg = ModelConfig.model_validate(dict(raw), context=validation_context(raw, label))
    except ValidationError as exc:
        raise ConfigError(format_errors(exc, ModelConfig), label) from None
    cfg._source = label
    return cfg


def load_model(source: str | os.PathLike | Mapping[str, Any],
               overrides: Sequence[str] | None = None) -> ModelConfig:
    """Read and validate a model.

    Parameters
    ----------
    source : path-like, str or mapping
        A model file path, a built-in model name (see :func:`builtin_models`),
        TOML text (a string with a newline, or one line with ``=`` or ``[`` that names
        no existing file), or a dict as
        from :meth:`ModelConfig.to_dict`.
    overrides : sequence of str, optional
        ``"key.path=value"`` items applied before validation (:func:`fdmm.config.apply_overrides`).

    Returns
    -------
    ModelConfig

    Raises
    ------
    ConfigError
        Listing every problem found.
    """
    from fdmm.config.overrides import apply_overrides

    raw, label = read_source(source)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return validate(raw, label)


__all__ = ["builtin_models", "load_model", "read_source", "validate", "validation_context"]
