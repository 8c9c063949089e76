"""DOLFINx Q2 x DPC1 solver (subprocess under the system Python) and its agreement with scikit-fem."""

import shutil
import sys
import textwrap

import numpy as np
import pytest

from fdmm.verification.fe import fenicsx_runner as fr
from fdmm.verification.cases import get as get_case
from fdmm.verification.fe.meshes import fitted_slope
from fdmm.verification.fe.skfem_q2p1 import solve as skfem_solve

OK, REASON = fr.available()
needs_dolfinx = pytest.mark.skipif(not OK, reason=f"DOLFINx unavailable: {REASON}")

NS = (8, 16, 32)
RNG = np.random.default_rng(7)
SOLVI_PTS = (RNG.uniform(-1, 1, 400), RNG.uniform(-1, 1, 400))


@pytest.fixture(scope="module")
def solkz_runs():
    return {n: fr.solve("solkz", n) for n in NS}


@needs_dolfinx
def test_solkz_converges_at_q2p1_orders(solkz_runs):
    ns = sorted(solkz_runs)
    s = {k: fitted_slope(ns, [solkz_runs[n]["errors"][k]["L2"] for n in ns]) for k in ("vx", "vy", "p")}
    # measured (8, 16, 32): vx 2.68, vy 2.95, p 1.93, the same as scikit-fem
    assert s["vx"] >= 2.6 and s["vy"] >= 2.85 and s["p"] >= 1.85, s


@needs_dolfinx
def test_solkz_matches_skfem_errors(solkz_runs):
    # same elements, same quadrature, same pressure space on rectangles: same numbers
    e_fx = solkz_runs[16]["errors"]
    e_sk = skfem_solve("solkz", 16).errors()
    for k in e_fx:
        for nrm in e_fx[k]:
            assert e_fx[k][nrm] == pytest.approx(e_sk[k][nrm], rel=1e-6)


@needs_dolfinx
def test_free_slip_zero_mean_and_materials(solkz_runs):
    r = solkz_runs[8]
    assert r["boundary_max"] == 0.0
    assert abs(r["pressure_mean"]) < 1e-14
    case = get_case("solkz")
    q = r["quadrature"]
    assert np.sum(q["qw"]) == pytest.approx(1.0, abs=1e-13)
    # the script's own material definitions agree with verification.analytic
    np.testing.assert_allclose(q["qeta"], case.viscosity(q["qx"], q["qy"]), rtol=1e-12)
    np.testing.assert_allclose(q["qrho"], case.density(q["qx"], q["qy"]), atol=1e-14)
    assert set(r["timings"]) >= {"import", "jit", "solve", "wall", "startup", "transfer"}


@needs_dolfinx
def test_solcx_fitted_mesh_errors_small():
    r = fr.solve("solcx", 32, conforming=True)
    e = r["errors"]
    # measured at 32 x 32 (identical to scikit-fem): L2 vx 8.04e-8, vy 1.92e-7, p 9.22e-5
    assert e["vx"]["L2"] < 1.2e-7 and e["vy"]["L2"] < 3e-7 and e["p"]["L2"] < 1.4e-4, e
    assert e["vx"]["Linf"] < 8e-7 and e["vy"]["Linf"] < 1.5e-6 and e["p"]["Linf"] < 1e-3, e
    assert r["boundary_max"] == 0.0
    q = r["quadrature"]
    case = get_case("solcx")
    np.testing.assert_array_equal(q["qeta"], case.viscosity(q["qx"], q["qy"]))
    np.testing.assert_allclose(q["qrho"], case.density(q["qx"], q["qy"]), atol=1e-14)


@needs_dolfinx
def test_solvi_agrees_with_skfem_on_sampled_viscosity_mesh():
    n = 16
    r = fr.solve("solvi", n, points=SOLVI_PTS)
    sk = skfem_solve("solvi", n)
    v_sk = sk.evaluate(*SOLVI_PTS)
    ex = get_case("solvi").exact(*SOLVI_PTS)
    assert r["boundary_max"] < 1e-14
    np.testing.assert_array_equal(r["quadrature"]["qeta"],
                                  get_case("solvi").viscosity(r["quadrature"]["qx"],
                                                              r["quadrature"]["qy"]))
    for k in ("vx", "vy", "p"):
        a, b, ref = r["points"][k], v_sk[k], ex[k]
        if k == "p":
            ref = ref - ref.mean()
            a, b = a - a.mean(), b - b.mean()
        diff = np.max(np.abs(a - b))
        err = min(np.max(np.abs(a - ref)), np.max(np.abs(b - ref)))
        assert diff <= err, (k, diff, err)
        # the same discretisation: agreement far below the error
        assert diff <= 1e-6 * max(1.0, np.max(np.abs(ref))), (k, diff)


