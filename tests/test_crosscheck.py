"""`fdmm crosscheck`: FD vs FE vs analytic, one JSON object."""

import json

import pytest

from fdmm.cli import main
from fdmm.verification import fe


def test_crosscheck_json_shape_and_agreement(capsys):
    assert main(["crosscheck", "solkz", "--fe", "skfem", "--nx", "41", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["case"] == "solkz" and out["fe"] == "skfem" and out["nx"] == 41 and out["ne"] == 20
    for key in ("errors", "fd_errors", "fd_vs_fe"):
        for field in ("vx", "vy", "p"):
            assert set(out[key][field]) == {"L1", "L2", "Linf"}
    # Both discretisations converge to the same solution: their difference is no larger than
    # the sum of their errors against the analytic one (a triangle inequality on the L1 norms).
    for field in ("vx", "vy"):
        d = out["fd_vs_fe"][field]["L1"]
        assert d <= 1.5 * (out["errors"][field]["L1"] + out["fd_errors"][field]["L1"])


def test_crosscheck_solcx_conforming_fe_beats_fd(capsys):
    # Q2P-1 on a mesh with a node line at the viscosity step is third/second order (docs/fe-crosscheck.md):
    # at 20 x 20 cells its velocity error is already below the FD error at 41 x 41 nodes.
    assert main(["crosscheck", "solcx", "--nx", "41", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["conforming"] is True
    assert out["errors"]["vx"]["L1"] < out["fd_errors"]["vx"]["L1"]


@pytest.mark.skipif(not fe.available("fenicsx")[0], reason="DOLFINx (python3-dolfinx-real) not installed")
def test_crosscheck_fenicsx_matches_skfem(capsys):
    assert main(["crosscheck", "solkz", "--fe", "fenicsx", "--nx", "21", "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["crosscheck", "solkz", "--fe", "skfem", "--nx", "21", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    for field in ("vx", "vy", "p"):
        assert a["errors"][field]["L2"] == pytest.approx(b["errors"][field]["L2"], rel=1e-6)


@pytest.mark.parametrize("backend", ["skfem", "fenicsx"])
def test_conforming_fe_at_32_beats_fd_at_101_on_solcx(backend):
    # The criterion. Measured (L1, FE at 32 x 32 cells, conforming mesh): vx 3.7e-8, vy 9.7e-8,
    # p 6.6e-5; FD at 101 x 101 nodes with point-sampled viscosity: 1.6e-5, 3.1e-5, 7.3e-4; with the
    # default harmonic control-volume sampling 6.4e-7, 1.0e-6, 1.3e-5. The FE solution wins every field
    # against point sampling, and velocity (by 17x) against harmonic sampling, whose SolCx pressure is
    # second order and 5x below the FE pressure here (docs/fe-crosscheck.md).
    ok, reason = fe.available(backend)
    if not ok:
        pytest.skip(reason)
    from fdmm.verification.fd import run_case

    r = fe.solve(backend, "solcx", 32, conforming=True)
    point = run_case("solcx", 101, sampling="point")[0]["errors"]
    harmonic = run_case("solcx", 101, sampling="harmonic")[0]["errors"]
    for field in ("vx", "vy", "p"):
        assert r["errors"][field]["L1"] < point[field]["L1"], field
    for field in ("vx", "vy"):
        assert r["errors"][field]["L1"] < harmonic[field]["L1"], field
