"""Bounds on the values that model-file expressions take where they are evaluated.

A literal number is checked when the file is read (a fixed temperature ``-500`` is
refused); an expression can only be checked where it is evaluated. These checks give
evaluated expressions the same bounds, with the same key paths: boundary values at the
boundary face points of the grid (at the time they are used), layout predicates at the
marker points (a predicate that is NaN somewhere is an error, not "outside"). The initial
temperature is checked the same way in :mod:`fdmm.config.temperature`.
"""

from __future__ import annotations

import numpy as np

from fdmm.config.errors import ConfigError
from fdmm.expressions import Expression

#: Points along each side, ``(x, y)``, from coordinates ``xs`` along the bottom/top and ``ys`` along the left/right.
_SIDE_POINTS = {
    "left": lambda g, xs, ys: (np.full(ys.size, g.x0), ys),
    "right": lambda g, xs, ys: (np.full(ys.size, g.x1), ys),
    "bottom": lambda g, xs, ys: (xs, np.full(xs.size, g.y0)),
    "top": lambda g, xs, ys: (xs, np.full(xs.size, g.y1)),
}


def _first_bad(bad: np.ndarray, x: np.ndarray, y: np.ndarray) -> str:
    i = int(np.flatnonzero(bad)[0])
    return f"{int(bad.sum())} of {bad.size} points, first at (x, y) = ({float(x.flat[i]):.6g}, {float(y.flat[i]):.6g})"


def check_temperature_boundary(config, grid, t: float = 0.0) -> None:
    """Refuse evaluated temperature-boundary values that a literal number could not have.

    ``fixed`` values must be finite and, in SI models, >= 0 K; ``flux`` values finite; both
    at the face midpoints of their side (where the energy equation uses them) at time ``t``.

    Raises
    ------
    ConfigError
        Naming ``boundary.temperature.<side>.value`` and the first offending point.
    """
    errors = []
    for side, cond in config.boundary.temperature.items():
        if not isinstance(cond.value, Expression):
            continue
        x, y = _SIDE_POINTS[side](grid, grid.xc, grid.yc)
        v = cond.values(x, y, t)
        path = f"boundary.temperature.{side}.value"
        bad = ~np.isfinite(v)
        if bad.any():
            errors.append(f"{path}: {cond.value.text!r} is not finite at {_first_bad(bad, x, y)} (t = {t:g})")
        elif cond.kind == "fixed" and config.units.si and (v < 0).any():
            errors.append(f"{path}: {cond.value.text!r} gives temperatures below 0 K (min {v.min():.6g} K) at "
                          f"{_first_bad(v < 0, x, y)} (t = {t:g}); absolute temperatures must be >= 0 K")
    if errors:
        raise ConfigError(errors, config.source)


def check_velocity_boundary(config, grid, t: float = 0.0) -> None:
    """Refuse prescribed boundary velocities that are not finite where the Stokes solver uses them.

    Raises
    ------
    ConfigError
        Naming ``boundary.velocity.<side>.vx`` / ``.vy`` and the first offending point.
    """
    errors = []
    for side, cond in config.boundary.velocity.items():
        if cond.kind != "velocity":
            continue
        # the vx and vy points of a side lie at node and at centre coordinates along it
        x, y = _SIDE_POINTS[side](grid, np.concatenate([grid.xv, grid.xc]), np.concatenate([grid.yv, grid.yc]))
        for comp in ("vx", "vy"):
            value = getattr(cond, comp)
            if not isinstance(value, Expression):
                continue
            v = np.broadcast_to(value(x=x, y=y, t=t), x.shape)
            bad = ~np.isfinite(v)
            if bad.any():
                errors.append(f"boundary.velocity.{side}.{comp}: {value.text!r} is not finite at "
                              f"{_first_bad(bad, x, y)} (t = {t:g})")
    if errors:
        raise ConfigError(errors, config.source)


def check_layout_predicates(config, x, y) -> None:
    """Refuse a layout predicate that is not finite (NaN) at some marker point.

    Raises
    ------
    ConfigError
        Naming ``layout[i].where`` and the first offending point.
    """
    errors = []
    for i, shape in enumerate(config.layout):
        where = getattr(shape, "where", None)
        if not isinstance(where, Expression):
            continue
        xb, yb = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        with np.errstate(all="ignore"):
            v = np.asarray(where(x=xb, y=yb), dtype=float)
        bad = ~np.isfinite(np.broadcast_to(v, xb.shape))
        if bad.any():
            errors.append(f"layout[{i}].where: {where.text!r} is not finite at {_first_bad(bad, xb, yb)}: "
                          "a predicate must be a number (non-zero: inside) at every point")
    if errors:
        raise ConfigError(errors, config.source)
