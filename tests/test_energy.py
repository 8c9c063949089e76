"""Energy equation: convergence against analytic solutions, exact conservation, BCs and validation.

Observed orders are fitted log-log slopes of the max-norm error against the
spacing over (at least) three resolutions; the expected order of the
cell-centred conservative scheme is 2 in space, 1 in time for backward Euler and
2 for Crank-Nicolson.
"""

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import erfc

from fdmm.boundary import BoundaryConditionError, TemperatureBC, TemperatureBCs
from fdmm.conduction import EnergyConvergenceError, EnergyInputError, face_conductivity
from fdmm.energy import EnergySolver
from fdmm.heat_flow import boundary_flux, heat_content, heat_flow, nusselt
from fdmm.grid import Grid


def slope(h, err):
    """Fitted order: slope of log(err) against log(h)."""
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def column(n, axis, length=1.0, across=2):
    """A 1-D problem as a strip `n` square cells long in `axis` ("x" or "y"), `across` cells wide."""
    width = across * length / n
    if axis == "y":
        return Grid(across + 1, n + 1, 0.0, width, 0.0, length)
    return Grid(n + 1, across + 1, 0.0, length, 0.0, width)


def along(grid, axis, T):
    """Coordinates and values along the strip (checks it is uniform across)."""
    if axis == "y":
        assert np.ptp(T, axis=1).max() < 1e-12 * max(1.0, np.abs(T).max())
        return grid.yc, T[:, 0]
    assert np.ptp(T, axis=0).max() < 1e-12 * max(1.0, np.abs(T).max())
    return grid.xc, T[0, :]


def end_bcs(axis, low, high):
    """BCs at the low end (x0 or y0) and the high end of a strip; the long sides insulating."""
    if axis == "y":
        return TemperatureBCs(bottom=low, top=high)
    return TemperatureBCs(left=low, right=high)


# ---------------------------------------------------------------- transient erfc
@pytest.mark.parametrize("theta,max_fine", [(1.0, 4e-4), (0.5, 1e-4)])
@pytest.mark.parametrize("axis", ["y", "x"])
def test_half_space_cooling_erfc_order(axis, theta, max_fine):
    """Half-space with T = Ts fixed at the low end: T = Ts erfc(s / (2 sqrt(kappa t))).

    Set-up: length 2 (the far end, insulating, sees erfc(2 / (2 sqrt(0.03))) ~ 1e-16),
    kappa = k / rhoCp = 3 / 2, started from the exact profile at t0 = 0.01 / kappa and run
    to t1 = 0.03 / kappa with dt = 0.5 dx^2 / kappa on 20, 40, 80, 160 cells. With backward
    Euler the O(dt) time error is then O(dx^2) too (measured: 3.2e-4 at 160 cells, of which
    the spatial part is ~8e-5); with Crank-Nicolson the time error is negligible and the
    error is the spatial one (7.9e-5). Either way the fitted slope must be >= 1.8.
    """
    k, rhocp, Ts = 3.0, 2.0, 1.0
    kappa = k / rhocp
    t0, t1 = 0.01 / kappa, 0.03 / kappa
    hs, errs = [], []
    for n in (20, 40, 80, 160):
        grid = column(n, axis, length=2.0)
        h = 2.0 / n
        nsteps = int(round((t1 - t0) / (0.5 * h * h / kappa)))
        dt = (t1 - t0) / nsteps
        s = grid.coords("centres")[1 if axis == "y" else 0]
        T = Ts * erfc(s / (2.0 * np.sqrt(kappa * t0)))
        solver = EnergySolver(grid, end_bcs(axis, ("fixed", Ts), "insulating"), theta=theta)
        for _ in range(nsteps):
            T = solver.step(T, dt, rhocp, k).T
        x, Tn = along(grid, axis, T)
        hs.append(h)
        errs.append(np.abs(Tn - Ts * erfc(x / (2.0 * np.sqrt(kappa * t1)))).max())
    order = slope(hs, errs)
    assert order >= 1.8, (order, errs)
    assert errs[-1] < max_fine, errs


