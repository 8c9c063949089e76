"""PARDISO repeats itself bit for bit: the same solve twice, two processes, a restart (docs/solvers.md).

Before PARDISO's reproducible mode (``iparm[33]``) became fdmm's default, two identical runs of
the falling block with two threads differed already at step 1 (relative 1.6e-14) because MKL
schedules the parallel numerical factorisation dynamically. These tests run at 101 x 101 nodes,
where that factorisation has enough supernodes to be split between two threads, and with two
threads (``MKL_NUM_THREADS=2`` in the child processes). They skip without PARDISO (but the argument check).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from fdmm.checkpoint import load_checkpoint
from fdmm.grid import Grid
from fdmm.linalg.pardiso import PardisoSolver
from fdmm.output import read_csv
from fdmm.stokes import StokesSolver, density_at_velocity_points

from linalg_matrices import needs_pardiso

NODES = 101
# The falling block (contrast 1: with MKL's dynamic scheduling its runs differed from the first step,
# where the 1e27 block's happened to agree in three tries), few markers per cell (the solver is the point),
# no images or ParaView files; a checkpoint every 2 steps, so each run also refactorises with a
# reused analysis (step 2) and restarts the analysis at the checkpoint (as a restart must).
RUN = ["falling-block", "--set", f"domain.nx={NODES}", "--set", f"domain.ny={NODES}",
       "--set", "markers.per_cell=4", "--set", "solver.backend=pardiso", "--set", "output.png=false",
       "--set", "output.paraview=false", "--set", "output.checkpoint_every=2", "--quiet"]
TWO_THREADS = {"MKL_NUM_THREADS": "2", "OMP_NUM_THREADS": "2", "MKL_DYNAMIC": "FALSE"}
TIMING = {"t_properties", "t_to_grid", "t_solve", "t_energy", "t_to_markers", "t_advect", "t_population", "t_output"}


def _fdmm(args: list[str]) -> None:
    """``fdmm ARGS`` in a child process with two MKL/OpenMP threads."""
    code = "import sys; from fdmm.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {**os.environ, **TWO_THREADS}
    done = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]


def _markers(path):
    m = load_checkpoint(path).markers
    o = np.argsort(m.ids)
    return m.ids[o], m.x[o], m.y[o]


def _rows(folder):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in read_csv(folder / "diagnostics.csv")]


def _stokes_fields(grid: Grid):
    """A dense, 1e6 times stiffer square inclusion: the falling block's Stokes problem, dimensionless."""
    def block(X, Y):
        return (np.abs(X - 0.5) < 0.1) & (np.abs(Y - 0.8) < 0.1)

    eta_s = grid.sample(lambda X, Y: np.where(block(X, Y), 1e6, 1.0), "nodes")
    eta_n = grid.sample(lambda X, Y: np.where(block(X, Y), 1e6, 1.0), "centres")
    rho = grid.sample(lambda X, Y: np.where(block(X, Y), 1.1, 1.0), "nodes")
    return (eta_s, eta_n, *density_at_velocity_points(grid, rho))


def _solve(fields, solver: StokesSolver) -> np.ndarray:
    sol = solver.solve(*fields)
    return np.concatenate([sol.vx.ravel(), sol.vy.ravel(), sol.p.ravel()])


@needs_pardiso
def test_pardiso_stokes_solves_repeat_bit_for_bit():
    grid = Grid(NODES, NODES)
    fields = _stokes_fields(grid)
    first = StokesSolver(grid, backend="pardiso")
    a = _solve(fields, first)  # analysis + factorisation
    again = _solve(fields, first)  # factorisation with the analysis reused
    b = _solve(fields, StokesSolver(grid, backend="pardiso"))  # a second solver, a fresh analysis
    assert first.linear.cnr_threads >= 1 and first.linear.info["cnr_threads"] == first.linear.cnr_threads
    np.testing.assert_array_equal(a, again)
    np.testing.assert_array_equal(a, b)


@needs_pardiso
def test_the_split_changes_the_last_bits():
    # What makes the equality above mean something: the factorisation's split between threads
    # (iparm[33] = 2 or 4) changes the solution in its last bits, as MKL's dynamic scheduling
    # does from call to call; the split alone, not the threads that run it, fixes them.
    grid = Grid(NODES, NODES)
    fields = _stokes_fields(grid)
    x = {}
    for k in (2, 4):
        s = StokesSolver(grid, backend="pardiso")
        s.linear = PardisoSolver(symmetric=True, reproducible=k)
        x[k] = _solve(fields, s)
    assert not np.array_equal(x[2], x[4])
    np.testing.assert_allclose(x[2], x[4], rtol=0, atol=1e-10 * np.abs(x[2]).max())


@pytest.mark.parametrize("bad", [0, -1, 2.5, "yes", None])
def test_reproducible_must_be_a_bool_or_a_thread_count(bad):
    # checked before PARDISO is looked for, so this runs without it too
    with pytest.raises(ValueError, match="reproducible must be True, False or a thread count >= 1"):
        PardisoSolver(symmetric=True, reproducible=bad)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two runs in two processes (4 and 2 steps), and a restart of the first from its step-2 checkpoint."""
    root = tmp_path_factory.mktemp("reproducible")
    _fdmm(["run", *RUN, "--steps", "4", "--out", str(root / "one")])
    _fdmm(["run", *RUN, "--steps", "2", "--out", str(root / "two")])
    _fdmm(["run", "--restart", str(root / "one" / "checkpoint_000002.npz"), "--steps", "2",
           "--out", str(root / "restart"), "--quiet"])
    return root


@needs_pardiso
def test_two_processes_give_the_same_bits(runs):
    # step 1 analyses and factorises, step 2 refactorises with the analysis reused
    one, two = _markers(runs / "one" / "checkpoint_000002.npz"), _markers(runs / "two" / "checkpoint_000002.npz")
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a, b)
    assert _rows(runs / "one")[:2] == _rows(runs / "two")
    assert len(_rows(runs / "one")) == 4


@needs_pardiso
def test_a_restart_continues_bit_for_bit(runs):
    one = _markers(runs / "one" / "checkpoint_000004.npz")
    restarted = _markers(runs / "restart" / "checkpoint_000004.npz")
    for a, b in zip(one, restarted, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len(_rows(runs / "restart")) == 4
    assert _rows(runs / "one") == _rows(runs / "restart")
    # the markers moved: the comparison is not of an unchanged initial state
    start = _markers(runs / "one" / "checkpoint_000002.npz")
    assert not np.array_equal(start[2], one[2])
