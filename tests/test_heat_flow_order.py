"""Wall heat flux and Nusselt number: observed orders of the two wall-gradient estimates.

``order=1`` is the discrete flux of the energy equation, ``k_b (T_1 - T_w) / (h/2)``;
``order=2`` the slope at the wall of the quadratic through ``T_w``, ``T_1``, ``T_2``,
``k_b (-8 T_w + 9 T_1 - T_2) / (3 h)`` (:mod:`fdmm.heat_flow`). Observed orders are
fitted log-log slopes of the max-norm error against the spacing over 9, 17, 33 and
65 nodes across the walls. On point values of a smooth profile the quadratic is the
second-order one; on the energy solver's own steady solution it is the discrete flux.
"""

import numpy as np
import pytest

from fdmm.boundary import TemperatureBCs
from fdmm.conduction import EnergyInputError
from fdmm.energy import EnergySolver
from fdmm.grid import Grid
from fdmm.heat_flow import boundary_flux, heat_flow, nusselt, wall_heat_flow, wall_heat_flux

NODES = (9, 17, 33, 65)
#: The profile across the walls, s in [0, L] (neither quadratic nor with T'' or T''' zero at a wall).
A, L = 1.7, 1.3


def profile(s):
    return np.exp(-A * s) + 0.3 * np.sin(2.0 * s)


def dprofile(s):
    return -A * np.exp(-A * s) + 0.6 * np.cos(2.0 * s)


def d3profile(s):
    return -A ** 3 * np.exp(-A * s) - 2.4 * np.cos(2.0 * s)


def slope(h, err):
    """Fitted order: slope of log(err) against log(h)."""
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def box(n, axis):
    """``n`` nodes across the walls normal to ``axis``, 5 along them; the profile in ``axis``."""
    if axis == "y":
        return Grid(5, n, 0.0, 2.0, 0.0, L)
    return Grid(n, 5, 0.0, L, 0.0, 2.0)


def fixed_walls(axis):
    lo, hi = ("bottom", "top") if axis == "y" else ("left", "right")
    return lo, hi, TemperatureBCs(**{lo: ("fixed", float(profile(0.0))), hi: ("fixed", float(profile(L)))})


def conductivity(grid, axis):
    """Conductivity at the centres varying along the walls only, so its boundary-face value is exact."""
    if axis == "y":
        return grid.sample(lambda x, y: 2.0 + np.cos(x) + 0 * y, "centres")
    return grid.sample(lambda x, y: 2.0 + np.cos(y) + 0 * x, "centres")


def wall_errors(axis, order):
    """Spacings and max errors of the outward wall flux densities of the sampled profile, both walls."""
    h, err = [], []
    for n in NODES:
        g = box(n, axis)
        lo, hi, bcs = fixed_walls(axis)
        T = g.sample((lambda x, y: profile(y) + 0 * x) if axis == "y" else (lambda x, y: profile(x) + 0 * y),
                     "centres")
        k = conductivity(g, axis)
        k_wall = k[0, :] if axis == "y" else k[:, 0]  # uniform across the walls
        q = wall_heat_flux(T, k, bcs, g, order=order)
        exact = {lo: k_wall * dprofile(0.0), hi: -k_wall * dprofile(L)}  # outward: -k dT/dn
        h.append(g.dy if axis == "y" else g.dx)
        err.append(max(float(np.abs(q[s] - exact[s]).max()) for s in (lo, hi)))
    return np.array(h), np.array(err)


@pytest.mark.parametrize("axis", ["y", "x"])
def test_wall_gradient_second_order_on_sampled_profile(axis):
    h, err = wall_errors(axis, 2)
    assert 1.8 < slope(h, err) < 2.3, err
    # and the error is its leading term, k T'''(s_wall) h^2 / 8 (largest at the low wall, largest k)
    g = box(NODES[-1], axis)
    k_max = float(conductivity(g, axis).max())
    lead = k_max * max(abs(d3profile(0.0)), abs(d3profile(L))) * h[-1] ** 2 / 8
    assert err[-1] == pytest.approx(lead, rel=0.05)


@pytest.mark.parametrize("axis", ["y", "x"])
def test_discrete_flux_first_order_on_sampled_profile(axis):
    h, err = wall_errors(axis, 1)
    assert 0.85 < slope(h, err) < 1.15, err
    h2, err2 = wall_errors(axis, 2)
    assert (err2 < err).all()


def test_nusselt_order_on_sampled_profile():
    """Nu of the sampled profile between fixed top and bottom: errors of order 2 and 1."""
    k, h, e1, e2 = 1.6, [], [], []
    delta_T = float(profile(0.0) - profile(L))
    for n in NODES:
        g = box(n, "y")
        _, _, bcs = fixed_walls("y")
        T = g.sample(lambda x, y: profile(y) + 0 * x, "centres")
        exact = {"top": -dprofile(L) * L / delta_T, "bottom": -dprofile(0.0) * L / delta_T}
        h.append(g.dy)
        e1.append(max(abs(nusselt(T, k, bcs, g, side=s, order=1) - exact[s]) for s in exact))
        e2.append(max(abs(nusselt(T, k, bcs, g, side=s, order=2) - exact[s]) for s in exact))
    assert 1.8 < slope(h, e2) < 2.3, e2
    assert 0.85 < slope(h, e1) < 1.15, e1


