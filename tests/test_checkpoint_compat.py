"""Checkpoints written before the re-layout still load and continue as the old run did.

The data (``tests/data/checkpoint_v1/``, see its README) were written by the code of
commit 986dc04 with SuperLU, whose solves repeat bit for bit; continuing them gave the very
rows the uninterrupted old run wrote, bit for bit, until the Stokes solve's two refinement
loops (the backend's and the one on the unscaled system) became one: the iterates differ in
the last digits since. So the continued rows must now equal the old run's in every text and
integer column and agree to ``RTOL`` in the others (measured worst: 7.6e-11, vrms of
falling-block-1e27; 2.6e-14 with the energy equation), and the Stokes residual column, which
measures the refinement itself, must stay below the solver's ``residual_tol`` in both. A
restart that lost part of the state (a marker field, the time, the random generator) differs
far more than that. A checkpoint of another format version is refused with a message naming
both versions.

The old run's ``vrms`` column is the cell-centre average (``vrms("centres")``, the definition
before the staggered quadrature); the continued run is made to write that one so the column
still tells whether the flow is the old run's. Likewise the old run carried the temperature change
to the markers by plain interpolation (``markers.increment_correction = 0``, the default before the
correction sweeps); the continued run is given that setting.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from fdmm.checkpoint import VERSION, CheckpointError, load_checkpoint
from fdmm.runner import Runner
from fdmm.stokes import StokesSolution

DATA = Path(__file__).parent / "data" / "checkpoint_v1"


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:  # diagnostics.csv's first line, "# units: ...", is a comment
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


RTOL = 1e-9
RESIDUAL_TOL = 1e-10  # fdmm.stokes.StokesSolver's default residual_tol


def _same(key: str, old: str, new: str) -> bool:
    if key == "stokes_residual":
        return float(old) <= RESIDUAL_TOL and float(new) <= RESIDUAL_TOL
    try:
        a, b = float(old), float(new)
    except ValueError:
        return old == new
    if old.lstrip("-").isdigit():  # counts and steps: exactly
        return old == new
    return abs(a - b) <= RTOL * abs(a) or a == b


@pytest.mark.parametrize("model", ["falling-block-1e27", "falling-block-thermal"])
def test_old_checkpoint_continues_as_the_old_run_did(model, tmp_path, monkeypatch):
    centres = StokesSolution.vrms
    monkeypatch.setattr(StokesSolution, "vrms", lambda self, quadrature="centres": centres(self, quadrature))
    shutil.copy(DATA / model / "checkpoint_000003.npz", tmp_path)
    runner = Runner.from_checkpoint(tmp_path / "checkpoint_000003.npz", overrides=["markers.increment_correction=0"])
    assert runner.model.config.solver.backend == "superlu"
    runner.run(steps=3, quiet=True)
    old = _rows(DATA / model / "diagnostics.csv")
    new = _rows(tmp_path / "diagnostics.csv")
    assert [r["step"] for r in new] == [r["step"] for r in old] == [str(i) for i in range(1, 7)]
    for a, b in zip(old, new):
        for key, value in a.items():
            if key.startswith("t_"):  # timings
                continue
            assert _same(key, value, b[key]), f"{model} step {a['step']} column {key}: {b[key]} != {value} (old run)"


def test_checkpoint_of_another_version_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match=rf"format version {VERSION + 1}.*reads version {VERSION}"):
        load_checkpoint(_tampered(tmp_path, version=VERSION + 1))


def _tampered(tmp_path, **changes):
    src = DATA / "falling-block-1e27" / "checkpoint_000003.npz"
    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    meta.update(changes)
    arrays["meta"] = np.array(json.dumps(meta))
    path = tmp_path / "tampered.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("changes,words", [
    ({"time": float("nan")}, "model time is nan"),
    ({"time": float("inf")}, "model time is inf"),
    ({"time": -1.0}, "model time is -1.0"),
    ({"time": "soon"}, "model time is 'soon'"),
    ({"step": -3}, "step is -3"),
    ({"step": 2.5}, "step is 2.5"),
])
def test_damaged_checkpoint_is_refused(tmp_path, changes, words):
    with pytest.raises(CheckpointError, match=re.escape(words)):
        load_checkpoint(_tampered(tmp_path, **changes))