@needs_dolfinx
def test_solvi_fitted_mesh_agrees_with_skfem():
    n = 16
    r = fr.solve("solvi", n, conforming=True, points=SOLVI_PTS)
    ex = get_case("solvi").exact(*SOLVI_PTS)
    inside = r["points"]
    assert not np.any(np.isnan(inside["vx"]))
    # DPC1 is the mapped P-1: equal to scikit-fem's mapped variant
    mapped = skfem_solve("solvi", n, conforming=True, pressure="mapped")
    for k in ("vx", "vy", "p"):
        assert r["errors"][k]["L2"] == pytest.approx(mapped.errors()[k]["L2"], rel=1e-6)
    # and within discretisation error of the (default) physical P-1
    phys = skfem_solve("solvi", n, conforming=True)
    v_ph = phys.evaluate(*SOLVI_PTS)
    for k in ("vx", "vy", "p"):
        a, b, ref = inside[k], v_ph[k], ex[k]
        if k == "p":
            ref = ref - ref.mean()
            a, b = a - a.mean(), b - b.mean()
        diff = np.max(np.abs(a - b))
        err = max(np.max(np.abs(a - ref)), np.max(np.abs(b - ref)))
        assert diff <= err, (k, diff, err)
        l2_fx, l2_sk = r["errors"][k]["L2"], phys.errors()[k]["L2"]
        assert np.sqrt(np.mean((a - b) ** 2)) <= 2 * max(l2_fx, l2_sk), k


@needs_dolfinx
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not installed")
def test_two_mpi_ranks_give_the_serial_answer(solkz_runs):
    pts = (np.array([0.1, 0.53, 0.9, 2.0]), np.array([0.2, 0.47, 0.7, 0.5]))  # off cell edges
    r1 = fr.solve("solkz", 8, points=pts)
    r2 = fr.solve("solkz", 8, mpi_ranks=2, points=pts)
    assert r2["mpi_ranks"] == 2 and r2["ncells"] == 64
    for k in r1["errors"]:
        assert r2["errors"][k]["L2"] == pytest.approx(r1["errors"][k]["L2"], rel=1e-8)
    for k in ("vx", "vy", "p"):
        np.testing.assert_allclose(r2["points"][k][:3], r1["points"][k][:3], rtol=1e-7, atol=1e-14)
        assert np.isnan(r2["points"][k][3])


def _fake_script(tmp_path, body):
    script = tmp_path / "fake.py"
    script.write_text(textwrap.dedent(body))
    return script


@needs_dolfinx
def test_failure_carries_stderr_tail(tmp_path, monkeypatch):
    script = _fake_script(tmp_path, """
        import sys
        print("something went wrong in the solver", file=sys.stderr)
        sys.exit(3)
    """)
    monkeypatch.setattr(fr, "SCRIPT", script)
    with pytest.raises(fr.FEniCSxError, match="(?s)exit code 3.*something went wrong"):
        fr.solve("solkz", 4)


@needs_dolfinx
def test_timeout_is_reported(tmp_path, monkeypatch):
    script = _fake_script(tmp_path, """
        import time
        time.sleep(30)
    """)
    monkeypatch.setattr(fr, "SCRIPT", script)
    with pytest.raises(fr.FEniCSxError, match="timed out"):
        fr.solve("solkz", 4, timeout=1.0)


def test_unavailable_interpreter_is_reported(monkeypatch):
    monkeypatch.setenv("FDMM_FENICSX_PYTHON", "/nonexistent/python3")
    ok, reason = fr.available()
    assert not ok and "not found" in reason
    with pytest.raises(fr.FEniCSxError, match="unavailable"):
        fr.solve("solkz", 4)
    # the venv interpreter has no DOLFINx (numpy 2 ABI): reported, not raised
    monkeypatch.setenv("FDMM_FENICSX_PYTHON", sys.executable)
    ok, reason = fr.available()
    assert not ok and "dolfinx" in reason.lower()


@needs_dolfinx
def test_backend_dispatcher_fenicsx(solkz_runs):
    import fdmm.verification.fe as fe

    r = fe.solve("fenicsx", "solkz", 8, points=(np.array([0.3]), np.array([0.6])))
    assert r["backend"] == "fenicsx" and r["solution"] is None
    assert r["errors"]["vx"]["L2"] == pytest.approx(solkz_runs[8]["errors"]["vx"]["L2"], rel=1e-10)
    s = fe.solve("skfem", "solkz", 8, points=(np.array([0.3]), np.array([0.6])))
    assert r["points"]["vx"][0] == pytest.approx(s["points"]["vx"][0], rel=1e-8)