@pytest.mark.parametrize("order", [1, 2])
def test_conductive_profile_has_nusselt_one(order):
    """A linear profile: both estimates are exact, Nu = 1 on both sides (sampled and solved)."""
    g = Grid(7, 12, 0.0, 3.0, -1.0, 1.5)
    bcs = TemperatureBCs(bottom=("fixed", 1350.0), top=("fixed", 273.0))
    T_lin = g.sample(lambda x, y: 1350.0 + (273.0 - 1350.0) * (y + 1.0) / 2.5 + 0 * x, "centres")
    T_solved = EnergySolver(g, bcs).steady(3.2)
    for T in (T_lin, T_solved):
        for side in ("top", "bottom"):
            assert nusselt(T, 3.2, bcs, g, side=side, order=order) == pytest.approx(1.0, rel=1e-12)


def test_nusselt_default_is_the_discrete_flux():
    """The diagnostics' Nu (``nusselt`` without ``order``) stays the conservative one: Nu_top - Nu_bottom
    is exactly the discrete sources (the reason and the Blankenbach numbers: docs/thermal.md)."""
    g = Grid(6, 11)
    bcs = TemperatureBCs(bottom=("fixed", 1.0), top=("fixed", 0.0))
    T = g.sample(lambda x, y: 1 - y + 0.2 * np.cos(np.pi * x) * np.sin(np.pi * y) ** 2 + 0.1 * y ** 3, "centres")
    for side in ("top", "bottom"):
        assert nusselt(T, 1.0, bcs, g, side=side) == nusselt(T, 1.0, bcs, g, side=side, order=1)
        assert nusselt(T, 1.0, bcs, g, side=side) != nusselt(T, 1.0, bcs, g, side=side, order=2)


def test_flux_walls_are_the_prescribed_flux():
    g = Grid(6, 9)
    bcs = TemperatureBCs(left=("flux", 0.4), right="insulating", bottom=("fixed", 1.0), top=("fixed", 0.0))
    T = g.sample(lambda x, y: 1 - y + 0.1 * np.sin(3 * x) * np.sin(np.pi * y), "centres")
    q1, q2 = boundary_flux(T, 2.0, bcs, g), wall_heat_flux(T, 2.0, bcs, g)
    for side in ("left", "right"):
        assert np.array_equal(q1[side], q2[side])
    assert np.all(q2["left"] == 0.4) and np.all(q2["right"] == 0.0)
    assert not np.allclose(q1["top"], q2["top"])  # the fixed walls do differ
    assert wall_heat_flow(T, 2.0, bcs, g, order=1) == heat_flow(T, 2.0, bcs, g)
    flows = wall_heat_flow(T, 2.0, bcs, g)
    assert flows["top"] == pytest.approx(q2["top"].sum() * g.dx, rel=1e-14)
    assert flows["left"] == pytest.approx(0.4 * g.ly, rel=1e-14) and flows["right"] == 0.0


def steady_errors(order):
    """Wall-flux errors of the energy solver's own steady solution, -k T'' = H, per wall."""
    k, h, err = 2.0, [], {"bottom": [], "top": []}
    c = 5.0 / (9.0 * k)  # T = c sin(3 y) + 1 + b y, T(0) = 1, T(1) = 0
    b = -1.0 - c * np.sin(3.0)
    exact = {"bottom": k * (3 * c + b), "top": -k * (3 * c * np.cos(3.0) + b)}
    for n in (17, 33, 65, 129):
        g = Grid(3, n)
        bcs = TemperatureBCs(bottom=("fixed", 1.0), top=("fixed", 0.0))
        T = EnergySolver(g, bcs).steady(k, g.sample(lambda x, y: 5.0 * np.sin(3.0 * y) + 0 * x, "centres"))
        q = wall_heat_flux(T, k, bcs, g, order=order)
        h.append(g.dy)
        for s in err:
            err[s].append(abs(float(q[s][0]) - exact[s]))
    return np.array(h), err


def test_orders_on_the_discrete_steady_solution():
    """On the solver's own solution the discrete flux is the second-order one.

    The discrete T_1 is off the exact T(h/2) by about -T''(0) h^2 / 8, just what
    cancels the one-sided difference's error; the quadratic multiplies it by 3/h: an
    O(h) error where T''(wall) != 0 (here the top, H(1) = 5 sin 3), O(h^2) where
    T''(wall) = 0 (the bottom, H(0) = 0; and any fixed-temperature wall of convection
    without heat sources and with constant k).
    """
    h, e1 = steady_errors(1)
    _, e2 = steady_errors(2)
    for side in ("bottom", "top"):
        assert 1.8 < slope(h, e1[side]) < 2.3, e1
    assert 1.8 < slope(h, e2["bottom"]) < 2.3, e2
    assert 0.9 < slope(h, e2["top"]) < 1.5, e2


def test_order_validated():
    g = Grid(4, 4)
    bcs = TemperatureBCs(bottom=("fixed", 1.0), top=("fixed", 0.0))
    for bad in (3, 0, True, "2"):
        with pytest.raises(EnergyInputError, match="order"):
            wall_heat_flux(np.zeros(g.shape("centres")), 1.0, bcs, g, order=bad)
        with pytest.raises(EnergyInputError, match="order"):
            nusselt(np.zeros(g.shape("centres")), 1.0, bcs, g, order=bad)
