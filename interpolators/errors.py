"""The errors the interpolators raise: invalid input, invalid parameters, empty support."""

from __future__ import annotations


class InterpolatorError(ValueError):
    """Base class of interpolation errors (invalid input, parameters, empty support)."""


class ParameterError(InterpolatorError):
    """An invalid interpolator parameter (unknown key, wrong type or value).

    Parameters
    ----------
    message : str
        What is wrong, naming the parameter.
    key : str, optional
        The parameter's name, where one parameter is at fault (``""`` otherwise);
        :func:`fdmm.interpolators.parameter_problems` reports it.

    Attributes
    ----------
    key : str
        As given.
    """

    def __init__(self, message: str, key: str = "") -> None:
        super().__init__(message)
        self.key = key


class EmptySupportError(InterpolatorError):
    """A grid point that no marker reaches (or a marker that no grid point reaches).

    Attributes
    ----------
    location : str
        Grid location.
    ix, iy : int or None
        Index of the first empty grid point (None for markers).
    marker : int or None
        Storage index of the first empty marker (None for grid points).
    x, y : float
        Coordinates of that point or marker.
    count : int
        Number of empty points (or markers).
    """

    def __init__(self, message: str, *, location: str, x: float, y: float, count: int,
                 ix: int | None = None, iy: int | None = None, marker: int | None = None) -> None:
        super().__init__(message)
        self.location = location
        self.ix = ix
        self.iy = iy
        self.marker = marker
        self.x = x
        self.y = y
        self.count = count
