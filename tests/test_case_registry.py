"""The case registry drives every consumer: a case registered here shows up in the FD verify,
the finite-element solvers, the report's variants and the command line's choices."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fdmm.cli import build_parser, main
from fdmm.verification import cases
from fdmm.verification.analytic import solkz as analytic
from fdmm.verification.report.config import case_variants
from fdmm.verification.report.fe_runs import fe_resolutions
from fdmm.verification.report.config import ReportConfig


@pytest.fixture
def soft_solkz():
    """A throw-away case: SolKz with a viscosity contrast of e^2, two report variants."""
    base = cases.get("solkz")
    case = cases.register(cases.Case(
        name="softkz", title="SoftKz", description="SolKz with viscosity contrast e^2 (registry test)",
        domain=analytic.DOMAIN, defaults={"B": 1.0}, solution=analytic.solkz, eta=analytic.viscosity,
        rho=analytic.density, discontinuous=False, fe=base.fe, variants=({"B": 1.0}, {"B": 0.5}),
        param_symbols={"B": "B"}))
    yield case
    cases.unregister("softkz")
    assert "softkz" not in cases.available()


def test_builtins_are_registered_in_order():
    assert cases.available()[:3] == ["solcx", "solkz", "solvi"]
    assert cases.get("SolVI").boundary == "exact_velocity"
    with pytest.raises(cases.CaseError, match="unknown verification case 'nope'.*solcx, solkz, solvi"):
        cases.get("nope")
    with pytest.raises(cases.CaseError, match="unknown parameter"):
        cases.get("solkz").params(radius=1.0)


def test_boundary_is_checked():
    with pytest.raises(cases.CaseError, match="free_slip, exact_velocity"):
        cases.Case("x", "X", "", (0, 1, 0, 1), {}, analytic.solkz, analytic.viscosity, analytic.density,
                   boundary="dirichlet")


def test_a_registered_case_reaches_every_consumer(soft_solkz, capsys):
    assert "softkz" in cases.available()
    # the report's variants and FE resolutions
    keys = [v.key for v in case_variants()]
    assert "softkz-B1" in keys and "softkz-B0.5" in keys
    assert fe_resolutions(ReportConfig.quick(), soft_solkz) == [10, 20, 40]
    # the command line: help of verify, choices of crosscheck
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert "softkz" in sub.choices["verify"].format_help()
    assert "softkz" in next(a for a in sub.choices["crosscheck"]._actions if a.dest == "case").choices
    # the FD verify
    assert main(["verify", "softkz", "--nx", "11", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["case"] == "softkz" and out["params"] == {"B": 1.0} and out["errors"]["vx"]["L1"] < 1e-2
    # the finite elements
    from fdmm.verification import fe

    r = fe.solve("skfem", "softkz", 4)
    assert r["case"] == "softkz" and r["errors"]["vx"]["L2"] < 1e-2


def test_case_modules_import_numpy_only():
    """The DOLFINx script imports a case module without the rest of the package (no scipy, numba)."""
    import fdmm
    import fdmm.verification

    code = (
        "import sys, types, importlib\n"
        f"for name, path in (('fdmm', {str(Path(fdmm.__file__).parent)!r}), "
        f"('fdmm.verification', {str(Path(fdmm.verification.__file__).parent)!r})):\n"
        "    m = types.ModuleType(name); m.__path__ = [path]; sys.modules[name] = m\n"
        "for c in ('solcx', 'solkz', 'solvi'):\n"
        "    importlib.import_module('fdmm.verification.cases.' + c)\n"
        "heavy = [m for m in ('scipy', 'numba', 'matplotlib', 'skfem', 'fdmm.grid') if m in sys.modules]\n"
        "sys.exit(1 if heavy else 0)\n")
    proc = subprocess.run([sys.executable, "-I", "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
