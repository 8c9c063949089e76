"""The base of the property laws: :class:`Law`, :class:`MaterialError` and the parameter checks.

The laws themselves and their registry are :mod:`fdmm.laws` (which re-exports these names)
and :mod:`fdmm.creep`; this module holds what both need, so that neither imports the other
in a cycle.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

#: The molar gas constant, J/(mol K).
R_GAS: float = 8.314462618

#: Property names, in the order :meth:`MaterialTable.evaluate` returns them.
PROPERTY_NAMES: tuple[str, ...] = ("density", "viscosity", "conductivity", "heat_capacity", "radiogenic_heat",
                                   "expansivity")


class MaterialError(ValueError):
    """An invalid law definition, or inputs a law cannot evaluate.

    Attributes
    ----------
    problems : list of (str or None, str)
        ``(key, message)`` pairs: the offending key of a law table (``"law"``,
        ``"eta0"``, ...) or ``None``, and what is wrong.
    """

    def __init__(self, message: str, problems: list[tuple[str | None, str]] | None = None) -> None:
        super().__init__(message)
        self.problems = problems if problems is not None else [(None, message)]


_REQUIRED = object()


def _fmt(v: float) -> str:
    return f"{v:.6g}"


# ---------------------------------------------------------------------------
# Laws
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Law:
    """Base class of the property laws: a frozen parameter set plus :meth:`evaluate`.

    Subclasses set ``law`` (the name used in model files), ``properties`` (the
    properties they may describe) and ``uses_temperature``. A law that sets
    ``uses_strain_rate`` also takes the strain-rate invariant ``e_II`` (1/s) at the
    markers, as the keyword ``e_II`` of :meth:`evaluate` (the creep laws, :mod:`fdmm.creep`).
    """

    law: ClassVar[str] = ""
    properties: ClassVar[tuple[str, ...]] = ()
    uses_temperature: ClassVar[bool] = True
    uses_strain_rate: ClassVar[bool] = False

    @property
    def uses_pressure(self) -> bool:
        """Whether :meth:`evaluate` needs ``P``."""
        return False

    def check_inputs(self, T: np.ndarray | None, P: np.ndarray | None) -> str | None:
        """Why the law cannot be evaluated at these inputs, or ``None`` when it can."""
        if self.uses_temperature:
            if T is None:
                return "needs the temperature, none was given"
            bad = ~np.isfinite(T)
            if bad.any():
                return f"temperature is not finite at {int(bad.sum())} markers (e.g. {float(T[bad][0])!r})"
        if self.uses_pressure:
            if P is None:
                return "needs the pressure (activation volume V is non-zero), none was given"
            bad = ~np.isfinite(P)
            if bad.any():
                return f"pressure is not finite at {int(bad.sum())} markers"
        return None

    def evaluate(self, T: np.ndarray | None = None, P: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover
        """The property at temperatures ``T`` (K) and pressures ``P`` (Pa)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any] | float:
        """The law as a model-file value: a number for ``constant``, else a table with ``law``."""
        out: dict[str, Any] = {"law": self.law}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = v
        return out

    @classmethod
    def parameters(cls) -> dict[str, object]:
        """Parameter names and defaults (``REQUIRED`` marks a required one)."""
        out = {}
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING:
                out[f.name] = f.default
            else:
                out[f.name] = _REQUIRED
        return out


def _positive(name: str, value: float, problems: list, strict: bool = True) -> None:
    if value is None:
        return
    if not (math.isfinite(value) and (value > 0 if strict else value >= 0)):
        problems.append((name, f"must be {'> 0' if strict else '>= 0'} and finite, got {value!r}"))


def _finite(name: str, value: float, problems: list) -> None:
    if value is not None and not math.isfinite(value):
        problems.append((name, f"must be finite, got {value!r}"))


def _raise(law: str, problems: list) -> None:
    if problems:
        raise MaterialError(f"{law}: " + "; ".join(f"{k}: {m}" if k else m for k, m in problems), problems)


def _limits(log_v: np.ndarray, vmin: float | None, vmax: float | None) -> np.ndarray:
    if vmin is not None or vmax is not None:
        np.clip(log_v, -np.inf if vmin is None else math.log(vmin), np.inf if vmax is None else math.log(vmax),
                out=log_v)
    with np.errstate(over="ignore"):
        return np.exp(log_v)


def _check_limits(law, p: list) -> None:
    _positive("min", law.min, p)
    _positive("max", law.max, p)
    if law.min is not None and law.max is not None and not law.min <= law.max:
        p.append(("max", f"must be >= min, got min={law.min!r}, max={law.max!r}"))
