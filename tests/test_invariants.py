"""Strain-rate and stress invariants on the staggered grid (fdmm.invariants) against analytic velocity fields."""

import math

import numpy as np
import pytest

from fdmm.grid import Grid
from fdmm.invariants import centre_average, invariants, node_average, strain_rates


def _sample(grid, fvx, fvy):
    X, Y = grid.coords("vx")
    vx = fvx(X, Y)
    X, Y = grid.coords("vy")
    return vx, fvy(X, Y)


GRID = Grid(11, 9, -1.0, 2.0, 0.5, 2.0)


@pytest.mark.parametrize("name, fvx, fvy, expected", [
    # pure shear vx = e x, vy = -e y: exx = e, eyy = -e, exy = 0, e_II = sqrt(0.5 (e^2 + e^2)) = e
    ("pure shear", lambda x, y: 3e-15 * x, lambda x, y: -3e-15 * y, 3e-15),
    # simple shear vx = g y: exy = g/2, e_II = g/2
    ("simple shear", lambda x, y: 4e-14 * y, lambda x, y: 0.0 * x, 2e-14),
    # rigid rotation vx = -w y, vy = w x: dvx/dy + dvy/dx = -w + w = 0, no strain rate at all
    ("rotation", lambda x, y: -0.7 * y, lambda x, y: 0.7 * x, 0.0),
])
def test_homogeneous_fields_have_their_exact_invariant_everywhere(name, fvx, fvy, expected):
    vx, vy = _sample(GRID, fvx, fvy)
    inv = invariants(GRID, vx, vy)
    scale = max(expected, 1e-16)
    assert np.max(np.abs(inv.e_II_centres - expected)) <= 1e-12 * max(scale, 0.7), name
    assert np.max(np.abs(inv.e_II_nodes - expected)) <= 1e-12 * max(scale, 0.7), name
    assert inv.e_II_centres.shape == GRID.shape("centres") and inv.e_II_nodes.shape == GRID.shape("nodes")


def test_stress_invariant_is_twice_viscosity_times_strain_rate_invariant():
    vx, vy = _sample(GRID, lambda x, y: 1e-15 * (x + y), lambda x, y: -1e-15 * y)
    rng = np.random.default_rng(3)
    eta_n = 10 ** rng.uniform(19, 23, GRID.shape("centres"))
    eta_s = 10 ** rng.uniform(19, 23, GRID.shape("nodes"))
    inv = invariants(GRID, vx, vy, eta_n, eta_s)
    # exx = 1e-15, eyy = -1e-15, exy = 0.5e-15: e_II = sqrt(1e-30 + 0.25e-30)
    e = math.sqrt(1.25) * 1e-15
    np.testing.assert_allclose(inv.tau_II_centres, 2 * eta_n * e, rtol=1e-12)
    np.testing.assert_allclose(inv.tau_II_nodes, 2 * eta_s * e, rtol=1e-12)


def test_squares_not_values_are_averaged():
    # exy alternating in sign from node to node: the mean of the values is 0 at every centre,
    # the mean of the squares is exy^2; e_II at the centres must see the shear.
    g = Grid(6, 5)
    vx = np.zeros(g.shape("vx"))
    vy = np.zeros(g.shape("vy"))
    vx[1::2] = 1.0  # vx rows alternate 0, 1: dvx/dy = +-1/dy at the interior nodes
    rates = strain_rates(g, vx, vy)
    inner = rates.exy[1:-1, 1:-1]
    assert np.all(np.abs(inner) == pytest.approx(0.5 / g.dy))
    e = invariants(g, vx, vy).e_II_centres
    assert np.all(e[1:-1, 1:-1] == pytest.approx(0.5 / g.dy))
    assert np.allclose(centre_average(rates.exy)[1:-1, 1:-1], 0.0)


def test_node_average_counts_the_cells_that_touch_a_node():
    c = np.arange(6.0).reshape(2, 3)
    n = node_average(c)
    assert n[0, 0] == c[0, 0] and n[0, 1] == (c[0, 0] + c[0, 1]) / 2
    assert n[1, 1] == c[:, :2].mean() and n[-1, -1] == c[-1, -1]


def _manufactured(n):
    """Largest error of e_II at interior centres and interior nodes for a smooth non-homogeneous field."""
    g = Grid(n + 1, n + 1, 0.0, 1.0, 0.0, 1.0)
    # a pure shear of rate 3 keeps exx >= 1: e_II stays away from 0, where its square root is not smooth
    vx, vy = _sample(g, lambda x, y: np.sin(2 * x + y) + 3 * x, lambda x, y: np.cos(x - 3 * y) - 3 * y)

    def exact(x, y):
        exx, eyy = 2 * np.cos(2 * x + y) + 3, 3 * np.sin(x - 3 * y) - 3
        exy = 0.5 * (np.cos(2 * x + y) - np.sin(x - 3 * y))
        return np.sqrt(0.5 * (exx ** 2 + eyy ** 2) + exy ** 2)

    inv = invariants(g, vx, vy)
    # the cells and nodes away from the boundary: without boundary conditions the boundary
    # nodes copy their neighbour's exy (first order there, module notes)
    err_c = np.abs(inv.e_II_centres - exact(*g.coords("centres")))[1:-1, 1:-1].max()
    err_n = np.abs(inv.e_II_nodes - exact(*g.coords("nodes")))[1:-1, 1:-1].max()
    return err_c, err_n


def test_manufactured_field_converges_at_second_order():
    errs = np.array([_manufactured(n) for n in (16, 32, 64)])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all(orders[:, 0] > 1.9), orders  # centres
    assert np.all(orders[:, 1] > 1.9), orders  # nodes
    assert errs[-1, 0] < 1e-3


def test_the_wall_shear_rate_of_a_prescribed_velocity_is_second_order():
    """A parabolic flow vx = y (1 - y) between no-slip walls: the one-sided wall difference
    (-8 vb + 9 v1 - v2) / (3 h) is exact for it (dvx/dy = 1 - 2y), where the Stokes mirror 2 vb - v1 is
    off by h/2 in the derivative (first order)."""
    from fdmm.boundary import SideBC, VelocityBCs
    from fdmm.invariants import shear_strain_rate_nodes

    grid = Grid(9, 11, 0.0, 1.0, 0.0, 1.0)
    vx = np.broadcast_to(grid.yc[:, None] * (1 - grid.yc[:, None]), grid.shape("vx")).copy()
    vy = np.zeros(grid.shape("vy"))
    bcs = VelocityBCs(left="free_slip", right="free_slip", bottom=SideBC("no_slip"), top=SideBC("no_slip"))
    exy = shear_strain_rate_nodes(grid, vx, vy, bcs)
    np.testing.assert_allclose(exy[0], 0.5, rtol=1e-12)   # 0.5 dvx/dy at y = 0
    np.testing.assert_allclose(exy[-1], -0.5, rtol=1e-12)  # at y = 1
