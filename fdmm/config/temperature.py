"""The initial temperature of a model at marker coordinates."""

from __future__ import annotations

import numpy as np

from fdmm.config.errors import ConfigError
from fdmm.config.layout import layout_phase
from fdmm.expressions import Expression


def initial_temperature(config, x, y, phase=None) -> np.ndarray:
    """Initial temperature at points ``(x, y)``.

    ``[initial_temperature] expression`` if given; otherwise each material's
    ``temperature`` (number or expression) on the points of that phase, and
    :attr:`ModelConfig.default_temperature` where a material has none.

    Parameters
    ----------
    config : fdmm.config.ModelConfig
    x, y : array_like
        Coordinates.
    phase : array_like of int, optional
        Phase ids of the points (default: :func:`layout_phase`).

    Returns
    -------
    ndarray
        Temperatures (K in SI), float, of the broadcast shape.

    Raises
    ------
    ConfigError
        The expression gives non-finite (or, in SI, negative) values somewhere.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    shape = np.broadcast_shapes(x.shape, y.shape)
    x, y = np.broadcast_to(x, shape), np.broadcast_to(y, shape)
    if config.initial_temperature is not None:
        T = config.initial_temperature(x=x, y=y)
        _check_temperature(config, T, "initial_temperature.expression")
        return T
    if phase is None:
        phase = layout_phase(config, x, y)
    phase = np.broadcast_to(np.asarray(phase), shape)
    T = np.full(shape, config.default_temperature, dtype=float)
    for m in config.materials:
        if m.temperature is None:
            continue
        mask = phase == m.id
        if not mask.any():
            continue
        if isinstance(m.temperature, Expression):
            vals = m.temperature(x=x[mask], y=y[mask])
            _check_temperature(config, vals, f"materials.{m.name}.temperature")
            T[mask] = vals
        else:
            T[mask] = m.temperature
    return T


def _check_temperature(config, T: np.ndarray, path: str) -> None:
    bad = ~np.isfinite(T)
    if bad.any():
        raise ConfigError([f"{path}: the expression is not finite at {int(bad.sum())} of {T.size} points"],
                          config.source)
    if config.units.si and T.size and T.min() < 0:
        raise ConfigError([f"{path}: the expression gives negative absolute temperatures "
                           f"(min {T.min():.6g} K)"], config.source)


