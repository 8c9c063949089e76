"""Thread counts by problem size (fdmm.threads): the choice, its overrides, and PARDISO surviving a change."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numba
import pytest

from fdmm import linalg, threads
from fdmm.cli import main
from fdmm.config import load_model
from fdmm.stepping import Model

SMALL = 32 * 32
LARGE = threads.SERIAL_BELOW_CELLS


@pytest.fixture(autouse=True)
def _clean(monkeypatch):
    for var in (threads.ENV_VAR, *threads.NUMBA_VARS, *threads.MKL_VARS):
        monkeypatch.delenv(var, raising=False)
    threads.request(None)
    yield
    threads.request(None)
    for var in (threads.ENV_VAR, *threads.NUMBA_VARS, *threads.MKL_VARS):
        monkeypatch.delenv(var, raising=False)
    threads.configure(SMALL)


def test_small_grids_get_one_thread_and_large_ones_every_core():
    small, large = threads.choose(SMALL), threads.choose(LARGE)
    assert (small.numba, small.mkl) == (1, 1) and "below" in small.reason
    assert (large.numba, large.mkl) == (threads.cores(), threads.cores()) and "per core" in large.reason
    assert threads.choose(LARGE - 1).numba == 1


def test_configure_applies_the_choice_to_numba():
    chosen = threads.configure(SMALL)
    assert chosen.numba == 1 == numba.get_num_threads()
    big = threads.configure(LARGE)
    assert big.numba == numba.get_num_threads() == min(threads.cores(), numba.config.NUMBA_NUM_THREADS)


@pytest.mark.skipif("pardiso" not in linalg.available_backends(), reason="MKL is not installed")
def test_configure_applies_the_choice_to_mkl():
    threads.configure(SMALL)
    assert threads.current()["mkl"] == 1
    threads.request(2)
    assert threads.configure(SMALL).mkl == 2 == threads.current()["mkl"]


def test_the_environment_and_the_command_line_win_in_that_order(monkeypatch):
    monkeypatch.setenv(threads.ENV_VAR, "3")
    assert threads.choose(SMALL) == threads.Choice(3, 3, threads.ENV_VAR)
    threads.request(2)
    assert threads.choose(LARGE) == threads.Choice(2, 2, "--threads")


def test_a_library_variable_leaves_that_library_alone(monkeypatch):
    monkeypatch.setenv("MKL_NUM_THREADS", "2")
    chosen = threads.choose(SMALL)
    assert chosen.numba == 1 and chosen.mkl is None and "MKL_NUM_THREADS as set" in chosen.reason
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    assert threads.choose(SMALL).numba is None


@pytest.mark.parametrize("value", ["0", "two", "-1", "1.5"])
def test_a_bad_thread_count_names_where_it_came_from(monkeypatch, value):
    monkeypatch.setenv(threads.ENV_VAR, value)
    with pytest.raises(threads.ThreadsError, match=f"{threads.ENV_VAR} must be a whole number >= 1"):
        threads.choose(SMALL)
    with pytest.raises(threads.ThreadsError, match="--threads"):
        threads.request(value)


def test_a_model_records_what_it_chose():
    model = Model(load_model("falling-block", overrides=["domain.nx=21", "domain.ny=21"]))
    assert model.threads.numba == 1 and "400 cells" in model.threads.reason
    assert "1 thread(s)" in model.threads.describe()


def test_the_command_line_refuses_a_bad_count(capsys, tmp_path, monkeypatch):
    with pytest.raises(SystemExit) as info:
        main(["run", "falling-block", "--threads", "0", "--out", str(tmp_path / "o")])
    assert info.value.code == 2 and "--threads: expected a whole number >= 1" in capsys.readouterr().err
    monkeypatch.setenv(threads.ENV_VAR, "many")
    assert main(["run", "falling-block", "--steps", "1", "--set", "domain.nx=11", "--set", "domain.ny=11",
                 "--out", str(tmp_path / "o2"), "--quiet"]) == 2
    assert "FDMM_THREADS must be a whole number >= 1" in capsys.readouterr().err


@pytest.mark.skipif("pardiso" not in linalg.available_backends(), reason="PARDISO is not installed")
def test_pardiso_survives_fewer_threads_than_its_analysis_had():
    # MKL crashes (a segmentation fault) in a numerical factorisation on fewer threads than the
    # analysis: a child process, so that a regression fails this test and not the whole run
    script = textwrap.dedent("""
        from fdmm import threads
        from fdmm.linalg.pardiso import PardisoSolver
        from fdmm.stokes import StokesAssembler
        from fdmm.verification.cases import get
        from fdmm.verification.fd import grid_materials
        case = get("solcx"); grid = case.grid(41); m = grid_materials(case, grid, "point")
        system = StokesAssembler(grid).assemble(m["eta_s"], m["eta_n"], m["rho_vx"], m["rho_vy"])
        A, sc = system.equilibrated()
        threads.request(2); threads.configure(1)
        solver = PardisoSolver(symmetric=True)
        solver.factorize(A); solver.solve(sc * system.rhs)
        threads.request(1); threads.configure(1)
        solver.refactorize(A); solver.solve(sc * system.rhs)
        print("reanalysed", solver.counts.get("reanalyse", 0), solver.counts["analyse"])
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    assert "reanalysed 1 2" in out.stdout
