"""Outputs are in one stated unit system, with their units written beside them (issue #12 item 18).

SI models write SI throughout (coordinates in m, time stamps in s, pressure in Pa), the units in
the ParaView files' field data and in ``diagnostics.csv``'s first line; nondimensional models
say ``nondimensional``. The pressure written is the total pressure referenced to the top surface
and, as its own array, the dynamic pressure.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from fdmm.fields import WRITABLE, written_arrays
from fdmm.output import read_csv
from fdmm.output_units import DIAGNOSTIC_UNITS, GRID_ARRAY_UNITS, MARKER_ARRAY_UNITS, markdown_table
from fdmm.runner import Runner
from fdmm.stepping import DIAGNOSTIC_COLUMNS, Model

pv = pytest.importorskip("pyvista")
ROOT = Path(__file__).resolve().parents[1]
OUT = ["output.every=2", "output.png=false", "output.checkpoint_every=2"]


def _units_line(path: Path) -> dict[str, str]:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# units: "), first
    pairs = re.findall(r"(\w+) \[([^\]]+)\]", first)
    assert [name for name, _ in pairs] == DIAGNOSTIC_COLUMNS  # every column, in the header's order
    return dict(pairs)


def _field_data(data) -> dict[str, str]:
    return {k: str(data.field_data[k][0]) for k in ("unit_system", "units")}


def test_every_output_has_a_unit():
    assert set(DIAGNOSTIC_UNITS) == set(DIAGNOSTIC_COLUMNS)
    assert written_arrays(WRITABLE) <= set(GRID_ARRAY_UNITS)
    assert {"id", "phase", "T"} <= set(MARKER_ARRAY_UNITS)


def test_si_outputs_are_si_with_their_units(small_config, tmp_path):
    model = Model(small_config("falling-block", OUT, nodes=13))
    rows = Runner(model, tmp_path).run(steps=3, quiet=True).rows
    units = _units_line(tmp_path / "diagnostics.csv")
    assert (units["time"], units["vrms"], units["t_solve"], units["markers"]) == ("s", "m/s", "s (wall clock)", "1")
    assert [int(r["step"]) for r in read_csv(tmp_path / "diagnostics.csv")] == [1, 2, 3]
    grid = model.grid
    vti = pv.read(tmp_path / "fields_000002.vti")
    # coordinates in m, not in the display unit (km)
    np.testing.assert_allclose(vti.spacing[:2], (grid.dx, grid.dy), rtol=1e-12)
    np.testing.assert_allclose(vti.bounds[1], grid.x1, rtol=1e-12)
    meta = _field_data(vti)
    assert meta["unit_system"] == "SI"
    assert {"coordinates: m", "time: s", "p: Pa", "p_dynamic: Pa", "velocity: m/s", "rho: kg/m^3"} <= \
        set(meta["units"].split("; "))
    # the time stamps of the collection: model time in s (the state at the start of step 3)
    stamps = [float(t) for t in re.findall(r'timestep="([^"]+)"', (tmp_path / "fields.pvd").read_text())]
    assert stamps[1] == float(rows[1]["time"])
    vtp = pv.read(tmp_path / "markers_000002.vtp")
    assert vtp.points[:, 0].max() > 0.5 * grid.x1 and _field_data(vtp)["units"].startswith("coordinates: m")
    # total pressure referenced to the surface: the weight of the column below the top, ~ rho g (y1 - y)
    ny, nx = grid.shape("centres")
    p = vti.cell_data["p"].reshape(ny, nx)
    p_dyn = vti.cell_data["p_dynamic"].reshape(ny, nx)
    _, yc = grid.coords("centres")
    weight = 3200.0 * 9.81 * (grid.y1 - yc)
    np.testing.assert_allclose(p[0].mean(), weight[0, 0], rtol=0.02)  # the block (3300) adds < 1 %
    assert abs(p_dyn[-1].mean()) < 1e-9 * weight[0, 0]
    assert 0 < np.abs(p_dyn).max() < 0.01 * weight[0, 0]  # the sinking block's dynamic pressure


def test_nondimensional_outputs_say_nondimensional(small_config, tmp_path):
    model = Model(small_config("blankenbach-1a", [*OUT, "output.paraview=true"], nodes=11))
    Runner(model, tmp_path).run(steps=2, quiet=True)
    units = _units_line(tmp_path / "diagnostics.csv")
    assert (units["time"], units["vrms"], units["nu_top"], units["t_solve"]) == \
        ("nondimensional", "nondimensional", "1", "s (wall clock)")
    meta = _field_data(pv.read(tmp_path / "fields_000000.vti"))
    assert meta["unit_system"] == "nondimensional" and "p: nondimensional" in meta["units"]


def test_an_older_checkpoints_time_stamps_are_taken_to_seconds(small_config, tmp_path):
    Runner(Model(small_config("falling-block", OUT, nodes=13)), tmp_path / "a").run(steps=2, quiet=True)
    ck = tmp_path / "a" / "checkpoint_000002.npz"
    with np.load(ck, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    seconds = meta["collections"]["fields"]
    myr = 1e6 * 365.25 * 86400.0  # the model's display unit; older checkpoints stored the stamps in it
    meta["collections"] = {k: [[t / myr, f] for t, f in v] for k, v in meta["collections"].items()}
    del meta["collection_time_scale"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "old.npz", **arrays)
    runner = Runner.from_checkpoint(tmp_path / "old.npz", tmp_path / "b")
    got = runner.pvd["fields"].entries
    assert [f for _, f in got] == [f for _, f in seconds]
    np.testing.assert_allclose([t for t, _ in got], [t for t, _ in seconds], rtol=1e-14)


def test_the_units_table_of_the_docs_is_the_one_written():
    assert markdown_table() in (ROOT / "docs" / "running.md").read_text()