def test_time_order_backward_euler_and_crank_nicolson():
    """Temporal order at a fixed grid: error against a 1024-step CN reference on the same grid.

    Expected: 1 for backward Euler (theta = 1), 2 for Crank-Nicolson (theta = 1/2).
    Smooth initial data (the erfc profile at t0 > 0), so CN is in its asymptotic range.
    """
    grid = column(40, "y", length=2.0)
    t0, t1 = 0.01, 0.03
    T0 = erfc(grid.coords("centres")[1] / (2.0 * np.sqrt(t0)))
    bcs = end_bcs("y", ("fixed", 1.0), "insulating")

    def run(theta, nsteps):
        solver = EnergySolver(grid, bcs, theta=theta)
        T = T0.copy()
        for _ in range(nsteps):
            T = solver.step(T, (t1 - t0) / nsteps, 1.0, 1.0).T
        return T

    ref = run(0.5, 1024)
    steps = np.array([8, 16, 32, 64])
    for theta, expected in ((1.0, 1.0), (0.5, 2.0)):
        errs = [np.abs(run(theta, m) - ref).max() for m in steps]
        order = slope(1.0 / steps, errs)
        assert abs(order - expected) < 0.2, (theta, order, errs)


# ----------------------------------------------------------- steady, analytic
def hofmeister_k(T):
    return 0.73 + 1293.0 / (T + 77.0)


def hofmeister_phi(T):
    """Kirchhoff potential: int k dT = 0.73 T + 1293 ln(T + 77) (+ const)."""
    return 0.73 * T + 1293.0 * np.log(T + 77.0)


def test_hofmeister_geotherm_order():
    """Steady k(T) = 0.73 + 1293/(T + 77) between T = 1600 (bottom) and 273 (top), 100 km.

    Kirchhoff: q = -k dT/dy is constant and Phi(T) = int k dT is linear in y, so
    T(y) = Phi^-1(Phi(Tb) + (Phi(Tt) - Phi(Tb)) y / L), inverted with brentq.
    """
    L, Tb, Tt = 100e3, 1600.0, 273.0
    hs, errs = [], []
    for n in (10, 20, 40, 80):
        grid = column(n, "y", length=L)
        solver = EnergySolver(grid, TemperatureBCs(bottom=("fixed", Tb), top=("fixed", Tt)))
        T = solver.steady_nonlinear(hofmeister_k, tol=1e-12)
        assert solver.info["picard_iterations"] < 40
        y, Tn = along(grid, "y", T)
        pb, pt = hofmeister_phi(Tb), hofmeister_phi(Tt)
        exact = np.array([brentq(lambda t: hofmeister_phi(t) - (pb + (pt - pb) * yi / L), Tt, Tb, xtol=1e-13)
                          for yi in y])
        hs.append(L / n)
        errs.append(np.abs(Tn - exact).max())
    order = slope(hs, errs)
    assert order >= 1.8, (order, errs)
    assert errs[-1] < 0.05  # K, at dy = 1.25 km


def test_picard_not_converged_raises():
    grid = column(10, "y", length=100e3)
    solver = EnergySolver(grid, TemperatureBCs(bottom=("fixed", 1600.0), top=("fixed", 273.0)))
    with pytest.raises(EnergyConvergenceError, match="did not converge.*after 2 iterations"):
        solver.steady_nonlinear(hofmeister_k, maxiter=2)


@pytest.mark.parametrize("axis", ["y", "x"])
def test_radiogenic_parabola(axis):
    """-k T'' = H, T(0) = T0, T(L) = T1: T = T0 + (T1 - T0) s/L + H s (L - s) / (2k).

    The interior stencil is exact for a quadratic; the ghost-value boundary cells make the
    discrete solution the exact one shifted by the uniform constant H dx^2 / (8k)
    (substitute T + c into the boundary-cell balance), so the order is exactly 2.
    """
    k, H, T0, T1, L = 2.5, 3.0, 1.0, 0.2, 1.5
    hs, errs = [], []
    for n in (10, 20, 40):
        grid = column(n, axis, length=L)
        T = EnergySolver(grid, end_bcs(axis, ("fixed", T0), ("fixed", T1))).steady(k, H)
        s, Tn = along(grid, axis, T)
        exact = T0 + (T1 - T0) * s / L + H * s * (L - s) / (2 * k)
        h = L / n
        np.testing.assert_allclose(Tn - exact, H * h * h / (8 * k), rtol=1e-9, atol=1e-13)
        hs.append(h)
        errs.append(np.abs(Tn - exact).max())
    assert slope(hs, errs) == pytest.approx(2.0, abs=1e-6)


