"""The two-dimensional fully staggered grid (Gerya 2010, ch. 7).

Naming, used throughout fdmm:

* ``nx, ny`` count **basic nodes** in x and y; ``dx, dy`` are the (uniform) spacings.
* ``xv, yv``: basic-node coordinates (length ``nx`` and ``ny``).
* ``xc, yc``: cell-centre coordinates (length ``nx - 1`` and ``ny - 1``).
* Arrays are indexed ``[iy, ix]`` (row = y, column = x), y pointing up.

Locations, with the array shape a field there has:

========== ======================= ================ ==========================
location   coordinates             shape            holds
========== ======================= ================ ==========================
``nodes``  ``(xv[ix], yv[iy])``    ``(ny, nx)``     shear viscosity ``eta_s``
``centres````(xc[ix], yc[iy])``    ``(ny-1, nx-1)`` pressure, ``eta_n``
``vx``     ``(xv[ix], yc[iy])``    ``(ny-1, nx)``   x velocity
``vy``     ``(xc[ix], yv[iy])``    ``(ny, nx-1)``   y velocity
========== ======================= ================ ==========================

``vx`` lives on the midpoints of vertical cell faces, ``vy`` on the midpoints of
horizontal faces. Ghost values beyond the boundary (tangential velocity half a
cell outside the domain) are not stored: the Stokes assembly expresses each ghost
as a linear combination of the interior value it mirrors and the boundary data
(:mod:`fdmm.boundary`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal

import numpy as np

Location = Literal["nodes", "centres", "vx", "vy"]

#: All grid locations, in a fixed order.
LOCATIONS: tuple[str, ...] = ("nodes", "centres", "vx", "vy")


class GridError(ValueError):
    """Raised for an invalid grid definition or an unknown location."""


@dataclass(frozen=True)
class Grid:
    """A uniform, fully staggered 2-D grid over ``[x0, x1] x [y0, y1]``.

    Parameters
    ----------
    nx, ny : int
        Number of basic nodes in x and y (at least 3 each).
    x0, x1, y0, y1 : float
        Domain bounds, ``x0 < x1`` and ``y0 < y1`` (y points up).
    """

    nx: int
    ny: int
    x0: float = 0.0
    x1: float = 1.0
    y0: float = 0.0
    y1: float = 1.0

    def __post_init__(self) -> None:
        for name in ("nx", "ny"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise GridError(f"grid.{name} must be an integer number of basic nodes >= 3, got {value!r}")
            if value < 3:
                raise GridError(f"grid.{name} must be at least 3 basic nodes, got {value}")
        for lo, hi in (("x0", "x1"), ("y0", "y1")):
            a, b = getattr(self, lo), getattr(self, hi)
            if not (np.isfinite(a) and np.isfinite(b)):
                raise GridError(f"grid.{lo} and grid.{hi} must be finite, got {a!r} and {b!r}")
            if not b > a:
                raise GridError(f"grid.{hi} must be greater than grid.{lo}, got {lo}={a!r}, {hi}={b!r}")
        object.__setattr__(self, "nx", int(self.nx))
        object.__setattr__(self, "ny", int(self.ny))
        for name in ("x0", "x1", "y0", "y1"):
            object.__setattr__(self, name, float(getattr(self, name)))

    # ------------------------------------------------------------------ spacing
    @property
    def lx(self) -> float:
        """Domain width ``x1 - x0``."""
        return self.x1 - self.x0

    @property
    def ly(self) -> float:
        """Domain height ``y1 - y0``."""
        return self.y1 - self.y0

    @property
    def dx(self) -> float:
        """Node spacing in x."""
        return self.lx / (self.nx - 1)

    @property
    def dy(self) -> float:
        """Node spacing in y."""
        return self.ly / (self.ny - 1)

    @property
    def ncells(self) -> int:
        """Number of cells, ``(nx - 1) * (ny - 1)``."""
        return (self.nx - 1) * (self.ny - 1)

    # -------------------------------------------------------------- coordinates
    @cached_property
    def xv(self) -> np.ndarray:
        """Basic-node x coordinates, shape ``(nx,)``."""
        return np.linspace(self.x0, self.x1, self.nx)

    @cached_property
    def yv(self) -> np.ndarray:
        """Basic-node y coordinates, shape ``(ny,)``."""
        return np.linspace(self.y0, self.y1, self.ny)

    @cached_property
    def xc(self) -> np.ndarray:
        """Cell-centre x coordinates, shape ``(nx - 1,)``."""
        return 0.5 * (self.xv[1:] + self.xv[:-1])

    @cached_property
    def yc(self) -> np.ndarray:
        """Cell-centre y coordinates, shape ``(ny - 1,)``."""
        return 0.5 * (self.yv[1:] + self.yv[:-1])

    def axes(self, location: str) -> tuple[np.ndarray, np.ndarray]:
        """1-D x and y coordinates of a location.

        Parameters
        ----------
        location : {"nodes", "centres", "vx", "vy"}

        Returns
        -------
        x, y : ndarray
            Coordinates along x (columns) and y (rows).
        """
        if location == "nodes":
            return self.xv, self.yv
        if location == "centres":
            return self.xc, self.yc
        if location == "vx":
            return self.xv, self.yc
        if location == "vy":
            return self.xc, self.yv
        raise GridError(f"unknown grid location {location!r}; allowed: {', '.join(LOCATIONS)}")

    def shape(self, location: str) -> tuple[int, int]:
        """Array shape ``(rows, columns)`` of a field at ``location``."""
        x, y = self.axes(location)
        return (y.size, x.size)

    def coords(self, location: str) -> tuple[np.ndarray, np.ndarray]:
        """2-D coordinate arrays ``(X, Y)`` of a location, each of :meth:`shape`."""
        x, y = self.axes(location)
        return np.meshgrid(x, y, indexing="xy")

    def origin(self, location: str) -> tuple[float, float]:
        """Coordinates of the ``[0, 0]`` point of ``location``."""
        x, y = self.axes(location)
        return float(x[0]), float(y[0])

    # ------------------------------------------------------------------ helpers
    def cell_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(ix, iy)`` of the cell holding each point, clipped to the domain.

        A point on the right or top boundary belongs to the last cell.
        """
        ix = np.floor((np.asarray(x) - self.x0) / self.dx).astype(np.int64)
        iy = np.floor((np.asarray(y) - self.y0) / self.dy).astype(np.int64)
        np.clip(ix, 0, self.nx - 2, out=ix)
        np.clip(iy, 0, self.ny - 2, out=iy)
        return ix, iy

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Boolean mask of points inside the closed domain."""
        x = np.asarray(x)
        y = np.asarray(y)
        return (x >= self.x0) & (x <= self.x1) & (y >= self.y0) & (y <= self.y1)

    def zeros(self, location: str, dtype=float) -> np.ndarray:
        """A zero field at ``location``."""
        return np.zeros(self.shape(location), dtype=dtype)

    def sample(self, func, location: str) -> np.ndarray:
        """Evaluate ``func(X, Y)`` at every point of ``location``; scalars are broadcast."""
        X, Y = self.coords(location)
        return np.broadcast_to(np.asarray(func(X, Y), dtype=float), X.shape).copy()


def as_field(grid: Grid, name: str, arr: Any, location: str, positive: bool = False,
             error: type[Exception] = ValueError) -> np.ndarray:
    """Validate a field for ``location``: a float array of ``grid.shape(location)``.

    Scalars are broadcast. A wrong shape, a non-finite value or (with ``positive``) a value
    <= 0 raises ``error`` with a message naming the field, the first bad index and what is
    allowed.

    Parameters
    ----------
    grid : Grid
    name : str
        How the field is named in messages (e.g. ``"eta_s (shear viscosity at nodes)"``).
    arr : array_like or float
    location : {"nodes", "centres", "vx", "vy"}
    positive : bool
        Require values > 0.
    error : exception type
        Raised on bad input (a ``ValueError`` subclass of the calling module).
    """
    shape = grid.shape(location)
    try:
        a = np.asarray(arr, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number or an array of shape {shape} (grid {location}), "
                    f"got {type(arr).__name__}") from None
    if a.ndim == 0:
        a = np.full(shape, float(a))
    if a.shape != shape:
        raise error(f"{name} must have shape {shape} (grid {location}), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        iy, ix = np.argwhere(bad)[0]
        raise error(f"{name} is not finite at {location} index (ix={ix}, iy={iy}): {float(a[iy, ix])!r}; "
                    "it must be a finite number everywhere")
    if positive and (a <= 0).any():
        iy, ix = np.argwhere(a <= 0)[0]
        raise error(f"{name} must be positive, got {float(a[iy, ix])!r} at {location} index (ix={ix}, iy={iy}); "
                    "allowed: finite values > 0")
    return a
