"""Marker advection through the staggered velocity field.

Velocities are interpolated bilinearly from their own staggered points: ``vx`` from
``(xv, yc)``, ``vy`` from ``(xc, yv)``. Within half a cell of a wall, where one of the
two grids has no points beyond the marker, the nearest row (or column) is used; that
is the free-slip ghost value (zero normal derivative of the tangential velocity) and
keeps the wall-normal component, which is a boundary value, exact.

Time integration (``scheme``): ``rk4`` (classical fourth-order Runge-Kutta, the
default, as the paper's Section 2.2 step 9), ``rk2`` (midpoint) or ``euler``, all in
the velocity field of the current step (the field is frozen during the step, so the
scheme is fourth order for the marker paths in a steady field and first order in time
for an evolving one).

Kernels are numba functions over arrays, parallel over markers (each marker is
independent: no races).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from fdmm.grid import Grid
from fdmm.kernels import parallel_njit

#: Time-integration schemes for marker advection.
SCHEMES: tuple[str, ...] = ("rk4", "rk2", "euler")


@nb.njit(inline="always", cache=True)
def _locate(f, n):
    """Interval ``i`` (0 .. n-2) and fraction ``t`` of a fractional index ``f`` on ``n`` points, clamped."""
    if f <= 0.0:
        return 0, 0.0
    if f >= n - 1:
        return n - 2, 1.0
    i = min(int(f), n - 2)
    return i, f - i


@nb.njit(inline="always", cache=True)
def _bilinear(f, x0, y0, dx, dy, nxf, nyf, x, y):
    """Bilinear interpolation of ``f[iy, ix]`` sampled at ``(x0 + ix dx, y0 + iy dy)``; clamped at the edges."""
    ix, tx = _locate((x - x0) / dx, nxf)
    iy, ty = _locate((y - y0) / dy, nyf)
    return ((1.0 - tx) * (1.0 - ty) * f[iy, ix] + tx * (1.0 - ty) * f[iy, ix + 1]
            + (1.0 - tx) * ty * f[iy + 1, ix] + tx * ty * f[iy + 1, ix + 1])


@nb.njit(inline="always", cache=True)
def _velocity(vx, vy, g, x, y):
    """``(u, v)`` at ``(x, y)``: each component bilinear from its own staggered points."""
    x0, y0, dx, dy = g[0], g[1], g[2], g[3]
    nyx, nxx = vx.shape
    nyy, nxy = vy.shape
    return (_bilinear(vx, x0, y0 + 0.5 * dy, dx, dy, nxx, nyx, x, y),
            _bilinear(vy, x0 + 0.5 * dx, y0, dx, dy, nxy, nyy, x, y))


@parallel_njit()
def _velocity_kernel(x, y, vx, vy, g, out_u, out_v):
    for i in nb.prange(x.size):
        out_u[i], out_v[i] = _velocity(vx, vy, g, x[i], y[i])


@parallel_njit()
def _advect_euler(x, y, vx, vy, g, dt):
    for i in nb.prange(x.size):
        u1, v1 = _velocity(vx, vy, g, x[i], y[i])
        x[i] += dt * u1
        y[i] += dt * v1


@parallel_njit()
def _advect_rk2(x, y, vx, vy, g, dt):
    for i in nb.prange(x.size):
        xa, ya = x[i], y[i]
        u1, v1 = _velocity(vx, vy, g, xa, ya)
        u2, v2 = _velocity(vx, vy, g, xa + 0.5 * dt * u1, ya + 0.5 * dt * v1)
        x[i] = xa + dt * u2
        y[i] = ya + dt * v2


@parallel_njit()
def _advect_rk4(x, y, vx, vy, g, dt):
    # The stages as a loop around one inlined velocity evaluation, with the sums in the order of
    # x + dt (u1 + 2 u2 + 2 u3 + u4) / 6 (the same bits): written out, the four inlined copies took
    # 7.4 s to compile, a third of a first run's wall time; the loop takes 2 s. Only variables
    # assigned before the stage loop are read after it: a value from inside the loop read after it
    # (tried for RK2) came out as NaN in the parallel version with numba 0.68.1 and numpy 2.5.5.
    for i in nb.prange(x.size):
        xa, ya = x[i], y[i]
        xs, ys = xa, ya
        sx = sy = 0.0
        for s in range(4):
            u, v = _velocity(vx, vy, g, xs, ys)
            b = 1.0 if s == 0 or s == 3 else 2.0
            sx += b * u
            sy += b * v
            c = 0.5 if s < 2 else 1.0
            xs, ys = xa + c * dt * u, ya + c * dt * v
        x[i] = xa + dt * sx / 6.0
        y[i] = ya + dt * sy / 6.0


#: The kernel of each scheme (one specialised loop each: no branching on the scheme per marker).
_KERNELS = {"euler": _advect_euler, "rk2": _advect_rk2, "rk4": _advect_rk4}


def _grid_params(grid: Grid) -> np.ndarray:
    return np.array([grid.x0, grid.y0, grid.dx, grid.dy], dtype=np.float64)


def _check_velocity(grid: Grid, vx: np.ndarray, vy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vx = np.ascontiguousarray(vx, dtype=np.float64)
    vy = np.ascontiguousarray(vy, dtype=np.float64)
    if vx.shape != grid.shape("vx") or vy.shape != grid.shape("vy"):
        raise ValueError(f"vx and vy must have shapes {grid.shape('vx')} and {grid.shape('vy')}, "
                         f"got {vx.shape} and {vy.shape}")
    return vx, vy


def velocity_at(grid: Grid, vx: np.ndarray, vy: np.ndarray, x: np.ndarray, y: np.ndarray):
    """Velocity interpolated from the staggered grid to arbitrary points.

    Parameters
    ----------
    grid : Grid
    vx, vy : ndarray
        Velocity at the vx and vy points.
    x, y : ndarray
        Point coordinates (1-D, float64).

    Returns
    -------
    u, v : ndarray
    """
    vx, vy = _check_velocity(grid, vx, vy)
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    u = np.empty_like(x)
    v = np.empty_like(y)
    _velocity_kernel(x, y, vx, vy, _grid_params(grid), u, v)
    return u, v


class MarkerAdvector:
    """Moves markers through a frozen staggered velocity field; the scheme is fixed at construction.

    Parameters
    ----------
    grid : Grid
    scheme : {"rk4", "rk2", "euler"}
        Time integration (see the module docstring); each has its own compiled loop.
    """

    def __init__(self, grid: Grid, scheme: str = "rk4") -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"unknown advection scheme {scheme!r}; allowed: {', '.join(SCHEMES)}")
        self.grid = grid
        self.scheme = scheme
        self._kernel = _KERNELS[scheme]
        self._g = _grid_params(grid)

    def advect(self, vx: np.ndarray, vy: np.ndarray, x: np.ndarray, y: np.ndarray, dt: float) -> None:
        """Move points ``(x, y)`` in place for one step ``dt``.

        Parameters
        ----------
        vx, vy : ndarray
            Velocity at the vx and vy points.
        x, y : ndarray
            Marker coordinates (contiguous float64, updated in place).
        dt : float
            Time step (finite, >= 0).
        """
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"time step must be finite and >= 0, got {float(dt)!r}")
        if x.dtype != np.float64 or y.dtype != np.float64 or not (x.flags.c_contiguous and y.flags.c_contiguous):
            raise ValueError("marker coordinates must be contiguous float64 arrays (they are updated in place)")
        vx, vy = _check_velocity(self.grid, vx, vy)
        self._kernel(x, y, vx, vy, self._g, float(dt))


def advect(grid: Grid, vx: np.ndarray, vy: np.ndarray, x: np.ndarray, y: np.ndarray, dt: float,
           scheme: str = "rk4") -> None:
    """Move points ``(x, y)`` in place for one step ``dt``: ``MarkerAdvector(grid, scheme).advect(...)``.

    Parameters
    ----------
    grid : Grid
    vx, vy : ndarray
        Velocity at the vx and vy points.
    x, y : ndarray
        Marker coordinates (contiguous float64, updated in place).
    dt : float
        Time step.
    scheme : {"rk4", "rk2", "euler"}
    """
    MarkerAdvector(grid, scheme).advect(vx, vy, x, y, dt)


def courant_dt(grid: Grid, vx: np.ndarray, vy: np.ndarray, courant: float) -> float:
    """Largest time step that moves no marker more than ``courant`` cells in x or y.

    Uses the largest velocity component at its own staggered points. Returns ``inf``
    for a field at rest.
    """
    if not (0.0 < courant <= 1.0):
        raise ValueError(f"courant must be in (0, 1], got {courant!r}")
    vxmax = float(np.abs(vx).max())
    vymax = float(np.abs(vy).max())
    limits = [courant * grid.dx / vxmax if vxmax > 0 else np.inf,
              courant * grid.dy / vymax if vymax > 0 else np.inf]
    return float(min(limits))