# ------------------------------------------------------------- variable k
@pytest.mark.parametrize("si", [0.4, 0.05, 0.95])
@pytest.mark.parametrize("axis", ["y", "x"])
def test_two_layer_conductor_exact_with_harmonic_mean(axis, si):
    """k = 1 below s = si, k = 10 above (interface on a face): piecewise-linear T, exact.

    si = 0.05 and 0.95 put the interface on the first/last interior face, so the boundary
    faces must take the conductivity of their own cell.

    Series resistance: q = (T0 - T1) / (s_i / k1 + (L - s_i) / k2). The harmonic face mean
    adds the two half-cell resistances, so the profile is reproduced to round-off; the
    arithmetic mean is not exact (the test can fail).
    """
    n, L, k1, k2, T0, T1 = 20, 1.0, 1.0, 10.0, 1.0, 0.0
    grid = column(n, axis, length=L)
    s = grid.coords("centres")[1 if axis == "y" else 0]
    k = np.where(s < si, k1, k2)
    bcs = end_bcs(axis, ("fixed", T0), ("fixed", T1))
    q = (T0 - T1) / (si / k1 + (L - si) / k2)
    sl, Tn = along(grid, axis, EnergySolver(grid, bcs).steady(k))
    exact = np.where(sl < si, T0 - q * sl / k1, T1 + q * (L - sl) / k2)
    np.testing.assert_allclose(Tn, exact, rtol=0, atol=1e-13)

    T = EnergySolver(grid, bcs).steady(k)
    flows = heat_flow(T, k, bcs, grid)
    width = grid.lx if axis == "y" else grid.ly
    lo, hi = ("bottom", "top") if axis == "y" else ("left", "right")
    assert flows[lo] == pytest.approx(-q * width, rel=1e-12)
    assert flows[hi] == pytest.approx(q * width, rel=1e-12)
    # Flux continuity: the same flux through every interior face.
    kx, ky = face_conductivity(grid, k)
    if axis == "y":
        qf = -ky[1:-1, :] * np.diff(T, axis=0) / grid.dy
    else:
        qf = -kx[:, 1:-1] * np.diff(T, axis=1) / grid.dx
    np.testing.assert_allclose(qf, q, rtol=1e-12)

    Ta = EnergySolver(grid, bcs, face_mean="arithmetic").steady(k)
    assert np.abs(along(grid, axis, Ta)[1] - exact).max() > 1e-2


def _manufactured(grid):
    """T = exp(x) sin(2y) + y, k = 1 + 0.5 x^2 + 0.3 sin(3y): H = -div(k grad T)."""
    T = lambda x, y: np.exp(x) * np.sin(2 * y) + y
    Tx = lambda x, y: np.exp(x) * np.sin(2 * y)
    Ty = lambda x, y: 2 * np.exp(x) * np.cos(2 * y) + 1.0
    k = lambda x, y: 1.0 + 0.5 * x * x + 0.3 * np.sin(3 * y)
    kx_ = lambda x, y: x
    ky_ = lambda x, y: 0.9 * np.cos(3 * y)
    H = lambda x, y: -(kx_(x, y) * Tx(x, y) + ky_(x, y) * Ty(x, y)
                       + k(x, y) * (np.exp(x) * np.sin(2 * y) - 4 * np.exp(x) * np.sin(2 * y)))
    bcs = TemperatureBCs(
        left=("fixed", T),
        top=("fixed", T),
        right=("flux", lambda x, y: -k(x, y) * Tx(x, y)),     # outward normal +x: q = -k dT/dx
        bottom=("flux", lambda x, y: k(x, y) * Ty(x, y)),     # outward normal -y: q = +k dT/dy
    )
    return T, k, H, bcs


@pytest.mark.parametrize("k_at", ["centres", "faces"])
def test_manufactured_2d_variable_k_order(k_at):
    """2-D steady state with smooth variable k, fixed (x-dependent) and flux sides; order 2."""
    hs, errs = [], []
    for n in (8, 16, 32):
        grid = Grid(n + 1, int(1.5 * n) + 1, 0.0, 1.0, 0.0, 1.5)
        Tf, kf, Hf, bcs = _manufactured(grid)
        k = grid.sample(kf, "centres") if k_at == "centres" else (grid.sample(kf, "vx"), grid.sample(kf, "vy"))
        T = EnergySolver(grid, bcs).steady(k, grid.sample(Hf, "centres"))
        hs.append(grid.dx)
        errs.append(np.abs(T - grid.sample(Tf, "centres")).max())
    order = slope(hs, errs)
    assert order >= 1.8, (order, errs)


