"""``mpiexec -n 2 fdmm run``: results equal the serial run's, outputs are written once, and an error on
any rank ends every rank with its message (no hang).

Each test starts ``mpiexec`` from the environment's own MPI (the ``fdmm[mpi]`` extra puts MPICH's
``mpiexec`` beside the Python executable). Skipped where petsc4py or that ``mpiexec`` is missing;
``.ci/run`` installs the extra in a second environment and runs these tests there.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fdmm.linalg.petsc_ranks import probe

MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable))
pytestmark = [
    pytest.mark.skipif(probe() is not None, reason=f"petsc4py not available: {probe()}"),
    pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec beside this Python (pip install 'fdmm[mpi]')"),
]

#: Seconds any one MPI run may take here (a hang fails the test instead of the suite).
LIMIT_S = 120
MODEL = ["falling-block", "--set", "domain.nx=41", "--set", "domain.ny=41", "--steps", "5"]


def fdmm(ranks: int, args: list[str], cwd: Path, script: str | None = None) -> subprocess.CompletedProcess:
    """Run the fdmm command line on ``ranks`` ranks (or ``script``, which calls it) and wait for it."""
    if script is None:
        script = "import sys; from fdmm.cli import main; sys.exit(main())"
    cmd = [sys.executable, "-c", script, *args]
    if ranks > 1:
        cmd = [MPIEXEC, "-n", str(ranks), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=LIMIT_S, env=env)


def diagnostics(folder: Path) -> list[dict]:
    with open(folder / "diagnostics.csv") as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def test_two_ranks_equal_the_serial_run_and_write_once(tmp_path):
    serial = fdmm(1, ["run", *MODEL, "--set", "solver.backend=petsc", "--out", "serial"], tmp_path)
    assert serial.returncode == 0, serial.stderr
    parallel = fdmm(2, ["run", *MODEL, "--out", "two"], tmp_path)  # "auto" takes petsc under MPI
    assert parallel.returncode == 0, parallel.stderr
    assert parallel.stdout.count("finished at step 5") == 1  # only rank 0 reports
    a, b = diagnostics(tmp_path / "serial"), diagnostics(tmp_path / "two")
    assert [r["step"] for r in b] == ["1", "2", "3", "4", "5"]
    for ra, rb in zip(a, b):
        assert abs(float(ra["vrms"]) - float(rb["vrms"])) <= 1e-8 * float(ra["vrms"]), (ra["vrms"], rb["vrms"])
    written = sorted(p.name for p in (tmp_path / "two").iterdir())
    assert written == sorted(p.name for p in (tmp_path / "serial").iterdir())


def test_two_ranks_iterative(tmp_path):
    out = fdmm(2, ["verify", "solcx", "--nx", "41", "--backend", "petsc-iterative", "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert '"backend": "petsc-iterative"' in out.stdout or "petsc-iterative" in out.stdout


def test_error_inside_a_solve_on_rank_1_ends_both_ranks_with_its_message(tmp_path):
    # rank 0 is inside the collective factorisation when rank 1 fails: only an abort can end it
    script = textwrap.dedent("""
        import sys
        from fdmm import parallel
        from fdmm.linalg import petsc_ranks
        from fdmm.cli import main
        if parallel.rank() == 1:
            def broken(self, *args, **kwargs):
                raise RuntimeError("injected failure on rank 1")
            petsc_ranks._Part.setup = broken
        sys.exit(main())
    """)
    out = fdmm(2, ["run", *MODEL, "--out", "broken"], tmp_path, script)
    assert out.returncode != 0
    assert "fdmm (rank 1 of 2): error: RuntimeError: injected failure on rank 1" in out.stderr, out.stderr
    assert not (tmp_path / "broken" / "diagnostics.csv").exists() or len(diagnostics(tmp_path / "broken")) == 0


def test_fatal_error_on_a_waiting_rank_aborts_every_rank_with_its_message(tmp_path):
    script = textwrap.dedent("""
        import sys
        from fdmm import parallel
        from fdmm.cli import main
        if parallel.rank() == 1:
            import fdmm.linalg.petsc_ranks
            def broken(payload):
                raise MemoryError("injected: rank 1 ran out of memory")
            parallel.register("petsc.setup", broken)
        sys.exit(main())
    """)
    out = fdmm(2, ["run", *MODEL, "--out", "fatal"], tmp_path, script)
    assert out.returncode != 0
    assert "fdmm (rank 1 of 2): error: MemoryError: injected: rank 1 ran out of memory" in out.stderr, out.stderr


def test_bad_input_on_rank_0_ends_both_ranks(tmp_path):
    out = fdmm(2, ["run", *MODEL, "--set", "domain.nx=1"], tmp_path)
    assert out.returncode == 2
    assert out.stderr.count("domain.nx") >= 1


def test_a_solver_failure_all_ranks_see_is_reported_once_by_rank_0(tmp_path):
    out = fdmm(2, ["run", *MODEL, "--set", "solver.backend=petsc-iterative", "--set", "solver.petsc.ksp_max_it=3",
                   "--out", "unconverged"], tmp_path)
    assert out.returncode == 1, out.stderr
    assert out.stderr.count("DIVERGED_MAX_IT after 3 iteration(s)") == 1, out.stderr
    assert "MPI_Abort" not in out.stderr  # an orderly stop: rank 0 released rank 1
