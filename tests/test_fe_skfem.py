"""scikit-fem Q2P-1 solver: convergence orders, interface-fitted meshes, boundary checks."""

import numpy as np
import pytest

from fdmm.verification.cases import get as get_case
from fdmm.verification.fe.meshes import case_mesh, fitted_slope, quadrature_errors, solvi_fitted_mesh, structured_mesh
from fdmm.verification.fe.skfem_q2p1 import solve

NS = (8, 16, 32)


@pytest.fixture(scope="module")
def solkz_runs():
    return {n: solve("solkz", n) for n in NS}


@pytest.fixture(scope="module")
def solcx_fitted_runs():
    return {n: solve("solcx", n, conforming=True) for n in NS}


def _slopes(runs, field="L2"):
    ns = sorted(runs)
    errs = {n: runs[n].errors() for n in ns}
    return {k: fitted_slope(ns, [errs[n][k][field] for n in ns]) for k in ("vx", "vy", "p")}


def test_solkz_converges_at_q2p1_orders(solkz_runs):
    # measured (8, 16, 32): vx 2.68, vy 2.95, p 1.93 (L2); 3 and 2 asymptotically
    s = _slopes(solkz_runs)
    assert s["vx"] >= 2.6 and s["vy"] >= 2.85, s
    assert s["p"] >= 1.85, s


def test_solcx_fitted_mesh_is_optimal_and_small(solcx_fitted_runs):
    # measured (8, 16, 32): vx 3.00, vy 2.99, p 2.00
    s = _slopes(solcx_fitted_runs)
    assert min(s["vx"], s["vy"]) >= 2.9 and s["p"] >= 1.9, s
    e = solcx_fitted_runs[32].errors()
    # measured at 32 x 32: L2 vx 8.04e-8, vy 1.92e-7, p 9.22e-5; Linf p 6.8e-4
    assert e["vx"]["L2"] < 1.2e-7 and e["vy"]["L2"] < 3e-7 and e["p"]["L2"] < 1.4e-4, e
    assert e["vx"]["Linf"] < 8e-7 and e["vy"]["Linf"] < 1.5e-6 and e["p"]["Linf"] < 1e-3, e
    for k in e:
        assert e[k]["L1"] <= e[k]["L2"] <= e[k]["Linf"]


def test_solcx_sampled_viscosity_is_first_order():
    # the step cuts cells (odd n): interface error dominates, about first order
    runs = {n: solve("solcx", n) for n in (9, 17, 33)}
    s = _slopes(runs)
    assert 0.6 <= s["vx"] <= 1.3 and 0.5 <= s["p"] <= 1.3, s
    assert runs[33].errors()["vx"]["L2"] > 10 * solve("solcx", 32, conforming=True).errors()["vx"]["L2"]


def test_conforming_solcx_needs_step_on_grid_line():
    with pytest.raises(ValueError, match="grid line"):
        solve("solcx", 9, conforming=True)


def test_free_slip_and_zero_mean_pressure(solkz_runs):
    sol = solkz_runs[8]
    assert sol.boundary_normal_velocity() == 0.0
    assert abs(sol.pressure_mean()) < 1e-14
    t = np.linspace(0.0, 1.0, 41)
    left, right = sol.evaluate(0.0 * t, t), sol.evaluate(1.0 + 0.0 * t, t)
    bottom, top = sol.evaluate(t, 0.0 * t), sol.evaluate(t, 1.0 + 0.0 * t)
    assert np.max(np.abs(left["vx"])) < 1e-15 and np.max(np.abs(right["vx"])) < 1e-15
    assert np.max(np.abs(bottom["vy"])) < 1e-15 and np.max(np.abs(top["vy"])) < 1e-15
    # the tangential component is free (not forced to zero) and follows the analytic one
    ex = sol.case.exact(t, 0.0 * t, **sol.params)["vx"]
    fine = solkz_runs[32].evaluate(t, 0.0 * t)["vx"]
    assert np.max(np.abs(ex)) > 1e-4
    assert np.max(np.abs(fine - ex)) < 0.01 * np.max(np.abs(ex))


def test_pressure_bases_agree_on_rectangles():
    a = solve("solkz", 8)
    b = solve("solkz", 8, pressure="mapped")
    pts = np.random.default_rng(0).uniform(0, 1, (2, 200))
    va, vb = a.evaluate(*pts), b.evaluate(*pts)
    for k in ("vx", "vy", "p"):
        assert np.allclose(va[k], vb[k], rtol=1e-8, atol=1e-12 * np.max(np.abs(va[k])))
    with pytest.raises(ValueError):
        solve("solkz", 4, pressure="nope")