# ------------------------------------------------------------- conservation
def _random_fields(grid, seed):
    rng = np.random.default_rng(seed)
    shape = grid.shape("centres")
    k = np.exp(rng.uniform(-2.3, 2.3, shape))       # contrast ~1e2
    rhocp = np.exp(rng.uniform(-1.0, 1.0, shape))
    H = rng.normal(size=shape)
    T = rng.uniform(0.0, 1.0, shape)
    return k, rhocp, H, T


@pytest.mark.parametrize("theta", [1.0, 0.5])
def test_insulated_box_heat_content_changes_by_sources(theta):
    grid = Grid(13, 10, 0.0, 2.0, 0.0, 1.0)
    k, rhocp, H, T_old = _random_fields(grid, 1)
    solver = EnergySolver(grid, theta=theta)  # insulating everywhere
    dt = 0.05
    res = solver.step(T_old, dt, rhocp, k, H)
    gain = heat_content(res.T, rhocp, grid) - heat_content(T_old, rhocp, grid)
    sources = dt * H.sum() * grid.dx * grid.dy
    assert abs(gain - sources) <= 1e-10 * abs(sources)
    assert all(v == 0.0 for v in res.heat_flow.values())
    assert res.residual < 1e-12
    np.testing.assert_allclose(res.dT, res.T - T_old)


@pytest.mark.parametrize("theta", [1.0, 0.5])
def test_open_box_balance_with_heat_flow(theta):
    """Fixed, flux and insulating sides: heat gained = dt (sources - outward boundary heat flow)."""
    grid = Grid(11, 9, 0.0, 1.0, 0.0, 0.8)
    k, rhocp, H, T_old = _random_fields(grid, 2)
    bcs = TemperatureBCs(left=("fixed", lambda x, y: 1.0 + y), right="insulating",
                         bottom=("flux", lambda x, y: -0.5 * np.cos(x)), top=("fixed", 0.0))
    solver = EnergySolver(grid, bcs, theta=theta)
    dt = 0.02
    res = solver.step(T_old, dt, rhocp, k, H)
    gain = heat_content(res.T, rhocp, grid) - heat_content(T_old, rhocp, grid)
    budget = dt * (H.sum() * grid.dx * grid.dy - sum(res.heat_flow.values()))
    assert abs(gain - budget) <= 1e-10 * (abs(gain) + abs(budget))
    # The bottom flux is the prescribed one, integrated over the faces.
    assert res.heat_flow["bottom"] == pytest.approx(np.sum(-0.5 * np.cos(grid.xc)) * grid.dx, rel=1e-14)
    if theta == 1.0:
        assert res.heat_flow == pytest.approx(heat_flow(res.T, k, bcs, grid), rel=1e-14)


def test_steady_balance_and_nusselt():
    """Steady state: outward heat flow = sources; conductive profile Nu = 1; Nu_top - Nu_bot = H Ly^2/(k dT)."""
    grid = Grid(9, 17, 0.0, 2.0, 0.0, 1.0)
    bcs = TemperatureBCs(bottom=("fixed", 1.0), top=("fixed", 0.0))
    solver = EnergySolver(grid, bcs)
    T = solver.steady(1.0)
    assert nusselt(T, 1.0, bcs, grid) == pytest.approx(1.0, rel=1e-12)
    assert nusselt(T, 1.0, bcs, grid, side="bottom") == pytest.approx(1.0, rel=1e-12)
    k, H = 2.0, 0.7
    T = solver.steady(k, H)
    flows = solver.heat_flow(T, k)
    assert sum(flows.values()) == pytest.approx(H * grid.lx * grid.ly, rel=1e-12)
    nt = nusselt(T, k, bcs, grid, side="top")
    nb = nusselt(T, k, bcs, grid, side="bottom")
    assert nt - nb == pytest.approx(H * grid.ly ** 2 / (k * 1.0), rel=1e-12)
    q = boundary_flux(T, k, bcs, grid)
    assert q["top"].shape == (grid.nx - 1,) and q["left"].shape == (grid.ny - 1,)
    with pytest.raises(EnergyInputError, match="k_ref"):
        nusselt(T, grid.sample(lambda x, y: 1 + x, "centres"), bcs, grid)


def test_heat_content_value():
    grid = Grid(5, 4, 0.0, 2.0, 0.0, 3.0)
    assert heat_content(2.0, 3.0, grid) == pytest.approx(2.0 * 3.0 * 6.0)


