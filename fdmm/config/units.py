"""Units of model files: the unit systems, display units and time strings (``"20 Myr"``)."""

from __future__ import annotations

import math
import re

from fdmm.spelling import suggestion

#: Seconds in a Julian year (365.25 days).
YEAR: float = 365.25 * 86400.0
#: Time units accepted in unit strings (``"20 Myr"``) and as display units: seconds per unit.
TIME_UNITS: dict[str, float] = {"s": 1.0, "yr": YEAR, "kyr": 1e3 * YEAR, "Myr": 1e6 * YEAR}
#: Display length units: metres per unit.
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "km": 1e3}
#: Display velocity units: m/s per unit.
VELOCITY_UNITS: dict[str, float] = {"m/s": 1.0, "m/yr": 1.0 / YEAR, "cm/yr": 0.01 / YEAR, "mm/yr": 1e-3 / YEAR}
#: Unit systems.
UNIT_SYSTEMS: tuple[str, ...] = ("si", "nondimensional")

_TIME_HINTS = {"Ma": "Myr", "My": "Myr", "myr": "Myr", "ka": "kyr", "Ky": "kyr", "a": "yr", "y": "yr",
               "year": "yr", "years": "yr", "sec": "s", "seconds": "s", "Gyr": "Myr (1 Gyr = 1000 Myr)"}


def parse_time(text: str) -> float:
    """Seconds in a time string ``"<number> <unit>"``, unit one of :data:`TIME_UNITS`.

    Parameters
    ----------
    text : str

    Returns
    -------
    float

    Raises
    ------
    ValueError
        Unreadable number or unknown unit (with the nearest valid unit).

    Examples
    --------
    >>> parse_time("20 Myr") == 20e6 * YEAR
    True
    """
    parts = text.split()
    if len(parts) == 2:
        num, unit = parts
    else:
        m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*([A-Za-z]+)\s*", text)
        num, unit = (m.group(1), m.group(2)) if m else (text, "")
    try:
        value = float(num)
    except ValueError:
        raise ValueError(f"cannot read time {text!r}: expected '<number> <unit>' with unit one of "
                         f"{', '.join(TIME_UNITS)}") from None
    if not math.isfinite(value):
        raise ValueError(f"time {text!r} is not finite")
    if unit not in TIME_UNITS:
        hint = _TIME_HINTS.get(unit)
        hint = f"; did you mean {hint!r}?" if hint else suggestion(unit, TIME_UNITS)
        raise ValueError(f"unknown time unit {unit!r} in {text!r}{hint} "
                         f"(allowed: {', '.join(TIME_UNITS)})")
    return value * TIME_UNITS[unit]
