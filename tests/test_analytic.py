"""Tests of the analytic benchmark solutions in :mod:`verification.analytic`.

The solutions are checked against the problem they claim to solve, not against
themselves: the Stokes residual by central finite differences of the returned
fields (it must be small *and* shrink like h^2), the boundary conditions, the
continuity of velocity and traction across the material interfaces, the pressure
normalisation, and the published qualitative facts.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from fdmm.verification.analytic import solcx as solcx_mod
from fdmm.verification.analytic import solkz as solkz_mod
from fdmm.verification.analytic import solvi as solvi_mod

solcx, solkz, solvi = solcx_mod.solcx, solkz_mod.solkz, solvi_mod.solvi
MODULES = {"solcx": solcx_mod, "solkz": solkz_mod, "solvi": solvi_mod}


def _mod(sol):
    """The analytic module of a solution function."""
    return MODULES[sol.__name__]

CASES = {
    "solcx": (solcx, {}),
    "solcx_eta1e3_xc03": (solcx, {"eta_b": 1e3, "xc": 0.3}),
    "solkz": (solkz, {}),
    "solkz_B1": (solkz, {"B": 1.0}),
    "solvi": (solvi, {}),
    "solvi_R05": (solvi, {"radius": 0.5}),
}


# ----------------------------------------------------------------------------- helpers
def fd_residual(sol, x, y, h, **kw):
    """Momentum (x, y) and continuity residuals by nested central differences.

    Strain rates come from central differences of the velocity, stresses
    ``sigma = -p I + 2 eta eps`` are formed with the returned ``p`` and ``eta``,
    and their divergence is again a central difference; the force is
    ``-rho g = (0, rho)`` moved to the left: ``div sigma + rho g = 0``.
    """

    def stress(xs, ys):
        e, w = sol(xs + h, ys, **kw), sol(xs - h, ys, **kw)
        n, s = sol(xs, ys + h, **kw), sol(xs, ys - h, **kw)
        c = sol(xs, ys, **kw)
        exx = (e["vx"] - w["vx"]) / (2 * h)
        eyy = (n["vy"] - s["vy"]) / (2 * h)
        exy = 0.5 * ((n["vx"] - s["vx"]) + (e["vy"] - w["vy"])) / (2 * h)
        return -c["p"] + 2 * c["eta"] * exx, -c["p"] + 2 * c["eta"] * eyy, 2 * c["eta"] * exy, exx + eyy

    sxx_e, _, sxy_e, _ = stress(x + h, y)
    sxx_w, _, sxy_w, _ = stress(x - h, y)
    _, syy_n, sxy_n, _ = stress(x, y + h)
    _, syy_s, sxy_s, _ = stress(x, y - h)
    rho_gy = -sol(x, y, **kw)["rho"]  # g = (0, -1)
    rx = (sxx_e - sxx_w) / (2 * h) + (sxy_n - sxy_s) / (2 * h)
    ry = (sxy_e - sxy_w) / (2 * h) + (syy_n - syy_s) / (2 * h) + rho_gy
    return rx, ry, stress(x, y)[3]


def interior_points(name, kw, n=150, seed=1):
    """Random points inside the domain, at least 0.05 away from walls and interfaces."""
    rng = np.random.default_rng(seed)
    sol = CASES[name][0]
    x0, x1, y0, y1 = _mod(sol).DOMAIN
    x = rng.uniform(x0 + 0.05, x1 - 0.05, 4 * n)
    y = rng.uniform(y0 + 0.05, y1 - 0.05, 4 * n)
    if sol is solcx:
        keep = np.abs(x - kw.get("xc", 0.5)) > 0.05
    elif sol is solvi:
        keep = np.abs(np.hypot(x, y) - kw.get("radius", 0.2)) > 0.05
    else:
        keep = np.ones_like(x, dtype=bool)
    return x[keep][:n], y[keep][:n]


def force_scale(sol, kw):
    """Scale of the terms of the momentum equation (for relative residuals)."""
    if sol is solvi:
        R = kw.get("radius", 0.2)
        mm, mc = kw.get("eta_matrix", 1.0), kw.get("eta_inclusion", 1e3)
        A = mm * (mc - mm) / (mc + mm)
        return 4 * abs(kw.get("strain_rate", -1.0)) * A / R  # |grad p| near the interface
    return 1.0  # max |rho g|


# ----------------------------------------------------------------------------- API
@pytest.mark.parametrize("sol", [solcx, solkz, solvi])
def test_api_shapes_and_keys(sol):
    x0, x1, y0, y1 = _mod(sol).DOMAIN
    x = np.linspace(x0, x1, 7)[None, :] * np.ones((5, 1))
    y = np.linspace(y0, y1, 5)[:, None] * np.ones((1, 7))
    out = sol(x, y)
    for key in ("vx", "vy", "p", "eta", "rho", "exx", "eyy", "exy"):
        assert out[key].shape == x.shape, key
        assert np.all(np.isfinite(out[key])), key
    # broadcasting and scalars
    assert sol(x[0], y[:, :1])["vx"].shape == (5, 7)
    assert sol(0.5 * (x0 + x1) + 0.1, 0.5 * (y0 + y1) + 0.2)["p"].shape == ()
    # the material functions agree with the returned fields
    np.testing.assert_array_equal(_mod(sol).viscosity(x, y), out["eta"])
    np.testing.assert_array_equal(_mod(sol).density(x, y), out["rho"])


def test_submodules_importable():
    for name in ("solcx", "solkz", "solvi"):
        mod = importlib.import_module(f"fdmm.verification.analytic.{name}")
        assert MODULES[name] is mod  # the package no longer shadows its modules with functions
        assert callable(mod.viscosity) and callable(mod.density) and callable(getattr(mod, name))
    assert solcx_mod.DOMAIN == (0.0, 1.0, 0.0, 1.0)
    assert solkz_mod.DOMAIN == (0.0, 1.0, 0.0, 1.0)
    assert solvi_mod.DOMAIN == (-1.0, 1.0, -1.0, 1.0)


def test_material_fields():
    # SolCx: the step, with x == xc in the left region
    xs = [0.0, 0.5, np.nextafter(0.5, 1), 1.0]
    np.testing.assert_array_equal(solcx_mod.viscosity(xs, 0.3), [1, 1, 1e6, 1e6])
    np.testing.assert_array_equal(solcx_mod.viscosity(0.3, 0.1, eta_b=10.0, xc=0.25), 10.0)
    x, y = np.meshgrid(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    np.testing.assert_allclose(solcx_mod.density(x, y), -np.sin(np.pi * y) * np.cos(np.pi * x))
    # SolKz
    np.testing.assert_allclose(solkz_mod.viscosity(0.2, [0.0, 1.0]), [1.0, 1e6], rtol=1e-12)
    np.testing.assert_allclose(solkz_mod.density(x, y), -np.sin(2 * y) * np.cos(3 * np.pi * x))
    # SolVI: closed disc
    eta = solvi_mod.viscosity([0.0, 0.2, np.nextafter(0.2, 1), 0.9], 0.0)
    np.testing.assert_array_equal(eta, [1e3, 1e3, 1.0, 1.0])
    np.testing.assert_array_equal(solvi_mod.viscosity(0.3, 0.3, radius=0.5), 1e3)
    assert not np.any(solvi_mod.density(x, y))


# ----------------------------------------------------------------------------- PDE residual
@pytest.mark.parametrize("name", list(CASES))
def test_stokes_residual_is_small_and_second_order(name):
    sol, kw = CASES[name]
    x, y = interior_points(name, kw)
    scale = force_scale(sol, kw)
    hs = (4e-3, 2e-3, 1e-3)
    res = []
    for h in hs:
        rx, ry, div = fd_residual(sol, x, y, h, **kw)
        res.append((np.abs(rx).max() / scale, np.abs(ry).max() / scale))
    res = np.array(res)
    # small at the finest step ...
    assert res[-1].max() < 2e-4, res
    # ... and shrinking like h^2 (a wrong formula leaves an O(1) residual)
    ratios = res[:-1] / res[1:]
    assert np.all(ratios > 3.0), (res, ratios)
    assert np.all(ratios < 5.0), (res, ratios)


@pytest.mark.parametrize("name", list(CASES))
def test_continuity_and_strain_rates_match_velocity(name):
    sol, kw = CASES[name]
    x, y = interior_points(name, kw, seed=2)
    h = 1e-5
    c = sol(x, y, **kw)
    e, w = sol(x + h, y, **kw), sol(x - h, y, **kw)
    n, s = sol(x, y + h, **kw), sol(x, y - h, **kw)
    exx = (e["vx"] - w["vx"]) / (2 * h)
    eyy = (n["vy"] - s["vy"]) / (2 * h)
    exy = 0.5 * ((n["vx"] - s["vx"]) + (e["vy"] - w["vy"])) / (2 * h)
    gscale = max(np.abs(exx).max(), np.abs(exy).max())
    assert np.abs(exx + eyy).max() < 1e-7 * gscale  # div v = 0
    np.testing.assert_allclose(c["exx"], exx, atol=1e-7 * gscale)
    np.testing.assert_allclose(c["eyy"], eyy, atol=1e-7 * gscale)
    np.testing.assert_allclose(c["exy"], exy, atol=1e-7 * gscale)


# ----------------------------------------------------------------------------- boundaries
@pytest.mark.parametrize("name", ["solcx", "solcx_eta1e3_xc03", "solkz", "solkz_B1"])
def test_free_slip_walls(name):
    sol, kw = CASES[name]
    t = np.linspace(0.0, 1.0, 41)
    full = sol(*np.meshgrid(t, t), **kw)
    vscale = max(np.abs(full[k]).max() for k in ("vx", "vy"))
    gscale = max(np.abs(full[k]).max() for k in ("exx", "exy"))  # velocity-gradient scale
    zero, one = np.zeros_like(t), np.ones_like(t)
    h = 1e-5
    for xw in (zero, one):  # left / right walls: vx = 0, sigma_xy = 0
        out = sol(xw, t, **kw)
        assert np.abs(out["vx"]).max() < 1e-12 * vscale
        # shear stress by central differences straddling the wall (the formulas
        # extend smoothly) and from the returned strain rate
        dvy_dx = (sol(xw + h, t, **kw)["vy"] - sol(xw - h, t, **kw)["vy"]) / (2 * h)
        dvx_dy = (sol(xw, t + h, **kw)["vx"] - sol(xw, t - h, **kw)["vx"]) / (2 * h)
        assert np.abs(dvx_dy + dvy_dx).max() < 1e-6 * gscale
        assert np.abs(out["exy"]).max() < 1e-10 * gscale
    for yw in (zero, one):  # bottom / top walls: vy = 0, sigma_xy = 0
        out = sol(t, yw, **kw)
        assert np.abs(out["vy"]).max() < 1e-12 * vscale
        dvx_dy = (sol(t, yw + h, **kw)["vx"] - sol(t, yw - h, **kw)["vx"]) / (2 * h)
        dvy_dx = (sol(t + h, yw, **kw)["vy"] - sol(t - h, yw, **kw)["vy"]) / (2 * h)
        assert np.abs(dvx_dy + dvy_dx).max() < 1e-6 * gscale
        assert np.abs(out["exy"]).max() < 1e-10 * gscale


@pytest.mark.parametrize("R", [0.2, 0.5])
def test_solvi_far_field(R):
    e = -1.0
    th = np.linspace(0, 2 * np.pi, 37)
    dev = []
    for r in (10.0, 20.0, 40.0):
        x, y = r * np.cos(th), r * np.sin(th)
        out = solvi(x, y, radius=R)
        d = np.hypot(out["vx"] - e * x, out["vy"] + e * y) / (abs(e) * r)
        dev.append(d.max())
        # the pressure and strain-rate perturbations vanish at infinity too
        assert np.abs(out["p"]).max() < 4.0 * (R / r) ** 2 + 1e-14
        np.testing.assert_allclose(out["exx"], e, atol=10 * (R / r) ** 2)
        np.testing.assert_allclose(out["exy"], 0.0, atol=10 * (R / r) ** 2)
    dev = np.array(dev)
    assert dev[0] < 2 * (R / 10.0) ** 2
    # leading perturbation ~ R^2 / r relative to e r: the ratio decays like 1/r^2
    np.testing.assert_allclose(dev[:-1] / dev[1:], 4.0, rtol=0.05)
    # a different strain rate just scales the solution
    out1 = solvi(0.7, 0.4, radius=R, strain_rate=-1.0)
    out2 = solvi(0.7, 0.4, radius=R, strain_rate=2.5)
    for key in ("vx", "vy", "p", "exx", "exy"):
        np.testing.assert_allclose(out2[key], -2.5 * out1[key], rtol=1e-13)


# ----------------------------------------------------------------------------- interfaces
@pytest.mark.parametrize("name", ["solcx", "solcx_eta1e3_xc03"])
def test_solcx_interface_continuity(name):
    sol, kw = CASES[name]
    xc = kw.get("xc", 0.5)
    eta_a, eta_b = kw.get("eta_a", 1.0), kw.get("eta_b", 1e6)
    y = np.linspace(0.0, 1.0, 51)
    a = sol(np.full_like(y, xc), y, **kw)  # x == xc: left region (documented rule)
    b = sol(np.full_like(y, np.nextafter(xc, 2.0)), y, **kw)  # first double right of xc
    assert np.all(a["eta"] == eta_a) and np.all(b["eta"] == eta_b)
    t = np.linspace(0.0, 1.0, 41)
    full = sol(*np.meshgrid(t, t), **kw)
    vscale = max(np.abs(full["vx"]).max(), np.abs(full["vy"]).max())
    sscale = np.abs(full["p"]).max()
    for key in ("vx", "vy"):
        np.testing.assert_allclose(a[key], b[key], atol=1e-10 * vscale, rtol=0)
    sxx_a, sxx_b = -a["p"] + 2 * a["eta"] * a["exx"], -b["p"] + 2 * b["eta"] * b["exx"]
    sxy_a, sxy_b = 2 * a["eta"] * a["exy"], 2 * b["eta"] * b["exy"]
    np.testing.assert_allclose(sxx_a, sxx_b, atol=1e-10 * sscale, rtol=0)
    np.testing.assert_allclose(sxy_a, sxy_b, atol=1e-10 * sscale, rtol=0)
    # exx = -dvy/dy is a tangential derivative of the continuous vy: continuous too
    np.testing.assert_allclose(a["exx"], b["exx"], atol=1e-10 * np.abs(full["exx"]).max(), rtol=0)
    # the test is not vacuous: p jumps by 2 (eta_b - eta_a) exx, exy by the viscosity ratio
    np.testing.assert_allclose(b["p"] - a["p"], 2 * (eta_b - eta_a) * a["exx"], atol=1e-10 * sscale)
    assert np.abs(a["p"] - b["p"]).max() > 1e-2 * sscale
    np.testing.assert_allclose(b["exy"] * eta_b / eta_a, a["exy"], atol=1e-10 * np.abs(full["exy"]).max())
    assert np.abs(a["exy"]).max() > 0.1 * np.abs(full["exy"]).max()


@pytest.mark.parametrize("R", [0.2, 0.5])
@pytest.mark.parametrize("eta_inclusion", [1e3, 1e-2])
def test_solvi_interface_continuity(R, eta_inclusion):
    th = np.linspace(0.0, 2 * np.pi, 73)
    c, s = np.cos(th), np.sin(th)
    kw = {"radius": R, "eta_inclusion": eta_inclusion}
    ins = solvi(R * (1 - 1e-13) * c, R * (1 - 1e-13) * s, **kw)
    out = solvi(R * (1 + 1e-13) * c, R * (1 + 1e-13) * s, **kw)
    assert np.all(ins["eta"] == eta_inclusion) and np.all(out["eta"] == 1.0)
    assert np.all(ins["p"] == 0.0)
    for key in ("vx", "vy"):
        np.testing.assert_allclose(ins[key], out[key], atol=1e-10 * R, rtol=0)

    def traction(f):
        sxx = -f["p"] + 2 * f["eta"] * f["exx"]
        syy = -f["p"] + 2 * f["eta"] * f["eyy"]
        sxy = 2 * f["eta"] * f["exy"]
        tx, ty = sxx * c + sxy * s, sxy * c + syy * s
        return tx * c + ty * s, -tx * s + ty * c  # normal, tangential

    tn_i, tt_i = traction(ins)
    tn_o, tt_o = traction(out)
    scale = np.abs(out["p"]).max()
    np.testing.assert_allclose(tn_i, tn_o, atol=1e-9 * scale, rtol=0)
    np.testing.assert_allclose(tt_i, tt_o, atol=1e-9 * scale, rtol=0)
    # non-trivial shear traction (about 2 min(mm, mc) |e| at most)
    assert np.abs(tt_o).max() > 0.5 * min(1.0, eta_inclusion)


# ----------------------------------------------------------------------------- pressure
@pytest.mark.parametrize("name", ["solcx", "solcx_eta1e3_xc03", "solkz", "solkz_B1"])
def test_zero_mean_pressure(name):
    sol, kw = CASES[name]
    g, wg = np.polynomial.legendre.leggauss(24)
    # split at the SolCx step, where p is discontinuous
    cuts = [0.0, kw.get("xc", 0.5), 1.0] if sol is solcx else [0.0, 1.0]
    xs, wx = [], []
    for a, b in zip(cuts[:-1], cuts[1:]):
        xs.append(0.5 * (b - a) * g + 0.5 * (a + b))
        wx.append(0.5 * (b - a) * wg)
    xs, wx = np.concatenate(xs), np.concatenate(wx)
    ys, wy = 0.5 * g + 0.5, 0.5 * wg
    X, Y = np.meshgrid(xs, ys)
    p = sol(X, Y, **kw)["p"]
    mean = np.einsum("i,ij,j->", wy, p, wx)
    assert abs(mean) < 1e-13 * np.abs(p).max()
    assert np.abs(p).max() > 1e-3  # not trivially zero


def test_solvi_pressure_published_facts():
    e, R = -1.0, 0.2
    mm, mc = 1.0, 1e3
    A = mm * (mc - mm) / (mc + mm)
    # zero inside the inclusion
    r = np.linspace(0.0, R * (1 - 1e-12), 21)[:, None]
    th = np.linspace(0, 2 * np.pi, 37)[None, :]
    assert np.all(solvi(r * np.cos(th), r * np.sin(th))["p"] == 0.0)
    # extremal at the interface, decaying outward like 1/r^2
    r = R * np.linspace(1.0 + 1e-12, 5.0, 200)[:, None]
    out = solvi(r * np.cos(th), r * np.sin(th))
    absp = np.abs(out["p"])
    assert np.argmax(absp.max(axis=1)) == 0
    assert np.all(np.diff(absp[:, 0]) < 0)
    # sign from the PDE: with e < 0 (shortening along x) the matrix is compressed
    # (p > 0) just outside the interface on the x axis, extended (p < 0) on the y axis
    eps = 1e-12
    p_x = solvi(R * (1 + eps), 0.0)["p"]
    p_y = solvi(0.0, R * (1 + eps))["p"]
    np.testing.assert_allclose(p_x, -4 * e * A, rtol=1e-10)
    np.testing.assert_allclose(p_y, 4 * e * A, rtol=1e-10)
    assert p_x > 0 > p_y
    # the stiff inclusion barely deforms: uniform strain rate 2 mm e / (mc + mm)
    ins = solvi(0.05, -0.1)
    np.testing.assert_allclose(ins["exx"], 2 * mm * e / (mc + mm), rtol=1e-14)
    e_in = 2 * mm * e / (mc + mm)
    np.testing.assert_allclose([ins["vx"], ins["vy"]], [e_in * 0.05, -e_in * -0.1], rtol=1e-14)


# ----------------------------------------------------------------------------- references
def test_solcx_uniform_viscosity_closed_form():
    """eta_a == eta_b: the flow is the single mode of the particular solution."""
    x, y = np.meshgrid(np.linspace(0, 1, 11), np.linspace(0, 1, 13))
    for eta in (1.0, 7.0):
        out = solcx(x, y, eta_a=eta, eta_b=eta, xc=0.4)
        k2 = 4 * np.pi**2
        np.testing.assert_allclose(out["vx"], -np.sin(np.pi * x) * np.cos(np.pi * y) / (k2 * eta), atol=1e-15)
        np.testing.assert_allclose(out["vy"], np.cos(np.pi * x) * np.sin(np.pi * y) / (k2 * eta), atol=1e-15)
        np.testing.assert_allclose(out["p"], -np.cos(np.pi * x) * np.cos(np.pi * y) / (2 * np.pi), atol=1e-14)


def test_buoyant_fluid_rises():
    # rho < 0 (light) at the bottom-left corner region of SolCx and at x = 0 for SolKz
    assert solcx(0.02, 0.5)["vy"] > 0
    assert solcx(0.02, 0.5, eta_b=1.0)["vy"] > 0
    assert solkz(0.0, 0.2)["vy"] > 0


def test_solkz_particular_solution_matches_underworld_coefficients():
    """Cross-check of conventions with the Underworld SolKz (as shipped in ASPECT's
    ``benchmarks/solkz/solkz.h`` and fieldstone's ``mms_solkz.py``, both with
    sigma = 1, km = 2, n = 3, B = ln(1e6)/2, body force (0, sin(2 z) cos(3 pi x)),
    z up). Their z velocity contains the particular part
    ``kn e^{-2 B z} (AA cos(km z) + BB sin(km z))``; the numbers below are
    ``kn * AA`` and ``kn * BB`` evaluated from their closed-form AA, BB. Ours is
    ``Im(a e^{(2i - 2B) z})`` with ``a = k^2 / C(2i - 2B)``, so ``Im a`` and
    ``Re a`` must agree. The homogeneous part is then fixed by the same boundary
    conditions (uniqueness), so this pins force sign, viscosity orientation and axes.
    """
    mod = solkz_mod
    _, _, _, _, a = mod._coefficients(mod.B_DEFAULT)
    np.testing.assert_allclose(a.imag, -7.100569227635778e-04, rtol=1e-12)
    np.testing.assert_allclose(a.real, 3.4338102927357556e-03, rtol=1e-12)
    # and the exponent of the particular solution is not a characteristic root
    assert abs(mod.characteristic(complex(-2 * mod.B_DEFAULT, 2.0))) > 1.0


def test_solkz_requires_nonzero_B():
    with pytest.raises(ValueError):
        solkz(0.5, 0.5, B=0.0)