# --------------------------------------------------------- matrix and reuse
def test_matrix_symmetric_and_factorisation_reuse():
    grid = Grid(7, 6)
    k, rhocp, H, T = _random_fields(grid, 3)
    solver = EnergySolver(grid, TemperatureBCs(top=("fixed", 0.0), left=("flux", 1.0)))
    K = solver.conduction(k).K
    assert abs(K - K.T).max() == 0.0
    r1 = solver.step(T, 0.1, rhocp, k, H)
    r2 = solver.step(r1.T, 0.1, rhocp, k, H)
    r3 = solver.step(r2.T, 0.1, rhocp, 2 * k, H)
    assert (r1.info["factorised"], r2.info["factorised"], r3.info["factorised"]) == \
        ("analysed", "reused", "refactorised")
    assert set(r1.timings) == {"assemble_s", "solve_s"}


# --------------------------------------------------------------- validation
def test_bc_validation_messages():
    with pytest.raises(BoundaryConditionError, match=r"top.*unknown temperature boundary condition 'hot'.*"
                                               r"allowed: fixed, insulating, flux"):
        TemperatureBCs(top=("hot", 1.0))
    with pytest.raises(BoundaryConditionError, match=r"unknown side 'up'.*allowed: left, right, bottom, top"):
        TemperatureBCs.from_mapping({"up": ("fixed", 0.0)})
    with pytest.raises(BoundaryConditionError, match="finite"):
        TemperatureBC("fixed", np.nan)
    with pytest.raises(BoundaryConditionError, match="insulating side takes no value"):
        TemperatureBC("insulating", 3.0)
    with pytest.raises(BoundaryConditionError, match="bottom.*unknown keys"):
        TemperatureBCs(bottom={"kind": "flux", "q": 1.0})
    assert TemperatureBC("dirichlet", 1).kind == "fixed"
    assert TemperatureBC("neumann", 1).kind == "flux"
    assert TemperatureBCs.from_mapping({"top": {"kind": "fixed", "value": 2.0}}).top.value == 2.0

    grid = Grid(5, 5)
    bad = TemperatureBCs(left=("fixed", lambda x, y: np.where(y > 0.5, np.nan, 0.0)))
    with pytest.raises(EnergyInputError, match="left \\(fixed\\) value is not finite"):
        EnergySolver(grid, bad).steady(1.0)
    wrong = TemperatureBCs(top=("flux", lambda x, y: np.ones(3)))
    with pytest.raises(EnergyInputError, match="top \\(flux\\).*shape"):
        EnergySolver(grid, wrong).step(np.zeros(grid.shape("centres")), 1.0, 1.0, 1.0)


def test_field_validation_messages():
    grid = Grid(6, 5)
    solver = EnergySolver(grid, TemperatureBCs(top=("fixed", 0.0)))
    T = np.zeros(grid.shape("centres"))
    with pytest.raises(EnergyInputError, match=r"T_old .*shape \(4, 5\)"):
        solver.step(np.zeros((5, 6)), 1.0, 1.0, 1.0)
    k = np.ones(grid.shape("centres"))
    k[2, 3] = -1.0
    with pytest.raises(EnergyInputError, match=r"k \(conductivity.*positive.*ix=3, iy=2"):
        solver.step(T, 1.0, 1.0, k)
    with pytest.raises(EnergyInputError, match="dt must be a positive"):
        solver.step(T, 0.0, 1.0, 1.0)
    with pytest.raises(EnergyInputError, match="rhocp.*positive"):
        solver.step(T, 1.0, 0.0, 1.0)
    with pytest.raises(EnergyInputError, match="H .*not finite"):
        solver.step(T, 1.0, 1.0, 1.0, H=np.full(grid.shape("centres"), np.inf))
    with pytest.raises(EnergyInputError, match="kx .*shape"):
        solver.step(T, 1.0, 1.0, (np.ones(grid.shape("vy")), np.ones(grid.shape("vy"))))
    with pytest.raises(EnergyInputError, match="theta must lie in"):
        EnergySolver(grid, theta=0.2)
    with pytest.raises(EnergyInputError, match="unknown face mean 'geometric'.*harmonic, arithmetic"):
        EnergySolver(grid, face_mean="geometric")
    with pytest.raises(EnergyInputError, match="steady state needs at least one side with a fixed"):
        EnergySolver(grid, TemperatureBCs(top=("flux", 1.0))).steady(1.0)
