"""Marker advection: staggered-grid velocity interpolation and RK4 time integration."""

import numpy as np
import pytest

from fdmm.advection import advect, courant_dt, velocity_at
from fdmm.grid import Grid

OMEGA = 2 * np.pi  # one revolution per unit time


def rotation_field(grid):
    # Rigid rotation about the box centre: linear in x and y, so bilinear interpolation is exact.
    xc, yc = 0.5 * (grid.x0 + grid.x1), 0.5 * (grid.y0 + grid.y1)
    vx = grid.sample(lambda x, y: -OMEGA * (y - yc), "vx")
    vy = grid.sample(lambda x, y: OMEGA * (x - xc), "vy")
    return vx, vy


def test_interpolation_exact_for_linear_fields():
    grid = Grid(11, 9, -1.0, 1.0, 0.0, 1.0)
    vx = grid.sample(lambda x, y: 2 * x - 3 * y + 1, "vx")
    vy = grid.sample(lambda x, y: -x + 0.5 * y, "vy")
    rng = np.random.default_rng(1)
    # Stay half a cell away from the walls, where the rows beyond are clamped.
    x = rng.uniform(-1 + grid.dx / 2, 1 - grid.dx / 2, 1000)
    y = rng.uniform(grid.dy / 2, 1 - grid.dy / 2, 1000)
    u, v = velocity_at(grid, vx, vy, x, y)
    np.testing.assert_allclose(u, 2 * x - 3 * y + 1, atol=1e-12)
    np.testing.assert_allclose(v, -x + 0.5 * y, atol=1e-12)


def test_wall_normal_velocity_exact_at_wall():
    grid = Grid(6, 6)
    vx = grid.sample(lambda x, y: x * (1 - x), "vx")
    u, _ = velocity_at(grid, vx, grid.zeros("vy"), np.array([0.0, 1.0]), np.array([0.02, 0.97]))
    np.testing.assert_allclose(u, 0.0, atol=1e-15)


@pytest.mark.parametrize("scheme,order", [("rk4", 4.0), ("rk2", 2.0), ("euler", 1.0)])
def test_rigid_rotation_returns_to_start_at_expected_order(scheme, order):
    grid = Grid(21, 21)
    vx, vy = rotation_field(grid)
    rng = np.random.default_rng(0)
    r = rng.uniform(0.05, 0.3, 200)
    th = rng.uniform(0, 2 * np.pi, 200)
    x0, y0 = 0.5 + r * np.cos(th), 0.5 + r * np.sin(th)
    errors, dts = [], []
    for nsteps in (16, 32, 64):
        x, y = x0.copy(), y0.copy()
        dt = 1.0 / nsteps
        for _ in range(nsteps):
            advect(grid, vx, vy, x, y, dt, scheme)
        errors.append(np.sqrt(np.mean((x - x0) ** 2 + (y - y0) ** 2)))
        dts.append(dt)
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert slope > order - 0.15, (scheme, slope, errors)


def test_courant_dt():
    grid = Grid(11, 21, 0, 1, 0, 1)
    vx = np.full(grid.shape("vx"), 2.0)
    vy = np.full(grid.shape("vy"), -1.0)
    assert courant_dt(grid, vx, vy, 0.5) == pytest.approx(min(0.5 * 0.1 / 2.0, 0.5 * 0.05 / 1.0))
    assert courant_dt(grid, 0 * vx, 0 * vy, 0.5) == np.inf
    with pytest.raises(ValueError, match="courant"):
        courant_dt(grid, vx, vy, 1.5)


def test_bad_scheme():
    grid = Grid(5, 5)
    with pytest.raises(ValueError, match="rk4, rk2, euler"):
        advect(grid, grid.zeros("vx"), grid.zeros("vy"), np.zeros(3), np.zeros(3), 0.1, "leapfrog")


@pytest.mark.parametrize("scheme", ["rk4", "rk2", "euler"])
def test_parallel_and_serial_kernels_give_the_same_bits(scheme):
    # a value computed inside a loop of the kernel and read after it once came out NaN in the
    # parallel compilation only (numba 0.68.1, numpy 2.5.5)
    from fdmm.advection import _KERNELS, _grid_params

    grid = Grid(31, 21)
    vx, vy = rotation_field(grid)
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 1, 50_000), rng.uniform(0, 1, 50_000)
    out = []
    for kernel in (_KERNELS[scheme].parallel, _KERNELS[scheme].serial):
        xs, ys = x.copy(), y.copy()
        kernel(xs, ys, vx, vy, _grid_params(grid), 0.01)
        out.append((xs, ys))
    assert np.all(np.isfinite(out[0][0])) and np.all(np.isfinite(out[0][1]))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
