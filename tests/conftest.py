"""Shared fixtures: small versions of the built-in models; the linear solvers' test system; the quick report.

The quick verification report (``fdmm report --quick``, read by ``tests/test_report.py``) is the
longest single item of the suite; it starts in a subprocess as soon as collection finishes, so
that it runs beside the other tests instead of after them.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pytest

from fdmm.config import ModelConfig, load_model


def _small(name: str, extra: Sequence[str] = (), *, nodes: int = 13, per_cell: int = 9,
           layout: str = "regular") -> ModelConfig:
    base = [f"domain.nx={nodes}", f"domain.ny={nodes}", f"markers.per_cell={per_cell}", f"markers.layout={layout}"]
    return load_model(name, overrides=base + list(extra))


@pytest.fixture
def small_config() -> Callable[..., ModelConfig]:
    """``small_config(name, extra=(), *, nodes=13, per_cell=9, layout="regular")``: a built-in model on a
    coarse grid with few markers, ``extra`` ``--set`` overrides applied after those."""
    return _small


@pytest.fixture(scope="module")
def system():
    """``(A, nu, x, b)``: the saddle-point test matrix of ``tests/linalg_matrices.py``, its velocity-block size,
    a random solution and ``b = A x``."""
    from linalg_matrices import saddle_point

    A, nu = saddle_point()
    x = np.random.default_rng(1).standard_normal(A.shape[0])
    return A, nu, x, A @ x


_QUICK_REPORT: dict = {}


def _start_quick_report() -> None:
    work = Path(tempfile.mkdtemp(prefix="fdmm-quick-report-"))
    logs = (open(work / "stdout.txt", "w"), open(work / "stderr.txt", "w"))
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "fdmm.cli", "report", "--quick", "--out", str(work / "report")],
                            stdout=logs[0], stderr=logs[1], text=True)
    _QUICK_REPORT.update(work=work, proc=proc, t0=t0, logs=logs)

    def finished():  # the report's own wall time, whenever the fixture asks
        proc.wait()
        _QUICK_REPORT["t1"] = time.perf_counter()

    threading.Thread(target=finished, daemon=True).start()


def pytest_collection_finish(session):
    """Start the quick report in the background when a test that reads it was collected."""
    if any("quick_report" in getattr(item, "fixturenames", ()) for item in session.items):
        _start_quick_report()


def pytest_sessionfinish(session, exitstatus):
    started = _QUICK_REPORT.get("proc")
    if started is not None:
        if started.poll() is None:
            started.kill()
            started.wait()
        for fh in _QUICK_REPORT["logs"]:
            fh.close()
        shutil.rmtree(_QUICK_REPORT["work"], ignore_errors=True)


@pytest.fixture(scope="session")
def quick_report():
    """``{"out", "proc", "wall"}`` of ``fdmm report --quick``, started at collection and waited for here.

    ``proc`` has ``returncode``, ``stdout`` and ``stderr``; ``wall`` is the report's own wall time (s).
    """
    if "proc" not in _QUICK_REPORT:
        _start_quick_report()
    proc = _QUICK_REPORT["proc"]
    proc.wait(timeout=900)
    while "t1" not in _QUICK_REPORT:  # the waiting thread records the end a moment later
        time.sleep(0.01)
    for fh in _QUICK_REPORT["logs"]:
        fh.flush()
    work = _QUICK_REPORT["work"]
    done = subprocess.CompletedProcess(proc.args, proc.returncode, (work / "stdout.txt").read_text(),
                                       (work / "stderr.txt").read_text())
    return {"out": work / "report", "proc": done, "wall": _QUICK_REPORT["t1"] - _QUICK_REPORT["t0"]}
