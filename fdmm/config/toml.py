"""Writing model dicts as TOML text (with ``tomli_w``)."""

from __future__ import annotations

from typing import Any, Mapping

import tomli_w


def _drop_none(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {k: _drop_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, (list, tuple)):
        return [_drop_none(x) for x in v]
    return v


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write a dict of TOML types as TOML text.

    Parameters
    ----------
    data : mapping
        Nested dicts, lists, str, int, float, bool; ``None`` values are skipped.

    Returns
    -------
    str
    """
    return tomli_w.dumps(_drop_none(data))