def test_evaluate_matches_quadrature_values_and_shapes():
    sol = solve("solvi", 8, conforming=True)
    q = sol.quadrature_values(4)
    idx = np.arange(0, q["x"].size, 5)
    v = sol.evaluate(q["x"][idx], q["y"][idx])
    for k in ("vx", "vy", "p"):
        np.testing.assert_allclose(v[k], q[k][idx], rtol=1e-10, atol=1e-12)
    out = sol.evaluate(np.zeros((2, 3)), np.zeros((2, 3)))
    assert out["vx"].shape == (2, 3)
    assert np.isnan(sol.evaluate(1.5, 0.0)["vx"])


def test_solvi_dirichlet_boundary_and_fitted_convergence():
    runs = {n: solve("solvi", n, conforming=True) for n in (8, 16, 32)}
    assert runs[8].boundary_normal_velocity() < 1e-14
    assert abs(runs[8].pressure_mean()) < 1e-12
    s = _slopes(runs)
    # measured: vx 3.13, p 2.10 on the circle-fitted, graded mesh
    assert s["vx"] >= 2.9 and s["p"] >= 1.9, s
    # the sampled-viscosity uniform mesh is far worse at a similar number of cells
    e_fit = runs[16].errors()
    e_uni = solve("solvi", 16).errors()
    assert e_fit["vx"]["L2"] * 20 < e_uni["vx"]["L2"]
    assert e_fit["p"]["L2"] * 20 < e_uni["p"]["L2"]


def test_fitted_mesh_geometry():
    m = solvi_fitted_mesh(16, radius=0.2)
    sol = solve("solvi", 16, conforming=True)
    q = sol.quadrature_values(6)
    assert abs(q["w"].sum() - 4.0) < 1e-12
    r = np.hypot(q["x"], q["y"]).reshape(m.ncells, -1)
    assert np.all(r[m.region == 1] < 0.2) and np.all(r[m.region == 0] > 0.2)
    # interface edges: all three nodes on the circle
    rn = np.hypot(*m.nodes.T)
    assert np.sum(np.abs(rn - 0.2) < 1e-12) == 4 * 2 * (16 // 2)
    # each node of the outer boundary is uniformly spaced, as for the structured mesh
    bn = m.boundary_nodes((-1, 1, -1, 1))
    assert len(bn) == 4 * 2 * (16 // 2)


def test_meshes_and_case_table():
    m = structured_mesh((0, 2, 0, 1), 4, 2)
    assert m.ncells == 8 and m.nodes.shape == (9 * 5, 2)
    assert np.allclose(m.nodes[m.cells[5, 4]], [0.75, 0.75])
    with pytest.raises(ValueError, match="unknown verification case"):
        get_case("solxx")
    with pytest.raises(ValueError, match="unknown parameter"):
        solve("solkz", 4, eta_b=3.0)
    cm = case_mesh(get_case("solcx"), 4, conforming=True)
    assert cm.region.tolist() == [0, 0, 1, 1] * 4


def test_quadrature_errors_of_exact_fields_vanish():
    case = get_case("solvi")
    sol = solve("solvi", 4)
    q = sol.quadrature_values()
    ex = case.exact(q["x"], q["y"], **sol.params)
    e = quadrature_errors(case, q["x"], q["y"], q["w"], ex["vx"], ex["vy"], ex["p"] + 3.0,
                          **sol.params)
    assert all(e[k][n] < 1e-13 for k in e for n in e[k])


def test_case_parameters_are_used():
    soft = solve("solcx", 8, conforming=True, eta_b=1.0)
    stiff = solve("solcx", 8, conforming=True)
    assert soft.errors()["vx"]["L2"] < 1e-4
    pts = (np.array([0.75]), np.array([0.5]))
    assert abs(soft.evaluate(*pts)["vy"][0]) > 100 * abs(stiff.evaluate(*pts)["vy"][0])


def test_backend_dispatcher_skfem():
    import fdmm.verification.fe as fe

    assert fe.available("skfem")[0]
    r = fe.solve("skfem", "solkz", 8, points=(np.array([0.3]), np.array([0.6])))
    assert r["backend"] == "skfem" and r["errors"]["vx"]["L2"] < 2e-6
    assert r["points"]["vx"].shape == (1,) and r["boundary_max"] == 0.0
    with pytest.raises(ValueError, match="backend"):
        fe.solve("nope", "solkz", 8)
