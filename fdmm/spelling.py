"""The nearest valid spelling of a misspelt name, for the "did you mean" of every error message."""

from __future__ import annotations

import difflib
from typing import Iterable


def closest(word: str, allowed: Iterable[str]) -> str | None:
    """The nearest of ``allowed`` to ``word`` (difflib, cutoff 0.6), or ``None``."""
    close = difflib.get_close_matches(str(word), list(allowed), n=1, cutoff=0.6)
    return close[0] if close else None


def suggestion(word: str, allowed: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the nearest of ``allowed`` (:func:`closest`), or ``""``."""
    close = closest(word, allowed)
    return f"; did you mean {close!r}?" if close else ""
